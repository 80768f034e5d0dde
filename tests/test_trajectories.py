"""Reference trajectories (MODEL_SPEC 9.1, 9.2): values, derivatives, waypoint splines, errors."""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_dynamics.kinematics import jacobian_inverse
from auv_guidance_mpc.trajectories import Case1Helix, Case2Curve, make_trajectory, WaypointSpline

TIMES = np.array([0.5, 1.0, 2.0, 3.5, 5.0])
WAYPOINTS = np.array([[0.0, 0.0, 0.0, 0.0, 0.0],
                      [1.0, 0.5, 0.2, 0.05, 0.5],
                      [2.0, 1.5, 0.4, 0.10, 2.0],
                      [2.5, 3.0, 0.8, 0.00, 3.5],
                      [3.0, 3.0, 1.0, -0.05, 4.0]])


def _all_trajectories():
    return [Case1Helix(), Case2Curve(), WaypointSpline(TIMES, WAYPOINTS)]


def test_case1_helix_matches_spec_formulas():
    ref = Case1Helix()
    t = np.array([0.0, 7.3, 31.4, 100.0])
    expected = np.stack([10 * np.sin(0.1 * t), 10 - 10 * np.cos(0.1 * t), 0.25 * t,
                         0.002 * t, 0.1 * t], axis=1)
    assert_allclose(ref.eta(t), expected, atol=1e-12)
    assert_allclose(ref.eta(0.0), np.zeros(5), atol=1e-15)
    assert ref.eta(100.0)[4] == pytest.approx(10.0)  # yaw unwrapped past pi
    # spec 9.1: the ideal body velocity at t = 0 is [1, 0, 0.25, 0.002, 0.1]
    nu_d = jacobian_inverse(ref.eta(0.0)) @ ref.eta_dot(0.0)
    assert_allclose(nu_d, [1.0, 0.0, 0.25, 0.002, 0.1], atol=1e-12)


def test_case2_curve_matches_spec_formulas():
    ref = Case2Curve()
    t = np.array([0.0, 13.0, 77.7])
    w = 0.015 * np.pi
    expected = np.stack([2 * np.sin(0.1 * t) + 2 * np.sin(0.3 * t),
                         2 * np.sin(0.05 * t) + 2 * np.sin(0.15 * t),
                         0.1 * t, 0.001 * t, np.sin(w * t)], axis=1)
    assert_allclose(ref.eta(t), expected, atol=1e-12)
    assert_allclose(ref.eta_dot(0.0), [0.8, 0.4, 0.1, 0.001, w], atol=1e-12)


@pytest.mark.parametrize('ref', _all_trajectories(), ids=['case1', 'case2', 'spline'])
def test_derivatives_match_central_differences(ref):
    t = np.linspace(0.7, 4.7, 23) if isinstance(ref, WaypointSpline) else \
        np.linspace(0.3, 99.0, 41)
    h = 1e-4
    fd1 = (ref.eta(t + h) - ref.eta(t - h)) / (2 * h)
    fd2 = (ref.eta_dot(t + h) - ref.eta_dot(t - h)) / (2 * h)
    assert_allclose(ref.eta_dot(t), fd1, rtol=1e-6, atol=1e-7)
    assert_allclose(ref.eta_ddot(t), fd2, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize('ref', _all_trajectories(), ids=['case1', 'case2', 'spline'])
def test_scalar_and_array_shapes_agree(ref):
    t = np.array([0.0, 1.25, 2.5])
    for fun in (ref.eta, ref.eta_dot, ref.eta_ddot):
        batch = fun(t)
        assert batch.shape == (3, 5)
        assert fun(1.25).shape == (5,)
        assert_allclose(np.array([fun(float(s)) for s in t]), batch, atol=1e-15)


def test_waypoint_spline_interpolates_clamps_and_holds():
    ref = WaypointSpline(TIMES, WAYPOINTS)
    assert_allclose(ref.eta(TIMES), WAYPOINTS, atol=1e-12)
    assert_allclose(ref.eta_dot(TIMES[[0, -1]]), np.zeros((2, 5)), atol=1e-12)
    late = np.array([5.0 + 1e-9, 6.0, 1e3])
    assert_allclose(ref.eta(late), np.tile(WAYPOINTS[-1], (3, 1)), atol=1e-9)
    assert_allclose(ref.eta_dot(late), 0.0, atol=0.0)
    assert_allclose(ref.eta_ddot(late), 0.0, atol=0.0)
    assert_allclose(ref.eta(0.0), WAYPOINTS[0])
    assert_allclose(ref.eta_dot(0.0), 0.0, atol=0.0)


def test_make_trajectory_kinds():
    assert isinstance(make_trajectory({'kind': 'case1'}), Case1Helix)
    assert isinstance(make_trajectory({'kind': 'case2', 'times': [], 'waypoints': []}),
                      Case2Curve)
    nested = make_trajectory({'kind': 'waypoints', 'times': TIMES.tolist(),
                              'waypoints': WAYPOINTS.tolist()})
    flat = make_trajectory({'kind': 'waypoints', 'times': TIMES.tolist(),
                            'waypoints': WAYPOINTS.ravel().tolist()})
    t = np.linspace(0, 6, 13)
    assert_allclose(nested.eta(t), flat.eta(t))
    assert_allclose(nested.eta(t), WaypointSpline(TIMES, WAYPOINTS).eta(t))


NAN_WP = WAYPOINTS.copy()
NAN_WP[2, 1] = np.nan


@pytest.mark.parametrize('spec, exc, match', [
    ({'kind': 'circle'}, ValueError, r'kind: expected one of'),
    ({}, ValueError, r'kind: expected one of'),
    ({'kind': 'case1', 'speed': 2.0}, ValueError, r"unknown keys \['speed'\]"),
    ({'kind': 'case1', 'times': [0.0, 1.0]}, ValueError, r'times: only valid for kind'),
    ({'kind': 'waypoints', 'times': [0.0, 1.0]}, ValueError, r'both are required'),
    ({'kind': 'waypoints', 'times': [0.0, 1.0, 1.0], 'waypoints': np.zeros((3, 5))},
     ValueError, r'times: must be strictly increasing'),
    ({'kind': 'waypoints', 'times': [2.0, 1.0], 'waypoints': np.zeros((2, 5))},
     ValueError, r'times: must be strictly increasing'),
    ({'kind': 'waypoints', 'times': [0.0], 'waypoints': np.zeros((1, 5))},
     ValueError, r'times: expected shape \(K,\) with K >= 2'),
    ({'kind': 'waypoints', 'times': [0.0, 1.0], 'waypoints': np.zeros((2, 4))},
     ValueError, r'waypoints: expected shape \(2, 5\)'),
    ({'kind': 'waypoints', 'times': [0.0, 1.0], 'waypoints': np.zeros((3, 5))},
     ValueError, r'waypoints: expected shape \(2, 5\)'),
    ({'kind': 'waypoints', 'times': TIMES, 'waypoints': NAN_WP},
     ValueError, r'waypoints: all entries must be finite'),
    ({'kind': 'waypoints', 'times': [0.0, np.nan], 'waypoints': np.zeros((2, 5))},
     ValueError, r'times: all entries must be finite'),
    ({'kind': 'waypoints', 'times': [0.0, 1.0], 'waypoints': [[0, 0], [1, 2, 3]]},
     ValueError, r'times, waypoints: expected numbers'),
    ([('kind', 'case1')], ValueError, r'spec: expected a mapping'),
])
def test_make_trajectory_errors(spec, exc, match):
    with pytest.raises(exc, match=match):
        make_trajectory(spec)


@pytest.mark.parametrize('t, match', [
    (np.nan, r't: times must be finite'),
    (np.zeros((2, 2)), r't: expected a scalar or shape \(N,\)'),
])
def test_time_argument_errors(t, match):
    with pytest.raises(ValueError, match=match):
        Case1Helix().eta(t)
