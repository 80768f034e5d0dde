"""Operator control of the guidance (library): modes track / hold / off, and timed paths
given while running (validated, joined to the current state, tracked in closed loop)."""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_dynamics.kinematics import jacobian
from auv_guidance_mpc.loop import GuidanceLoop, GuidanceSettings
from auv_guidance_mpc.runtime_reference import HoldPose, joined_path

NS = 1_000_000_000


def test_hold_pose_is_constant_with_zero_rates():
    h = HoldPose([1.0, 2.0, 3.0, 0.1, -2.0])
    assert_allclose(h.eta([0.0, 5.0]), [[1.0, 2.0, 3.0, 0.1, -2.0]] * 2)
    assert_allclose(h.eta_dot(3.0), 0.0)
    assert_allclose(h.eta_ddot(3.0), 0.0)
    with pytest.raises(ValueError, match='hold pose'):
        HoldPose([0.0, float('nan'), 0.0, 0.0, 0.0])


def test_joined_path_starts_at_the_state_and_passes_the_poses_on_time():
    eta0 = np.array([1.0, 2.0, 0.5, 0.05, 3.0])
    rate0 = np.array([0.3, -0.1, 0.05, 0.0, 0.02])
    poses = np.array([[5.0, 2.0, 1.0, 0.0, -3.0], [8.0, 6.0, 1.0, 0.0, -2.0]])
    ref = joined_path(10.0, eta0, rate0, [20.0, 30.0], poses)
    assert_allclose(ref.eta(10.0), eta0, atol=1e-12)             # no jump at the switch
    assert_allclose(ref.eta_dot(10.0), rate0, atol=1e-12)        # nor in its rate (C1)
    assert_allclose(ref.eta(20.0)[:4], poses[0, :4], atol=1e-12)
    # yaw unwrapped from 3.0 rad: -3.0 becomes 2 pi - 3 (the short way, +0.28 rad)
    assert ref.eta(20.0)[4] == pytest.approx(-3.0 + 2 * np.pi)
    assert np.all(np.abs(np.diff(ref.eta(np.linspace(10, 20, 101))[:, 4])) < 0.05)
    assert_allclose(ref.eta(40.0)[:4], poses[1, :4], atol=1e-12)    # the last pose held
    assert_allclose(ref.eta_dot(40.0), 0.0)


@pytest.mark.parametrize('times, poses, text', [
    ([20.0, 20.0], np.zeros((2, 5)), 'strictly increasing'),
    ([20.0, 15.0], np.zeros((2, 5)), 'strictly increasing'),
    ([5.0, 20.0], np.zeros((2, 5)), 'not after the current time'),
    ([20.0, 30.0], [[0.0, 0.0, float('nan'), 0.0, 0.0], [0.0] * 5], 'finite'),
    ([20.0, 30.0], np.zeros((2, 4)), 'shape'),
    ([], np.zeros((0, 5)), 'at least one pose'),
])
def test_malformed_paths_are_refused_by_name(times, poses, text):
    with pytest.raises(ValueError, match=text):
        joined_path(10.0, np.zeros(5), np.zeros(5), times, poses)


def _loop(method='pd'):
    return GuidanceLoop(GuidanceSettings(method=method, profile='qp',
                                         trajectory={'kind': 'case1'}))


def test_modes_hold_keeps_the_pose_of_entry_and_track_resumes():
    loop = _loop()
    p1 = np.array([1.0, 2.0, 3.0, 0.0, 0.5])
    loop.update(0, p1, np.zeros(5))
    loop.set_mode('hold')
    out = loop.update(NS // 100, p1 + [1.0, 0, 0, 0, 0], np.zeros(5))   # pushed 1 m north
    assert_allclose(out.eta_ref, p1)
    assert_allclose(out.eta_dot_ref, 0.0)
    # PD outer loop: v = J^-1 (K_P e + ...): heading 0.5 rad, so north error -1 m -> back
    assert (jacobian(p1 + [1.0, 0, 0, 0, 0]) @ out.v_cmd)[0] < 0.0
    loop.set_mode('track')
    out = loop.update(2 * NS, p1, np.zeros(5))
    assert_allclose(out.eta_ref, loop.reference.eta(2.0))
    with pytest.raises(ValueError, match="mode: expected one of \\('track', 'hold', 'off'\\)"):
        loop.set_mode('dance')


def test_hold_before_any_sample_holds_the_first_one():
    loop = _loop()
    loop.set_mode('hold')
    p = np.array([4.0, 5.0, 6.0, 0.0, 0.0])
    assert_allclose(loop.update(0, p, np.zeros(5)).eta_ref, p)


def test_entering_track_or_a_new_path_solves_at_the_next_sample():
    loop = _loop('mpc')
    loop.update(0, np.zeros(5), np.zeros(5))
    assert loop.update(NS // 100, np.zeros(5), np.zeros(5)).status['solved'] == 0.0
    loop.set_path([5 * NS], [[1.0, 0.0, 0.0, 0.0, 0.0]])
    assert loop.update(2 * NS // 100, np.zeros(5), np.zeros(5)).status['solved'] == 1.0
    loop.set_mode('off')
    loop.observe(3 * NS // 100, np.zeros(5), np.zeros(5))
    loop.set_mode('track')
    assert loop.update(4 * NS // 100, np.zeros(5), np.zeros(5)).status['solved'] == 1.0


def test_path_stamps_relative_and_absolute():
    loop = _loop()
    loop.update(100 * NS, np.zeros(5), np.zeros(5))          # t0 = 100 s of ROS time
    loop.update(102 * NS, np.zeros(5), np.zeros(5))          # reference time 2 s
    rel = loop.set_path([3 * NS], [[1.0, 1.0, 1.0, 0.0, 0.0]])
    assert rel.times.tolist() == [2.0, 5.0]
    ab = loop.set_path([110 * NS], [[1.0, 1.0, 1.0, 0.0, 0.0]], absolute=True)
    assert ab.times.tolist() == [2.0, 10.0]
    with pytest.raises(ValueError, match='not after the current time'):
        loop.set_path([101 * NS], [[1.0, 1.0, 1.0, 0.0, 0.0]], absolute=True)
    assert loop.active_reference is ab                      # the refused one changed nothing


def test_path_needs_a_sample_first():
    with pytest.raises(ValueError, match='no odometry yet'):
        _loop().set_path([NS], [[0.0] * 5])


def test_a_path_given_mid_run_is_tracked_in_closed_loop():
    """Kinematic closed loop (the vehicle does what it is told): the MPC guidance, switched
    to a new path at t = 10 s, brings the vehicle to the path's poses; the reference is
    continuous at the switch."""
    loop = _loop('mpc')
    dt = 0.01
    eta = np.array([0.0, 10.0, 0.0, 0.0, 0.0])
    nu = np.zeros(5)
    target = np.array([[2.0, 12.0, 1.0, 0.0, 0.5], [4.0, 12.0, 1.0, 0.0, 0.5]])
    refs = []
    for n in range(4001):
        ns = n * NS // 100
        if n == 1000:
            before = loop.update(ns, eta, nu).eta_ref
            loop.set_path([10 * NS, 20 * NS], target)       # relative: at 20 s and 30 s
        out = loop.update(ns, eta, nu)
        if n == 1000:
            assert_allclose(out.eta_ref[:4], eta[:4], atol=1e-9)   # from the current state
            assert np.linalg.norm(out.eta_ref[:3] - before[:3]) < 15.0
        refs.append(out.eta_ref)
        nu = out.v_cmd                                       # ideal velocity loop
        eta = eta + dt * (jacobian(eta) @ nu)
    refs = np.array(refs)
    assert np.max(np.abs(np.diff(refs[1001:], axis=0))) < 0.05    # smooth after the switch
    assert_allclose(eta[:3], target[1, :3], atol=0.1)
    assert abs(eta[4] - 0.5) < 0.05

