"""Node health for ``/diagnostics``: per-input arrival statistics and levels from thresholds.

Pure logic (no rclpy): times are integer nanoseconds of the node's clock (ROS time: the
system clock in real time, ``/clock`` with ``use_sim_time``; the lockstep plant's own
simulated time). :class:`NodeHealth` accumulates, for each input of a node, the arrivals
(:class:`InputStats`) and turns them, with the node's own values and thresholds, into one
:class:`Status` (level, message, key-values) per report, which
:mod:`auv_msgs_py.diagnostics_msgs` turns into a ``diagnostic_msgs/DiagnosticStatus``.

Levels (``diagnostic_msgs/DiagnosticStatus``: OK 0, WARN 1, ERROR 2)
----------------------------------------------------------------------
ERROR
    a required input is stale: its newest sample is older than the input's timeout (the
    same rule as :class:`auv_msgs_py.input_guards.Staleness`, which drives the safe output);
    or a required input never arrived and more than :data:`STARTUP_GRACE` of node time has
    passed since start-up; or a value is beyond its ``error`` threshold.
WARN
    a required input has not arrived yet within the start-up grace; an optional input went
    stale; messages were rejected (malformed) since the last report; a value is beyond its
    ``warn`` threshold; or a problem the node names (``disarmed``, ...).
OK
    otherwise.

The message lists every problem, worst first, joined by ``'; '`` (``'OK'`` when none).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import math

from auv_msgs_py.input_guards import Freshness, Staleness

__all__ = ['OK', 'WARN', 'ERROR', 'STALE', 'LEVEL_NAMES', 'REPORT_PERIOD', 'POLL_PERIOD',
           'MAX_WALL_GAP', 'STARTUP_GRACE', 'SATURATION_WARN_SHARE', 'SOLVE_TIME_WARN_FRACTION',
           'STALL_ERROR_PERIODS', 'Status', 'Threshold', 'InputStats', 'Series',
           'NodeHealth', 'format_value', 'judge']

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

#: Report period [s of node time] (``diagnostic_updater``'s default ``period`` of 1 s).
REPORT_PERIOD = 1.0
#: The node checks whether a report is due every this many wall seconds; so at most
#: 1 / POLL_PERIOD = 10 reports per wall second when simulated time runs faster.
POLL_PERIOD = 0.1
#: A report is also sent when this many wall seconds passed without one (node time stands
#: still: sim time before the first ``/clock``, or a lockstep simulation waiting), so that a
#: monitor never sees a live node go silent.
MAX_WALL_GAP = 2.0
#: Node time [s] after start-up within which a required input that never arrived is WARN
#: (``waiting for first ...``), not yet ERROR.
STARTUP_GRACE = 5.0

# Thresholds of the nodes' own values (docs/DESIGN.md, "Diagnostics").
#: allocator: WARN when more than this share of a period's allocations saturate a thruster.
SATURATION_WARN_SHARE = 0.2
#: guidance: WARN when a solve takes longer than this fraction of ``odom_timeout`` (the
#: command it delays is judged by that timeout downstream), ERROR beyond the whole timeout.
SOLVE_TIME_WARN_FRACTION = 0.5
#: lockstep plant: WARN once it waited ``lockstep.resend_period`` wall seconds for a step's
#: answers (the odometry is re-sent), ERROR beyond this many resend periods.
STALL_ERROR_PERIODS = 5.0


@dataclass(frozen=True)
class Status:
    """One node's health: what a ``DiagnosticStatus`` carries.

    Attributes
    ----------
    name : str
        ``'<node name>: <what>'``.
    level : int
        :data:`OK`, :data:`WARN`, :data:`ERROR` (or :data:`STALE`).
    message : str
        The problems, worst first (``'OK'`` when none).
    hardware_id : str
        The vehicle (its namespace, or ``'auv'``).
    values : tuple of (str, str)
        Key-values, keys with their unit in brackets.
    """

    name: str
    level: int
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...] = ()

    def value(self, key: str) -> str:
        """The value of ``key`` (``KeyError`` names the missing key)."""
        for k, v in self.values:
            if k == key:
                return v
        raise KeyError(f'{self.name}: no key {key!r}; keys: {[k for k, _ in self.values]}')


@dataclass(frozen=True)
class Threshold:
    """Limits of one reported value: above ``warn`` gives WARN, above ``error`` ERROR.

    Attributes
    ----------
    key : str
        The key of the value judged (must be among the report's values).
    warn, error : float or None
        Limits (None: no such level). A non-finite value (no data yet) is not judged.
    what : str
        The problem, for the message (``'solve time over budget'``).
    """

    key: str
    warn: float | None = None
    error: float | None = None
    what: str = ''


def judge(value: float, threshold: Threshold) -> int:
    """Level of ``value`` against ``threshold`` (strictly above a limit; NaN is OK)."""
    if not math.isfinite(value):
        return OK
    if threshold.error is not None and value > threshold.error:
        return ERROR
    if threshold.warn is not None and value > threshold.warn:
        return WARN
    return OK


def format_value(value: object) -> str:
    """A key-value's text: bools ``true``/``false``, floats to 6 significant digits,
    None ``none``."""
    if value is None:
        return 'none'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else f'{value:.6g}'
    return str(value)


class InputStats:
    """Arrivals of one input: counts, rate, age of the newest sample, stale periods.

    Freshness follows :class:`auv_msgs_py.input_guards.Staleness` (the data time of a sample
    is the earlier of its stamp and its arrival; a sample older than ``timeout`` on arrival
    is *late* and counts as missing). A stale period is an interval in which the newest
    counted sample was older than ``timeout``; it is counted once, when it is first seen (at
    a report, or at the arrival that ends it).

    Parameters
    ----------
    name : str
        The input, for keys and messages (``'odometry'``).
    timeout : float
        [s], > 0.
    required : bool
        A stale or missing required input is ERROR; an optional one is at most WARN.
    window : float
        The rate is the number of arrivals in the last ``window`` seconds over ``window``.
    """

    def __init__(self, name: str, timeout: float, required: bool = True,
                 window: float = REPORT_PERIOD) -> None:
        if not window > 0.0:
            raise ValueError(f'{name}: rate window: expected a time > 0 s, got {window!r}')
        self.name = name
        self.required = bool(required)
        self.policy = Staleness(timeout)
        self.window_ns = int(round(window * 1e9))
        self.count = 0                  # samples counted as fresh
        self.late = 0                   # samples too old on arrival
        self.stale_periods = 0
        self._arrivals: deque[int] = deque()

    @property
    def timeout(self) -> float:
        """Current timeout [s]."""
        return self.policy.timeout

    def set_timeout(self, timeout: float) -> None:
        """Change the timeout [s] (> 0)."""
        self.policy.set_timeout(timeout)

    def arrived(self, now_ns: int, stamp_ns: int | None = None) -> bool:
        """Count a valid sample processed at ``now_ns`` with data stamped ``stamp_ns`` (None:
        judged by arrival); False when it was late."""
        self.check(now_ns)
        self._arrivals.append(now_ns)
        self._trim(now_ns)
        if self.policy.fresh(now_ns, stamp_ns) is Freshness.LATE:
            self.late += 1
            return False
        self.count += 1
        return True

    def check(self, now_ns: int) -> bool:
        """Count a stale period that has begun by ``now_ns``; True while stale."""
        if self.policy.check(now_ns):
            self.stale_periods += 1
        return self.policy.stale

    def age(self, now_ns: int) -> float | None:
        """Age [s] of the newest counted sample's data at ``now_ns`` (None: none yet)."""
        last = self.policy.last_ns
        return None if last is None else (now_ns - last) * 1e-9

    def rate(self, now_ns: int) -> float:
        """Arrivals per second over the last window ending at ``now_ns`` [Hz]."""
        self._trim(now_ns)
        return len(self._arrivals) / (self.window_ns * 1e-9)

    def _trim(self, now_ns: int) -> None:
        arrivals, start = self._arrivals, now_ns - self.window_ns
        while arrivals and arrivals[0] <= start:
            arrivals.popleft()


class Series:
    """A scalar reported per period: count, last, maximum and mean since the last report.

    :meth:`add` each value (NaN ignored); :meth:`take` returns the period's figures and
    starts a new period (``total`` counts every value ever added).
    """

    def __init__(self) -> None:
        self.total = 0
        self.last = math.nan
        self._n = 0
        self._sum = 0.0
        self._max = -math.inf

    def add(self, value: float) -> None:
        """Add one value (non-finite values are not counted)."""
        value = float(value)
        if not math.isfinite(value):
            return
        self.total += 1
        self.last = value
        self._n += 1
        self._sum += value
        self._max = max(self._max, value)

    def take(self) -> dict[str, float]:
        """``{'n', 'last', 'max', 'mean'}`` of the period (NaN when empty); resets the
        period."""
        out = {'n': self._n, 'last': self.last,
               'max': self._max if self._n else math.nan,
               'mean': self._sum / self._n if self._n else math.nan}
        self._n, self._sum, self._max = 0, 0.0, -math.inf
        return out


class NodeHealth:
    """Inputs of one node and the rules that turn them into a :class:`Status`.

    Parameters
    ----------
    node_name : str
        The node's name (without namespace, as ``diagnostic_updater`` names statuses).
    what : str
        What the status is about (``'guidance'``): the status is ``'<node_name>: <what>'``.
    hardware_id : str
        The vehicle (namespace, or ``'auv'``).
    start_ns : int
        Node time of start-up [ns]; the start-up grace counts from it.
    startup_grace : float
        [s] of node time, see :data:`STARTUP_GRACE`.
    """

    def __init__(self, node_name: str, what: str, hardware_id: str, start_ns: int,
                 startup_grace: float = STARTUP_GRACE) -> None:
        self.name = f'{node_name}: {what}'
        self.hardware_id = hardware_id
        self.start_ns = int(start_ns)
        self.grace_ns = int(round(startup_grace * 1e9))
        self.inputs: dict[str, InputStats] = {}
        self._rejected_reported = 0

    def add_input(self, name: str, timeout: float, required: bool = True) -> InputStats:
        """Declare an input (its keys appear in every report)."""
        if name in self.inputs:
            raise ValueError(f'input {name!r} declared twice')
        self.inputs[name] = stats = InputStats(name, timeout, required)
        return stats

    def arrived(self, name: str, now_ns: int, stamp_ns: int | None = None) -> bool:
        """A valid sample of input ``name`` (see :meth:`InputStats.arrived`)."""
        return self.inputs[name].arrived(now_ns, stamp_ns)

    def report(self, now_ns: int, values: Mapping[str, object] | Iterable = (),
               thresholds: Sequence[Threshold] = (),
               problems: Sequence[tuple[int, str]] = (), rejected: int | None = None
               ) -> Status:
        """The status at ``now_ns``.

        Parameters
        ----------
        values : mapping or iterable of (key, value)
            The node's own key-values (after the input keys), in order.
        thresholds : sequence of Threshold
            Limits of some of ``values`` (numbers).
        problems : sequence of (level, text)
            Problems the node names itself.
        rejected : int, optional
            Total count of rejected (malformed) messages; an increase since the last report
            is WARN.
        """
        found: list[tuple[int, str]] = [(lvl, text) for lvl, text in problems if lvl > OK]
        kv: list[tuple[str, str]] = []
        for stats in self.inputs.values():
            found.extend(self._judge_input(stats, now_ns))
            age = stats.age(now_ns)
            kv += [(f'{stats.name} age [s]', format_value(age)),
                   (f'{stats.name} rate [Hz]', format_value(stats.rate(now_ns))),
                   (f'{stats.name} count', str(stats.count)),
                   (f'{stats.name} late', str(stats.late)),
                   (f'{stats.name} stale periods', str(stats.stale_periods)),
                   (f'{stats.name} timeout [s]', format_value(stats.timeout))]
        own = list(values.items()) if isinstance(values, Mapping) else list(values)
        numbers = dict(own)
        for th in thresholds:
            if th.key not in numbers:
                raise KeyError(f'{self.name}: threshold on {th.key!r}, which is not reported')
            value = float(numbers[th.key])
            level = judge(value, th)
            if level > OK:
                limit = th.error if level == ERROR else th.warn
                found.append((level, f'{th.what or th.key}: {value:.4g} > {limit:g}'))
        kv += [(k, format_value(v)) for k, v in own]
        if rejected is not None:
            new = rejected - self._rejected_reported
            self._rejected_reported = rejected
            kv.append(('rejected messages', str(rejected)))
            if new > 0:
                found.append((WARN, f'{new} malformed message(s) rejected'))
        found.sort(key=lambda p: -p[0])
        level = found[0][0] if found else OK
        message = '; '.join(text for _, text in found) if found else 'OK'
        return Status(self.name, level, message, self.hardware_id, tuple(kv))

    def _judge_input(self, stats: InputStats, now_ns: int) -> list[tuple[int, str]]:
        stale = stats.check(now_ns)
        age = stats.age(now_ns)
        if age is None:
            if not stats.required:
                return []
            if now_ns - self.start_ns > self.grace_ns:
                return [(ERROR, f'no {stats.name} since start-up')]
            return [(WARN, f'waiting for first {stats.name}')]
        if stale:
            level = ERROR if stats.required else WARN
            return [(level, f'{stats.name} stale: newest {age:.3g} s old '
                            f'(timeout {stats.timeout:g} s)')]
        return []
