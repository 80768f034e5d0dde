"""Every subscribed topic of every node, fed malformed messages through the running executable.

For each node (started as ``ros2 run`` would, with its default parameters) and each topic it
subscribes to, the applicable defects are sent over DDS on loopback: NaN, a wrong frame, a
wrong size, a stamp going backwards, a roll beyond the node's bound. The node must log one
``rejected <input>: ...`` line naming the defect and keep running (issue 15). Rejections are
throttled per kind of problem, so each message is re-sent until its line appears.
"""

import math
import time

from graph_util import ros_context, start_node, stop
import pytest

pytestmark = pytest.mark.graph

#: node -> (package, executable)
NODES = {'plant': ('auv_dynamics', 'plant'),
         'guidance': ('auv_guidance_mpc', 'guidance'),
         'velocity_controller': ('auv_velocity_ntsmc', 'velocity_controller'),
         'allocator': ('auv_thrust_alloc', 'allocator'),
         'mock_driver': ('auv_thrust_alloc', 'mock_driver'),
         'thruster_driver': ('auv_thrust_alloc', 'thruster_driver'),
         'teleop': ('auv_bringup', 'teleop')}

def nan(n):
    """The rejection text of a NaN entry in a field of ``n`` values."""
    return f'expected shape ({n},) of finite numbers, got NaN at index'


#: (node, topic, defect, text the rejection line must contain)
SHORT = "unknown thrusters [], missing ['heave_aft']"
CASES = [
    ('plant', 'thrusters/setpoint', 'nan',
     f'rejected setpoint: thrust setpoint effort: {nan(5)}'),
    ('plant', 'thrusters/setpoint', 'size', f'rejected setpoint: thrust setpoint: {SHORT}'),
    ('plant', 'disturbance/current', 'nan', f'rejected current: twist: {nan(6)}'),
    ('plant', 'disturbance/current', 'frame',
     "rejected current: twist: frame_id 'base_link_frd', expected 'odom_ned'"),
    ('plant', 'disturbance/wrench', 'nan', f'rejected disturbance wrench: wrench: {nan(6)}'),
    ('plant', 'disturbance/wrench', 'frame',
     "rejected disturbance wrench: wrench: frame_id 'map', expected 'base_link_frd'"),
    ('guidance', 'odometry', 'nan', f'rejected odometry: odometry position: {nan(3)}'),
    ('guidance', 'odometry', 'frame',
     "rejected odometry: odometry header: frame_id 'map', expected 'odom_ned'"),
    ('guidance', 'odometry', 'roll',
     'rejected odometry: odometry orientation: roll 0.5000 rad beyond the 0.35 rad bound'),
    ('guidance', 'odometry', 'backwards', 'rejected odometry: stamp went backwards'),
    ('guidance', 'guidance/path', 'nan',
     f'rejected path (the reference in use is kept): path pose 1 position: {nan(3)}'),
    ('guidance', 'guidance/path', 'frame',
     "rejected path (the reference in use is kept): path: frame_id 'map', expected 'odom_ned'"),
    ('velocity_controller', 'odometry', 'nan',
     f'rejected odometry: odometry position: {nan(3)}'),
    ('velocity_controller', 'odometry', 'child',
     "rejected odometry: odometry child: frame_id 'base_link', expected 'base_link_frd'"),
    ('velocity_controller', 'odometry', 'backwards', 'rejected odometry: stamp went backwards'),
    ('velocity_controller', 'cmd_vel', 'nan', f'rejected command: twist: {nan(6)}'),
    ('velocity_controller', 'cmd_vel', 'frame',
     "rejected command: twist: frame_id 'map', expected 'base_link_frd'"),
    ('allocator', 'wrench_cmd', 'nan', f'rejected wrench: wrench: {nan(6)}'),
    ('allocator', 'wrench_cmd', 'frame',
     "rejected wrench: wrench: frame_id 'map', expected 'base_link_frd'"),
    ('allocator', 'wrench_cmd', 'backwards', 'rejected wrench: stamp went backwards'),
    ('mock_driver', 'thrusters/setpoint', 'nan',
     f'rejected setpoint: thrust setpoint effort: {nan(5)}'),
    ('mock_driver', 'thrusters/setpoint', 'size', f'rejected setpoint: thrust setpoint: {SHORT}'),
    ('thruster_driver', 'thrusters/setpoint', 'nan',
     f'rejected setpoint: thrust setpoint effort: {nan(5)}'),
    ('thruster_driver', 'thrusters/setpoint', 'size',
     f'rejected setpoint: thrust setpoint: {SHORT}'),
    ('teleop', '/joy', 'nan', 'rejected joy: joy: axis 1 (surge) is NaN or Inf'),
    ('teleop', '/joy', 'size', 'but the message has only 1 axes'),
]


def bad_messages(topic, defect, now_ns):
    """The messages to send for one case: a good one first where the defect is a stamp going
    backwards (``now_ns`` and 1 s before it), else the one malformed message."""
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import Joy

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.contract import THRUSTER_NAMES

    if topic == 'odometry':
        def odom(ns):
            return cv.odometry_to_msg(ns, [1.0, 2.0, 3.0, 0.0, 0.1], [0.0] * 5)
        if defect == 'backwards':
            return [odom(now_ns), odom(now_ns - 10**9)]
        msg = odom(now_ns)
        if defect == 'nan':
            msg.pose.pose.position.x = math.nan
        elif defect == 'frame':
            msg.header.frame_id = 'map'
        elif defect == 'child':
            msg.child_frame_id = 'base_link'
        elif defect == 'roll':                       # 0.5 rad of roll, beyond the 0.35 bound
            q = msg.pose.pose.orientation
            q.w, q.x, q.y, q.z = math.cos(0.25), math.sin(0.25), 0.0, 0.0
        return [msg]
    if topic == 'cmd_vel':
        msg = cv.twist_to_msg(now_ns, [0.1, 0.0, 0.0, 0.0, 0.0])
    elif topic == 'disturbance/current':
        msg = cv.current_to_msg(now_ns, [0.1, 0.0, 0.0])
    elif topic in ('disturbance/wrench', 'wrench_cmd'):
        def wrench(ns):
            return cv.wrench_to_msg(ns, [1.0, 0.0, 0.0, 0.0, 0.0])
        if defect == 'backwards':
            return [wrench(now_ns), wrench(now_ns - 10**9)]
        msg = wrench(now_ns)
    elif topic == 'thrusters/setpoint':
        msg = cv.thrust_to_msg(now_ns, [1.0] * 5, THRUSTER_NAMES)
        if defect == 'size':
            msg.name, msg.effort = list(msg.name)[:4], list(msg.effort)[:4]
        else:
            msg.effort = [math.nan] + list(msg.effort)[1:]
        return [msg]
    elif topic == 'guidance/path':
        msg = cv.path_to_msg([10**9, 2 * 10**9], [[1.0, 0, 0, 0, 0], [2.0, 0, 0, 0, 0]])
        if defect == 'nan':
            msg.poses[1].pose.position.x = math.nan
        else:
            msg.header.frame_id = 'map'
        return [msg]
    elif topic == '/joy':
        msg = Joy()
        msg.header.stamp = cv.ns_to_stamp(now_ns)
        msg.axes = [0.0] * 8 if defect == 'nan' else [0.0]
        if defect == 'nan':
            msg.axes[1] = math.nan
        msg.buttons = [1] * 12
        return [msg]
    else:
        raise AssertionError(topic)
    if defect == 'nan':
        target = msg.twist if isinstance(msg, TwistStamped) else msg.wrench
        (target.linear if isinstance(msg, TwistStamped) else target.force).x = math.nan
    elif defect == 'frame':
        msg.header.frame_id = 'base_link_frd' if topic == 'disturbance/current' else 'map'
    return [msg]


def endpoint(node, topic):
    """A publisher for ``topic`` that matches the node's subscription."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry, Path
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState, Joy

    from auv_msgs_py.qos import qos_for

    types = {'odometry': Odometry, 'cmd_vel': TwistStamped,
             'disturbance/current': TwistStamped, 'disturbance/wrench': WrenchStamped,
             'wrench_cmd': WrenchStamped, 'thrusters/setpoint': JointState,
             'guidance/path': Path, '/joy': Joy}
    name = topic if topic.startswith('/') else f'/auv/{topic}'
    if topic in ('guidance/path', '/joy'):        # not in the contract: reliable, volatile
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    else:
        qos = qos_for(name)
    return node.create_publisher(types[topic], name, qos)


@pytest.mark.parametrize('name', sorted(NODES))
def test_every_malformed_input_is_named_and_survived(tmp_path, name, report):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    package, exe = NODES[name]
    cases = [c for c in CASES if c[0] == name]
    proc = start_node(package, exe, name, {}, tmp_path)
    log = tmp_path / f'{name}.log'
    seen = {}
    try:
        with ros_context() as ctx:
            node = Node('bad_message_probe', context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            pubs = {topic: endpoint(node, topic) for _, topic, _, _ in cases}
            for _, topic, defect, text in cases:
                start = len(log.read_text())
                t0 = time.monotonic()
                while time.monotonic() - t0 < 30.0 and proc.poll() is None:
                    if pubs[topic].get_subscription_count() > 0:
                        now_ns = node.get_clock().now().nanoseconds
                        for i, msg in enumerate(bad_messages(topic, defect, now_ns)):
                            if i:   # a real-time node's odometry queue is best effort, depth
                                time.sleep(0.1)   # 1: the newer sample must be taken first
                            pubs[topic].publish(msg)
                    ex.spin_once(timeout_sec=0.25)
                    if text in log.read_text()[start:]:
                        seen[(topic, defect)] = time.monotonic() - t0
                        break
                assert proc.poll() is None, f'{name} died on {defect} {topic}:\n{log.read_text()}'
            ex.shutdown()
            node.destroy_node()
    finally:
        code = stop(proc)
    text = log.read_text()
    missing = [(t, d, want) for _, t, d, want in cases if (t, d) not in seen]
    assert not missing, f'{name}: no rejection line for {missing}:\n{text[-3000:]}'
    assert 'Traceback' not in text, text
    assert code in (0, -2), (code, text)
    report(f'malformed inputs of {name}', {f'{t}:{d}_s': s for (t, d), s in seen.items()})
