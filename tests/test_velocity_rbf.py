"""RBF-NN compensator (MODEL_SPEC 7.3) alone and inside the NTSMC loop (7.2, 7.5).

Closed loops run the RK4 :class:`auv_dynamics.plant.Plant`; disturbances go to the plant only.

Sign convention of ``disturbance_estimate``: it is ``Theta_hat``, the force the controller
*adds* to its law (7.2c). The model writes the uncertainty on the left,
``M nu_dot + n = tau - Theta``, so an external wrench ``tau_d`` on the plant is
``Theta = -tau_d`` and the ideal estimate is ``-tau_d``.

What the tests show (measured, h = 0.01 s, defaults of 7.4 unless stated):

* The adaptive law ``w_j_dot = -Gamma_j h rho_j s_j`` is driven by ``rho_j s_j`` with
  ``rho_j ~ |e_j|^(2/3)``. The terminal term keeps ``e`` tiny, so adaptation is slow. For the
  constant wrench (20 N surge, 5 N m yaw, vehicle at the commanded 0.5 m/s / 0.05 rad/s) the
  estimate converges only as the integral ``eps`` hands the load over along the equilibrium
  set ``K s + kappa tanh(s/gamma) = -(Theta - Theta_hat)/M_hat``: with the leak-free
  ``law='projection'`` it is within 10 % of ``-tau_d`` from 141 s (surge) and 311 s (yaw) and
  ends at -20.00 N / -5.04 N m at 400 s while ``eps`` goes to ~0. With the default
  sigma-modification (``lambda_sigma = 0.01``) the leakage biases it: -16.1 N / -4.40 N m
  (81 % / 88 %), steady from about 250 s.
* Steady velocity error, with and without the compensator: with the integral on, *both* end
  at the discrete-time chatter floor (the integral alone removes a constant wrench), so the
  steady error shows no difference. To isolate the compensator the comparison uses
  ``eps_max = 0`` (integral disabled): the terminal term alone leaves the offset
  ``sig(tau_d / (M c))^3`` (4.4e-4 m/s, 6.5e-4 rad/s; checked against the simulation); with
  the learned weights loaded the *mean* error is more than 5x smaller (measured 1.2e-7 m/s
  and 6e-6 rad/s). The RMS, however, does not fall in surge: once the offset is gone the
  terminal term chatters (RMS 4.6e-4 m/s against the 4.4e-4 m/s steady offset without the
  compensator; yaw 1.7e-4 against 6.5e-4 rad/s). With ``eps_max = 0`` the compensator cannot
  learn by itself (``rho s ~ |e|^(7/3)``), hence the weights are learned with the integral on.
* Model mismatch (+20 % added mass, +30 % damping in the plant): tracking stays bounded with
  and without the compensator, and the RMS velocity error is the same (measured within 1 %,
  asserted within 10 %): it is dominated by the chatter floor of the terminal term, which
  the compensator does not touch.
  The requirement "the compensator reduces the RMS error" is therefore not met by the spec's
  design; the improved loop (linear zone + error-driven law, tests/test_velocity_improved.py)
  meets it.
* One hour with a random wrench and random current (seeded; dt = 0.05 s, see the test): the
  weight norm stays bounded without drift.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.optimize import brentq
from velocity_util import closed_loop, H, noisy_hour, NOMINAL, profile, TRUTH, ZERO

from auv_dynamics.model import VehicleModel
from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
from auv_velocity_ntsmc.rbf import (
    diagonal_centres,
    kmeans_centres,
    N_INPUT,
    RbfCompensator,
    RbfConfig,
)

M_HAT = NOMINAL.m_diag
TAU_D = np.array([20.0, 0.0, 0.0, 0.0, 5.0])                      # [N, N m], to the plant
V_CRUISE = np.array([0.5, 0.0, 0.0, 0.0, 0.05])



# -- the network and the law on their own --------------------------------------------------------
def test_features_output_and_centres():
    cfg = RbfConfig()
    rbf = RbfCompensator(cfg, M_HAT)
    c = diagonal_centres(15)
    assert c.shape == (15, N_INPUT)
    assert_allclose(c[[0, 7, 14], 0], [-1.0, 0.0, 1.0])
    assert_allclose(c[:, 0], -1.0 + 2.0 * np.arange(15) / 14.0)     # c_bar_i of 7.3
    rng = np.random.default_rng(0)
    nu, e = rng.normal(0, 0.3, 5), rng.normal(0, 0.05, 5)
    z = np.concatenate([nu / np.array(cfg.v_max), e / np.array(cfg.dv_max)])
    h = rbf.features(nu, e)
    expected = np.exp(-np.sum((c - z) ** 2, axis=1) / (2.0 * cfg.sigma_h ** 2))
    assert_allclose(h, expected, rtol=1e-13)
    w = rng.normal(0, 0.1, (15, 5))
    rbf.set_weights(w)
    assert_allclose(rbf.output(h), M_HAT * (w.T @ h), rtol=1e-13)
    assert rbf.weight_norm == pytest.approx(np.linalg.norm(w))
    rbf.reset()
    assert rbf.weight_norm == 0.0


def test_adaptive_law_step_sign_and_freeze():
    """One Euler step of ``w_dot = -Gamma h rho s - lambda w``; s > 0 (vehicle pushed ahead of
    the command) lowers Theta_hat, the force the controller adds; frozen columns keep their
    weights."""
    cfg = RbfConfig(gamma_w=(5.0, 4.0, 3.0, 2.0, 1.0))
    rbf = RbfCompensator(cfg, M_HAT)
    w0 = np.full((15, 5), 0.01)
    rbf.set_weights(w0)
    h = rbf.features(np.array([0.5, 0, 0, 0, 0.05]), ZERO)
    rho, s = np.array([0.2, 0.1, 0.3, 0.4, 0.5]), np.array([0.01, -0.02, 0.03, 0.0, 0.02])
    theta0 = rbf.output(h)
    rbf.step(0.1, h, rbf.drive(ZERO, s, rho, np.ones(5, bool)))
    expected = w0 + 0.1 * (-np.outer(h, np.array(cfg.gamma_w) * rho * s) - 0.01 * w0)
    assert_allclose(rbf.weights, expected, rtol=1e-13)
    assert rbf.output(h)[0] < theta0[0] and rbf.output(h)[1] > theta0[1]
    rbf.set_weights(w0)
    rbf.step(0.1, h, rho * s, freeze=np.array([True, False, False, False, True]))
    assert_allclose(rbf.weights[:, [0, 4]], w0[:, [0, 4]], atol=0.0)
    assert_allclose(rbf.weights[:, 1:4], expected[:, 1:4], rtol=1e-13)


def test_learning_signals():
    """``rho_s``: ``rho .* s`` whatever the gate; ``error``: ``e`` where the gate is open, 0
    elsewhere; the error law needs the linear zone (it learns inside it)."""
    e, s, rho = np.array([1e-3, -2e-3, 0.1, -0.2, 0.0]), np.full(5, 0.3), np.full(5, 0.5)
    gate = np.array([True, True, False, False, True])
    assert_allclose(RbfCompensator(RbfConfig(), M_HAT).drive(e, s, rho, gate), rho * s)
    assert_allclose(RbfCompensator(RbfConfig(signal='error'), M_HAT).drive(e, s, rho, gate),
                    [1e-3, -2e-3, 0.0, 0.0, 0.0], atol=0.0)
    with pytest.raises(ValueError, match=r"rbf.signal: 'error' .* needs ntsmc.linear_zone > 0"):
        NtsmcController(NtsmcConfig(), NOMINAL, RbfConfig(signal='error'))
    NtsmcController(NtsmcConfig(), NOMINAL, RbfConfig(signal='error', enabled=False))


def test_sigma_law_fixed_point():
    """Constant h, rho, s: the sigma law converges to ``w* = -Gamma h rho s / lambda``."""
    cfg = RbfConfig(lambda_sigma=0.5)
    rbf = RbfCompensator(cfg, M_HAT)
    h = rbf.features(np.full(5, 0.1), np.full(5, 0.01))
    rho, s = np.full(5, 0.1), np.array([0.01, -0.01, 0.02, 0.0, -0.03])
    for _ in range(4000):
        rbf.step(0.01, h, rho * s)
    assert_allclose(rbf.weights, -np.outer(h, np.array(cfg.gamma_w) * rho * s) / 0.5,
                    rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize('law', ['projection', 'both'])
def test_projection_keeps_columns_inside_w_max(law):
    """Persistent one-sided drive: every column norm stays <= w_max and reaches it."""
    cfg = RbfConfig(law=law, w_max=0.3, gamma_w=(50.0,) * 5)
    rbf = RbfCompensator(cfg, M_HAT)
    rng = np.random.default_rng(2)
    norms = []
    for _ in range(3000):
        nu, e = rng.uniform(-1, 1, 5) * np.array(cfg.v_max), rng.normal(0, 0.05, 5)
        rbf.step(0.01, rbf.features(nu, e), np.full(5, 0.5 * -0.05))
        norms.append(np.linalg.norm(rbf.weights, axis=0))
    norms = np.array(norms)
    assert norms.max() <= 0.3 * (1.0 + 1e-12)
    if law == 'projection':
        assert norms[-1].min() > 0.3 * (1.0 - 1e-6)


def test_kmeans_centres_recover_clusters_and_width():
    """15 well-separated synthetic clusters: every true centre gets a k-means centre within
    0.1; the same seed gives the same centres; ``sigma_h = d_max / sqrt(2 n)``."""
    rng = np.random.default_rng(11)
    true = rng.uniform(-1, 1, (15, N_INPUT))
    samples = np.repeat(true, 40, axis=0) + rng.normal(0, 0.02, (600, N_INPUT))
    centres, sigma = kmeans_centres(samples, 15, np.random.default_rng(4))
    again, _ = kmeans_centres(samples, 15, np.random.default_rng(4))
    assert_allclose(centres, again)
    dist = np.linalg.norm(true[:, None, :] - centres[None, :, :], axis=2)
    assert dist.min(axis=1).max() < 0.1
    d_max = max(np.linalg.norm(a - b) for a in centres for b in centres)
    assert sigma == pytest.approx(d_max / math.sqrt(30.0))
    cfg = RbfConfig.from_kmeans(samples, np.random.default_rng(4))
    assert_allclose(cfg.centre_array, centres)
    assert cfg.sigma_h == pytest.approx(sigma)
    NtsmcController(NtsmcConfig(), NOMINAL, cfg).step(H, ZERO, ZERO, ZERO, ZERO)


# -- constant disturbance ------------------------------------------------------------------------
@pytest.fixture(scope='module')
def learned():
    """400 s at 0.5 m/s / 0.05 rad/s with the wrench switched on at t = 0, leak-free law."""
    ctrl = NtsmcController(NtsmcConfig(), NOMINAL, RbfConfig(law='projection'))
    log = closed_loop(ctrl, V_CRUISE, 400.0, tau_d=TAU_D, nu0=V_CRUISE)
    return ctrl, log


def test_rbf_estimate_converges_to_constant_wrench(learned):
    """``disturbance_estimate`` within 10 % of ``-tau_d`` over 350-400 s (surge and yaw),
    near zero elsewhere; the integral has handed the load over: ``|eps|`` below a fifth of
    the value the integral alone needs, ``s*`` with ``K s* + kappa tanh(s*/gamma) =
    |tau_d| / M``."""
    ctrl, log = learned
    late = log['t'] >= 350.0
    for j in (0, 4):
        assert_allclose(log['theta'][late, j], -TAU_D[j], rtol=0.10)
    assert np.abs(log['theta'][:, 1:4]).max() < 0.01
    cfg = NtsmcConfig()

    def balance(s, j):
        return cfg.K[j] * s + cfg.kappa[j] * math.tanh(s / cfg.gamma) - TAU_D[j] / M_HAT[j]

    for j in (0, 4):
        s_star = brentq(balance, 0.0, 1.0, args=(j,))
        assert abs(ctrl.eps[j]) < 0.2 * s_star


def test_compensator_removes_the_terminal_offset(learned):
    """Integral disabled (``eps_max = 0``) to isolate the compensator. Without it the steady
    mean error equals the terminal-term offset ``sig(tau_d/(M c))^3`` (within 5 %); with the
    weights learned above it is at most a fifth of that (measured 1.2e-7 m/s, 6e-6 rad/s)."""
    ctrl, _ = learned
    no_int = NtsmcConfig(eps_max=(0.0,) * 5)
    plain = closed_loop(NtsmcController(no_int, NOMINAL), V_CRUISE, 20.0, tau_d=TAU_D,
                        nu0=V_CRUISE)
    comp = NtsmcController(no_int, NOMINAL, RbfConfig(law='projection'))
    comp.rbf.set_weights(ctrl.rbf.weights)
    with_rbf = closed_loop(comp, V_CRUISE, 20.0, tau_d=TAU_D, nu0=V_CRUISE)
    late = plain['t'] >= 10.0
    c = 0.6 * np.array(no_int.delta)
    for j in (0, 4):
        offset = (TAU_D[j] / (M_HAT[j] * c[j])) ** 3
        mean_plain = plain['e'][late, j].mean()
        mean_rbf = with_rbf['e'][late, j].mean()
        assert_allclose(mean_plain, offset, rtol=0.05)
        assert abs(mean_rbf) <= 0.2 * abs(mean_plain), (j, mean_rbf, mean_plain)


def test_sigma_modification_biases_the_estimate_low():
    """Default law (sigma, lambda = 0.01 1/s), same scenario as the fixture: the estimate has
    the right sign but settles short of the wrench (measured 81 % / 88 %, steady from about
    250 s to 400 s): leakage trades bias for boundedness. Asserted at 250 s: between 60 % and
    100 %."""
    ctrl = NtsmcController(NtsmcConfig(), NOMINAL, RbfConfig())
    log = closed_loop(ctrl, V_CRUISE, 250.0, tau_d=TAU_D, nu0=V_CRUISE)
    ratio = -log['theta'][-1, [0, 4]] / TAU_D[[0, 4]]
    assert np.all((ratio > 0.6) & (ratio < 1.0)), ratio


# -- model mismatch ------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def mismatch_runs():
    """Plant +20 % added mass, +30 % damping vs nominal; 60 s, RBF default vs disabled."""
    nominal = VehicleModel(TRUTH.with_model_error(1.0 / 1.2, 1.0 / 1.3))
    out = {}
    for name, rbf in (('rbf', RbfConfig()), ('off', RbfConfig(enabled=False))):
        log = closed_loop(NtsmcController(NtsmcConfig(), nominal, rbf), profile, 60.0)
        out[name] = np.sqrt(np.mean(log['e'][log['t'] >= 20.0] ** 2, axis=0))
    return out


def test_mismatch_tracking_bounded_and_compensator_harmless(mismatch_runs):
    """Both RMS errors (20-60 s) stay within the chatter band of the terminal term (1.3 E,
    see tests/test_velocity_ntsmc.py) and differ by less than 10 % per DOF."""
    band = 1.3 * (2.0 * H * 0.6 * np.array(NtsmcConfig().delta) / 3.0) ** 1.5
    for name in ('rbf', 'off'):
        assert np.all(mismatch_runs[name] < band), (name, mismatch_runs[name])
    assert_allclose(mismatch_runs['rbf'], mismatch_runs['off'], rtol=0.10)


# -- one hour, noisy disturbance ---------------------------------------------------------------
def test_one_hour_noisy_disturbance_keeps_weights_bounded():
    """3600 s with model mismatch, a seeded random wrench (uniform, +-20 N / +-5 N m around a
    10 N / 2 N m bias) and a seeded random NED current (0.1 rand m/s, spec 3.1), both held
    for 0.1 s, and the smooth profile as command.

    dt = 0.05 s for plant and controller: at 0.01 s the hour takes 360000 plant steps, about
    55 s here (plant ~80 us + controller ~50 us per step), too slow for this suite. 0.05 s
    still resolves every time constant of the loop (fastest 1/(K + kappa/gamma) = 0.29 s and
    the pitch restoring period ~10 s; the RK4 plant is accurate at that step); the chatter band
    grows with dt^1.5, which is why the tracking bound below is loose.

    Bounded: the weight norm never exceeds w_max = 0.5 (it is not enforced by the sigma law)
    and shows no drift (maximum over the second half <= 1.2 x maximum over the first).
    Measured: maximum 0.049 (first half) and 0.045 (second half); max |e| 0.13 (current
    jumps).
    """
    nominal = VehicleModel(TRUTH.with_model_error(1.0 / 1.2, 1.0 / 1.3))
    w_norm, e_max = noisy_hour(NtsmcController(NtsmcConfig(), nominal, RbfConfig()))
    n = w_norm.size
    assert np.all(np.isfinite(w_norm))
    assert w_norm.max() < RbfConfig().w_max
    assert w_norm[n // 2:].max() <= 1.2 * w_norm[: n // 2].max()
    assert e_max < 0.25                                            # current jumps up to 0.1


# -- error paths ---------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, match', [
    ({'n': 0}, r'n: must be an integer >= 1'),
    ({'n': 2.5}, r'n: must be an integer >= 1'),
    ({'sigma_h': 0.0}, r'sigma_h: expected a finite number > 0, got 0.0'),
    ({'gamma_w': (5, 5, 5, 5)}, r'gamma_w: expected shape \(5,\)'),
    ({'gamma_w': (5, 5, -5, 5, 5)}, r'gamma_w: expected .* every entry > 0, got -5.0 at index 2'),
    ({'lambda_sigma': -0.01}, r'lambda_sigma: expected a finite number >= 0, got -0.01'),
    ({'law': 'gradient'}, r"law: expected one of \('sigma', 'projection', 'both'\)"),
    ({'w_max': -1.0}, r'w_max: expected a finite number > 0, got -1.0'),
    ({'signal': 'sliding'}, r"signal: expected one of \('rho_s', 'error'\)"),
    ({'v_max': (2, 2, 2, 0.5, 0)}, r'v_max: expected .* every entry > 0, got 0.0 at index 4'),
    ({'dv_max': (0.15, 0.1, 0.1, 0.05, np.nan)},
     r'dv_max: expected .* finite numbers, got NaN at index 4'),
    ({'centres': np.zeros((14, 10))}, r'centres: expected finite entries of shape \(15, 10\)'),
])
def test_rbf_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RbfConfig(**kwargs)


@pytest.mark.parametrize('call, match', [
    (lambda: kmeans_centres(np.zeros((100, 9)), 15, np.random.default_rng(0)),
     r'samples: expected shape \(N, 10\)'),
    (lambda: kmeans_centres(np.zeros((10, 10)), 15, np.random.default_rng(0)),
     r'n: must be an integer in \[2, N=10\]'),
    (lambda: kmeans_centres(np.ones((50, 10)), 15, 0), r'rng: expected a numpy.random.Generator'),
    (lambda: RbfCompensator(RbfConfig(), M_HAT[:4]), r'm_hat: expected shape \(5,\)'),
    (lambda: RbfCompensator(RbfConfig(), M_HAT).set_weights(np.zeros((5, 15))),
     r'w: expected finite entries of shape \(15, 5\)'),
    (lambda: RbfCompensator(RbfConfig(), M_HAT).step(H, np.ones(15), ZERO,
                                                     freeze=[True]), r'freeze: expected shape'),
    (lambda: RbfCompensator(RbfConfig(), M_HAT).step(H, np.ones(14), ZERO),
     r'h: expected finite entries of shape \(15,\)'),
    (lambda: RbfCompensator(RbfConfig(), M_HAT).step(H, np.ones(15), [np.nan] * 5),
     r'y: expected shape \(5,\) of finite numbers, got NaN at index 0'),
    (lambda: RbfCompensator(RbfConfig(), M_HAT).step(0.0, np.ones(15), ZERO),
     r'dt: expected a finite number > 0 \[s\], got 0.0'),
])
def test_rbf_call_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()
