"""The in-process runner's odometry path (:func:`conversions.odometry_roundtrip`, no message
object) reads exactly what a node reads from the message the plant publishes, bit for bit,
and refuses the same states with the same errors; the trajectories' one-call evaluation
equals their two separate evaluators."""

import math

import numpy as np
import pytest

from auv_guidance_mpc.trajectories import Case1Helix, Case2Curve, make_trajectory
from auv_msgs_py import conversions as cv


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        eta = np.concatenate([rng.normal(0, 50, 3), rng.uniform(-1.5, 1.5, 1),
                              rng.uniform(-30, 30, 1)])      # unwrapped yaw as the plant's
        nu = np.concatenate([rng.normal(0, 1.5, 3), rng.normal(0, 0.5, 2)])
        yield int(rng.integers(0, 10**12)), eta, nu


def test_roundtrip_equals_the_message_path_bit_for_bit():
    for ns, eta, nu in _states(500):
        via_msg = cv.navigation_from_msg(cv.odometry_to_msg(ns, eta, nu))
        direct = cv.odometry_roundtrip(ns, eta, nu)
        assert direct.ns == via_msg.ns == ns
        assert direct.eta.tobytes() == via_msg.eta.tobytes()
        assert direct.nu.tobytes() == via_msg.nu.tobytes()
        assert (direct.roll, direct.roll_rate) == (via_msg.roll, via_msg.roll_rate)
        # and the quaternion rounding is there: psi comes back wrapped, theta to round-off
        assert abs(direct.eta[4]) <= math.pi
        assert direct.eta[3] == pytest.approx(eta[3], abs=1e-12)


def test_message_fields_are_the_values():
    eta, nu = np.array([1.0, -2.0, 3.0, 0.2, 4.0]), np.array([0.5, 0.1, -0.1, 0.02, 0.03])
    msg = cv.odometry_to_msg(7, eta, nu)
    pos, quat, twist = cv.odometry_values(eta, nu)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    assert (p.x, p.y, p.z) == pos
    assert (q.x, q.y, q.z, q.w) == quat
    assert (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z) == twist
    assert math.isclose(sum(c * c for c in quat), 1.0, rel_tol=1e-15)


@pytest.mark.parametrize('index, value, text', [
    (0, math.nan, 'odometry position: expected shape (3,) of finite numbers, got NaN at index 0'),
    (2, 2e5, 'odometry position: expected every |entry| <= 100000 [m], got 200000.0 at index 2'),
    (5, math.inf, 'odometry twist: expected shape (6,) of finite numbers, got Inf at index 0'),
    (6, 25.0, 'odometry twist linear: expected every |entry| <= 20 [m/s], got 25.0 at index 1'),
    (9, -11.0, 'odometry twist angular: expected every |entry| <= 10 [rad/s], got -11.0 at '
     'index 2'),
])
def test_roundtrip_refuses_what_the_message_path_refuses(index, value, text):
    eta, nu = np.array([1.0, 2.0, 3.0, 0.1, 0.2]), np.array([0.5, 0.0, 0.1, 0.01, 0.02])
    state = np.concatenate([eta, nu])
    state[index] = value
    errors = []
    for fun in (lambda: cv.navigation_from_msg(cv.odometry_to_msg(0, state[:5], state[5:])),
                lambda: cv.odometry_roundtrip(0, state[:5], state[5:])):
        with pytest.raises(cv.MessageError) as info:
            fun()
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    assert text in errors[0]


@pytest.mark.parametrize('trajectory', [
    Case1Helix(), Case2Curve(),
    make_trajectory({'kind': 'waypoints', 'times': [0.0, 5.0, 20.0],
                     'waypoints': [[0, 0, 0, 0, 0], [2, 1, 1, 0.1, 1.0], [5, 3, 2, 0.0, 3.0]]})])
def test_eta_and_rate_equals_the_two_evaluators(trajectory):
    for t in np.linspace(-3.0, 130.0, 401):
        eta, rate = trajectory.eta_and_rate(float(t))
        assert eta.tobytes() == trajectory.eta(float(t)).tobytes()
        assert rate.tobytes() == trajectory.eta_dot(float(t)).tobytes()
        assert eta.tobytes() == trajectory.eta(np.array([t]))[0].tobytes()   # array path
    for bad in (math.nan, math.inf, 'one'):
        with pytest.raises(ValueError, match='t: times must be finite'):
            trajectory.eta_and_rate(bad)
