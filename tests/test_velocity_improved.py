"""The improved velocity loop against the acceptance criteria of issue 4.

"Improved" = the NTSMC of spec 7.2 with the linear zone (``linear_zone = 0.5``) and the RBF
compensator driven by the velocity error inside that zone (``signal = 'error'``,
``Gamma = 20`` 1/s^2): the velocity loop of ``mpc_apso_ntsmc_improved``
(config/controllers.yaml). The spec's own design (pure power law, ``rho s`` learning signal)
is tested in tests/test_velocity_ntsmc.py and tests/test_velocity_rbf.py, where it misses two
of the criteria (chatter floor at h = 0.01 s; no RMS benefit of the compensator).

Why the error signal (docs/DESIGN.md has the derivation): with ``g(x) = K x + kappa
tanh(x/gamma)`` and ``G' = g``, the function ``V = 1/2 e^2 + G(eps) + 1/2 w~^T w~ / Gamma``
has ``V_dot = -c e phi(e) - e (g(s) - g(eps)) - e epsilon`` under ``w_dot = -Gamma h e``
(``phi`` the terminal term, with or without the linear zone, ``epsilon`` the approximation
error; ``s - eps`` has the sign of ``e`` and ``g`` is increasing, so the first two terms are
<= 0). The spec's ``rho s`` law vanishes as ``|e|^(2/3)``, which is why it learns in minutes
instead of seconds. The weights adapt only inside the linear zone (``|e_j| < e0_j``); outside,
the terminal law reaches the zone in finite time with the weights held, which keeps the
adaptive integral from winding up in large transients (without the gate: 46 % overshoot on a
0.05 rad/s yaw step; with it 0.6 %).

What the weights do (measured, and asserted below so that the claim in the docs cannot rot):
the benefit is adaptive feedback, not a stored model. Inside the linear zone the error
integral ``eps`` has a slow mode: the closed loop is ``e_dot = -(r/h) e - (K + kappa/gamma)
eps``, poles -49.9 and -0.07 1/s for the 7.4 gains. The error-driven weights add an integral
gain ``Gamma ||h||^2`` (``||h||^2`` = 5.88 near ``z = 0``) and move the slow pole to -2.55
1/s. Weights learned over 300 s and then frozen give no benefit on the same profile (RMS
ratio 0.99-1.12 per DOF).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from velocity_util import closed_loop, H, last_exit, noisy_hour, NOMINAL, profile, TRUTH

from auv_dynamics.model import VehicleModel
from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
from auv_velocity_ntsmc.rbf import RbfConfig
from auv_velocity_ntsmc.smc import SmcConfig, SmcController

LOOP = NtsmcConfig(linear_zone=0.5)
RBF = RbfConfig(signal='error', gamma_w=(20.0,) * 5)
MISMATCH = VehicleModel(TRUTH.with_model_error(1.0 / 1.2, 1.0 / 1.3))
TAU_D = np.array([20.0, 0.0, 0.0, 0.0, 5.0])                      # [N, N m], to the plant
V_CRUISE = np.array([0.5, 0.0, 0.0, 0.0, 0.05])


def improved(nominal=NOMINAL, loop=LOOP, rbf=RBF):
    return NtsmcController(loop, nominal, rbf)


# -- nominal model, velocity steps ----------------------------------------------------------------
#: Step (from rest) and measured time after which |e_j| <= 1e-3 |step_j| for good [s].
STEPS = {
    'surge': ((0.5, 0.0, 0.0, 0.0, 0.0), (1.10, 0, 0, 0, 0)),
    'yaw': ((0.0, 0.0, 0.0, 0.0, 0.05), (0, 0, 0, 0, 1.06)),
    'all': ((0.5, 0.1, 0.1, 0.05, 0.05), (1.10, 1.22, 1.21, 1.12, 1.17)),
}


@pytest.mark.parametrize('case', sorted(STEPS))
def test_step_error_below_a_thousandth_of_the_step(case, report):
    """Exact model, no disturbance: every stepped DOF stays below 1e-3 of its step from the
    measured settling time (+0.3 s allowed) to the end of 10 s; unstepped DOFs stay below
    1e-6; the overshoot is below 1 % of the step (measured 0.1 % surge); the force does not
    chatter (largest step-to-step change over the last 2 s below 0.05 N / N m, against
    +-20 N for the pure power law)."""
    step, measured = STEPS[case]
    step = np.array(step)
    log = closed_loop(improved(), step, 10.0)
    settle = []
    for j in range(5):
        band = 1e-3 * abs(step[j]) if step[j] else 1e-6
        t_settle = last_exit(log['t'], log['e'][:, j], band)
        assert t_settle <= measured[j] + 0.3, (j, t_settle)
        settle.append(t_settle)
        if step[j]:
            assert np.max(np.sign(step[j]) * log['e'][:, j]) < 0.01 * abs(step[j])
    assert np.abs(np.diff(log['tau'][-200:], axis=0)).max() < 0.05
    report(f'improved velocity loop, step {case}: settling to 1e-3 of the step [s]',
           {d: settle[j] for j, d in enumerate('uvwqr') if step[j]})


@pytest.mark.parametrize('dof, size', [(0, 0.1), (4, 0.05)])
def test_finite_time_reaching_of_the_linear_zone(dof, size):
    """Outside the zone the law is the terminal one: ``|e|`` reaches ``e0`` no later than the
    comparison bound ``1.5 (|step|^(2/3) - e0^(2/3)) / c`` of ``e_dot = -c sig(e)^(1/3)``;
    the linear SMC (spec 8.2 defaults, exponential) needs longer for the same distance than
    an exponential at its own initial decay rate ``lambda_0 = -ln(e_1/e_0)/h``."""
    step = np.zeros(5)
    step[dof] = size
    e0 = improved().zone_edge(H)[dof]      # checked in tests/test_velocity_linear_zone.py
    nt = closed_loop(improved(), step, 3.0)
    smc = closed_loop(SmcController(SmcConfig(), NOMINAL), step, 12.0)
    c = LOOP.delta[dof] / LOOP.ratio
    t_zone = last_exit(nt['t'], nt['e'][:, dof], e0)
    assert t_zone <= 1.5 * (size ** (2.0 / 3.0) - e0 ** (2.0 / 3.0)) / c
    lam0_smc = -math.log(abs(smc['e'][1, dof] / smc['e'][0, dof])) / H
    assert last_exit(smc['t'], smc['e'][:, dof], e0) > math.log(size / e0) / lam0_smc


# -- constant unknown disturbance -----------------------------------------------------------------
def test_estimate_converges_to_a_constant_wrench():
    """20 N surge and 5 N m yaw on the plant, vehicle at the commanded cruise: the estimate is
    within 10 % of ``-tau_d`` from 5 s to 60 s (measured: within 10 % from 1.1 s / 1.0 s;
    95 % / 97 % at 60 s, sigma-modification keeps it slightly short), near zero elsewhere."""
    log = closed_loop(improved(), V_CRUISE, 60.0, tau_d=TAU_D, nu0=V_CRUISE)
    late = log['t'] >= 5.0
    for j in (0, 4):
        assert_allclose(log['theta'][late, j], -TAU_D[j], rtol=0.10)
    assert np.abs(log['theta'][:, 1:4]).max() < 0.05 * TAU_D.max()


def test_steady_error_with_the_compensator_a_fifth_of_without():
    """Error integral disabled (``eps_max = 0``), so that only the compensator can remove the
    offset: without it the terminal line leaves the steady offset ``tau_d / (M_hat c k)``
    (``c k = linear_zone / h``, ``k`` the slope of the line); with it the mean error over
    20-30 s is at most a fifth of that (measured 1.8e-3 m/s -> 8e-6 m/s,
    1.0e-3 rad/s -> 4.5e-6 rad/s)."""
    loop = NtsmcConfig(linear_zone=0.5, eps_max=(0.0,) * 5)
    plain = closed_loop(improved(loop=loop, rbf=None), V_CRUISE, 30.0, tau_d=TAU_D,
                        nu0=V_CRUISE)
    comp = closed_loop(improved(loop=loop), V_CRUISE, 30.0, tau_d=TAU_D, nu0=V_CRUISE)
    late = plain['t'] >= 20.0
    gain = loop.linear_zone / H                     # c k of the zone: 50 1/s
    for j in (0, 4):
        mean_plain = plain['e'][late, j].mean()
        # Balance of the closed loop inside the zone: c k e = tau_d / M_hat (the K and kappa
        # terms act on s = delta^-1 sig(e)^(5/3), ~1e-5 of e here, and are left out).
        assert_allclose(mean_plain, TAU_D[j] / NOMINAL.m_diag[j] / gain, rtol=0.02)
        assert abs(comp['e'][late, j].mean()) <= 0.2 * abs(mean_plain)


# -- model mismatch -------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def mismatch():
    """Plant +20 % added mass, +30 % damping vs nominal; smooth profile, RMS over 20-60 s."""
    out = {}
    for name, rbf in (('rbf', RBF), ('off', None)):
        ctrl = improved(MISMATCH, rbf=rbf)
        log = closed_loop(ctrl, profile, 60.0)
        out[name] = np.sqrt(np.mean(log['e'][log['t'] >= 20.0] ** 2, axis=0))
        out[name + '_max'] = np.abs(log['e']).max(axis=0)
    return out


def test_compensator_reduces_the_error_under_mismatch(mismatch, report):
    """Bounded (max |e| below 0.01 m/s, rad/s in both runs) and the compensator takes the RMS
    error down to at most half per DOF (measured ratio 0.10-0.14)."""
    for name in ('rbf', 'off'):
        assert np.all(mismatch[name + '_max'] < 0.01), (name, mismatch[name + '_max'])
    ratio = mismatch['rbf'] / mismatch['off']
    assert np.all(ratio <= 0.5), ratio
    report('improved velocity loop under +20 % added mass / +30 % damping: RMS ratio '
           'RBF on/off', {d: float(r) for d, r in zip('uvwqr', ratio, strict=True)})


def test_benefit_is_adaptive_feedback_not_a_stored_model(mismatch):
    """Weights learned over 300 s, then frozen (``Gamma`` ~ 0) in a fresh run of the same
    profile: the RMS error is that of the loop without compensator (ratio 0.8-1.3 per DOF;
    measured 0.99-1.12), far from the 0.10-0.14 while adapting."""
    learner = improved(MISMATCH)
    closed_loop(learner, profile, 300.0)
    # Projection with a huge radius: no leakage, so the loaded weights stay as learned.
    frozen = improved(MISMATCH, rbf=RbfConfig(signal='error', gamma_w=(1e-12,) * 5,
                                              law='projection', w_max=1e6))
    frozen.rbf.set_weights(learner.rbf.weights)
    log = closed_loop(frozen, profile, 60.0)
    rms = np.sqrt(np.mean(log['e'][log['t'] >= 20.0] ** 2, axis=0))
    ratio = rms / mismatch['off']
    assert np.all((ratio > 0.8) & (ratio < 1.3)), ratio


# -- one hour, noisy disturbance ------------------------------------------------------------------
def test_one_hour_noisy_disturbance_keeps_weights_bounded():
    """The scenario of tests/test_velocity_rbf.py (mismatch, seeded random wrench and current
    held 0.1 s, smooth profile, dt = 0.05 s for the run time; the zone edge follows dt) with
    the improved loop: finite weights, no drift (second-half maximum <= 1.2 x first-half),
    tracking bounded. Measured: weight norm 1.97 / 1.91 (sigma-modification bounds the norm,
    it does not keep it below w_max), max |e| 0.15."""
    w_norm, e_max = noisy_hour(improved(MISMATCH))
    n = w_norm.size
    assert np.all(np.isfinite(w_norm))
    assert w_norm[n // 2:].max() <= 1.2 * w_norm[: n // 2].max()
    assert e_max < 0.25
