"""auv_msgs_py.qos.publisher / subscription: endpoints made from the contract table.

A recording stand-in for the node checks what each helper asks rclpy for: the topic's
relative name (``/clock`` stays absolute), the message class of the contract's type name
(imported independently here) and the contract's QoS profile, or the one given.
"""

import pytest


class RecordingNode:
    def __init__(self):
        self.calls = []

    def create_publisher(self, *args, **kwargs):
        self.calls.append(('pub', args, kwargs))
        return 'publisher'

    def create_subscription(self, *args, **kwargs):
        self.calls.append(('sub', args, kwargs))
        return 'subscription'


def test_publisher_takes_name_type_and_qos_from_the_table():
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from auv_msgs_py.qos import CLOCK_QOS, COMMAND_QOS, publisher, SENSOR_QOS

    node = RecordingNode()
    assert publisher(node, 'odometry') == 'publisher'
    publisher(node, '/auv/odometry', SENSOR_QOS)
    publisher(node, '/clock')
    assert node.calls == [('pub', (Odometry, 'odometry', COMMAND_QOS), {}),
                          ('pub', (Odometry, 'odometry', SENSOR_QOS), {}),
                          ('pub', (Clock, '/clock', CLOCK_QOS), {})]


def test_subscription_passes_callback_and_options():
    from std_msgs.msg import Bool

    from auv_msgs_py.qos import LATCHED_QOS, subscription

    node = RecordingNode()

    def callback(msg):
        return None

    assert subscription(node, 'armed', callback, raw=True) == 'subscription'
    assert node.calls == [('sub', (Bool, 'armed', callback, LATCHED_QOS), {'raw': True})]


def test_unknown_topic_is_named():
    from auv_msgs_py.qos import publisher

    with pytest.raises(KeyError, match="unknown topic 'odom'"):
        publisher(RecordingNode(), 'odom')
