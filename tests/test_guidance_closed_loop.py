"""Guidance laws in closed loop with a perfect velocity loop (nu = v_cmd, spec 5.8, 8.1, 9).

The "plant" integrates ``eta_dot = J(eta) v_cmd`` in small explicit-Euler substeps over each
sample and feeds the wrapped yaw back, as a quaternion-based state estimate would.
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_dynamics.kinematics import jacobian, ssa
from auv_guidance_mpc.mpc import MpcGuidance, profile_config
from auv_guidance_mpc.pd_outer import PdOuterConfig, PdOuterLoop
from auv_guidance_mpc.trajectories import Case1Helix, Trajectory

ETA0 = np.array([0.0, 10.0, 0.0, 0.0, 0.0])  # paper's initial state (spec 9.3)


def _closed_loop(guidance, ref, Ts, T, substeps, eta0=ETA0):
    """Run ``guidance`` (MPC or PD) every ``Ts``; return times, states, results."""
    eta, nu = np.array(eta0, dtype=float), np.zeros(5)
    times, states, results = [], [], []
    h = Ts / substeps
    for k in range(int(round(T / Ts))):
        t = k * Ts
        meas = eta.copy()
        meas[4] = ssa(meas[4])  # wrapped yaw feedback
        out = guidance.step(t, meas, nu, ref)
        v_cmd = out if isinstance(out, np.ndarray) else out.v_cmd
        results.append(out)
        for i in range(substeps):
            times.append(t + i * h)
            states.append(eta.copy())
            eta = eta + h * jacobian(eta) @ v_cmd
        nu = v_cmd
    return np.array(times), np.array(states), results


def _mae(times, states, ref, t_from=20.0):
    mask = times >= t_from
    err = states[mask] - ref.eta(times[mask])
    err[:, 4] = ssa(err[:, 4])
    return np.mean(np.abs(err), axis=0)


@pytest.mark.parametrize('profile', ['paper', 'pso', 'qp'])
def test_helix_tracking_at_Ts_0_1_and_yaw_through_pi(profile):
    """Ts = 0.1 s, full swarm (100 particles x 50 iterations), 40 s from the paper's start."""
    ref = Case1Helix()
    mpc_cfg, pso_cfg = profile_config(profile, Ts=0.1)
    guidance = MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(3))
    times, states, results = _closed_loop(guidance, ref, 0.1, 40.0, substeps=5)
    mae = _mae(times, states, ref)
    print(f'\n{profile}: MAE after 20 s (x, y, z, theta, psi) = {np.round(mae, 4)}')
    assert np.all(mae[:3] < 0.03)
    # yaw passes +pi at t = 31.4 s; the wrapped measurement jumps, the commands do not
    psi_meas = np.array([ssa(s[4]) for s in states[::5]])
    assert np.any(np.diff(psi_meas) < -6.0), 'the run must cross the +-pi seam'
    late = np.array([r.v_cmd for r in results[200:]])  # a 2 pi slip would reverse the turn
    assert np.all((late[:, 4] > 0.02) & (late[:, 4] < 0.2))
    err_psi = ssa(states[times >= 20.0][:, 4] - ref.eta(times[times >= 20.0])[:, 4])
    assert np.max(np.abs(err_psi)) < 0.05
    assert all(r.success for r in results)
    print(f'max constraint violation {max(r.constraint_violation for r in results):.1e}')


def test_anchor_modes_take_v_prev_from_their_own_source():
    """``v(k-1)``: the measured ``nu`` or the previous command (spec 5.8).

    With the measured velocity deliberately off the previous command, the ``command`` anchor
    must ignore it (same output as with ``nu`` = previous command), the ``measured`` anchor
    must not; with ``nu`` equal to the previous command the two coincide exactly.
    """
    ref = Case1Helix()
    eta = np.array([0.3, 9.6, 0.1, 0.02, 0.1])
    off = np.array([0.2, -0.1, 0.05, 0.02, -0.02])
    out = {}
    for anchor in ('measured', 'command'):
        mpc_cfg, _ = profile_config('qp', Ts=0.5, anchor=anchor)
        for label, nu_offset in (('same', 0.0), ('off', 1.0)):
            g = MpcGuidance(mpc_cfg)
            first = g.step(0.0, ETA0, np.zeros(5), ref).v_cmd
            out[anchor, label] = g.step(0.5, eta, first + nu_offset * off, ref).v_cmd
    assert_allclose(out['measured', 'same'], out['command', 'same'], rtol=0, atol=1e-12)
    assert_allclose(out['command', 'off'], out['command', 'same'], rtol=0, atol=1e-12)
    assert np.max(np.abs(out['measured', 'off'] - out['measured', 'same'])) > 1e-3


def test_frozen_jacobian_bias_against_rollout_at_Ts_1():
    """Spec 12.3: at Ts = 1 s the frozen-J prediction lags the helix; the rollout fixes it."""
    ref = Case1Helix()
    mae = {}
    for label, profile in (('QP', 'qp'), ('APSO improved', 'improved')):
        for prediction in ('frozen', 'rollout'):
            mpc_cfg, pso_cfg = profile_config(profile, Ts=1.0, prediction=prediction)
            guidance = MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(0))
            times, states, _ = _closed_loop(guidance, ref, 1.0, 100.0, substeps=20)
            mae[label, prediction] = _mae(times, states, ref)
            print(f'\n{label:13s} {prediction:7s}: MAE after 20 s = '
                  f'{np.round(mae[label, prediction], 4)}')
    for label in ('QP', 'APSO improved'):
        frozen, rollout = mae[label, 'frozen'], mae[label, 'rollout']
        assert np.all(frozen[:2] > 0.3)  # the frozen-J bias (spec: 0.59 / 0.63 m)
        assert np.all(rollout[:2] < 0.5 * frozen[:2])


class _Ramp(Trajectory):
    """Straight line along x at constant speed [m/s], heading 3 rad (close to pi)."""

    def __init__(self, speed):
        self.speed = speed

    def _eta(self, t):
        out = np.zeros((t.size, 5))
        out[:, 0] = self.speed * t
        out[:, 4] = 3.0
        return out

    def _eta_dot(self, t):
        out = np.zeros((t.size, 5))
        out[:, 0] = self.speed
        return out

    def _eta_ddot(self, t):
        return np.zeros((t.size, 5))


def test_pd_outer_loop_has_the_predicted_ramp_lag():
    """Spec 8.1: without feed-forward a ramp is tracked with a lag of speed / K_P."""
    ref, kp = _Ramp(0.5), 0.8
    loop = PdOuterLoop(PdOuterConfig(K_P=(kp,) * 5, K_D=(0.2,) * 5))
    start = np.array([0.0, 1.0, 0.5, 0.1, -3.0])  # yaw error 6 - 2 pi = -0.28 rad via ssa
    times, states, cmds = _closed_loop(loop, ref, 0.05, 40.0, substeps=2, eta0=start)
    final = states[-1]
    assert ref.eta(times[-1])[0] - final[0] == pytest.approx(0.5 / kp, rel=1e-3)
    assert_allclose(final[1:4], 0.0, atol=1e-4)
    assert abs(ssa(final[4] - 3.0)) < 1e-4  # converged the short way round
    assert np.all(np.abs(np.array(cmds)) <= [2.0, 2.0, 2.0, 0.5, 0.5])


def test_pd_outer_loop_clips_and_validates():
    loop = PdOuterLoop()
    v = loop.step(0.0, [0.0, 50.0, 0.0, 0.0, 0.0], np.zeros(5), Case1Helix())
    assert v[1] == pytest.approx(-2.0)  # 50 m off in y: saturated command
    with pytest.raises(ValueError, match=r'nu: expected shape \(5,\)'):
        loop.step(0.0, np.zeros(5), np.zeros(3), Case1Helix())
    with pytest.raises(ValueError, match=r'K_P: .* every entry >= 0, got -1.0 at index 2'):
        PdOuterConfig(K_P=(1, 1, -1, 1, 1))
    with pytest.raises(ValueError, match=r'v_max: .* every entry > 0, got 0.0 at index 4'):
        PdOuterConfig(v_max=(2, 2, 2, 0.5, 0.0))
