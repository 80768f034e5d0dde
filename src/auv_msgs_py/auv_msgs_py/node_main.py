"""The Jazzy ``main()`` shape shared by every node of the stack.

``rclpy.init()``, spin in ``try``, catch ``KeyboardInterrupt`` and
``ExternalShutdownException``, ``destroy_node()`` and ``rclpy.try_shutdown()`` in
``finally`` (``demo_nodes_py/topics/talker.py``), after ``executor.shutdown()`` and under a
watchdog (:func:`teardown`: a teardown blocked for :data:`TEARDOWN_LIMIT` s exits the
process). A node whose start-up fails with a configuration error prints one line naming the
problem and exits with status 2 instead of a traceback.

With ``AUV_REALTIME_PRIORITY=<1..99>`` in its environment a node runs under ``SCHED_FIFO`` at
that priority, set before ``rclpy.init()`` so that the DDS threads inherit it (the launcher
does this for the control path in real-time mode, as ros2_control's controller manager runs
its loop at ``SCHED_FIFO`` 50); where that is not permitted the node says so and runs at
normal priority.

Executor: rclpy's ``EventsExecutor`` (``rclpy.experimental``, on Jazzy since rclpy 7.1.4),
which dispatches from C++ and costs a node less CPU per message than the
``SingleThreadedExecutor``'s Python wait-set loop (``make bench`` measures both: README,
Performance). ``AUV_EXECUTOR=single`` chooses the ``SingleThreadedExecutor``; an rclpy
without the ``EventsExecutor`` falls back to it with a warning. A callback ends the run by
raising :class:`RunFinished` under :func:`ends_run`.

Kernels: a node built on the numba-compiled libraries calls :func:`warm_up` on the objects it
steps before it subscribes, so that its first sample is not the one that loads their machine
code from the cache.

A node leaves ``ROS_AUTOMATIC_DISCOVERY_RANGE`` alone (the ROS default reaches other hosts):
the project's entry points (``env.sh``, the Makefile, the launcher, the tests) set
``LOCALHOST`` unless the user chose a range.

Shutdown: SIGINT and SIGTERM end the spin loop between callbacks (the node's own handlers;
rclpy's, which would invalidate the context first, are not installed), so the node's
``close()`` still runs with a live context and can publish its safe output (the allocator
and the drivers publish zero thrust) before ``destroy_node()``. A second SIGINT during
``close()`` acts at once (an operator's second Ctrl-C); a repeated SIGTERM does not: the
kernel may send the parent-death signal more than once while a multi-threaded parent
exits, and the clean shutdown must not be cut by it. With ``AUV_PARENT_PID=<pid>`` in its
environment (the launcher sets it) the node asks the kernel for SIGTERM when its parent
dies (``prctl(PR_SET_PDEATHSIG)``) and exits at once if that parent is already gone, so a
launcher killed hard leaves no headless node behind.

The input guards every node applies to what it receives (rejection log, staleness policy,
watchdog, stamped answers) are in :mod:`auv_msgs_py.input_guards`.
"""

from __future__ import annotations

from collections.abc import Callable
import ctypes
import functools
import os
import signal
import sys
import time
from typing import Any

__all__ = ['run_node', 'StartupError', 'RunFinished', 'ends_run', 'REALTIME_PRIORITY_ENV',
           'PARENT_PID_ENV', 'EXECUTOR_ENV', 'make_executor', 'warm_up', 'teardown',
           'TEARDOWN_LIMIT']

#: Environment variable: ``SCHED_FIFO`` priority of the node's process (unset or 0: normal).
REALTIME_PRIORITY_ENV = 'AUV_REALTIME_PRIORITY'

#: Environment variable: pid of the launcher; the node ends (SIGTERM) when that parent dies.
PARENT_PID_ENV = 'AUV_PARENT_PID'

#: Environment variable: the executor of the spin loop, ``events`` or ``single`` (module note).
EXECUTOR_ENV = 'AUV_EXECUTOR'

#: Longest wait of the spin loop [s]: the latency of a stop signal on an idle node.
_SPIN_PERIOD = 0.05

#: Seconds the rclpy teardown of a stopping node may take before it exits without it
#: (:func:`teardown`); below the launcher's 15 s wait before SIGKILL.
TEARDOWN_LIMIT = 5.0
_PR_SET_PDEATHSIG = 1


class StartupError(RuntimeError):
    """A node cannot start (bad parameter, malformed file); the message names the cause."""


class RunFinished(Exception):  # noqa: N818 (a signal, not an error)
    """Raised from a callback to end the node's process with ``status``.

    Raise it inside a callback decorated with :func:`ends_run`: rclpy's ``EventsExecutor``
    logs an exception that escapes a callback as FATAL before re-raising it.
    """

    def __init__(self, status: int = 0) -> None:
        super().__init__(status)
        self.status = status


def ends_run(callback: Callable[..., Any]) -> Callable[..., Any]:
    """Decorate a node method (a callback) that may raise :class:`RunFinished`: the status
    is noted on the node (``exit_status``) and :func:`run_node` ends its spin loop after the
    callback, with that status."""
    @functools.wraps(callback)
    def wrapper(self: Any, *args: Any) -> Any:
        try:
            return callback(self, *args)
        except RunFinished as done:
            self.exit_status = done.status
            return None
    return wrapper


def run_node(factory: Callable[[], object], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until shutdown; return the exit status.

    A stop signal (SIGINT, SIGTERM) gives status 0 after ``close()`` has run.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    stop = _StopSignals()
    if not _die_with_parent():
        return 0                             # the launcher is gone already: nothing to do
    scheduling = _realtime_priority()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl's errors for bad --ros-args / parameter files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f'[startup error] cannot start: bad command line or parameter file: {first}',
              file=sys.stderr, flush=True)
        return 2
    node = executor = None
    status = 0
    try:
        executor, note = make_executor(os.environ.get(EXECUTOR_ENV, ''))
        node = factory()
        if scheduling is not None:
            level, text = scheduling
            getattr(node.get_logger(), level)(text)
        if note:
            node.get_logger().warning(note)
        executor.add_node(node)
        while not stop.received and executor.context.ok() \
                and getattr(node, 'exit_status', None) is None:
            executor.spin_once(timeout_sec=_SPIN_PERIOD)
        if getattr(node, 'exit_status', None) is not None:
            status = node.exit_status
        elif stop.received:
            node.get_logger().info(f'{stop.name}: shutting down')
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
        stop.restore(signal.SIGINT)          # a second Ctrl-C now acts at once
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
        teardown(executor, node, rclpy.try_shutdown, status)
    return status


def teardown(executor: Any, node: Any, shutdown: Callable[[], object], status: int,
             limit: float = TEARDOWN_LIMIT) -> None:
    """Shut the executor down, destroy the node, shut rclpy down (the order of rclpy's
    examples), under a watchdog: if these have not returned after ``limit`` seconds the
    process says so on stderr and exits with ``status`` at once. They release only rclpy's
    and the DDS's handles: the node's outputs, its safe output and its bag are done by then.
    Once (``make bench`` at 7513618, a lockstep graph) the velocity controller logged its
    shutdown and did not exit until the launcher's SIGKILL 15 s later, which failed the run;
    where it blocked was not seen, and the executor had not been shut down before the node
    was destroyed (now it is)."""
    import threading

    def force_exit() -> None:
        print(f'[shutdown] rclpy teardown blocked for {limit:g} s: exiting with status '
              f'{status}', file=sys.stderr, flush=True)
        os._exit(status)

    watchdog = threading.Timer(limit, force_exit)
    watchdog.daemon = True
    watchdog.start()
    try:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        shutdown()
    finally:
        watchdog.cancel()


def warm_up(node: Any, *objects: Any) -> None:
    """Call ``warm_up()`` of each library object a node steps (loading their compiled
    kernels from numba's cache, which a kernel's first call would do at the first sample)
    before the node subscribes; log how long it took. A warm-up that fails is logged as a
    warning and the node goes on (the first sample then loads the kernels, late)."""
    t0 = time.perf_counter()
    for obj in objects:
        try:
            obj.warm_up()
        except Exception as exc:  # noqa: BLE001 (an optimisation: never a reason to stop)
            node.get_logger().warning(f'kernel warm-up of {type(obj).__name__} failed '
                                      f'({exc}); its first step loads them')
    node.get_logger().info(f'compiled kernels loaded in {time.perf_counter() - t0:.2f} s')


def make_executor(choice: str) -> tuple[Any, str]:
    """The executor named by ``choice`` (``$AUV_EXECUTOR``) and a warning ('' if none).

    ``events`` or '' (the default): rclpy's ``EventsExecutor`` (``rclpy.experimental``,
    rclpy >= 7.1.4 on Jazzy), else ``SingleThreadedExecutor`` with a warning saying why;
    ``single``: ``SingleThreadedExecutor``. Anything else is refused (``StartupError``).
    """
    from rclpy.executors import SingleThreadedExecutor

    choice = choice.strip().lower()
    if choice == 'single':
        return SingleThreadedExecutor(), ''
    if choice not in ('', 'events'):
        raise StartupError(f"{EXECUTOR_ENV}={choice!r}: expected 'events' or 'single'")
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError as exc:
        return SingleThreadedExecutor(), (f'{EXECUTOR_ENV}: no EventsExecutor in this rclpy '
                                          f'({exc}); spinning a SingleThreadedExecutor')
    return EventsExecutor(), ''


class _StopSignals:
    """SIGINT/SIGTERM handlers that only note the signal (the spin loop then ends)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old = {sig: signal.signal(sig, self._note) for sig in (signal.SIGINT,
                                                                      signal.SIGTERM)}

    def _note(self, signum, frame) -> None:
        self.signum = signum

    @property
    def received(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    def restore(self, sig: int) -> None:
        """Give ``sig`` its previous handler back."""
        signal.signal(sig, self._old[sig])


def _die_with_parent() -> bool:
    """Ask for SIGTERM at the death of ``$AUV_PARENT_PID``; False if it has died already."""
    text = os.environ.get(PARENT_PID_ENV, '').strip()
    if not text:
        return True
    try:
        parent = int(text)
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))
    except (ValueError, OSError, AttributeError) as exc:
        print(f'[warning] {PARENT_PID_ENV}={text}: cannot follow the parent ({exc})',
              file=sys.stderr, flush=True)
        return True
    # The parent may have died before prctl: then we were re-parented already.
    if os.getppid() != parent:
        print(f'[shutdown] parent {parent} is gone: not starting', file=sys.stderr, flush=True)
        return False
    return True


def _realtime_priority() -> tuple[str, str] | None:
    """Apply ``$AUV_REALTIME_PRIORITY`` to this process; (log level, message) or None."""
    text = os.environ.get(REALTIME_PRIORITY_ENV, '').strip()
    if text in ('', '0'):
        return None
    try:
        priority = int(text)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (ValueError, OSError) as exc:
        return 'warning', (f'{REALTIME_PRIORITY_ENV}={text}: SCHED_FIFO not applied ({exc}); '
                           'running at normal priority')
    return 'info', f'scheduling: SCHED_FIFO priority {priority}'
