"""NTSMC velocity controller (MODEL_SPEC 7.2, 7.5), force box and command prefilter (4.4, 5.9).

Closed loops run the real RK4 :class:`auv_dynamics.plant.Plant` at h = 0.01 s with the controller
called every step (spec 11). Oracles are analytic: the finite-time bound of the terminal
surface, the decay rate of the linear SMC, the discrete-time chatter bound derived below and
the first-order step response of the prefilter.

Discrete-time chatter floor (a finding, not a tuning artefact). With the nominal model exact
the sampled error obeys ``e_{k+1} = e_k - h (c sig(e_k)^(1/3) + b_k)`` with
``c = (beta/alpha) delta`` and a slowly varying bias ``b = K s + kappa tanh(s/gamma)``. Its
slope is unbounded at ``e = 0``, so the loop cannot settle at 0: it settles on a period-2 (or,
for some biases, irregular) oscillation. A period-2 orbit with constant ``b`` has amplitude at
most ``E = (2 h c / 3)^(3/2)`` (maximised over ``b``); a scan of the scalar map over ``b``
gives at most ``1.21 E`` for every orbit. ``E`` = 7.2e-4 m/s (surge, sway, heave; delta = 2)
and 2.5e-4 rad/s (pitch, yaw; delta = 1). The tests use the band ``1.3 E`` (margin for the
plant terms the scalar map leaves out). Consequence: with the spec 7.4 gains the criterion
"error below 1e-3 of the step" is reachable by the NTSMC only for steps larger than
``1.3 E / 1e-3`` (0.94 m/s, 0.33 rad/s); for the 0.5 m/s and 0.05 rad/s steps here the NTSMC
settles into the chatter band instead, and the force chatters by about +-20 N in surge at the
Nyquist rate. The linear SMC has no such floor (see tests/test_velocity_baselines.py).

Measured with the nominal model = truth, no disturbance (h = 0.01 s; settling time = last exit
from the band ``max(1e-3 |step|, 1.3 E)``):

=========================================  =======================  ========================
step (v_d from 0, vehicle at rest)         NTSMC settling time      ``|s| < gamma`` from
=========================================  =======================  ========================
surge 0.5 m/s (box saturates 0-0.66 s)     0.89 s                   0.59 s
yaw 0.05 rad/s                             0.30 s                   0 s (starts inside)
all (0.5, 0.1, 0.1, 0.05, 0.05)            0.89 / 0.23 / 0.23 /     0.59 s (surge), others
                                           0.30 / 0.30 s            from 0 s
=========================================  =======================  ========================

The linear SMC (spec 8.2 defaults) needs 6.6-7.1 s to reach 1e-3 of the same steps.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from velocity_util import closed_loop, H, last_exit, NOMINAL, profile, TRUTH, ZERO

from auv_dynamics.model import VehicleModel
from auv_velocity_ntsmc.limits import TauLimits, VelocityControlResult
from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
from auv_velocity_ntsmc.prefilter import CommandPrefilter
from auv_velocity_ntsmc.rbf import RbfConfig
from auv_velocity_ntsmc.sig import sig
from auv_velocity_ntsmc.smc import SmcConfig, SmcController
from auv_velocity_ntsmc.windup import windup_freeze, windup_integral

#: Period-2 chatter bound E = (2 h c / 3)^(3/2), c = (beta/alpha) delta (module docstring).
CHATTER = (2.0 * H * 0.6 * np.array(NtsmcConfig().delta) / 3.0) ** 1.5
BAND = 1.3 * CHATTER



# -- closed loop, exact model --------------------------------------------------------------------
STEPS = {
    'surge': ((0.5, 0.0, 0.0, 0.0, 0.0), (0.89,) + (0.0,) * 4),
    'yaw': ((0.0, 0.0, 0.0, 0.0, 0.05), (0.0,) * 4 + (0.30,)),
    'all': ((0.5, 0.1, 0.1, 0.05, 0.05), (0.89, 0.23, 0.23, 0.30, 0.30)),
}


@pytest.mark.parametrize('case', sorted(STEPS))
def test_step_settles_into_band_and_reaches_boundary_layer(case):
    """Velocity steps converge; settling times (last exit from the band) as in the table.

    The assertion allows 0.3 s above the measured time; the band is ``max(1e-3 |step|,
    1.3 E)``, and once inside the error stays there for the remaining 9 s. The sliding
    variable enters the boundary layer ``|s| < gamma`` in finite time and stays.
    """
    step, measured = STEPS[case]
    step = np.array(step)
    ctrl = NtsmcController(NtsmcConfig(), NOMINAL)
    log = closed_loop(ctrl, step, 10.0)
    band = np.maximum(1e-3 * np.abs(step), BAND)
    for j in range(5):
        t_settle = last_exit(log['t'], log['e'][:, j], band[j])
        assert t_settle <= measured[j] + 0.3, (j, t_settle)
        assert last_exit(log['t'], log['s'][:, j], NtsmcConfig().gamma) <= 1.0
    # The floor is real: the error keeps oscillating at the predicted order of magnitude.
    moving = np.abs(step) > 0
    peak = np.abs(log['e'][500:, moving]).max(axis=0)
    assert np.all(peak > 0.5 * CHATTER[moving]) and np.all(peak <= BAND[moving])


@pytest.mark.parametrize('dof, size', [(0, 0.1), (4, 0.05)])
def test_finite_time_reaching_versus_exponential_smc(dof, size):
    """Terminal surface: finite time; linear SMC: exponential with its predicted rate.

    Unsaturated steps (0.1 m/s surge, 0.05 rad/s yaw). Criteria:

    * NTSMC: the error enters the chatter band no later than the comparison-lemma bound
      ``t_f = 1.5 |step|^(2/3) / c`` of ``e_dot = -c sig(e)^(1/3)`` (the other terms of 7.2c
      only speed it up; measured 0.23 s / 0.29 s vs bound 0.27 s / 0.34 s), and faster than
      half the time an exponential with the loop's own *initial* decay rate
      ``lambda_0 = -ln(e_1/e_0)/h`` would need: the decay rate grows as ``|e|`` shrinks, the
      signature of finite-time convergence.
    * SMC (same K, kappa and boundary layer phi = gamma, Lambda_s = 1): ``ln|e|`` falls on a
      straight line of slope ``-min(Lambda_s, K + kappa/phi) = -1 1/s`` (within 2 %) over
      4 decades, and it needs longer than that initial-rate exponential.
    """
    step = np.zeros(5)
    step[dof] = size
    nt = closed_loop(NtsmcController(NtsmcConfig(), NOMINAL), step, 3.0)
    smc = closed_loop(SmcController(SmcConfig(), NOMINAL), step, 12.0)
    c = 0.6 * NtsmcConfig().delta[dof]
    assert np.all(nt['tau'][:, dof] == nt['tau_c'][:, dof])          # no saturation
    t_hit = last_exit(nt['t'], nt['e'][:, dof], BAND[dof])
    assert t_hit <= 1.5 * size ** (2.0 / 3.0) / c
    lam0 = -math.log(abs(nt['e'][1, dof] / nt['e'][0, dof])) / H
    assert t_hit < 0.5 * math.log(size / BAND[dof]) / lam0
    # Linear SMC: exponential tail with the predicted rate.
    e = np.abs(smc['e'][:, dof])
    tail = (e < 1e-2 * size) & (e > 1e-6 * size) & (smc['t'] > 1.0)
    slope = np.polyfit(smc['t'][tail], np.log(e[tail]), 1)[0]
    rate = min(SmcConfig().Lambda_s[dof], SmcConfig().boundary_layer_rate[dof])
    assert_allclose(-slope, rate, rtol=0.02)
    lam0_smc = -math.log(abs(smc['e'][1, dof] / smc['e'][0, dof])) / H
    t_smc = last_exit(smc['t'], smc['e'][:, dof], 1e-3 * size)
    assert t_smc > math.log(1e3) / lam0_smc


def test_step_under_model_mismatch_stays_bounded():
    """Plant +20 % added mass, +30 % damping: smooth profile tracked within the chatter band.

    ``nominal = truth.with_model_error(1/1.2, 1/1.3)``. The terminal term rejects the model
    error as a residual ``((M_hat^-1 Theta_tilde) / c)^3``, far below the chatter band, so
    the error stays at the band (RMS over 10-40 s below ``1.3 E``) for every DOF.
    """
    nominal = VehicleModel(TRUTH.with_model_error(1.0 / 1.2, 1.0 / 1.3))
    log = closed_loop(NtsmcController(NtsmcConfig(), nominal), profile, 40.0)
    rms = np.sqrt(np.mean(log['e'][log['t'] >= 10.0] ** 2, axis=0))
    assert np.all(rms < BAND), rms


# -- anti-windup (7.5) ---------------------------------------------------------------------------
def test_eps_frozen_while_saturated_and_clamped():
    """A 1.5 m/s surge step saturates the box: eps is frozen while the surge DOF is saturated
    and e would drive it further, never leaves +-eps_max, and the loop still converges."""
    ctrl = NtsmcController(NtsmcConfig(), NOMINAL)
    step = np.array([1.5, 0.0, 0.0, 0.0, 0.0])
    log = closed_loop(ctrl, step, 15.0)
    sat = log['tau_c'][:, 0] > TauLimits().tau_max[0]
    assert sat[:50].all()                                          # saturated at the start
    frozen = sat[:-1] & (log['e'][:-1, 0] < 0)
    assert_allclose(log['eps'][1:, 0][frozen], log['eps'][:-1, 0][frozen], atol=0.0)
    assert np.all(np.abs(log['eps']) <= np.array(NtsmcConfig().eps_max) + 1e-12)
    assert abs(log['e'][-1, 0]) <= BAND[0]


def test_tau_applied_refines_the_freeze():
    """A deficit reported by the allocator (previous tau not delivered) freezes eps of that
    DOF when e pushes further; without the argument the box alone decides."""
    eta = ZERO
    nu = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    v_d = np.array([0.05, 0.0, 0.0, 0.0, 0.0])                     # e_u = -0.05 < 0
    for applied, expect_frozen in ((None, False), ('deficit', True)):
        ctrl = NtsmcController(NtsmcConfig(), NOMINAL)
        first = ctrl.step(H, eta, nu, v_d, ZERO)
        assert not first.saturated.any()
        tau_applied = None if applied is None else first.tau - np.array([5.0, 0, 0, 0, 0])
        ctrl.step(H, eta, nu, v_d, ZERO, tau_applied=tau_applied)
        eps_u = ctrl.eps[0]
        assert bool(eps_u == pytest.approx(-0.05 * H)) == expect_frozen


def test_windup_freeze_direction():
    excess = np.array([10.0, 10.0, -10.0, -10.0, 1e-9])
    e = np.array([-0.1, 0.1, 0.1, -0.1, -0.1])
    assert windup_freeze(excess, e).tolist() == [True, False, True, False, False]


def test_windup_integral_holds_advances_and_clamps():
    """The one conditional integration of both sliding-mode laws, worked out by hand."""
    eps = np.array([0.5, 0.5, 0.95, -0.95, 0.0])
    e = np.array([-0.1, 0.1, 10.0, -10.0, 0.2])
    eps_max = np.array([1.0, 1.0, 1.0, 1.0, 0.0])
    excess = np.array([10.0, 10.0, 0.0, 0.0, 0.0])       # DOF 0 pushes further: frozen
    freeze, nxt = windup_integral(eps, e, 0.01, eps_max, excess)
    assert freeze.tolist() == [True, False, False, False, False]
    assert nxt.tolist() == [0.5, 0.5 + 0.01 * 0.1, 1.0, -1.0, 0.0]   # held, Euler, clamped
    applied = np.array([0.0, -10.0, 0.0, 0.0, 0.0])      # the allocator fell short on DOF 1
    freeze, nxt = windup_integral(eps, e, 0.01, eps_max, excess, applied)
    assert freeze.tolist() == [True, True, False, False, False]
    assert nxt[:2].tolist() == [0.5, 0.5]


# -- law (7.2) -----------------------------------------------------------------------------------
def test_single_step_matches_equations():
    """One step against eqs. 7.2b-c written out by hand (random state, RBF off)."""
    rng = np.random.default_rng(3)
    cfg = NtsmcConfig()
    ctrl = NtsmcController(cfg, NOMINAL)
    eta, nu = rng.normal(0, 0.1, 5), rng.normal(0, 0.02, 5)
    v_d, v_d_dot = nu + rng.normal(0, 0.01, 5), rng.normal(0, 0.01, 5)
    assert not ctrl.step(0.3, eta, nu, v_d, ZERO).saturated.any()  # eps = 0.3 e_0
    eps = ctrl.eps
    res = ctrl.step(H, eta, nu, v_d, v_d_dot)
    assert not res.saturated.any()
    e = nu - v_d
    delta, K, kappa = (np.array(x) for x in (cfg.delta, cfg.K, cfg.kappa))
    s = eps + np.abs(e) ** (5 / 3) * np.sign(e) / delta
    tau = NOMINAL.m_diag * (v_d_dot - 0.6 * delta * np.cbrt(e) - K * s
                            - kappa * np.tanh(s / cfg.gamma)) + NOMINAL.n(eta, nu)
    assert_allclose(res.s, s, rtol=1e-12)
    assert_allclose(res.tau_unsaturated, tau, rtol=1e-12)
    assert_allclose(res.tau, np.clip(tau, TauLimits().tau_min, TauLimits().tau_max))
    assert_allclose(res.eps, eps)
    assert_allclose(ctrl.eps, np.clip(eps + H * e, -np.array(cfg.eps_max), cfg.eps_max))
    assert_allclose(ctrl.rho(e), (5 / 3) / delta * np.abs(e) ** (2 / 3))
    assert isinstance(res, VelocityControlResult) and res.rbf_weight_norm == 0.0
    ctrl.reset()
    assert_allclose(ctrl.eps, ZERO)


def test_sig_is_odd_and_real():
    x = np.array([-8.0, -1.0, 0.0, 1.0, 27.0])
    assert_allclose(sig(x, 1 / 3), [-2.0, -1.0, 0.0, 1.0, 3.0])
    assert_allclose(sig(-x, 5 / 3), -sig(x, 5 / 3))


def test_rbf_disabled_is_the_plain_law():
    args = (H, ZERO, np.full(5, 0.1), ZERO, ZERO)
    plain = NtsmcController(NtsmcConfig(), NOMINAL).step(*args)
    off = NtsmcController(NtsmcConfig(), NOMINAL, RbfConfig(enabled=False))
    res = off.step(*args)
    assert off.rbf is None
    assert_allclose(res.tau, plain.tau)
    assert_allclose(res.disturbance_estimate, ZERO)


# -- force box and prefilter ---------------------------------------------------------------------
def test_tau_limits_defaults_and_paper_preset():
    lim = TauLimits()
    assert lim.tau_max == (135.0, 270.0, 270.0, 100.0, 100.0)
    assert lim.tau_min == (-90.0, -180.0, -180.0, -100.0, -100.0)
    paper = TauLimits.paper_literal()
    assert paper.tau_max[3:] == (20.0, 20.0) and paper.tau_min[3:] == (-20.0, -20.0)
    tau, sat = lim.clip(np.array([200.0, -200.0, 0.0, 100.0, -101.0]))
    assert_allclose(tau, [135.0, -180.0, 0.0, 100.0, -100.0])
    assert sat.tolist() == [True, True, False, False, True]


@pytest.mark.parametrize('T_f', [0.25, 0.1])
def test_prefilter_matches_first_order_step_response(T_f):
    """Unit step held from t = 0: ``v_df = 1 - exp(-t/T_f)``, ``v_df_dot = exp(-t/T_f)/T_f``
    at every sample (exact discretisation), and two half steps equal one full step."""
    pf = CommandPrefilter(T_f)
    pf.reset(ZERO)
    step = np.array([1.0, -0.5, 0.2, 0.1, -0.05])
    t = np.arange(200) * H
    out = np.array([pf.step(H, step) for _ in t])
    assert_allclose(out[:, 0], (1.0 - np.exp(-t / T_f))[:, None] * step, rtol=1e-12, atol=1e-15)
    assert_allclose(out[:, 1], (np.exp(-t / T_f) / T_f)[:, None] * step, rtol=1e-9, atol=1e-12)
    a, b = CommandPrefilter(T_f), CommandPrefilter(T_f)
    a.step(0.02, step)
    b.step(0.01, step)
    b.step(0.01, step)
    assert_allclose(a.state, b.state, rtol=1e-14)


def test_prefilter_pass_through_and_reset():
    pf = CommandPrefilter(0.0)
    v, v_dot = pf.step(H, [0.3, 0, 0, 0, 0.1])
    assert_allclose(v, [0.3, 0, 0, 0, 0.1])
    assert_allclose(v_dot, ZERO)
    pf = CommandPrefilter()
    pf.reset([0.2, 0, 0, 0, 0])
    v, v_dot = pf.step(H, [0.2, 0, 0, 0, 0])
    assert_allclose(v, [0.2, 0, 0, 0, 0])
    assert_allclose(v_dot, ZERO)


# -- error paths ---------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, exc, match', [
    ({'alpha': 4, 'beta': 3}, ValueError, r'alpha: must be odd'),
    ({'alpha': 5, 'beta': 2}, ValueError, r'beta: must be odd'),
    ({'alpha': 7, 'beta': 3}, ValueError, r'alpha/beta: must lie in \(1, 2\)'),
    ({'alpha': 3, 'beta': 5}, ValueError, r'alpha/beta: must lie in \(1, 2\)'),
    ({'alpha': 3, 'beta': 3}, ValueError, r'alpha/beta'),
    ({'alpha': 5.5}, ValueError, r'alpha: must be a positive odd integer'),
    ({'beta': -3}, ValueError, r'beta: must be a positive odd integer'),
    ({'delta': (2, 2, 2, 1)}, ValueError, r'delta: expected shape \(5,\)'),
    ({'delta': (2, 2, 2, 1, 0)}, ValueError,
     r'delta: expected .* every entry > 0, got 0.0 at index 4'),
    ({'K': (1, 1, -1, 1, 1)}, ValueError, r'K: expected .* every entry > 0, got -1.0 at index 2'),
    ({'kappa': (0.05,) * 4 + (-0.01,)}, ValueError,
     r'kappa: expected .* every entry >= 0, got -0.01 at index 4'),
    ({'gamma': 0.0}, ValueError, r'gamma: expected a finite number > 0, got 0.0'),
    ({'gamma': float('nan')}, ValueError, r'gamma: expected a finite number > 0, got NaN'),
    ({'eps_max': (1, 1, 1, -0.3, 0.3)}, ValueError,
     r'eps_max: expected .* every entry >= 0, got -0.3 at index 3'),
    ({'eps_max': [[1, 1, 1, 0.3, 0.3]]}, ValueError, r'eps_max: expected shape \(5,\)'),
    ({'limits': (135, 270)}, ValueError, r'limits: expected TauLimits'),
])
def test_ntsmc_config_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        NtsmcConfig(**kwargs)


@pytest.mark.parametrize('kwargs, exc, match', [
    ({'tau_max': (1, 2, 3)}, ValueError, r'tau_max: expected shape \(5,\)'),
    ({'tau_min': (0, 0, 0, 0, float('nan'))}, ValueError,
     r'tau_min: expected .* finite numbers, got NaN at index 4'),
    ({'tau_min': (-90, -180, 300, -100, -100)}, ValueError, r'tau_min: every entry must be <'),
])
def test_tau_limits_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        TauLimits(**kwargs)


NAN5 = np.array([0.0, np.nan, 0.0, 0.0, 0.0])


@pytest.mark.parametrize('override, exc, match', [
    ({'dt': 0.0}, ValueError, r'dt: expected a finite number > 0 \[s\], got 0.0'),
    ({'dt': float('nan')}, ValueError, r'dt: expected a finite number > 0 \[s\], got NaN'),
    ({'dt': 'fast'}, ValueError, r'dt: expected a number'),
    ({'eta': np.zeros(6)}, ValueError, r'eta: expected shape \(5,\), got shape \(6,\)'),
    ({'nu': NAN5}, ValueError, r'nu: expected shape \(5,\) of finite numbers, got NaN at index 1'),
    ({'v_d': [0.0, np.inf, 0.0, 0.0, 0.0]}, ValueError,
     r'v_d: expected .* finite numbers, got Inf at index 1'),
    ({'v_d_dot': np.zeros((5, 1))}, ValueError, r'v_d_dot: expected shape \(5,\)'),
    ({'tau_applied': NAN5}, ValueError,
     r'tau_applied: expected .* finite numbers, got NaN at index 1'),
    ({'nu': 'abc'}, ValueError, r"nu: expected shape \(5,\) of numbers, got 'abc'"),
])
def test_step_input_errors(override, exc, match):
    ctrl = NtsmcController(NtsmcConfig(), NOMINAL, RbfConfig())
    args = {'dt': H, 'eta': ZERO, 'nu': ZERO, 'v_d': ZERO, 'v_d_dot': ZERO, 'tau_applied': None}
    args.update(override)
    with pytest.raises(exc, match=match):
        ctrl.step(**args)
    assert_allclose(ctrl.eps, ZERO)                                # state untouched


@pytest.mark.parametrize('args, exc, match', [
    ((NtsmcConfig(), TRUTH), ValueError, r'nominal: expected VehicleModel'),
    (({'alpha': 5}, NOMINAL), ValueError, r'config: expected NtsmcConfig'),
    ((NtsmcConfig(), NOMINAL, {'n': 15}), ValueError, r'rbf: expected RbfConfig'),
])
def test_controller_constructor_errors(args, exc, match):
    with pytest.raises(exc, match=match):
        NtsmcController(*args)


@pytest.mark.parametrize('call, match', [
    (lambda: CommandPrefilter(-0.1), r'T_f: expected a finite number >= 0, got -0.1'),
    (lambda: CommandPrefilter().reset([0.0, 0.0]), r'v0: expected shape \(5,\)'),
    (lambda: CommandPrefilter().step(H, NAN5),
     r'v_d: expected shape \(5,\) of finite numbers, got NaN at index 1'),
    (lambda: CommandPrefilter().step(-H, ZERO), r'dt: expected a finite number > 0 \[s\]'),
])
def test_prefilter_and_helper_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()
