"""QoS profiles of the contract (see :mod:`auv_msgs_py.contract`)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_msgs_py.contract import topic

__all__ = ['COMMAND_QOS', 'LATCHED_QOS', 'CLOCK_QOS', 'qos_for']

#: Reliable, depth 100: lockstep needs every message and the recorder must lose none.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: Latched state (armed flag): late joiners get the last value.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ``/clock``: reliable so that lockstep consumers see every tick.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

_BY_KIND = {'command': COMMAND_QOS, 'latched': LATCHED_QOS, 'clock': CLOCK_QOS}


def qos_for(name: str) -> QoSProfile:
    """QoS profile of a contract topic."""
    return _BY_KIND[topic(name).qos]
