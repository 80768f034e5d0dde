"""Guidance and velocity-controller nodes as processes: outputs, bad input, safe output,
gain changes while running."""

import time

from graph_util import ros_context, start_node, stop
import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_guidance_mpc.loop import GuidanceLoop
from auv_guidance_mpc.node_config import PARAMS as GUIDANCE_PARAMS
from auv_guidance_mpc.node_config import settings_from_params

pytestmark = pytest.mark.graph


class Driver:
    """A test node with publishers and recording subscriptions."""

    def __init__(self, ctx, publish, record):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from auv_msgs_py import conversions as cv
        from auv_msgs_py.contract import message_class, topic
        from auv_msgs_py.qos import qos_for

        self.cv = cv
        self.node = Node('ctrl_driver', context=ctx)
        self.pubs = {n: self.node.create_publisher(message_class(topic(n).type), n,
                                                   qos_for(n)) for n in publish}
        self.got = {n: [] for n in record}
        self.subs = [self.node.create_subscription(message_class(topic(n).type), n,
                                                   lambda m, n=n: self.got[n].append(m),
                                                   qos_for(n)) for n in record]
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)

    def wait(self, predicate, timeout=20.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            self.ex.spin_once(timeout_sec=0.01)
        return predicate()

    def connected(self):
        """Both directions matched: what the node answers must not be lost to discovery."""
        return self.wait(lambda: all(p.get_subscription_count() > 0
                                     for p in self.pubs.values())
                         and all(s.get_publisher_count() > 0 for s in self.subs))

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def test_guidance_node_matches_the_core_and_goes_safe_on_bad_odometry(tmp_path):
    params = {'profile': 'qp', 'odom_timeout': 1.0,   # the sample is judged by its stamp
              'odom_qos': 'reliable'}               # one sample: it must not be lost
    proc = start_node('auv_guidance_mpc', 'guidance', 'guidance', params, tmp_path)
    cfg = {**{s.name: s.default for s in GUIDANCE_PARAMS}, **params}
    loop = GuidanceLoop(settings_from_params(cfg))
    eta, nu = np.array([0.0, 10.0, 0.0, 0.0, 0.0]), np.zeros(5)
    try:
        with ros_context() as ctx:
            d = Driver(ctx, ['/auv/odometry'], ['/auv/cmd_vel', '/auv/guidance/status'])
            assert d.connected()
            t0 = d.node.get_clock().now().nanoseconds  # stamps are ROS time: a fresh sample
            d.pubs['/auv/odometry'].publish(d.cv.odometry_to_msg(t0, eta, nu))
            assert d.wait(lambda: len(d.got['/auv/cmd_vel']) == 1)
            ns, v_cmd = d.cv.twist_from_msg(d.got['/auv/cmd_vel'][0])
            assert ns == t0
            assert_allclose(v_cmd, loop.update(t0, eta, nu).v_cmd, atol=1e-12)
            bad = d.cv.odometry_to_msg(t0 + 10_000_000, eta, nu)
            bad.pose.pose.position.x = float('nan')
            for _ in range(40):                       # 0.4 s of NaN odometry only
                d.pubs['/auv/odometry'].publish(bad)
                d.wait(lambda: False, 0.01)
            assert d.wait(lambda: any(d.cv.status_from_msg(m)['stale'][0] == 1.0
                                      for m in d.got['/auv/guidance/status']), 5.0)
            last_ns, last = d.cv.twist_from_msg(d.got['/auv/cmd_vel'][-1])
            assert_allclose(last, 0.0)                 # the documented safe output
            d.close()
    finally:
        assert stop(proc) in (0, -2)
    log = (tmp_path / 'guidance.log').read_text()
    assert ('rejected odometry: odometry position: expected shape (3,) of finite numbers, '
            'got NaN') in log
    assert 'zero velocity command' in log


def test_velocity_node_pairs_by_stamp_rejects_nan_and_goes_safe(tmp_path):
    # Pairs are judged by their stamps; the queued ones wait for the first (cold) computation,
    # slow on a loaded machine, so the timeout leaves room for it.
    proc = start_node('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller',
                      {'input_timeout': 1.0, 'command_mode': 'stamp', 'odom_qos': 'reliable'},
                      tmp_path)
    eta, nu = np.zeros(5), np.zeros(5)
    try:
        with ros_context() as ctx:
            d = Driver(ctx, ['/auv/odometry', '/auv/cmd_vel'],
                       ['/auv/wrench_cmd', '/auv/velocity_controller/status'])
            assert d.connected()
            t0 = d.node.get_clock().now().nanoseconds  # stamps are ROS time: fresh samples
            for k in range(5):
                ns = t0 + k * 10_000_000
                d.pubs['/auv/cmd_vel'].publish(d.cv.twist_to_msg(ns, [0.5, 0, 0, 0, 0]))
                d.pubs['/auv/odometry'].publish(d.cv.odometry_to_msg(ns, eta, nu))
            assert d.wait(lambda: len(d.got['/auv/wrench_cmd']) == 5)
            stamps = [d.cv.wrench_from_msg(m)[0] for m in d.got['/auv/wrench_cmd']]
            assert stamps == [t0 + k * 10_000_000 for k in range(5)]
            assert d.cv.wrench_from_msg(d.got['/auv/wrench_cmd'][0])[1][0] > 0.0
            bad = d.cv.twist_to_msg(t0 + 50_000_000, [float('nan'), 0, 0, 0, 0])
            d.pubs['/auv/cmd_vel'].publish(bad)
            d.pubs['/auv/odometry'].publish(d.cv.odometry_to_msg(t0 + 50_000_000, eta, nu))
            assert d.wait(lambda: any(d.cv.status_from_msg(m)['stale'][0] == 1.0
                                      for m in d.got['/auv/velocity_controller/status']),
                          5.0)
            assert len(d.got['/auv/wrench_cmd']) == 6       # 5 + the safe zero wrench
            assert_allclose(d.cv.wrench_from_msg(d.got['/auv/wrench_cmd'][-1])[1], 0.0)
            d.close()
    finally:
        assert stop(proc) in (0, -2)
    log = (tmp_path / 'velocity_controller.log').read_text()
    assert 'rejected command: twist: expected shape (6,) of finite numbers, got NaN' in log
    assert 'zero wrench' in log


def test_velocity_node_serves_samples_between_solves_with_the_held_command(tmp_path):
    """command_hold: a command serves the later samples of its window at once, the window's
    end waits for its own command, and a different command for a sample answered already
    is held from the next sample on. Oracle: the VelocityLoop fed the same pairs."""
    from auv_bringup.inprocess import with_defaults
    from auv_msgs_py.install_paths import default_config_path
    from auv_velocity_ntsmc.loop import VelocityLoop
    from auv_velocity_ntsmc.node_config import PARAMS as VELOCITY_PARAMS
    from auv_velocity_ntsmc.node_config import settings_from_params as velocity_settings

    params = {'input_timeout': 5.0, 'command_mode': 'stamp', 'odom_qos': 'reliable',
              'command_hold': 0.03}                 # 3 samples of 10 ms per command
    proc = start_node('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller',
                      params, tmp_path)
    loop = VelocityLoop(velocity_settings(with_defaults(VELOCITY_PARAMS, params),
                                          default_config_path('auv_dynamics', 'vehicle.yaml')))
    eta, nu = np.zeros(5), np.zeros(5)
    first, second, changed = [0.5, 0, 0, 0, 0], [0.2, 0.1, 0, 0, 0], [-0.3, 0, 0, 0, 0]
    try:
        with ros_context() as ctx:
            d = Driver(ctx, ['/auv/odometry', '/auv/cmd_vel'], ['/auv/wrench_cmd'])
            assert d.connected()
            t0 = d.node.get_clock().now().nanoseconds
            ns = [t0 + k * 10_000_000 for k in range(6)]
            wrenches = d.got['/auv/wrench_cmd']

            def sample(k, expect):
                d.pubs['/auv/odometry'].publish(d.cv.odometry_to_msg(ns[k], eta, nu))
                assert d.wait(lambda: len(wrenches) == expect), (k, len(wrenches))

            d.pubs['/auv/cmd_vel'].publish(d.cv.twist_to_msg(ns[0], first))
            sample(0, 1)
            sample(1, 2)                            # no command for 1 and 2: held
            sample(2, 3)
            d.pubs['/auv/odometry'].publish(d.cv.odometry_to_msg(ns[3], eta, nu))
            assert not d.wait(lambda: len(wrenches) == 4, 1.0)   # 3 waits for its command
            d.pubs['/auv/cmd_vel'].publish(d.cv.twist_to_msg(ns[3], second))
            assert d.wait(lambda: len(wrenches) == 4)
            sample(4, 5)                            # held: the command of 3
            d.pubs['/auv/cmd_vel'].publish(d.cv.twist_to_msg(ns[4], changed))
            d.wait(lambda: False, 0.3)              # 4 was answered: held from 5 on
            sample(5, 6)
            got = [d.cv.wrench_from_msg(m) for m in wrenches]
            d.close()
    finally:
        assert stop(proc) in (0, -2)
    used = [first, first, first, second, second, changed]
    assert [g[0] for g in got] == ns
    for k, (stamp, tau) in enumerate(got):
        expected, _ = loop.update(stamp, eta, nu, np.array(used[k], dtype=float))
        assert_allclose(tau, expected, rtol=0, atol=1e-12, err_msg=f'sample {k}')


def test_velocity_gains_are_tunable_while_running(tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    proc = start_node('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller', {},
                      tmp_path)
    try:
        with ros_context() as ctx:
            d = Driver(ctx, [], [])
            client = d.node.create_client(SetParameters, '/auv/velocity_controller/set_parameters')
            assert d.wait(client.service_is_ready)

            def set_double(name, value):
                p = Parameter(name=name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=value))
                future = client.call_async(SetParameters.Request(parameters=[p]))
                assert d.wait(future.done)
                return future.result().results[0]

            assert set_double('ntsmc.k.surge', 2.0).successful
            refused = set_double('ntsmc.k.surge', -1.0)           # outside the range
            assert not refused.successful
            refused = set_double('rbf.sigma_h', 2.0)              # structural: read-only
            assert not refused.successful and 'read-only' in refused.reason.lower()
            d.close()
    finally:
        assert stop(proc) in (0, -2)
