"""An in-process run's topics kept in memory, as :func:`~auv_bringup.bag_io.read_bag` would
decode them from the run's bag: :class:`RunTrace`.

A sweep point needs the metrics of a run, not its bag; writing the bag and reading it back
costs several times the run itself (CDR, MCAP, decoding). The in-process
runner therefore offers a second sink beside :class:`~auv_bringup.bag_writer.BagWriter`: the
numbers each recorded message would hold, put straight into the rows that
:func:`auv_bringup.bag_io.read_bag` decodes from such a message, and assembled by the reader's
own :func:`auv_bringup.bag_io.topic_series`. :class:`~auv_bringup.run_alignment.RunData` and the
analysis then run unchanged on :meth:`RunTrace.contents`.

Each row function below is the counterpart of one builder of :mod:`auv_msgs_py.conversions`
(the numbers the builder puts into the message, as Python floats); tests/test_run_trace.py
requires every topic of the trace to equal the one read back from the bag of the same run,
bit for bit, and the metrics to be equal, so a builder that changes without its row fails
there. No rclpy, no message objects; the module imports :mod:`auv_msgs_py.conversions` (and
with it the message packages) for the numbers its builders use and to key the rows by
builder, so it is a ROS-side tool of the runner like :mod:`auv_bringup.inprocess`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import pathlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from auv_bringup.bag_io import BagContents, topic_series
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import THRUSTER_NAMES, TOPICS

__all__ = ['RunTrace', 'MEMORY_PATH']

#: ``BagContents.path`` of a trace (no file behind it).
MEMORY_PATH = pathlib.Path('<in-memory trace>')

#: One decoded message: (stamp [ns] or None, stamp source, flat fields), as ``bag_io._row``.
Row = tuple[int | None, str, dict[str, Any]]


def _floats(values: ArrayLike) -> list[float]:
    return [float(x) for x in np.asarray(values, dtype=float).ravel()]


def _clock_row(ns: int) -> Row:
    return ns, 'clock', {}


def _odometry_row(ns: int, eta: ArrayLike, nu: ArrayLike, *_frames: str) -> Row:
    position, quaternion, twist = cv.odometry_values(eta, nu)
    return ns, 'header', {'position': list(position), 'orientation': list(quaternion),
                          'linear': list(twist[:3]), 'angular': list(twist[3:])}


def _twist_row(ns: int, nu: ArrayLike, *_frame: str) -> Row:
    v = _floats(nu)
    return ns, 'header', {'linear': v[:3], 'angular': [0.0, v[3], v[4]]}


def _current_row(ns: int, current_ned: ArrayLike) -> Row:
    c = np.asarray(current_ned, dtype=float)
    return _twist_row(ns, [c[0], c[1], c[2], 0.0, 0.0])


def _wrench_row(ns: int, tau: ArrayLike, *_frame: str) -> Row:
    t = _floats(tau)
    return ns, 'header', {'force': t[:3], 'torque': [0.0, t[3], t[4]]}


def _thrust_row(ns: int, thrust: ArrayLike, names: Sequence[str] = THRUSTER_NAMES) -> Row:
    effort = np.asarray(_floats(thrust))
    if sorted(names) == sorted(THRUSTER_NAMES) and effort.size == len(names):
        effort = effort[[list(names).index(n) for n in THRUSTER_NAMES]]
    return ns, 'header', {'effort': effort}


def _status_row(fields: Mapping[str, Any]) -> Row:
    """:func:`auv_msgs_py.conversions.status_to_msg`'s layout, as ``bag_io._row`` reads it."""
    # float64 in, float64 out: the values the message's float list holds
    out = {name: np.atleast_1d(np.asarray(value, dtype=float)).ravel().copy()
           for name, value in fields.items()}
    stamp = out.get('stamp')
    if stamp is not None and stamp.size == 1 and np.isfinite(stamp[0]):
        return int(round(float(stamp[0]) * 1e9)), 'status', out
    return None, 'log_time', out


#: The row of each message builder the in-process runner records with.
ROWS: dict[Callable[..., Any], Callable[..., Row]] = {
    cv.clock_msg: _clock_row, cv.odometry_to_msg: _odometry_row,
    cv.twist_to_msg: _twist_row, cv.current_to_msg: _current_row,
    cv.wrench_to_msg: _wrench_row, cv.thrust_to_msg: _thrust_row,
    cv.status_to_msg: _status_row,
}


class RunTrace:
    """The recorded topics of an in-process run, in memory (see the module docstring)."""

    def __init__(self) -> None:
        self._items: dict[tuple[str, str], list[tuple[int, int | None, str, dict]]] = {}

    def add(self, topic: str, log_ns: int, make: Callable[..., Any], *args: Any) -> None:
        """What ``BagWriter.write_message(topic, log_ns, make(*args))`` records, decoded."""
        self._items.setdefault((topic, TOPICS[topic].type), []).append(
            (log_ns, *ROWS[make](*args)))

    def add_text(self, topic: str, log_ns: int, text: str | None = None) -> None:
        """A ``std_msgs/String`` (``text``) or ``std_msgs/Bool`` (None: no fields) message."""
        row: Row = (None, 'log_time', {} if text is None else {'text': text})
        self._items.setdefault((topic, TOPICS[topic].type), []).append((log_ns, *row))

    def contents(self) -> BagContents:
        """The trace as :func:`~auv_bringup.bag_io.read_bag` returns a bag."""
        return BagContents(MEMORY_PATH, {topic: topic_series(topic, msgtype, items)
                                         for (topic, msgtype), items in self._items.items()})
