"""Operational envelope of the guidance command (pitch barrier, Munk products and their pitch
relief, heading barrier, box) and the reference feed-forward between MPC samples.

Oracles: the closed-form bounds of the barrier, the invariants of a direction-keeping scale
(ratio of components, product equal to the bound), the explicit inverse of ``J`` for the
feed-forward, and the measured pitch of closed-loop runs against the configured bound.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_guidance_mpc.envelope import PitchEnvelope
from auv_guidance_mpc.loop import GuidanceLoop, GuidanceSettings

TH = math.radians(30.0)


def test_barrier_bounds_the_pitch_rate_by_the_distance_to_the_envelope():
    env = PitchEnvelope(TH, rate_gain=2.0, uw_max=0.0)
    for theta in (-0.4, 0.0, 0.3, 0.5):
        up = env.apply([0, 0, 0, 0.5, 0], theta)[3]
        down = env.apply([0, 0, 0, -0.5, 0], theta)[3]
        assert up == pytest.approx(min(0.5, 2.0 * (TH - theta)))
        assert down == pytest.approx(max(-0.5, -2.0 * (TH + theta)))
    # outside the envelope the command points back, limited by the box
    assert env.apply([0, 0, 0, 0.3, 0], 0.7)[3] == pytest.approx(-2.0 * (0.7 - TH))
    assert env.apply([0, 0, 0, 0.3, 0], 1.2)[3] == pytest.approx(-0.5)
    # a command inside every bound passes unchanged
    v = np.array([0.5, 0.1, -0.2, 0.05, -0.3])
    assert_allclose(env.apply(v, 0.1), v, rtol=0, atol=0)


def test_munk_products_are_bounded_with_the_direction_kept():
    env = PitchEnvelope(TH, uw_max=0.5)
    v = np.array([1.2, 0.3, 1.1, 0.0, 0.1])
    out = env.apply(v, 0.0)
    assert abs(out[0] * out[2]) == pytest.approx(0.5)
    assert_allclose(out[:3] / np.linalg.norm(out[:3]), v[:3] / np.linalg.norm(v[:3]))
    assert_allclose(out[3:], v[3:])
    out = env.apply([-1.5, 0.8, 0.1, 0, 0], 0.0)         # sway product binds
    assert abs(out[0] * out[1]) == pytest.approx(0.5)


def test_velocity_box_holds_on_the_output():
    env = PitchEnvelope(TH, v_max=(1.0, 1.0, 1.0, 0.2, 0.2), uw_max=0.0)
    assert_allclose(env.apply([3.0, -3.0, 0.5, 0.0, 0.9], 0.0), [1.0, -1.0, 0.5, 0.0, 0.2])


def test_pitch_relief_shrinks_the_munk_bound_linearly_across_the_band():
    f = 0.25
    env = PitchEnvelope(TH, uw_max=0.5, uw_relief=f)
    v = np.array([1.2, 0.0, 1.1, 0.0, 0.0])
    lo, hi = (1 - f) * TH, (1 + f) * TH
    for theta in (0.0, 0.5 * lo, lo, 0.5 * (lo + hi), hi - 1e-3):
        expected = 0.5 * min(1.0, (hi - abs(theta)) / (hi - lo))
        for sign in (1.0, -1.0):                         # symmetric in the pitch
            out = env.apply(v, sign * theta)
            assert abs(out[0] * out[2]) == pytest.approx(expected, rel=1e-12)
    # from (1 + f) theta_max on, no translation with a Munk product is commanded
    assert_allclose(env.apply(v, hi + 0.1)[:3], 0.0, atol=0)
    # pure heave has no Munk product and passes
    assert env.apply([0.0, 0.0, 0.4, 0.0, 0.0], hi + 0.1)[2] == pytest.approx(0.4)
    # off: the plain bound at any pitch
    out = PitchEnvelope(TH, uw_max=0.5).apply(v, hi)
    assert abs(out[0] * out[2]) == pytest.approx(0.5)


def test_heading_barrier_bounds_the_yaw_rate_by_the_heading_margin():
    k, pmax, theta, psi_dot = 2.0, 0.7854, 0.2, 0.1
    env = PitchEnvelope(TH, rate_gain=k, uw_max=0.0, psi_max=pmax)
    r_ref = psi_dot * math.cos(theta)
    for e in (-1.0, -0.5, 0.0, 0.3, 0.78):
        up = env.apply([0, 0, 0, 0, 0.5], theta, e, psi_dot)[4]
        down = env.apply([0, 0, 0, 0, -0.5], theta, e, psi_dot)[4]
        lo, hi = r_ref - k * (pmax + e), r_ref + k * (pmax - e)
        assert up == pytest.approx(np.clip(min(0.5, hi), -0.5, 0.5))     # the box wins
        assert down == pytest.approx(np.clip(max(-0.5, lo), -0.5, 0.5))
    # a heading outside the bound is turned back (sign of the rate against the error)
    assert env.apply([0, 0, 0, 0, 0.4], theta, 2.5, 0.0)[4] == pytest.approx(-0.5)
    assert env.apply([0, 0, 0, 0, -0.4], theta, -1.2, 0.0)[4] == pytest.approx(
        min(0.5, k * (1.2 - pmax)))
    # integrating the barrier's extreme command keeps the error inside (first-order bound)
    e, dt = 0.0, 0.01
    for _ in range(2000):
        r = env.apply([0, 0, 0, 0, 0.5], 0.0, e, 0.0)[4]
        e += r * dt
    assert pmax - 0.01 < e <= pmax
    # off: the heading error is not read
    assert PitchEnvelope(TH).apply([0, 0, 0, 0, 0.3], 0.0, float('nan'), 0.0)[4] == 0.3
    with pytest.raises(ValueError, match='psi_error'):
        env.apply([0.0] * 5, 0.0, float('nan'), 0.0)


def test_guidance_core_feeds_the_heading_error_to_the_barrier():
    eta = np.array([0.0, 0.0, 0.0, 0.0, 2.0])            # 2 rad off the case 2 heading
    loop = _loop(pitch_max=TH, heading_max=0.5)
    out = loop.update(0, eta, np.zeros(5))
    e = float((eta[4] - out.eta_ref[4] + math.pi) % (2 * math.pi) - math.pi)
    upper = out.eta_dot_ref[4] + 1.0 * (0.5 - e)         # theta = 0: r_ref = psi_dot_ref
    assert upper < -0.5                                  # beyond the box: the box wins
    assert out.v_cmd[4] == -0.5                          # turned back as fast as allowed


@pytest.mark.parametrize('kwargs, match', [
    ({'theta_max': 0.0}, 'theta_max'), ({'theta_max': 1.6}, 'theta_max'),
    ({'rate_gain': 0.0}, 'rate_gain'), ({'rate_gain': float('nan')}, 'rate_gain'),
    ({'v_max': (1.0,) * 4}, 'v_max'), ({'uw_max': -1.0}, 'uw_max'),
    ({'uw_relief': 1.0}, 'uw_relief'), ({'uw_relief': -0.1}, 'uw_relief'),
    ({'psi_max': math.pi}, 'psi_max'), ({'psi_max': -0.1}, 'psi_max')])
def test_bad_envelope_settings_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PitchEnvelope(**kwargs)


def test_bad_input_is_refused_by_name():
    env = PitchEnvelope()
    with pytest.raises(ValueError, match='v_cmd'):
        env.apply([0.0, np.nan, 0, 0, 0], 0.0)
    with pytest.raises(ValueError, match='theta'):
        env.apply([0.0] * 5, float('inf'))
    with pytest.raises(ValueError, match='pitch_max|theta_max'):
        GuidanceSettings(pitch_max=2.0)


def _loop(**kw):
    return GuidanceLoop(GuidanceSettings(profile='qp', trajectory={'kind': 'case2'}, **kw))


def test_guidance_core_applies_the_envelope_on_the_measured_pitch():
    eta = np.array([0.0, 10.0, 0.0, 0.45, 0.0])
    free = _loop().update(0, eta, np.zeros(5)).v_cmd
    env = _loop(pitch_max=TH).update(0, eta, np.zeros(5)).v_cmd
    assert env[3] <= 1.0 * (TH - 0.45) + 1e-12
    assert abs(env[0]) * max(abs(env[1]), abs(env[2])) <= 0.5 + 1e-12
    # off (the paper-faithful setting): the MPC's command exactly
    assert np.array_equal(free, _loop(pitch_max=0.0).update(0, eta, np.zeros(5)).v_cmd)


def test_feedforward_adds_the_reference_rate_change_since_the_solve():
    loop = _loop(feedforward=True)
    eta, nu = np.array([1.0, 9.0, 0.2, 0.05, 0.3]), np.zeros(5)
    out0 = loop.update(0, eta, nu)
    out = loop.update(int(0.5e9), eta, nu)                # between solves (Ts = 1 s)
    c, s, ct, st = math.cos(0.3), math.sin(0.3), math.cos(0.05), math.sin(0.05)
    r = np.array([[c * ct, -s, c * st], [s * ct, c, s * st], [-st, 0.0, ct]])
    d = out.eta_dot_ref - out0.eta_dot_ref
    expected = out0.v_cmd + np.concatenate([r.T @ d[:3], [d[3], d[4] * ct]])
    assert_allclose(out.v_cmd, expected, atol=1e-12)
    assert np.any(np.abs(d) > 1e-3)                       # the test sees a real change


@pytest.mark.slow
@pytest.mark.parametrize('scenario', ['robust_far_reversed', 'case1_none'])
def test_measured_pitch_stays_in_the_envelope_from_a_far_start(scenario):
    from tracking_util import tracking_mae

    _, theta_max, lost = tracking_mae(scenario, 'mpc_apso_ntsmc_improved', duration=30.0)
    assert not lost
    # the barrier acts on the command; the velocity loop's lag allows a small overshoot
    assert theta_max <= TH + 0.02, theta_max


@pytest.mark.slow
def test_heading_is_held_in_a_strong_head_current():
    """From 10 m off the helix in a 0.5 m/s current, the improved combination without the
    heading barrier turned to pursue the path and then tracked it backwards (psi error near
    pi, x/y MAE 2.8/5.1 m over 100 s, issue 14); with it, it keeps the heading."""
    from tracking_util import tracking_mae

    mae, theta_max, lost = tracking_mae('robust_current_head', 'mpc_apso_ntsmc_improved',
                                        duration=60.0)
    assert not lost
    assert mae['psi'] < 0.15, mae           # measured 0.04 over 100 s; 2.06 without
    assert mae['x'] < 1.0 and mae['y'] < 1.0, mae   # 0.28 / 0.29; 2.8 / 5.1 without
    assert theta_max <= TH + 0.02, theta_max


@pytest.mark.slow
@pytest.mark.parametrize('seed', [0, 1])
def test_pitch_and_track_are_held_in_a_time_varying_current(seed):
    """Gauss-Markov current (mean 0.3 m/s, 10 m off the helix): with the NTSMC's model
    terms at the ground velocity and the +-100 N m box the vehicle pitched to 0.66-0.69 rad
    (seeds 0-2; 0.52 allowed) and kept x / y MAE of 0.49-0.75 / 0.44-0.52 m over 20-100 s;
    the current observer, the heave pair's whole pitch authority and the barrier's lead
    hold the envelope (issue 14, docs/DESIGN.md)."""
    from tracking_util import tracking_mae

    mae, theta_max, lost = tracking_mae('robust_current_varying', 'mpc_apso_ntsmc_improved',
                                        seed=seed)
    assert not lost
    assert theta_max <= TH, theta_max
    assert mae['x'] < 0.3 and mae['y'] < 0.3, mae
