"""Baseline velocity controllers: linear integral SMC (spec 8.2) and velocity PD (spec 8.1).

Closed loops on the RK4 :class:`auv_dynamics.plant.Plant`, h = 0.01 s, nominal model = truth,
no disturbance, vehicle at rest and the command stepped at t = 0. Measured settling times
(last exit from a band of 1e-3 of the step):

=====================================  ===============================  ====================
step                                   SMC (8.2 defaults) to 1e-3       PD to 1e-3 around
                                                                        its steady state
=====================================  ===============================  ====================
surge 0.5 m/s (box saturates 0-0.6 s)  6.90 s                           3.96 s
yaw 0.05 rad/s                         7.05 s                           4.28 s
sway 0.1 m/s                           6.59 s                           3.87 s
all (0.5, 0.1, 0.1, 0.05, 0.05)        6.90 / 6.59 / 6.59 / 7.08 /      (not run)
                                       7.03 s
=====================================  ===============================  ====================

The SMC error decays as ``exp(-Lambda_s t)`` (1 1/s) down to machine-level values: no
chatter floor, unlike the NTSMC (tests/test_velocity_ntsmc.py). The PD has no integral: its
error settles at the root of ``K_Pv e_v = D(v_d - e_v) (v_d - e_v)`` (3.5 % of a 0.5 m/s surge
step), which is the oracle here.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.optimize import brentq
from velocity_util import closed_loop, H, last_exit, NOMINAL, TRUTH, ZERO

from auv_velocity_ntsmc.limits import TauLimits
from auv_velocity_ntsmc.pd_inner import PdConfig, VelocityPdController
from auv_velocity_ntsmc.smc import SmcConfig, SmcController

# -- linear SMC ----------------------------------------------------------------------------------
SMC_STEPS = {
    'surge': ((0.5, 0, 0, 0, 0), (6.90, 0, 0, 0, 0)),
    'yaw': ((0, 0, 0, 0, 0.05), (0, 0, 0, 0, 7.05)),
    'sway': ((0, 0.1, 0, 0, 0), (0, 6.59, 0, 0, 0)),
    'all': ((0.5, 0.1, 0.1, 0.05, 0.05), (6.90, 6.59, 6.59, 7.08, 7.03)),
}


@pytest.mark.parametrize('case', sorted(SMC_STEPS))
def test_smc_step_settles_to_1e3_of_step(case):
    """Settling to 1e-3 of the step within the measured time + 0.3 s, then the exponential
    decay continues (no chatter floor): below 1e-4 of the step by t = 14 s. What remains
    (about 1e-6 rad/s in pitch in the 'all' case) is the O(h) residual of cancelling the
    model at the samples while g(theta) and C(nu) change within a step."""
    step, measured = (np.array(x, dtype=float) for x in SMC_STEPS[case])
    log = closed_loop(SmcController(SmcConfig(), NOMINAL), step, 14.0)
    for j in np.nonzero(step)[0]:
        assert last_exit(log['t'], log['e'][:, j], 1e-3 * step[j]) <= measured[j] + 0.3
        assert abs(log['e'][-1, j]) < 1e-4 * step[j]
    assert np.all(np.abs(log['e'][:, step == 0]) < 1e-9)


def test_smc_surface_decays_with_boundary_layer_rate():
    """Inside the boundary layer the exact-model loop gives (8.2d) ``s_dot = -(K + kappa/phi)
    s``; sampled with Euler eps this is the factor ``1 - h (K + kappa/phi)`` per step, i.e.
    rate ``-ln(1 - 3.5 h)/h = 3.56 1/s`` for surge (within 3 %)."""
    log = closed_loop(SmcController(SmcConfig(), NOMINAL), (0.5, 0, 0, 0, 0), 4.0)
    s = np.abs(log['s'][:, 0])
    window = (s < 0.5 * SmcConfig().phi) & (s > 1e-4) & (log['t'] > 1.0)
    slope = np.polyfit(log['t'][window], np.log(s[window]), 1)[0]
    a = SmcConfig().boundary_layer_rate[0]
    assert_allclose(-slope, -math.log(1.0 - H * a) / H, rtol=0.03)


def test_smc_single_step_matches_equations():
    rng = np.random.default_rng(5)
    cfg = SmcConfig()
    ctrl = SmcController(cfg, NOMINAL)
    eta, nu = rng.normal(0, 0.1, 5), rng.normal(0, 0.02, 5)
    v_d, v_d_dot = nu + rng.normal(0, 0.01, 5), rng.normal(0, 0.01, 5)
    ctrl.step(0.2, eta, nu, v_d, ZERO)
    eps = ctrl.eps
    res = ctrl.step(H, eta, nu, v_d, v_d_dot)
    e = nu - v_d
    lam, K, kappa = (np.array(x) for x in (cfg.Lambda_s, cfg.K, cfg.kappa))
    s = e + lam * eps
    tau = NOMINAL.m_diag * (v_d_dot - lam * e - K * s - kappa * np.clip(s / cfg.phi, -1, 1))
    tau += NOMINAL.n(eta, nu)
    assert not res.saturated.any()
    assert_allclose(res.s, s, rtol=1e-12)
    assert_allclose(res.tau, tau, rtol=1e-12)
    assert_allclose(ctrl.eps, eps + H * e)
    assert_allclose(res.disturbance_estimate, ZERO)
    ctrl.reset()
    assert_allclose(ctrl.eps, ZERO)


def test_smc_anti_windup_freezes_and_clamps():
    """Same anti-windup as the NTSMC (7.5): eps frozen while surge saturates with e < 0."""
    log = closed_loop(SmcController(SmcConfig(), NOMINAL), (1.5, 0, 0, 0, 0), 12.0)
    sat = log['tau_c'][:, 0] > TauLimits().tau_max[0]
    assert sat[:50].all()
    frozen = sat[:-1] & (log['e'][:-1, 0] < 0)
    assert_allclose(log['eps'][1:, 0][frozen], log['eps'][:-1, 0][frozen], atol=0.0)
    assert np.all(np.abs(log['eps']) <= np.array(SmcConfig().eps_max) + 1e-12)
    assert abs(log['e'][-1, 0]) < 1e-3 * 1.5


# -- velocity PD ---------------------------------------------------------------------------------
PD_STEPS = [(0, 0.5, 3.96), (4, 0.05, 4.28), (1, 0.1, 3.87)]


@pytest.mark.parametrize('dof, size, measured', PD_STEPS)
def test_pd_settles_at_analytic_steady_state(dof, size, measured):
    """Steady error = root of ``K_Pv e_v = (d_l + d_q |v_d - e_v|)(v_d - e_v)``; settling to
    1e-3 of the step around it within the measured time + 0.3 s."""
    step = np.zeros(5)
    step[dof] = size
    log = closed_loop(VelocityPdController(PdConfig()), step, 8.0)
    kp = PdConfig().K_Pv[dof]
    d_l, d_q = TRUTH.linear_damping[dof], TRUTH.quadratic_damping[dof]
    e_v = brentq(lambda x: kp * x - (d_l + d_q * abs(size - x)) * (size - x), 0.0, size)
    assert_allclose(-log['e'][-1, dof], e_v, rtol=1e-4)
    assert last_exit(log['t'], log['e'][:, dof] + e_v, 1e-3 * size) <= measured + 0.3


def test_pd_dirty_derivative_exact_discrete_response():
    """Error ramp ``e_v = a t`` sampled every h: after the first call (x = e_v, no kick) the
    filter obeys ``x_{k+1} = e_k + (x_k - e_k) exp(-h/T_d)``; its steady derivative estimate
    is ``a h / (T_d (1 - exp(-h/T_d)))`` (the zero-order hold of the ramp adds h/2 of lag:
    1.10 a for h = 0.01 s, T_d = 0.05 s)."""
    cfg = PdConfig()
    ctrl = VelocityPdController(cfg)
    a = 0.2
    taus = []
    for k in range(100):
        v_d = np.full(5, a * k * H)
        taus.append(ctrl.step(H, ZERO, ZERO, v_d, ZERO).tau_unsaturated)
    taus = np.array(taus)
    assert_allclose(taus[0], ZERO, atol=0.0)                       # no derivative kick
    phi = math.exp(-H / cfg.T_d)
    x, expected = 0.0, []
    for k in range(100):
        e = a * k * H
        expected.append(np.array(cfg.K_Pv) * e + np.array(cfg.K_Dv) * (e - x) / cfg.T_d)
        x = e + (x - e) * phi
    assert_allclose(taus, np.array(expected), rtol=1e-12, atol=1e-12)
    d_ss = a * H / (cfg.T_d * (1.0 - phi))
    assert_allclose((taus[-1] - np.array(cfg.K_Pv) * a * 99 * H) / np.array(cfg.K_Dv), d_ss,
                    rtol=1e-6)


def test_pd_result_conventions():
    ctrl = VelocityPdController(PdConfig())
    res = ctrl.step(H, ZERO, np.array([0.1, 0, 0, 0, 0]), np.array([0.3, 0, 0, 0, 0]), ZERO)
    assert_allclose(res.e, [-0.2, 0, 0, 0, 0])                     # e = nu - v_d
    assert_allclose(res.tau, [80.0, 0, 0, 0, 0])                   # K_Pv e_v
    for field in (res.s, res.eps, res.disturbance_estimate):
        assert_allclose(field, ZERO)
    big = ctrl.step(H, ZERO, ZERO, np.array([0, 0, 0, 0, 2.0]), ZERO)
    assert big.saturated.tolist() == [False] * 4 + [True] and big.tau[4] == 100.0


# -- error paths ---------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, match', [
    ({'Lambda_s': (1, 1, 1, 1)}, r'Lambda_s: expected shape \(5,\)'),
    ({'Lambda_s': (1, 1, 1, 1, -1)},
     r'Lambda_s: expected .* every entry > 0, got -1.0 at index 4'),
    ({'K': (0, 1, 1, 1, 1)}, r'K: expected shape \(5,\) with every entry > 0, got 0.0 at index 0'),
    ({'kappa': (-0.1, 0, 0, 0, 0)}, r'kappa: expected .* every entry >= 0, got -0.1 at index 0'),
    ({'phi': -0.02}, r'phi: expected a finite number > 0, got -0.02'),
    ({'eps_max': (1, 1, 1, 1, np.nan)},
     r'eps_max: expected .* finite numbers, got NaN at index 4'),
    ({'limits': None}, r'limits: expected TauLimits'),
])
def test_smc_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SmcConfig(**kwargs)


@pytest.mark.parametrize('kwargs, match', [
    ({'K_Pv': (400, 600, 600, 150)}, r'K_Pv: expected shape \(5,\)'),
    ({'K_Pv': (400, 600, -600, 150, 150)},
     r'K_Pv: expected .* every entry > 0, got -600.0 at index 2'),
    ({'K_Dv': (20, 30, 30, 5, -5)}, r'K_Dv: expected .* every entry >= 0, got -5.0 at index 4'),
    ({'T_d': 0.0}, r'T_d: expected a finite number > 0, got 0.0'),
    ({'T_d': 'slow'}, r'T_d: expected a number'),
])
def test_pd_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PdConfig(**kwargs)


@pytest.mark.parametrize('make', [
    lambda: SmcController(SmcConfig(), NOMINAL),
    lambda: VelocityPdController(PdConfig()),
])
@pytest.mark.parametrize('override, match', [
    ({'dt': -0.01}, r'dt: expected a finite number > 0 \[s\], got -0.01'),
    ({'eta': np.zeros(4)}, r'eta: expected shape \(5,\)'),
    ({'nu': [0, 0, np.nan, 0, 0]}, r'nu: expected .* finite numbers, got NaN at index 2'),
    ({'v_d': np.ones((5, 5))}, r'v_d: expected shape \(5,\)'),
    ({'v_d_dot': [np.inf] * 5}, r'v_d_dot: expected .* finite numbers, got Inf at index 0'),
    ({'tau_applied': [0, 0, 0]}, r'tau_applied: expected shape \(5,\)'),
])
def test_baseline_step_input_errors(make, override, match):
    args = {'dt': H, 'eta': ZERO, 'nu': ZERO, 'v_d': ZERO, 'v_d_dot': ZERO, 'tau_applied': None}
    args.update(override)
    with pytest.raises(ValueError, match=match):
        make().step(**args)


@pytest.mark.parametrize('call, match', [
    (lambda: SmcController(PdConfig(), NOMINAL), r'config: expected SmcConfig'),
    (lambda: SmcController(SmcConfig(), TRUTH), r'nominal: expected VehicleModel'),
    (lambda: VelocityPdController(SmcConfig()), r'config: expected PdConfig'),
])
def test_baseline_constructor_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()
