"""Guards on the inputs of a node: what every subscriber of the graph applies to a message.

* :class:`RejectionLog`: the throttled error log of rejected inputs, per kind of problem;
* :class:`Freshness` / :class:`Staleness`: the one staleness policy of the graph (pure);
* :class:`InputWatchdog`: its exact-deadline timer on the node's clock;
* :class:`StampedAnswers`: the answers a node gives per input stamp.

The process main of a node (``run_node``, signals, real-time priority) is
:mod:`auv_msgs_py.node_main`.
"""

from __future__ import annotations

from collections.abc import Callable
import enum
import re
from typing import Any

__all__ = ['RejectionLog', 'Freshness', 'Staleness', 'InputWatchdog', 'StampedAnswers']


class RejectionLog:
    """Throttled error log of rejected inputs, throttled per kind of problem.

    rclpy's ``throttle_duration_sec`` throttles per call site, which would hide a second,
    different problem arriving within the period; here each problem kind (the message text
    without its numbers and bracketed values) has its own throttle. Counts are kept.
    """

    def __init__(self, logger: Any, period: float = 1.0) -> None:
        import time

        self._logger = logger
        self._period = period
        self._last: dict[str, float] = {}
        self._clock = time.monotonic
        self.count = 0

    def reject(self, what: str, exc: Exception) -> None:
        """Log ``rejected <what>: <exc>`` unless the same kind was logged within the period."""
        self.count += 1
        text = str(exc)
        key = what + re.sub(r'\[.*?\]|\(.*?\)|[-+.\deE]+', '', text)
        now = self._clock()
        if now - self._last.get(key, -1e18) >= self._period:
            self._last[key] = now
            self._logger.error(f'rejected {what}: {text} ({self.count} rejected so far)')


class Freshness(enum.Enum):
    """What :meth:`Staleness.fresh` made of a valid input."""

    FRESH = 'fresh'        # counted; the input was fresh already
    RESUMED = 'resumed'    # counted; it ends a stale period
    LATE = 'late'          # older than the timeout when processed: not counted, as if missing


class Staleness:
    """The one staleness policy of the graph (pure logic; times are integer nanoseconds).

    An input is fresh while its *data* is younger than ``timeout``. The data time of a
    sample is the earlier of its stamp (``header.stamp``: in this graph the odometry sample
    time, ROS time) and the time it is processed, so a sample that sat in a queue is judged
    by its age, not by its arrival, and a stamp from the future cannot extend its own life.
    Without a stamp the processing time is the data time (judged by arrival).

    Every consumer of commands or state (guidance, velocity controller, allocator, real-time
    plant, driver) holds one, through :class:`InputWatchdog`: :meth:`fresh` on each valid
    input, :meth:`check` when its deadline passes. After ``timeout`` without a fresh input
    the node goes to its documented safe output, says so in its status (``stale``) and
    recovers at the next fresh input. A sample already older than ``timeout`` when it is
    processed is :attr:`Freshness.LATE`: it counts as missing and does not end a stale
    period.
    """

    def __init__(self, timeout: float) -> None:
        self.set_timeout(timeout)
        self.last_ns: int | None = None     # data time of the newest counted input
        self.stale = False

    def set_timeout(self, timeout: float) -> None:
        """Change the timeout [s] (> 0)."""
        if not timeout > 0.0:
            raise ValueError(f'timeout: expected a time > 0 s, got {timeout!r}')
        self.timeout = float(timeout)
        self._timeout_ns = int(round(timeout * 1e9))

    @property
    def deadline_ns(self) -> int | None:
        """Last instant [ns] at which the newest counted input is still fresh (None: none yet)."""
        return None if self.last_ns is None else self.last_ns + self._timeout_ns

    def fresh(self, now_ns: int, stamp_ns: int | None = None) -> Freshness:
        """Count a valid input processed at ``now_ns`` whose data is stamped ``stamp_ns``."""
        data_ns = now_ns if stamp_ns is None else min(stamp_ns, now_ns)
        if now_ns - data_ns > self._timeout_ns:
            return Freshness.LATE
        if self.last_ns is None or data_ns > self.last_ns:
            self.last_ns = data_ns
        resumed, self.stale = self.stale, False
        return Freshness.RESUMED if resumed else Freshness.FRESH

    def check(self, now_ns: int) -> bool:
        """True exactly once, when the input has just become stale (``now_ns`` past the
        deadline)."""
        if self.last_ns is None or self.stale or now_ns <= self.last_ns + self._timeout_ns:
            return False
        self.stale = True
        return True


class InputWatchdog:
    """:class:`Staleness` of one input of a node, with an exact-deadline timer.

    One rclpy timer on ``clock`` (default the node's clock: ROS time, i.e. the system clock
    in real time and ``/clock`` with ``use_sim_time``) is re-armed at every counted input to
    fire 1 ns after its deadline; it is cancelled while the input is stale. The safe output
    therefore follows the deadline by the executor's wake-up latency (0.2-0.5 ms measured
    here), with no polling. Log lines: a warning when the input goes stale (``no fresh
    <what> for <timeout> s: <safe>``), an info line when it resumes, and a throttled warning
    for each late sample.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the timer and the logger.
    timeout : float
        [s], > 0.
    what : str
        The input, for the log (``'odometry'``).
    safe : str
        The safe output, for the log (``'zero velocity command'``).
    on_stale : callable, optional
        ``on_stale(now_ns)``, called once when the input goes stale: publish the safe output.
    clock : rclpy.clock.Clock, optional
        The clock of the deadline (the mock driver judges by arrival on the steady clock).
    """

    def __init__(self, node: Any, timeout: float, what: str, safe: str,
                 on_stale: Callable[[int], None] | None = None, clock: Any = None) -> None:
        self.policy = Staleness(timeout)
        self.late_count = 0
        self._clock = node.get_clock() if clock is None else clock
        self._logger = node.get_logger()
        self._what, self._safe, self._on_stale = what, safe, on_stale
        self._timer = node.create_timer(timeout, self._on_timer, clock=self._clock,
                                        autostart=False)

    @property
    def stale(self) -> bool:
        """The input went stale and has not resumed."""
        return self.policy.stale

    @property
    def live(self) -> bool:
        """A fresh input is in hand (one has been counted and the input is not stale)."""
        return self.policy.last_ns is not None and not self.policy.stale

    def now_ns(self) -> int:
        """Time of the watchdog's clock [ns]."""
        return self._clock.now().nanoseconds

    def set_timeout(self, timeout: float) -> None:
        """Change the timeout [s]; the deadline of the input in hand moves with it."""
        self.policy.set_timeout(timeout)
        self._arm(self.now_ns())

    def fresh(self, stamp_ns: int | None = None) -> bool:
        """Count a valid input stamped ``stamp_ns`` [ns]; False when it is too old to count
        (the caller then treats it as missing)."""
        now = self.now_ns()
        state = self.policy.fresh(now, stamp_ns)
        if state is Freshness.LATE:
            assert stamp_ns is not None               # LATE needs a stamp
            self.late_count += 1
            self._logger.warning(
                f'{self._what} sample {(now - stamp_ns) * 1e-6:.1f} ms old when processed, '
                f'beyond the {self.policy.timeout * 1e3:g} ms timeout: not counted as fresh '
                f'({self.late_count} late so far)', throttle_duration_sec=1.0)
            self.poll(now)                   # its deadline has passed: go stale now
            return False
        if state is Freshness.RESUMED:
            self._logger.info(f'{self._what} resumed')
        self._arm(now)
        return True

    def poll(self, now_ns: int | None = None) -> bool:
        """Go stale if the deadline has passed (safe output, log); True while :attr:`live`."""
        now = self.now_ns() if now_ns is None else now_ns
        if self.policy.check(now):
            self._timer.cancel()
            self._logger.warning(f'no fresh {self._what} for {self.policy.timeout:g} s: '
                                 f'{self._safe}')
            if self._on_stale is not None:
                self._on_stale(now)
        return self.live

    def _arm(self, now_ns: int) -> None:
        deadline = self.policy.deadline_ns
        if deadline is None or self.policy.stale:
            self._timer.cancel()
            return
        self._timer.timer_period_ns = max(1, deadline + 1 - now_ns)
        self._timer.reset()

    def _on_timer(self) -> None:
        now = self.now_ns()
        if self.poll(now):
            self._arm(now)                   # woke before the deadline: wait for it again
        else:
            self._timer.cancel()


class StampedAnswers:
    """One answer per stamp, for the nodes that answer every odometry sample (guidance,
    velocity controller).

    :meth:`admit` decides whether the sample stamped ``ns`` is computed: a stamp older than
    the last one is rejected by name; a repeated stamp (a lockstep re-send) gets the messages
    of the last answer again; a sample too old for ``watch`` counts as missing. :meth:`send`
    publishes an answer and keeps it for re-sends.

    Parameters
    ----------
    rejections : RejectionLog
        Where a stamp going backwards is reported (as ``rejected <what>: ...``).
    what : str
        The input, for the log (``'odometry'``, ``'sample'``).
    watch : InputWatchdog
        The staleness of the input.
    """

    def __init__(self, rejections: RejectionLog, what: str, watch: InputWatchdog) -> None:
        self._rejections, self._what, self._watch = rejections, what, watch
        self.last_ns: int | None = None          # stamp of the last sample admitted
        self._answer: tuple = ()                 # (publisher, message) pairs sent for it

    def admit(self, ns: int) -> bool:
        """True when the sample stamped ``ns`` [ns] is new and fresh: compute and send it."""
        from auv_msgs_py.conversions import MessageError

        if self.last_ns is not None and ns <= self.last_ns:
            if ns < self.last_ns:
                self._rejections.reject(self._what, MessageError(
                    f'stamp went backwards ({ns} ns after {self.last_ns} ns)'))
            else:                                # a lockstep re-send: answer it again
                for pub, msg in self._answer:
                    pub.publish(msg)
            return False
        self.last_ns = ns
        if not self._watch.fresh(ns):
            self._answer = ()                    # too old to act on: as if missing
            return False
        return True

    def send(self, *answer: Any) -> None:
        """Publish ``(publisher, message)`` pairs in order and keep them for a re-send of the
        stamp. A message may be given as a callable without arguments, built just before it
        is published: the answer's first message (the command on the control path) then goes
        out before the others (reference, status) are built."""
        sent = []
        for pub, msg in answer:
            if callable(msg):
                msg = msg()
            pub.publish(msg)
            sent.append((pub, msg))
        self._answer = tuple(sent)
