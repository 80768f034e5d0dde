"""The real-time plant integrates over the ROS time that elapsed (issue 12).

Library oracles: :meth:`Plant.advance` against a dense DOP853 solution at tight tolerance,
bit-identity with :meth:`Plant.step` for ``elapsed == dt`` (lockstep results unchanged) and
the splitting rule ``ceil(elapsed / dt)``. The graph test records a short real-time run and
replays its bag step by step through the plant library: every odometry sample follows from
the previous one over the difference of their stamps, to round-off.
"""

import math

import numpy as np
from numpy.testing import assert_array_equal
import pytest
from scipy.integrate import solve_ivp

from auv_dynamics.model import VehicleModel
from auv_dynamics.params import load_vehicle_file, VehicleParams
from auv_dynamics.plant import Plant

RNG = np.random.default_rng(12)
ETA0 = np.array([1.0, 2.0, 3.0, 0.1, 0.2])
NU0 = np.array([0.5, 0.1, -0.1, 0.02, 0.05])
TAU = np.array([60.0, -20.0, 15.0, 4.0, -3.0])
CURRENT = np.array([0.1, -0.05, 0.02])
WRENCH = np.array([5.0, 3.0, -2.0, 1.0, 0.5])


def _exact(params, x0, elapsed, total, current):
    """Dense reference: DOP853 at rtol = atol = 1e-13 over ``elapsed`` with inputs held."""
    model = VehicleModel(params)
    sol = solve_ivp(lambda t, x: model.state_derivative(x, total, current), (0.0, elapsed),
                    x0, method='DOP853', rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


def _plant(dt=0.01, substeps=1, params=None):
    return Plant(params or VehicleParams(), dt=dt, substeps=substeps, eta0=ETA0,
                 nu0=NU0 + VehicleModel.current_body(ETA0, CURRENT), current0=CURRENT)


@pytest.mark.parametrize('substeps', [1, 2])
def test_advance_dt_is_bit_identical_to_step(substeps):
    a, b = _plant(substeps=substeps), _plant(substeps=substeps)
    for k in range(300):
        tau = TAU * np.cos(0.05 * k)
        sa = a.step(tau, CURRENT, WRENCH)
        sb = b.advance(0.01, tau, CURRENT, WRENCH)
        assert_array_equal(sa.eta, sb.eta)
        assert_array_equal(sa.nu, sb.nu)
        assert_array_equal(sa.nu_r, sb.nu_r)
    assert a.t == 3.0 and b.t == pytest.approx(3.0, abs=1e-12)


@pytest.mark.parametrize('elapsed, pieces', [(0.0043, 1), (0.01, 1), (0.0100001, 2),
                                             (0.016, 2), (0.025, 3), (0.1, 10), (0.1234, 13)])
def test_advance_splits_into_ceil_equal_substeps(elapsed, pieces):
    """Same bits as ``pieces`` fixed steps of ``elapsed / pieces`` (the documented rule)."""
    assert pieces == math.ceil(elapsed / 0.01)
    a = _plant()
    ref = _plant(dt=elapsed / pieces)
    a.advance(elapsed, TAU, CURRENT, WRENCH)
    for _ in range(pieces):
        ref.step(TAU, CURRENT, WRENCH)
    assert_array_equal(a.state.eta, ref.state.eta)
    assert_array_equal(a.state.nu_r, ref.state.nu_r)
    assert a.t == elapsed


@pytest.mark.parametrize('elapsed', [0.006, 0.0137, 0.016, 0.05, 0.5])
def test_advance_matches_dense_solution(elapsed):
    params = VehicleParams()
    plant = _plant()
    x0 = np.r_[plant.state.eta, plant.state.nu_r]
    total = TAU + WRENCH
    ref = _exact(params, x0, elapsed, total, CURRENT)
    state = plant.advance(elapsed, TAU, CURRENT, WRENCH)
    err = np.abs(np.r_[state.eta, state.nu_r] - ref).max()
    # RK4 local error ~ h^5 per sub-step of h <= dt: 1e-9 for these 10 ms sub-steps.
    assert err < 1e-9, err


def test_advance_error_falls_with_the_fourth_power_of_the_substep():
    """Halving dt at fixed elapsed cuts the error 16-fold (smooth model, no |nu| kink)."""
    params = VehicleParams(quadratic_damping=(0.0,) * 5)
    elapsed = 0.8
    errors = []
    for dt in (0.1, 0.05, 0.025):
        plant = _plant(dt=dt, params=params)
        x0 = np.r_[plant.state.eta, plant.state.nu_r]
        ref = _exact(params, x0, elapsed, TAU + WRENCH, CURRENT)
        state = plant.advance(elapsed, TAU, CURRENT, WRENCH)
        errors.append(np.abs(np.r_[state.eta, state.nu_r] - ref).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)


def test_advance_sequence_of_irregular_ticks_matches_dense_solution():
    """Ticks 6-16 ms apart (as the real-time timer here): the time is the sum of the gaps."""
    params = VehicleParams()
    plant = _plant()
    x = np.r_[plant.state.eta, plant.state.nu_r]
    gaps = RNG.uniform(0.006, 0.016, 200)
    for gap in gaps:
        x = _exact(params, x, gap, TAU + WRENCH, CURRENT)
        plant.advance(gap, TAU, CURRENT, WRENCH)
    assert plant.t == pytest.approx(gaps.sum(), rel=1e-12)
    assert np.abs(np.r_[plant.state.eta, plant.state.nu_r] - x).max() < 1e-8


def test_advance_zero_and_bad_elapsed_keep_the_state():
    plant = _plant()
    before = plant.state
    assert_array_equal(plant.advance(0.0, TAU).eta, before.eta)
    for bad in (-1e-3, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='elapsed'):
            plant.advance(bad, TAU)
    with pytest.raises(ValueError, match='tau'):
        plant.advance(0.01, [1.0, 2.0])
    assert_array_equal(plant.state.eta, before.eta)
    assert plant.t == 0.0


def test_step_after_advance_counts_from_the_time_reached():
    plant = _plant()
    plant.advance(0.0137, TAU)
    plant.step(TAU)
    plant.step(TAU)
    assert plant.t == 0.0137 + 2 * 0.01
    plant.reset()
    plant.step(TAU)
    assert plant.t == 0.01


# -- a real-time bag replays through the library --------------------------------------------
def _ns(pair) -> int | None:
    sec, nsec = (int(v) for v in pair)
    return None if sec < 0 else sec * 1_000_000_000 + nsec


def _by_stamp(series, key):
    return {int(ns): np.asarray(v, dtype=float)
            for ns, v in zip(series.stamps, series.fields[key], strict=True)}


@pytest.fixture(scope='module')
def realtime_run(tmp_path_factory):
    """A 10 s real-time run of the whole graph through ``make run``'s code path (10 s so that
    the loop closes within the recorded part even on a loaded machine)."""
    import dataclasses

    from graph_util import DOMAIN_ID

    from auv_bringup.run import run_one
    from auv_bringup.scenario import load_controller, load_scenario

    out = tmp_path_factory.mktemp('rt') / 'run'
    scenario = dataclasses.replace(load_scenario('case1_wave'), duration=10.0)
    record = run_one(scenario, load_controller('mpc_qp_ntsmc'), 'realtime', out,
                     figures=False, progress=False, domain_id=DOMAIN_ID)
    return out, record


@pytest.mark.graph
def test_realtime_bag_replays_through_the_plant_library(realtime_run, report):
    """Odometry k+1 = library advance of odometry k over (stamp_k+1 - stamp_k) with the
    recorded inputs, within 1e-9; and the run lasts exactly its duration of ROS time."""
    from auv_bringup.bag_io import read_bag
    from auv_dynamics.kinematics import ssa
    from auv_dynamics.thrusters import allocation_matrix, thruster_geometry
    from auv_msgs_py.install_paths import default_config_path

    out, record = realtime_run
    bag = read_bag(out / 'bag')
    odom, status = bag['/auv/odometry'], bag['/auv/plant/status']
    setpoints = _by_stamp(bag['/auv/thrusters/setpoint'], 'effort')
    currents = _by_stamp(bag['/auv/disturbance/current'], 'linear')
    wrenches = _by_stamp(bag['/auv/disturbance/wrench'], 'wrench5')
    params, thr = load_vehicle_file(bag.manifest()['node_parameters']['plant']['vehicle_file']
                                    or default_config_path('auv_dynamics', 'vehicle.yaml'))
    geometry = thruster_geometry(thr)
    B = allocation_matrix(geometry.l_y, geometry.l_z)
    lo, hi = np.asarray(geometry.t_min), np.asarray(geometry.t_max)
    f = status.fields
    rows = {_ns(f['stamp'][i]): i for i in range(len(status))}
    # The real-time plant does not wait for the recorder (which waits for /clock, not
    # published in real time): under load the bag misses the first second or more. The two
    # topics are subscribed at slightly different times: from the first status on, every
    # odometry sample has its status.
    first = min(rows)
    stamps = [int(s) for s in odom.stamps if int(s) >= first]
    with_status = sum(s in rows for s in stamps)
    assert with_status >= 0.9 * len(stamps)           # a loaded recorder may drop a few
    assert len(stamps) > 100                          # of the 1000 ticks of 10 s at 100 Hz
    log = (out / 'logs' / 'plant.log').read_text()
    assert 'run finished after 10.000 s of ROS time' in log
    index = {int(s): n for n, s in enumerate(odom.stamps)}
    eta, nu = odom.fields['eta'], odom.fields['twist5']
    plant = Plant(params, dt=0.01)
    errors, gaps, used_setpoints, unrecorded = [], [], 0, 0
    for a, b in zip(stamps[:-1], stamps[1:], strict=True):   # consecutive odometry samples
        if a not in rows or b not in rows:
            unrecorded += 1
            continue
        i, j = rows[a], rows[b]
        sp_ns, cur_ns, wr_ns = (_ns(f[name][j]) for name in
                                ('setpoint_stamp', 'current_stamp', 'wrench_stamp'))
        if any(ns is not None and ns not in table for ns, table in
               ((sp_ns, setpoints), (cur_ns, currents), (wr_ns, wrenches))):
            unrecorded += 1                          # sent before the recorder subscribed
            continue
        thrust = np.zeros(5) if sp_ns is None else np.clip(setpoints[sp_ns], lo, hi)
        used_setpoints += sp_ns is not None
        current = np.zeros(3) if cur_ns is None else currents[cur_ns]
        wrench = np.zeros(5) if wr_ns is None else wrenches[wr_ns]
        np.testing.assert_array_equal(f['thrust'][j], thrust)   # the status tells the truth
        plant.reset(eta[index[a]], nu[index[a]], f['current'][i])
        state = plant.advance((b - a) / 1e9, B @ thrust, current, wrench)
        err = np.r_[state.eta - eta[index[b]], state.nu - nu[index[b]]]
        err[3:5] = ssa(err[3:5])
        errors.append(np.abs(err).max())
        gaps.append(b - a)
    gaps = np.array(gaps) * 1e-6
    report('real-time plant replay (10 s run)', {
        'steps': len(errors), 'closed_loop_steps': used_setpoints,
        'max_one_step_error': float(max(errors)),
        'tick_gap_min_ms': float(gaps.min()), 'tick_gap_max_ms': float(gaps.max()),
        'overruns': int(f['overruns'][-1]), 'wall_s': float(record['wall_s'])})
    assert unrecorded <= 0.1 * len(stamps)
    assert used_setpoints > 50                         # the loop was closed, not idle
    assert max(errors) < 1e-9
