"""The node side of ``/diagnostics``: one :class:`NodeDiagnostics` per node.

It holds the node's :class:`auv_msgs_py.diagnostics.NodeHealth`, and publishes its status as
a ``diagnostic_msgs/DiagnosticArray`` on the absolute topic ``/diagnostics`` (QoS of the
contract: reliable, volatile, keep last, as ``diagnostic_updater`` offers it) every
:data:`~auv_msgs_py.diagnostics.REPORT_PERIOD` of the node's clock, stamped with that clock.

Time. Whether a report is due is checked every
:data:`~auv_msgs_py.diagnostics.POLL_PERIOD` wall seconds (a steady-clock timer), so:

* in real time (system clock), one report a second;
* with simulated time (``use_sim_time``, ``/clock``; the lockstep plant's own time), one
  report per simulated second, at most ten per wall second when simulated time runs more
  than ten times faster than real time (then a report covers more than a second of node
  time; ages and rates stay in node time);
* when node time stands still (no ``/clock`` yet, or a lockstep simulation waiting), a report
  every :data:`~auv_msgs_py.diagnostics.MAX_WALL_GAP` wall seconds, so that monitors
  (``diagnostic_aggregator`` marks an item stale after 5 s without news) still see the node;
* when node time jumps back (a replayed ``/clock`` looping), a report at once and the period
  restarts.
"""

from __future__ import annotations

from collections.abc import Callable
import time

from auv_msgs_py.diagnostics import (
    ERROR,
    InputStats,
    MAX_WALL_GAP,
    NodeHealth,
    POLL_PERIOD,
    REPORT_PERIOD,
    Status,
)

__all__ = ['NodeDiagnostics', 'DIAGNOSTICS_TOPIC']

DIAGNOSTICS_TOPIC = '/diagnostics'


class NodeDiagnostics:
    """Publishes one node's health on ``/diagnostics``.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its name names the status, its namespace is the hardware id).
    what : str
        Status name suffix: ``'<node name>: <what>'``.
    collect : callable, optional
        ``collect() -> dict`` with optional keys ``values`` (key -> value, in order),
        ``thresholds`` (:class:`~auv_msgs_py.diagnostics.Threshold`) and ``problems``
        ((level, text) pairs); called at each report.
    rejections : RejectionLog, optional
        Its ``count`` is reported; new rejections are WARN.
    now_ns : callable, optional
        Node time [ns] (default: the node's clock).
    """

    def __init__(self, node, what: str, collect: Callable[[], dict] | None = None,
                 rejections=None, now_ns: Callable[[], int] | None = None) -> None:
        from rclpy.clock import Clock, ClockType

        from auv_msgs_py.qos import publisher

        self._node = node
        self._now = now_ns if now_ns is not None else (
            lambda: node.get_clock().now().nanoseconds)
        hardware_id = node.get_namespace().strip('/') or 'auv'
        self.health = NodeHealth(node.get_name(), what, hardware_id, self._now())
        self._collect = collect
        self._rejections = rejections
        self._period_ns = int(round(REPORT_PERIOD * 1e9))
        self._last_wall: float | None = None
        self._last_ns = 0
        self._next_ns = 0
        self.published = 0
        self.pub = publisher(node, DIAGNOSTICS_TOPIC)
        self._timer = node.create_timer(POLL_PERIOD, self._poll,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def add_input(self, name: str, timeout: float, required: bool = True) -> InputStats:
        """Declare an input (see :meth:`auv_msgs_py.diagnostics.NodeHealth.add_input`)."""
        return self.health.add_input(name, timeout, required)

    def arrived(self, name: str, stamp_ns: int | None = None, now_ns: int | None = None
                ) -> None:
        """A valid sample of input ``name`` with data stamped ``stamp_ns`` [ns] arrived
        (processed at node time ``now_ns``, default now)."""
        self.health.arrived(name, self._now() if now_ns is None else now_ns, stamp_ns)

    def status(self, now_ns: int) -> Status:
        """The status at node time ``now_ns`` (a failing ``collect`` is reported as ERROR)."""
        rejected = None if self._rejections is None else self._rejections.count
        try:
            extra = self._collect() if self._collect is not None else {}
            return self.health.report(now_ns, rejected=rejected, **extra)
        except Exception as exc:  # noqa: BLE001 (diagnostics must not stop the node)
            return self.health.report(now_ns, problems=[(ERROR, f'diagnostics failed: {exc}')],
                                      rejected=rejected)

    def publish(self) -> Status:
        """Publish the status now; returns it."""
        from auv_msgs_py.diagnostics_msgs import diagnostics_to_msg

        now = self._now()
        status = self.status(now)
        self.pub.publish(diagnostics_to_msg(now, [status]))
        self.published += 1
        self._last_wall = time.monotonic()
        self._last_ns = now
        self._next_ns = (now // self._period_ns + 1) * self._period_ns
        return status

    def _poll(self) -> None:
        now = self._now()
        if (self._last_wall is None or now >= self._next_ns or now < self._last_ns
                or time.monotonic() - self._last_wall >= MAX_WALL_GAP):
            self.publish()
