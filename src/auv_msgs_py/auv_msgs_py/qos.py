"""QoS profiles of the contract (see :mod:`auv_msgs_py.contract`), and the node-side
endpoints made from the contract table: :func:`publisher` and :func:`subscription` take a
topic's name, message type and QoS from :data:`auv_msgs_py.contract.TOPICS`, so a node names
a topic by its key only."""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_msgs_py.contract import message_class, topic

__all__ = ['COMMAND_QOS', 'LATCHED_QOS', 'CLOCK_QOS', 'RECORDER_QOS', 'SENSOR_QOS', 'qos_for',
           'odometry_qos', 'ODOM_QOS_CHOICES', 'publisher', 'subscription']

#: Reliable, depth 1000 (10 s at 100 Hz): lockstep needs every message, and a recorder that
#: falls behind for a while must still get every one (a reliable writer drops unacknowledged
#: samples once its history is full).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: Latched state (armed flag): late joiners get the last value.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ``/clock``: reliable so that lockstep consumers see every tick.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

#: The recorder's subscriptions: keep every sample until the recorder has taken it.
RECORDER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

_BY_KIND = {'command': COMMAND_QOS, 'latched': LATCHED_QOS, 'clock': CLOCK_QOS}


def qos_for(name: str) -> QoSProfile:
    """QoS profile of a contract topic."""
    return _BY_KIND[topic(name).qos]


#: Navigation input from a driver in real time: best effort, so it matches RELIABLE and
#: BEST_EFFORT publishers alike; depth 1: a node that falls behind acts on the newest sample
#: instead of working through a backlog that its timeout would then refuse as late.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)

#: Values of the nodes' ``odom_qos`` parameter.
ODOM_QOS_CHOICES = ('auto', 'reliable', 'best_effort')


def odometry_qos(choice: str, sim_time: bool) -> QoSProfile:
    """QoS of an odometry subscription: ``'reliable'`` (the contract's, depth 1000),
    ``'best_effort'`` (:data:`SENSOR_QOS`) or ``'auto'``: reliable with simulated time
    (lockstep must lose nothing), best effort otherwise (connects to any navigation driver).

    Raises
    ------
    ValueError
        Unknown choice.
    """
    if choice not in ODOM_QOS_CHOICES:
        raise ValueError(f'odom_qos: expected one of {ODOM_QOS_CHOICES}, got {choice!r}')
    if choice == 'reliable' or (choice == 'auto' and sim_time):
        return qos_for('/auv/odometry')
    return SENSOR_QOS


def publisher(node: Any, name: str, qos: QoSProfile | None = None) -> Any:
    """A publisher of contract topic ``name`` on ``node``: the topic's relative name (so it
    resolves in the node's namespace), its message type and, unless ``qos`` is given, its
    QoS profile from the contract table."""
    t = topic(name)
    return node.create_publisher(message_class(t.type), t.relative,
                                 qos_for(name) if qos is None else qos)


def subscription(node: Any, name: str, callback: Any, qos: QoSProfile | None = None,
                 **kwargs: Any) -> Any:
    """A subscription of ``node`` to contract topic ``name`` (name, type and QoS as in
    :func:`publisher`); ``kwargs`` go to ``create_subscription`` (``raw``,
    ``event_callbacks``)."""
    t = topic(name)
    return node.create_subscription(message_class(t.type), t.relative, callback,
                                    qos_for(name) if qos is None else qos, **kwargs)
