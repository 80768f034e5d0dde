"""On a vehicle (issue 12, points 1 and 2), with the installed executables over DDS:

* real navigation input: 20 Hz, best effort, 0.1 rad of roll, other frame names, drives the
  real-time guidance + velocity controller + allocator without a single rejection;
* any sender commands the vehicle: ``cmd_vel`` at 20 Hz from a test node (no guidance)
  moves the real-time plant in the commanded direction, and the wrench is zero within
  ``input_timeout`` after the commands stop (``command_mode: latest``);
* the guidance's operator modes (track / hold / off) set while running;
* a timed path sent mid-run is followed; malformed ones are refused and the old one kept.
"""

import math
import time

from graph_util import ros_context, start_node, stop
import numpy as np
import pytest

from auv_bringup.launcher import graph_parameters
from auv_bringup.scenario import load_controller, load_scenario, node_parameters

pytestmark = pytest.mark.graph

ROLL = 0.1
WORLD, BODY = 'map_ned', 'base_frd'


class Player:
    """Test-side node: publishers and recording subscriptions, with reception times."""

    def __init__(self, ctx):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from auv_msgs_py import conversions as cv
        from auv_msgs_py.qos import qos_for, SENSOR_QOS

        self.cv, self.qos_for, self.sensor_qos = cv, qos_for, SENSOR_QOS
        self.node = Node('vehicle_player', context=ctx)
        self.got: dict[str, list] = {}
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)

    def publisher(self, cls, name, qos=None):
        return self.node.create_publisher(cls, name, qos or self.qos_for(name))

    def record(self, cls, name, qos=None):
        self.got[name] = []
        return self.node.create_subscription(
            cls, name, lambda m: self.got[name].append((time.monotonic(), m)),
            qos or self.qos_for(name))

    def now(self):
        return self.node.get_clock().now().nanoseconds

    def spin(self, seconds, every=None, period=None):
        """Spin for ``seconds``; call ``every()`` each ``period`` s."""
        end = time.monotonic() + seconds
        due = time.monotonic()
        while time.monotonic() < end:
            if every is not None and time.monotonic() >= due:
                every()
                due += period
            self.ex.spin_once(timeout_sec=0.002)

    def wait(self, predicate, timeout=30.0, every=None, period=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            self.spin(0.02, every, period)
        return predicate()

    def set_param(self, node, name, value):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        client = self.node.create_client(SetParameters, f'/auv/{node}/set_parameters')
        assert self.wait(client.service_is_ready)
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                      string_value=value))
        future = client.call_async(SetParameters.Request(parameters=[p]))
        assert self.wait(future.done)
        return future.result().results[0]

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def rolled_odometry(cv, ns, eta, roll=ROLL, nu6=(0.0,) * 6):
    """A navigation driver's odometry: zyx (roll, theta, psi), frames WORLD / BODY."""
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp = cv.ns_to_stamp(ns)
    msg.header.frame_id, msg.child_frame_id = WORLD, BODY
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(v) for v in eta[:3])
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(eta[3] / 2), math.sin(eta[3] / 2)
    cy, sy = math.cos(eta[4] / 2), math.sin(eta[4] / 2)
    q = msg.pose.pose.orientation
    q.w = cr * cp * cy + sr * sp * sy
    q.x = sr * cp * cy - cr * sp * sy
    q.y = cr * sp * cy + sr * cp * sy
    q.z = cr * cp * sy - sr * sp * cy
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = nu6
    return msg


def realtime_params(controller='mpc_qp_ntsmc'):
    scenario = load_scenario('case1_none')
    return graph_parameters(node_parameters(scenario, load_controller(controller), 'realtime'),
                            None, None, 'realtime')


def test_launcher_modes_set_the_command_mode_qos_and_timeouts():
    """Lockstep: stamp pairing, reliable odometry, the paper runs' timeouts; real time:
    stamp pairing with the graph's own guidance (``latest`` is the node default for other
    senders), timeouts of 1.7 navigation periods (17 ms at the plant's 100 Hz)."""
    from auv_velocity_ntsmc.node_config import command_mode

    scenario = load_scenario('case1_none')
    lock = graph_parameters(node_parameters(scenario, load_controller('mpc_qp_ntsmc')),
                            None, None, 'lockstep')
    vc, g = lock['velocity_controller'], lock['guidance']
    assert (vc['command_mode'], vc['odom_qos'], g['odom_qos']) == ('stamp', 'reliable',
                                                                   'reliable')
    assert vc['input_timeout'] == g['odom_timeout'] == 0.5 and vc['use_sim_time']
    rt = realtime_params()
    vc, g = rt['velocity_controller'], rt['guidance']
    assert vc['command_mode'] == 'stamp' and 'odom_qos' not in vc     # auto: best effort
    assert vc['navigation_rate'] == g['navigation_rate'] == pytest.approx(100.0)
    for value in (vc['input_timeout'], vc['odom_timeout'], g['odom_timeout'],
                  rt['allocator']['wrench_timeout']):
        assert value == pytest.approx(0.017)
    assert command_mode({'command_mode': 'auto'}, sim_time=True) == 'stamp'
    assert command_mode({'command_mode': 'auto'}, sim_time=False) == 'latest'
    with pytest.raises(ValueError, match='command_mode: expected one of'):
        command_mode({'command_mode': 'newest'}, sim_time=False)


def _logs(tmp_path, names):
    return {n: (tmp_path / f'{n}.log').read_text() for n in names}


def test_rolled_best_effort_navigation_at_20hz_drives_the_realtime_graph(tmp_path, report):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    params = realtime_params()
    nav = {'world_frame': WORLD, 'body_frame': BODY, 'navigation_rate': 20.0}
    for name in ('guidance', 'velocity_controller'):
        params[name].update(nav)
        params[name].pop('odom_timeout', None)            # derived: 1.7 periods = 85 ms
        params[name].pop('input_timeout', None)
    params['allocator']['wrench_timeout'] = 1.7 / 20.0
    names = ('allocator', 'velocity_controller', 'guidance')
    procs = [start_node(pkg, exe, n, params[n], tmp_path) for pkg, exe, n in (
        ('auv_thrust_alloc', 'allocator', 'allocator'),
        ('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller'),
        ('auv_guidance_mpc', 'guidance', 'guidance'))]
    eta = np.array([0.0, 10.0, 0.0, 0.02, 0.3])
    sent = []
    try:
        with ros_context() as ctx:
            pl = Player(ctx)
            pub = pl.publisher(Odometry, '/auv/odometry', pl.sensor_qos)   # BEST_EFFORT
            pl.record(JointState, '/auv/thrusters/setpoint')
            for topic in ('/auv/velocity_controller/status', '/auv/guidance/status'):
                pl.record(Float64MultiArray, topic)

            def publish():
                ns = pl.now()
                sent.append(ns)
                pub.publish(rolled_odometry(pl.cv, ns, eta))

            assert pl.wait(lambda: pub.get_subscription_count() >= 2)
            pl.spin(6.0, publish, 0.05)                   # 20 Hz for 6 s
            pl.spin(0.3)
            pl.close()
    finally:
        for p in procs:
            assert stop(p) in (0, -2)
    logs = _logs(tmp_path, names)
    for name, text in logs.items():
        assert 'rejected' not in text, (name, text)
    setpoints = [pl.cv.thrust_from_msg(m) for _, m in pl.got['/auv/thrusters/setpoint']]
    stamps = {ns for ns, _ in setpoints}
    answered = [ns for ns in sent[20:] if ns in stamps]   # after 1 s of start-up
    # Each sample is answered unless the machine delays it past the 85 ms timeout (the
    # counts are printed); what must hold is that none is refused and setpoints come out.
    assert len(answered) >= 0.5 * len(sent[20:]), (len(answered), len(sent))
    assert max(np.abs(th).max() for _, th in setpoints) > 1.0   # the graph drives thrust
    vstat = [pl.cv.status_from_msg(m) for _, m in pl.got['/auv/velocity_controller/status']]
    gstat = [pl.cv.status_from_msg(m) for _, m in pl.got['/auv/guidance/status']]
    assert vstat[-1]['max_abs_roll'][0] == pytest.approx(ROLL, abs=1e-9)
    assert gstat[-1]['roll'][0] == pytest.approx(ROLL, abs=1e-9)
    late_stale = sum(s['stale'][0] == 1.0 for s in vstat[40:])
    report('20 Hz best-effort rolled navigation, real-time graph',
           {'samples': len(sent), 'answered_after_1s': len(answered),
            'stale_vc_statuses_after_2s': late_stale})


def test_external_cmd_vel_moves_the_vehicle_and_the_wrench_stops_within_the_timeout(
        tmp_path, report):
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry

    params = realtime_params()
    params['plant']['duration'] = 0.0                    # run until stopped
    timeout = 0.2                                        # above the 50 ms command period
    params['velocity_controller']['input_timeout'] = timeout
    # The other timeouts generous: this test is about the command, on a loaded machine.
    params['velocity_controller']['odom_timeout'] = 0.3
    params['allocator']['wrench_timeout'] = 0.3
    params['plant']['input_timeout'] = 0.3
    params['velocity_controller']['command_mode'] = 'latest'   # an external sender: latest
    names = ('allocator', 'velocity_controller', 'plant')
    procs = [start_node(pkg, exe, n, params[n], tmp_path) for pkg, exe, n in (
        ('auv_thrust_alloc', 'allocator', 'allocator'),
        ('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller'),
        ('auv_dynamics', 'plant', 'plant'))]
    command = np.array([0.0, 0.4, 0.0, 0.0, 0.0])         # sway to starboard (east, psi 0)
    try:
        with ros_context() as ctx:
            pl = Player(ctx)
            pub = pl.publisher(TwistStamped, '/auv/cmd_vel')
            pl.record(Odometry, '/auv/odometry', pl.sensor_qos)
            pl.record(WrenchStamped, '/auv/wrench_cmd')
            last = []

            def publish():
                ns = pl.now()
                last.append((ns, time.monotonic()))
                pub.publish(pl.cv.twist_to_msg(ns, command))

            assert pl.wait(lambda: pub.get_subscription_count() >= 1
                           and len(pl.got['/auv/odometry']) > 10)
            start = pl.cv.odometry_from_msg(pl.got['/auv/odometry'][-1][1])[1]
            pl.spin(4.0, publish, 0.05)                   # 20 Hz for 4 s
            stop_ns, stop_wall = last[-1]
            moved = pl.cv.odometry_from_msg(pl.got['/auv/odometry'][-1][1])[1]
            pl.spin(1.5)
            pl.close()
    finally:
        for p in procs:
            assert stop(p) in (0, -2)
    d = moved - start
    assert d[1] > 0.6, d                                   # east: the commanded direction
    assert abs(d[0]) < 0.2 * d[1] and abs(d[2]) < 0.2 * d[1], d
    wrenches = [(t, pl.cv.wrench_from_msg(m)) for t, m in pl.got['/auv/wrench_cmd']]
    assert any(np.abs(tau).max() > 1.0 for _, (ns, tau) in wrenches if ns < stop_ns)
    after = [(t, tau) for t, (ns, tau) in wrenches if ns > stop_ns + int(timeout * 1e9)]
    assert after and all(np.all(tau == 0.0) for _, tau in after)
    first_zero = next(t for t, (ns, tau) in wrenches if ns >= stop_ns and np.all(tau == 0.0))
    delay = first_zero - stop_wall
    assert delay < timeout + 0.1, delay
    logs = _logs(tmp_path, names)
    assert 'no fresh command for 0.2 s: zero wrench' in logs['velocity_controller']
    report('cmd_vel at 20 Hz from a test node (latest mode)',
           {'sway_m_in_4s': float(d[1]), 'zero_wrench_after_last_cmd_s': float(delay),
            'input_timeout_s': timeout})


def _velocity_controller_alone(tmp_path, **settings):
    """The velocity controller's executable with the real-time parameters and ``settings``."""
    params = realtime_params()['velocity_controller']
    params.update(settings)
    return start_node('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller',
                      params, tmp_path)


def _command_and_odometry_publishers(pl):
    """``cmd_vel`` and (best-effort) odometry publishers, once the node subscribes; the
    wrench recorded."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry

    cmd_pub = pl.publisher(TwistStamped, '/auv/cmd_vel')
    odom_pub = pl.publisher(Odometry, '/auv/odometry', pl.sensor_qos)
    pl.record(WrenchStamped, '/auv/wrench_cmd')
    assert pl.wait(lambda: cmd_pub.get_subscription_count() >= 1
                   and odom_pub.get_subscription_count() >= 1)
    return cmd_pub, odom_pub


def test_a_command_deadline_before_any_odometry_sends_nothing_and_stamps_never_go_back(
        tmp_path):
    """Latest mode: the command's deadline passing before the first odometry sample has no
    sample to answer, so no wrench goes out (before this, one stamped with the deadline's
    time did, and the first sample, stamped before it, then went backwards at the
    allocator: seen on a loaded machine); the samples that follow are answered in order."""
    proc = _velocity_controller_alone(tmp_path, command_mode='latest', input_timeout=0.2,
                                      odom_timeout=0.3)
    eta = np.array([0.0, 10.0, 0.0, 0.0, 0.0])
    command = np.array([0.3, 0.0, 0.0, 0.0, 0.0])
    try:
        with ros_context() as ctx:
            pl = Player(ctx)
            cmd_pub, odom_pub = _command_and_odometry_publishers(pl)
            early = pl.now() - 50_000_000           # a sample taken before the deadline
            cmd_pub.publish(pl.cv.twist_to_msg(pl.now(), command))
            pl.spin(0.6)                                # past the 0.2 s command deadline
            assert pl.got['/auv/wrench_cmd'] == []      # nothing answered: nothing sent

            def publish():
                ns = pl.now()
                cmd_pub.publish(pl.cv.twist_to_msg(ns, command))
                odom_pub.publish(pl.cv.odometry_to_msg(ns, eta, np.zeros(5)))

            cmd_pub.publish(pl.cv.twist_to_msg(pl.now(), command))
            odom_pub.publish(pl.cv.odometry_to_msg(early, eta, np.zeros(5)))
            assert pl.wait(lambda: len(pl.got['/auv/wrench_cmd']) >= 10, every=publish,
                           period=0.05)
            pl.close()
    finally:
        assert stop(proc) in (0, -2)
    stamps = [pl.cv.wrench_from_msg(m)[0] for _, m in pl.got['/auv/wrench_cmd']]
    assert stamps == sorted(stamps), stamps
    log = (tmp_path / 'velocity_controller.log').read_text()
    assert 'stamp went backwards' not in log, log


def test_a_pair_answered_after_the_deadline_goes_out_in_stamp_order(tmp_path):
    """Stamp mode: the deadline's zero wrench carries the stamp of the newest pair answered,
    so a pair stamped after that one but before the deadline's time, delayed yet still fresh,
    is answered in order (the zero wrench stamped at the deadline's time made that answer go
    backwards at the allocator: seen on a loaded machine)."""
    proc = _velocity_controller_alone(tmp_path, command_mode='stamp', input_timeout=1.0)
    eta = np.array([0.0, 10.0, 0.0, 0.0, 0.0])
    command = np.array([0.3, 0.0, 0.0, 0.0, 0.0])
    try:
        with ros_context() as ctx:
            pl = Player(ctx)
            cmd_pub, odom_pub = _command_and_odometry_publishers(pl)
            sent = []

            def pair(ns=None):
                ns = pl.now() if ns is None else ns
                sent.append(ns)
                cmd_pub.publish(pl.cv.twist_to_msg(ns, command))
                odom_pub.publish(pl.cv.odometry_to_msg(ns, eta, np.zeros(5)))

            assert pl.wait(lambda: len(pl.got['/auv/wrench_cmd']) >= 5, every=pair,
                           period=0.05)
            last = sent[-1]                              # then nothing until the deadline
            assert pl.wait(lambda: any(np.all(pl.cv.wrench_from_msg(m)[1] == 0.0)
                                       for _, m in pl.got['/auv/wrench_cmd']))
            delayed = last + 900_000_000      # before the deadline's time (last + 1 s), fresh
            pair(delayed)
            assert pl.wait(lambda: any(pl.cv.wrench_from_msg(m)[0] == delayed
                                       for _, m in pl.got['/auv/wrench_cmd']))
            pl.close()
    finally:
        assert stop(proc) in (0, -2)
    out = [pl.cv.wrench_from_msg(m) for _, m in pl.got['/auv/wrench_cmd']]
    stamps = [ns for ns, _ in out]
    assert stamps == sorted(stamps), stamps
    zeros = [ns for ns, tau in out if np.all(tau == 0.0)]
    assert zeros and zeros[0] <= last, (zeros, last)   # a sample's stamp, not the deadline's


def _guidance(tmp_path, extra=None):
    params = {'method': 'pd', 'odom_qos': 'reliable', 'odom_timeout': 1.0, **(extra or {})}
    return start_node('auv_guidance_mpc', 'guidance', 'guidance', params, tmp_path)


def test_guidance_modes_track_off_hold_while_running(tmp_path):
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    proc = _guidance(tmp_path)
    p1 = np.array([1.0, 2.0, 3.0, 0.0, 0.0])
    pose = {'eta': p1}
    try:
        with ros_context() as ctx:
            pl = Player(ctx)
            pub = pl.publisher(Odometry, '/auv/odometry')
            pl.record(TwistStamped, '/auv/cmd_vel')
            pl.record(Odometry, '/auv/guidance/reference')
            pl.record(Float64MultiArray, '/auv/guidance/status')

            def publish():
                pub.publish(pl.cv.odometry_to_msg(pl.now(), pose['eta'], np.zeros(5)))

            assert pl.wait(lambda: pub.get_subscription_count() >= 1)
            assert pl.wait(lambda: len(pl.got['/auv/cmd_vel']) > 10, every=publish,
                           period=0.02)                         # track: commands
            assert pl.set_param('guidance', 'mode', 'off').successful
            pl.spin(0.3, publish, 0.02)
            n_cmd, n_status = len(pl.got['/auv/cmd_vel']), len(pl.got['/auv/guidance/status'])
            pl.spin(1.0, publish, 0.02)
            assert len(pl.got['/auv/cmd_vel']) == n_cmd         # off: no command at all
            status = [pl.cv.status_from_msg(m) for _, m in pl.got['/auv/guidance/status']]
            assert len(status) > n_status + 20 and status[-1]['mode'][0] == 2.0
            assert pl.set_param('guidance', 'mode', 'hold').successful
            pl.spin(0.3, publish, 0.02)
            pose['eta'] = p1 + [1.0, 0.0, 0.0, 0.0, 0.0]        # pushed 1 m north
            n_ref = len(pl.got['/auv/guidance/reference'])
            pl.spin(1.0, publish, 0.02)
            refs = [pl.cv.odometry_from_msg(m, child_frame_id='reference')[1] for _, m in
                    pl.got['/auv/guidance/reference'][n_ref:]]
            cmds = [pl.cv.twist_from_msg(m)[1] for _, m in pl.got['/auv/cmd_vel'][-10:]]
            assert refs and all(np.allclose(r, p1, atol=1e-9) for r in refs)   # hold pose
            assert all(c[0] < 0.0 for c in cmds)                 # back to the south
            refused = pl.set_param('guidance', 'mode', 'dance')
            assert not refused.successful and 'mode: expected one of' in refused.reason
            assert pl.set_param('guidance', 'mode', 'track').successful
            n_ref = len(pl.got['/auv/guidance/reference'])
            pl.spin(0.5, publish, 0.02)
            refs = [pl.cv.odometry_from_msg(m, child_frame_id='reference')[1] for _, m in
                    pl.got['/auv/guidance/reference'][n_ref + 3:]]
            assert refs and not np.allclose(refs[-1], p1)        # the helix again
            pl.close()
    finally:
        assert stop(proc) in (0, -2)


def test_a_path_sent_mid_run_is_followed_and_malformed_ones_are_refused(tmp_path):
    from nav_msgs.msg import Odometry, Path

    from auv_guidance_mpc.guidance_node import PATH_QOS, PATH_TOPIC

    proc = _guidance(tmp_path)
    eta = np.array([0.0, 10.0, 0.0, 0.0, 0.0])
    poses = np.array([[0.0, 12.0, 1.0, 0.0, 0.5], [2.0, 14.0, 1.0, 0.0, 0.5]])
    try:
        with ros_context() as ctx:
            pl = Player(ctx)
            pub = pl.publisher(Odometry, '/auv/odometry')
            path_pub = pl.publisher(Path, f'/auv/{PATH_TOPIC}', PATH_QOS)  # relative name
            pl.record(Odometry, '/auv/guidance/reference')

            def publish():
                pub.publish(pl.cv.odometry_to_msg(pl.now(), eta, np.zeros(5)))

            assert pl.wait(lambda: pub.get_subscription_count() >= 1
                           and path_pub.get_subscription_count() >= 1)
            assert pl.wait(lambda: len(pl.got['/auv/guidance/reference']) > 10,
                           every=publish, period=0.02)
            path_pub.publish(pl.cv.path_to_msg([1_000_000_000, 2_000_000_000], poses))
            pl.spin(3.0, publish, 0.02)                     # past the path's end
            ref = pl.cv.odometry_from_msg(pl.got['/auv/guidance/reference'][-1][1],
                                        child_frame_id='reference')[1]
            np.testing.assert_allclose(ref, poses[1], atol=1e-9)    # the last pose, held
            bad_nan = pl.cv.path_to_msg([1_000_000_000], [[float('nan'), 0, 0, 0, 0]])
            bad_order = pl.cv.path_to_msg([2_000_000_000, 1_000_000_000], poses)
            bad_frame = pl.cv.path_to_msg([1_000_000_000], poses[:1], frame_id='map')
            for bad in (bad_nan, bad_order, bad_frame):
                path_pub.publish(bad)
                pl.spin(0.3, publish, 0.02)
            pl.spin(1.5, publish, 0.02)
            ref = pl.cv.odometry_from_msg(pl.got['/auv/guidance/reference'][-1][1],
                                        child_frame_id='reference')[1]
            np.testing.assert_allclose(ref, poses[1], atol=1e-9)    # the old path kept
            pl.close()
    finally:
        assert stop(proc) in (0, -2)
    log = (tmp_path / 'guidance.log').read_text()
    assert 'new path: 2 poses' in log
    assert 'rejected path (the reference in use is kept): path pose 0 position: expected ' \
           'shape (3,) of finite numbers, got NaN at index 0' in log
    assert 'strictly increasing' in log
    assert "path: frame_id 'map', expected 'odom_ned'" in log
