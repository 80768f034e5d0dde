"""Teleop: the pure joystick -> body velocity mapping and its deadman (library), and the
``teleop`` executable over DDS."""

import time

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_bringup.teleop import Deadman, joy_to_twist, TeleopConfig

CFG = TeleopConfig(axes=(1, 0, 4, -1, 3), scales=(0.5, -0.3, -0.3, 0.0, -0.4),
                   deadman_button=4, deadzone=0.1, joy_timeout=0.5, stop_time=0.3)
HELD = [0, 0, 0, 0, 1]


def test_axes_map_to_the_body_velocity_with_scale_and_deadzone():
    axes = [-0.55, 1.0, 0.0, 0.05, -1.0]      # left half-left, stick forward, yaw stick right
    engaged, nu = joy_to_twist(axes, HELD, CFG)
    assert engaged
    # deadzone 0.1 rescaled: 0.55 -> (0.55 - 0.1) / 0.9 = 0.5; 0.05 -> 0 (inside it)
    assert_allclose(nu, [0.5 * 1.0, -0.3 * -0.5, -0.3 * -1.0, 0.0, -0.4 * 0.0], atol=1e-12)
    _, nu = joy_to_twist([0.0, 0.0, 0.0, 0.5, 0.0], HELD, CFG)
    assert_allclose(nu[4], -0.4 * (0.4 / 0.9))


def test_deflection_beyond_one_is_clipped_to_the_scale():
    _, nu = joy_to_twist([0.0, 3.0, 0.0, 0.0, 0.0], HELD, CFG)
    assert nu[0] == pytest.approx(0.5)


def test_deadman_released_gives_zero_and_not_engaged():
    engaged, nu = joy_to_twist([0.0, 1.0, 0.0, 0.0, 0.0], [0, 0, 0, 0, 0], CFG)
    assert not engaged
    assert_allclose(nu, 0.0)


def test_bad_joy_messages_are_refused_by_name():
    with pytest.raises(ValueError, match=r'axis 4 \(mapped for heave, yaw\).*only 2 axes'):
        joy_to_twist([0.0, 1.0], HELD, CFG)
    with pytest.raises(ValueError, match='NaN'):
        joy_to_twist([0.0, float('nan'), 0.0, 0.0, 0.0], HELD, CFG)
    engaged, _ = joy_to_twist([0.0] * 5, [1], CFG)          # no button 4: not pressed
    assert not engaged


def test_config_is_validated():
    with pytest.raises(ValueError, match='axes: expected 5'):
        TeleopConfig(axes=(0, 1), scales=(1.0,) * 5)
    with pytest.raises(ValueError, match='deadzone'):
        TeleopConfig(deadzone=1.0)
    with pytest.raises(ValueError, match='scales'):
        TeleopConfig(scales=(float('nan'),) * 5)


def test_deadman_state_machine():
    d = Deadman(CFG)
    assert d.command(0.0) is None                           # nothing yet: publish nothing
    d.joy(1.0, [0.0, 1.0, 0.0, 0.0, 0.0], HELD)
    assert_allclose(d.command(1.1), [0.5, 0, 0, 0, 0])
    assert_allclose(d.command(1.5), [0.5, 0, 0, 0, 0])     # within joy_timeout
    assert_allclose(d.command(1.51), 0.0)                  # joystick silent: zero
    assert_allclose(d.command(1.79), 0.0)                  # for stop_time after release
    assert d.command(1.81) is None                         # then silent (hand back)
    d.joy(2.0, [0.0, 1.0, 0.0, 0.0, 0.0], HELD)
    assert d.command(2.0)[0] == pytest.approx(0.5)
    d.joy(2.1, [0.0, 1.0, 0.0, 0.0, 0.0], [0, 0, 0, 0, 0])  # deadman released
    assert_allclose(d.command(2.1), 0.0)
    assert_allclose(d.command(2.4), 0.0)
    assert d.command(2.41) is None
    d.joy(3.0, [0.0, 1.0, 0.0, 0.0, 0.0], [0, 0, 0, 0, 0])  # stick moved, deadman not held
    assert d.command(3.0) is None


def test_no_deadman_button_means_the_joystick_stream_is_the_deadman():
    d = Deadman(TeleopConfig(deadman_button=-1, joy_timeout=0.2, stop_time=0.1))
    d.joy(0.0, [0.0, 1.0, 0.0, 0.0, 0.0], [])
    assert d.command(0.1)[0] > 0.0
    assert_allclose(d.command(0.25), 0.0)
    assert d.command(0.5) is None


@pytest.mark.graph
def test_teleop_executable_publishes_cmd_vel_with_deadman(tmp_path):
    from graph_util import ros_context, start_node, stop
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import Joy

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.contract import message_class
    from auv_msgs_py.qos import qos_for

    proc = start_node('auv_bringup', 'teleop', 'teleop',
                      {'rate': 20.0, 'joy_timeout': 0.5, 'stop_time': 0.3}, tmp_path)
    try:
        with ros_context() as ctx:
            node = Node('joy_player', context=ctx)
            pub = node.create_publisher(Joy, '/joy', 10)
            got = []
            node.create_subscription(message_class('geometry_msgs/msg/TwistStamped'),
                                     '/auv/cmd_vel', got.append, qos_for('/auv/cmd_vel'))
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)

            def spin(seconds, joy=None):
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    if joy is not None:
                        pub.publish(joy)
                    ex.spin_once(timeout_sec=0.05)

            end = time.monotonic() + 20.0
            while time.monotonic() < end and pub.get_subscription_count() == 0:
                ex.spin_once(timeout_sec=0.05)
            assert pub.get_subscription_count() > 0
            spin(1.0)
            assert got == []                                  # no input: nothing published
            held = Joy(axes=[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], buttons=[0, 0, 0, 0, 1, 0])
            spin(1.0, held)
            moving = [cv.twist_from_msg(m)[1] for m in got]
            assert moving and max(v[0] for v in moving) > 0.0
            n = len(got)
            spin(1.5, Joy(axes=held.axes, buttons=[0] * 6))   # deadman released
            after = [cv.twist_from_msg(m)[1] for m in got[n + 2:]]   # 2 may be in flight
            assert after and all(np.all(v == 0.0) for v in after)
            assert len(after) <= 0.3 * 20 + 3                 # then silent
            n = len(got)
            spin(0.5)
            assert len(got) == n
            ex.shutdown()
            node.destroy_node()
    finally:
        assert stop(proc) in (0, -2)
