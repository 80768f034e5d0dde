"""The Jazzy ``main()`` shape shared by every node of the stack.

``rclpy.init()``, spin in ``try``, catch ``KeyboardInterrupt`` and
``ExternalShutdownException``, ``destroy_node()`` and ``rclpy.try_shutdown()`` in ``finally``
(``demo_nodes_py/topics/talker.py``). A node whose start-up fails with a configuration error
prints one line naming the problem and exits with status 2 instead of a traceback.
"""

from __future__ import annotations

from collections.abc import Callable
import os
import re
import sys

__all__ = ['run_node', 'StartupError', 'RunFinished', 'RejectionLog', 'Staleness']


class StartupError(RuntimeError):
    """A node cannot start (bad parameter, malformed file); the message names the cause."""


class RunFinished(Exception):  # noqa: N818 (a signal, not an error)
    """Raised from a callback to end the node's process with ``status``."""

    def __init__(self, status: int = 0) -> None:
        super().__init__(status)
        self.status = status


def run_node(factory: Callable[[], object], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until shutdown; return the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        rclpy.init(args=args)
    except Exception as exc:  # rcl's errors for bad --ros-args / parameter files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f'[startup error] cannot start: bad command line or parameter file: {first}',
              file=sys.stderr, flush=True)
        return 2
    node = None
    status = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RunFinished as done:
        status = done.status
    except (StartupError, ValueError) as exc:
        if node is not None:
            raise
        print(f'[startup error] {exc}', file=sys.stderr, flush=True)
        status = 2
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


class RejectionLog:
    """Throttled error log of rejected inputs, throttled per kind of problem.

    rclpy's ``throttle_duration_sec`` throttles per call site, which would hide a second,
    different problem arriving within the period; here each problem kind (the message text
    without its numbers and bracketed values) has its own throttle. Counts are kept.
    """

    def __init__(self, logger, period: float = 1.0) -> None:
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


class Staleness:
    """The one staleness policy of the graph (pure logic; times are ROS-time nanoseconds).

    Every consumer of commands or state (guidance, velocity controller, allocator, driver)
    holds one: :meth:`fresh` on each valid input, :meth:`check` from a watchdog timer. After
    ``timeout`` seconds without a valid input the node goes to its documented safe output,
    says so in its status (``stale``) and recovers at the next valid input.
    """

    def __init__(self, timeout: float) -> None:
        self.set_timeout(timeout)
        self.last_ns: int | None = None
        self.stale = False

    def set_timeout(self, timeout: float) -> None:
        """Change the timeout [s] (> 0)."""
        if not timeout > 0.0:
            raise ValueError(f'timeout: expected a time > 0 s, got {timeout!r}')
        self.timeout = float(timeout)
        self._timeout_ns = int(round(timeout * 1e9))

    def fresh(self, now_ns: int) -> bool:
        """Record a valid input at ``now_ns``; True when it ends a stale period."""
        self.last_ns = now_ns
        resumed, self.stale = self.stale, False
        return resumed

    def check(self, now_ns: int) -> bool:
        """True exactly once, when the input has just become stale."""
        if self.last_ns is None or self.stale or now_ns - self.last_ns <= self._timeout_ns:
            return False
        self.stale = True
        return True
