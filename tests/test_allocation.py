"""Tests of auv_thrust_alloc.allocation (MODEL_SPEC section 4)."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from auv_dynamics.thrusters import allocation_matrix
from auv_msgs_py.contract import THRUSTER_NAMES
from auv_thrust_alloc.allocation import (
    allocation_inverse,
    MODES,
    ThrustAllocator,
    ThrusterConfig,
)

T_MIN, T_MAX = -90.0, 135.0  # paper limits [N]
#: Box of random requests, well beyond the reachable set [N, N, N, N m, N m].
BIG = np.array([400.0, 600.0, 600.0, 300.0, 300.0])


def random_wrenches(n, seed, half_width=BIG):
    rng = np.random.default_rng(seed)
    return rng.uniform(-half_width, half_width, size=(n, 5))


def allocator(**kwargs):
    return ThrustAllocator(ThrusterConfig(**kwargs))


# --- matrix and inverse ------------------------------------------------------------------

def test_matrix_matches_spec_4_1():
    expected = np.array([
        [1, 0, 0, 0, 0],
        [0, 1, 1, 0, 0],
        [0, 0, 0, 1, 1],
        [0, 0, 0, -0.8, 0.8],
        [0, 0.8, -0.8, 0, 0],
    ])
    assert_array_equal(allocation_matrix(0.8, 0.8), expected)


@pytest.mark.parametrize('l_y, l_z', [(0.8, 0.8), (0.3, 1.2), (1e-3, 5.0)])
def test_closed_form_inverse(l_y, l_z):
    B = allocation_matrix(l_y, l_z)
    B_inv = allocation_inverse(l_y, l_z)
    assert_allclose(B @ B_inv, np.eye(5), atol=1e-12)
    assert_allclose(B_inv @ B, np.eye(5), atol=1e-12)
    assert_allclose(B_inv, np.linalg.inv(B), rtol=1e-12, atol=1e-12)
    assert_allclose(np.linalg.det(B), -4.0 * l_y * l_z, rtol=1e-12)


# --- unsaturated requests ------------------------------------------------------------------

@pytest.mark.parametrize('mode', MODES)
def test_unsaturated_wrench_is_exact(mode):
    alloc = allocator(mode=mode)
    thrust = np.array([50.0, -30.0, 80.0, 120.0, -85.0])  # inside [-90, 135]
    tau = alloc.matrix @ thrust
    res = alloc.allocate(tau)
    assert_allclose(res.thrust, thrust, atol=1e-12)
    assert_allclose(res.tau_achieved, tau, atol=1e-12)
    assert_allclose(res.shortfall, 0.0, atol=1e-12)
    assert not res.saturated.any()
    assert res.scale == 1.0
    assert not res.degraded


# --- saturation --------------------------------------------------------------------------

@pytest.mark.parametrize('mode', MODES)
def test_random_saturated_wrenches_stay_within_limits(mode):
    alloc = allocator(mode=mode)
    for tau in random_wrenches(300, seed=1):
        res = alloc.allocate(tau)
        assert np.all(res.thrust >= T_MIN) and np.all(res.thrust <= T_MAX)
        assert_allclose(res.tau_achieved, alloc.matrix @ res.thrust, atol=1e-12)
        assert_allclose(res.shortfall, tau - res.tau_achieved, atol=1e-12)
        assert_array_equal(res.tau_requested, tau)


def test_asymmetric_limits_respected():
    t_min, t_max = (-10.0, -20.0, -30.0, -40.0, -50.0), (60.0, 50.0, 40.0, 30.0, 20.0)
    for mode in MODES:
        alloc = allocator(mode=mode, t_min=t_min, t_max=t_max)
        for tau in random_wrenches(200, seed=2):
            thrust = alloc.allocate(tau).thrust
            assert np.all(thrust >= t_min) and np.all(thrust <= t_max), mode


def test_clip_mode_is_elementwise_clip():
    alloc = allocator(mode='clip')
    B_inv = allocation_inverse(0.8, 0.8)
    for tau in random_wrenches(100, seed=3):
        assert_array_equal(alloc.allocate(tau).thrust, np.clip(B_inv @ tau, T_MIN, T_MAX))


def test_scale_mode_is_parallel_to_request():
    alloc = allocator(mode='scale')
    for tau in random_wrenches(300, seed=4):
        res = alloc.allocate(tau)
        assert 0.0 < res.scale <= 1.0
        assert_allclose(res.tau_achieved, res.scale * tau, rtol=1e-12, atol=1e-9)
        raw = allocation_inverse(0.8, 0.8) @ tau
        if np.all((raw >= T_MIN) & (raw <= T_MAX)):
            assert res.scale == 1.0
        else:
            assert res.scale < 1.0
            at_limit = np.isclose(res.thrust, T_MIN) | np.isclose(res.thrust, T_MAX)
            assert at_limit.any()
            assert res.saturated.any()


def test_scale_mode_uses_the_side_of_each_limit():
    # Surge alone: +270 N hits t_max = 135 (s = 0.5); -270 N hits t_min = -90 (s = 1/3).
    alloc = allocator(mode='scale')
    assert alloc.allocate([270.0, 0, 0, 0, 0]).scale == pytest.approx(0.5)
    assert alloc.allocate([-270.0, 0, 0, 0, 0]).scale == pytest.approx(1.0 / 3.0)


def test_priority_keeps_feasible_moments():
    alloc = allocator(mode='priority')
    # Alone, a moment is feasible if |d| = |moment| / (2 l) <= (135 + 90) / 2 = 112.5 N,
    # i.e. |M|, |N| <= 180 N m at l = 0.8 m.
    half_width = np.array([400.0, 600.0, 600.0, 179.0, 179.0])
    for tau in random_wrenches(300, seed=5, half_width=half_width):
        res = alloc.allocate(tau)
        assert_allclose(res.tau_achieved[3:], tau[3:], rtol=1e-12, atol=1e-9)
        assert_allclose(res.tau_achieved[0], np.clip(tau[0], T_MIN, T_MAX))


def test_priority_spec_example():
    # Spec 4.3: tau_v = 270 N, tau_r = 20 N m would need T_y1 = 147.5 N.  Priority keeps
    # N = 20 N m: d = 12.5 N, c = clip(135, -77.5, 122.5) = 122.5 N.
    res = allocator(mode='priority').allocate([0.0, 270.0, 0.0, 0.0, 20.0])
    assert_allclose(res.thrust, [0.0, 135.0, 110.0, 0.0, 0.0], atol=1e-12)
    assert_allclose(res.tau_achieved, [0.0, 245.0, 0.0, 0.0, 20.0], atol=1e-12)
    assert_array_equal(res.saturated, [False, True, False, False, False])


def test_priority_infeasible_moment_is_clipped_to_capacity():
    # M = -300 N m needs d = 187.5 N > 112.5 N: the pair gives its pure-moment maximum.
    res = allocator(mode='priority').allocate([0.0, 0.0, 0.0, -300.0, 0.0])
    assert_allclose(res.thrust[3:], [135.0, -90.0], atol=1e-12)
    assert_allclose(res.tau_achieved[3], -0.8 * 225.0, atol=1e-12)


def test_saturated_mask():
    res = allocator(mode='clip').allocate([200.0, 0.0, 0.0, 0.0, 0.0])
    assert_array_equal(res.saturated, [True, False, False, False, False])
    assert res.thrust[0] == T_MAX


# --- disabled thrusters --------------------------------------------------------------------

@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('failed', range(5))
def test_disabled_thruster_outputs_zero(mode, failed):
    enabled = [True] * 5
    enabled[failed] = False
    alloc = allocator(mode=mode, enabled=enabled)
    assert alloc.lower[failed] == alloc.upper[failed] == 0.0
    for tau in random_wrenches(50, seed=6):
        res = alloc.allocate(tau)
        assert res.thrust[failed] == 0.0
        assert res.degraded
        assert np.all(res.thrust >= T_MIN) and np.all(res.thrust <= T_MAX)
        assert 0.0 < res.scale <= 1.0


def test_priority_with_failed_aft_sway_keeps_yaw():
    # With T_y2 = 0 the yaw moment comes from T_y1 alone (N = l_y T_y1), at the cost of Y.
    alloc = allocator(mode='priority', enabled=(True, True, False, True, True))
    res = alloc.allocate([0.0, 0.0, 0.0, 0.0, 40.0])  # unsaturated: T_y1,2 = +-25 N
    assert_allclose(res.thrust[1:3], [50.0, 0.0], atol=1e-12)
    assert_allclose(res.tau_achieved[[1, 4]], [50.0, 40.0], atol=1e-12)
    assert_array_equal(res.saturated, [False, False, True, False, False])


# --- configuration -----------------------------------------------------------------------

def test_config_accepts_lists_and_is_frozen():
    cfg = ThrusterConfig(t_min=[-50] * 5, t_max=[60] * 5, enabled=[True, False] + [True] * 3)
    assert cfg.t_min == (-50.0,) * 5 and isinstance(cfg.t_max, tuple)
    assert cfg.enabled == (True, False, True, True, True)
    hash(cfg)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.mode = 'clip'
    assert len(THRUSTER_NAMES) == 5


@pytest.mark.parametrize('kwargs, exc, match', [
    ({'l_y': 0.0}, ValueError,
     r'l_y: expected a finite number > 0 \[m\], got 0.0; .*singular allocation matrix'),
    ({'l_z': -0.5}, ValueError, r'l_z: .* got -0.5; .*singular allocation matrix'),
    ({'l_y': float('nan')}, ValueError, r'l_y: expected a finite number > 0 \[m\], got NaN'),
    ({'l_z': float('inf')}, ValueError, r'l_z: expected a finite number > 0 \[m\], got Inf'),
    ({'t_min': (-90.0,) * 4}, ValueError, r't_min: expected shape \(5,\) \[N\], got shape \(4,\)'),
    ({'t_max': [[135.0] * 5]}, ValueError,
     r't_max: expected shape \(5,\) \[N\], got shape \(1, 5\)'),
    ({'t_min': -90.0}, ValueError, r't_min: expected shape \(5,\) \[N\], got shape \(\)'),
    ({'t_min': (float('nan'),) + (-90.0,) * 4}, ValueError,
     r't_min: expected .* finite numbers \[N\], got NaN at index 0'),
    ({'t_min': (10.0,) + (-90.0,) * 4}, ValueError, r"thruster 0 \('surge'\).*t_min\[0\] < 0"),
    ({'t_max': (135.0,) * 4 + (0.0,)}, ValueError, r"thruster 4 \('heave_aft'\)"),
    ({'mode': 'prio'}, ValueError, r"mode must be one of \('clip', 'scale', 'priority'\)"),
    ({'enabled': (True,) * 4}, ValueError, r'enabled must be 5 booleans'),
    ({'enabled': (1, 1, 1, 1, 1)}, ValueError, r'enabled must be 5 booleans'),
])
def test_config_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        ThrusterConfig(**kwargs)


@pytest.mark.parametrize('func', [allocation_matrix, allocation_inverse])
def test_matrix_functions_reject_singular_arms(func):
    with pytest.raises(ValueError, match=r'l_y: .*singular'):
        func(0.0, 0.8)


@pytest.mark.parametrize('tau, match', [
    (np.zeros(4), r'tau: expected shape \(5,\) .*, got shape \(4,\)'),
    (np.zeros((5, 1)), r'tau: expected shape \(5,\) .*, got shape \(5, 1\)'),
    (1.0, r'tau: expected shape \(5,\) .*, got shape \(\)'),
    ([0.0, np.nan, 0.0, 0.0, 0.0], r'tau: expected shape \(5,\) of finite .*, got NaN at index 1'),
    ([0.0, 0.0, 0.0, np.inf, 0.0], r'tau: expected shape \(5,\) of finite .*, got Inf at index 3'),
])
def test_allocate_rejects_bad_tau(tau, match):
    with pytest.raises(ValueError, match=match):
        ThrustAllocator().allocate(tau)


def test_library_does_not_import_ros():
    code = ('import sys; import auv_thrust_alloc.allocation; '
            'assert "rclpy" not in sys.modules')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, '-c', code], check=True, env=env)
