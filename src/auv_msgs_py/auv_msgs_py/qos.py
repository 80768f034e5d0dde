"""QoS profiles of the contract (see :mod:`auv_msgs_py.contract`)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_msgs_py.contract import topic

__all__ = ['COMMAND_QOS', 'LATCHED_QOS', 'CLOCK_QOS', 'RECORDER_QOS', 'qos_for']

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
