"""Plant, disturbance and allocator nodes as real processes over DDS (loopback)."""

from graph_util import ros_context, spin_until, start_node, stop
import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_dynamics.disturbance import make_disturbance
from auv_dynamics.params import VehicleParams
from auv_dynamics.plant import Plant
from auv_dynamics.thrusters import allocation_matrix
from auv_thrust_alloc.allocation import ThrustAllocator

pytestmark = pytest.mark.graph

THRUST = np.array([80.0, 20.0, 10.0, 30.0, 25.0])


def _answer_odometry(tmp_path, plant_params, thrust_fn, expect_steps, extra=None):
    """Run the plant node, answer each odometry stamp with ``thrust_fn(ns)``; collect odom."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    procs = [start_node('auv_dynamics', 'plant', 'plant', plant_params, tmp_path)]
    procs += [start_node(*spec, tmp_path) for spec in (extra or [])]
    records = {}
    try:
        with ros_context() as ctx:
            node = Node('test_driver', context=ctx)
            pub = node.create_publisher(cv.JointState, '/auv/thrusters/setpoint',
                                        qos_for('/auv/thrusters/setpoint'))

            def on_odom(msg):
                ns, eta, nu = cv.odometry_from_msg(msg)
                if ns not in records:
                    records[ns] = (eta, nu)
                    pub.publish(cv.thrust_to_msg(ns, thrust_fn(ns)))

            node.create_subscription(cv.Odometry, '/auv/odometry', on_odom,
                                     qos_for('/auv/odometry'))
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            done = spin_until(node, ex, lambda: procs[0].poll() is not None, timeout=60.0)
            ex.shutdown()
            node.destroy_node()
        assert done, 'plant did not finish its run'
        assert procs[0].returncode == 0
    finally:
        codes = [stop(p) for p in procs]
    assert len(records) == expect_steps + 1, sorted(records)[:3]
    return records, codes


def test_constant_setpoints_match_library_integration(tmp_path):
    params = {'duration': 1.0, 'dt': 0.01, 'initial_pose': [0.0, 10.0, 0.0, 0.0, 0.3],
              'lockstep.expect_disturbance': False, 'lockstep.wait_subscribers': 1}
    records, _ = _answer_odometry(tmp_path, params, lambda ns: THRUST, expect_steps=100)
    plant = Plant(VehicleParams(weight=1795.23, buoyancy=1795.23), dt=0.01,
                  eta0=[0.0, 10.0, 0.0, 0.0, 0.3])
    tau = allocation_matrix(0.8, 0.8) @ THRUST
    for k, ns in enumerate(sorted(records)):
        assert ns == k * 10_000_000
        eta, nu = records[ns]
        state = plant.state
        assert_allclose(eta, state.eta, atol=1e-12)
        assert_allclose(nu, state.nu, atol=1e-12)
        plant.step(tau)


def test_plant_with_disturbance_node_in_lockstep(tmp_path):
    params = {'duration': 0.5, 'lockstep.expect_disturbance': True}
    dist = {'kind': 'random', 'seed': 7, 'amplitude': 0.1, 'period': 0.1}
    records, codes = _answer_odometry(
        tmp_path, params, lambda ns: THRUST, expect_steps=50,
        extra=[('auv_dynamics', 'disturbance', 'disturbance', dist)])
    assert codes[1] in (0, -2, 130)
    model = make_disturbance(dist)
    plant = Plant(VehicleParams(weight=1795.23, buoyancy=1795.23), dt=0.01,
                  eta0=[0.0, 10.0, 0.0, 0.0, 0.0])
    plant.reset(current0=model.sample(0.0).current_ned)   # the start under the current
    tau = allocation_matrix(0.8, 0.8) @ THRUST
    for ns in sorted(records):
        eta, nu = records[ns]
        assert_allclose(eta, plant.state.eta, atol=1e-12)
        assert_allclose(nu, plant.state.nu, atol=1e-12)
        plant.step(tau, model.sample(ns * 1e-9).current_ned)


def test_plant_rejects_bad_setpoints_and_keeps_running(tmp_path):
    """NaN, wrong length and unknown names are rejected; the last valid setpoint stays."""
    bad = {10_000_000: [np.nan, 0, 0, 0, 0]}

    def thrust_fn(ns):
        return bad.get(ns, THRUST)

    # A NaN setpoint is rejected: the plant keeps waiting for a valid one at that stamp, so
    # the driver re-answers after the plant re-sends; here we check the log and the rejection.
    params = {'duration': 0.05, 'lockstep.expect_disturbance': False,
              'lockstep.resend_period': 0.2}
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    proc = start_node('auv_dynamics', 'plant', 'plant', params, tmp_path)
    seen = {}
    try:
        with ros_context() as ctx:
            node = Node('bad_driver', context=ctx)
            pub = node.create_publisher(cv.JointState, '/auv/thrusters/setpoint',
                                        qos_for('/auv/thrusters/setpoint'))

            def on_odom(msg):
                ns, _, _ = cv.odometry_from_msg(msg)
                seen[ns] = seen.get(ns, 0) + 1
                if seen[ns] == 1 and ns == 10_000_000:
                    for m in (cv.thrust_to_msg(ns, [np.nan, 0, 0, 0, 0]),
                              cv.thrust_to_msg(ns, [1.0, 2.0, 3.0], names=['a', 'b', 'c'])):
                        pub.publish(m)
                    short = cv.thrust_to_msg(ns, THRUST)
                    short.effort = [1.0, 2.0]
                    pub.publish(short)
                    return
                pub.publish(cv.thrust_to_msg(ns, THRUST))

            node.create_subscription(cv.Odometry, '/auv/odometry', on_odom,
                                     qos_for('/auv/odometry'))
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            spin_until(node, ex, lambda: proc.poll() is not None, timeout=30.0)
            ex.shutdown()
            node.destroy_node()
    finally:
        stop(proc)
    assert proc.returncode == 0
    assert seen[10_000_000] >= 2          # re-sent after the rejected setpoints
    log = (tmp_path / 'plant.log').read_text()
    assert ('rejected setpoint: thrust setpoint effort: expected shape (5,) of finite numbers, '
            'got NaN') in log
    assert "unknown thrusters ['a', 'b', 'c']" in log
    assert '5 names but 2 efforts' in log


def test_plant_startup_error_names_the_parameter(tmp_path):
    bad = tmp_path / 'vehicle.yaml'
    bad.write_text('vehicle:\n  mass: -183\nthrusters: {l_y: 0.8, l_z: 0.8}\n')
    proc = start_node('auv_dynamics', 'plant', 'plant', {'vehicle_file': str(bad)}, tmp_path)
    assert proc.wait(30) == 2
    assert 'mass: expected a finite number > 0' in (tmp_path / 'plant.log').read_text()
    sing = tmp_path / 'vehicle_sing.yaml'
    sing.write_text('vehicle: {}\nthrusters: {l_y: 0.0, l_z: 0.8}\n')
    proc = start_node('auv_thrust_alloc', 'allocator', 'allocator',
                      {'vehicle_file': str(sing)}, tmp_path)
    assert proc.wait(30) == 2
    assert 'singular allocation matrix' in (tmp_path / 'allocator.log').read_text()


def test_allocator_node_allocates_and_holds_zero_until_armed(tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_srvs.srv import SetBool

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    proc = start_node('auv_thrust_alloc', 'allocator', 'allocator', {}, tmp_path)
    got = []
    tau = np.array([50.0, 100.0, -40.0, 30.0, -20.0])
    try:
        with ros_context() as ctx:
            node = Node('alloc_driver', context=ctx)
            pub = node.create_publisher(cv.WrenchStamped, '/auv/wrench_cmd',
                                        qos_for('/auv/wrench_cmd'))
            sub = node.create_subscription(cv.JointState, '/auv/thrusters/setpoint',
                                           lambda m: got.append(cv.thrust_from_msg(m)),
                                           qos_for('/auv/thrusters/setpoint'))
            client = node.create_client(SetBool, '/auv/allocator/arm')
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            assert spin_until(node, ex, lambda: pub.get_subscription_count() > 0
                              and sub.get_publisher_count() > 0, 20.0)   # both directions
            assert spin_until(node, ex, lambda: client.service_is_ready(), 20.0)
            t0 = node.get_clock().now().nanoseconds     # stamps are ROS time: fresh wrenches
            pub.publish(cv.wrench_to_msg(t0 + 1, tau))
            bad = cv.wrench_to_msg(t0 + 2, tau)
            bad.wrench.force.x = float('inf')
            pub.publish(bad)
            assert spin_until(node, ex, lambda: len(got) >= 1, 10.0)
            future = client.call_async(SetBool.Request(data=True))
            assert spin_until(node, ex, future.done, 10.0) and future.result().success
            t3 = node.get_clock().now().nanoseconds
            pub.publish(cv.wrench_to_msg(t3, tau))
            assert spin_until(node, ex, lambda: any(ns == t3 for ns, _ in got), 10.0)
            ex.shutdown()
            node.destroy_node()
    finally:
        assert stop(proc) in (0, -2)
    by_stamp = dict(got)
    assert_allclose(by_stamp[t0 + 1], 0.0)                  # not armed yet
    assert t0 + 2 not in by_stamp                           # Inf rejected
    assert_allclose(by_stamp[t3], ThrustAllocator().allocate(tau).thrust)
    assert 'rejected wrench: wrench: expected shape (6,) of finite numbers, got' in (
        tmp_path / 'allocator.log').read_text()
