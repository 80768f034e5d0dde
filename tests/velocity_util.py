"""Shared closed-loop harness of the velocity-controller tests (controller on the RK4 plant)."""

import math

import numpy as np

from auv_dynamics.model import VehicleModel
from auv_dynamics.params import VehicleParams
from auv_dynamics.plant import Plant

H = 0.01
TRUTH = VehicleParams()
NOMINAL = VehicleModel(TRUTH)
ZERO = np.zeros(5)

#: Smooth velocity profile of the model-mismatch tests [m/s, rad/s] and its frequencies.
AMP = np.array([0.3, 0.1, 0.1, 0.05, 0.05])
OMEGA = np.array([0.2, 0.3, 0.25, 0.2, 0.15])


def profile(t):
    """Smooth profile from rest: surge 0.3 (1 - cos), the others sines [m/s, rad/s]."""
    v, v_dot = AMP * np.sin(OMEGA * t), AMP * OMEGA * np.cos(OMEGA * t)
    v[0], v_dot[0] = AMP[0] * (1.0 - math.cos(OMEGA[0] * t)), AMP[0] * OMEGA[0] * math.sin(
        OMEGA[0] * t)
    return v, v_dot


def closed_loop(ctrl, command, duration, *, truth=TRUTH, tau_d=ZERO, nu0=ZERO, dt=H):
    """Run ``ctrl`` on the RK4 plant; ``command`` is a (5,) constant or ``t -> (v, v_dot)``.

    Returns a log of arrays: ``e, s, eps, tau, tau_c, theta`` (n, 5), ``w_norm`` (n,), ``t``.
    """
    plant = Plant(truth, dt=dt, nu0=nu0)
    state = plant.state
    n = int(round(duration / dt))
    log = {k: np.empty((n, 5)) for k in ('e', 's', 'eps', 'tau', 'tau_c', 'theta')}
    log['w_norm'] = np.empty(n)
    v_d, v_d_dot = (None, None) if callable(command) else (np.asarray(command, float), ZERO)
    for k in range(n):
        if callable(command):
            v_d, v_d_dot = command(k * dt)
        res = ctrl.step(dt, state.eta, state.nu, v_d, v_d_dot)
        state = plant.step(res.tau, tau_disturbance=tau_d)
        log['e'][k], log['s'][k], log['eps'][k] = res.e, res.s, res.eps
        log['tau'][k], log['tau_c'][k] = res.tau, res.tau_unsaturated
        log['theta'][k], log['w_norm'][k] = res.disturbance_estimate, res.rbf_weight_norm
    log['t'] = np.arange(n) * dt
    return log


def last_exit(t, x, band):
    """First time after which ``|x| <= band`` for the rest of the run (inf: never)."""
    bad = np.nonzero(np.abs(x) > band)[0]
    if bad.size == 0:
        return 0.0
    return math.inf if bad[-1] == x.size - 1 else float(t[bad[-1] + 1])


def noisy_hour(ctrl, *, dt=0.05, duration=3600.0, seed=20240601):
    """The noisy long run of the RBF tests: ``ctrl`` (its nominal model is the caller's
    choice) on the true plant with a seeded random wrench (uniform +-20 N / +-5 N m around a
    10 N / 2 N m bias) and a random NED current (0.1 rand m/s), both held for 0.1 s, and
    :func:`profile` as command.

    Returns the weight norm per step (n,) and the largest velocity error.
    """
    rng = np.random.default_rng(seed)
    plant = Plant(TRUTH, dt=dt)
    state = plant.state
    n = int(round(duration / dt))
    hold = int(round(0.1 / dt))
    w_norm, e_max = np.empty(n), 0.0
    scale, bias = np.array([20.0, 20.0, 20.0, 5.0, 5.0]), np.array([10.0, 0.0, 0.0, 0.0, 2.0])
    for k in range(n):
        if k % hold == 0:
            tau_d = bias + scale * rng.uniform(-1.0, 1.0, 5)
            current = 0.1 * rng.uniform(0.0, 1.0, 3)
        v_d, v_d_dot = profile(k * dt)
        res = ctrl.step(dt, state.eta, state.nu, v_d, v_d_dot)
        state = plant.step(res.tau, current_ned=current, tau_disturbance=tau_d)
        w_norm[k] = res.rbf_weight_norm
        e_max = max(e_max, float(np.abs(res.e).max()))
    return w_norm, e_max
