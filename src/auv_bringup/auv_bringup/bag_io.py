"""Read a recorded bag (rosbag2 directory, MCAP storage, CDR) into numpy arrays, without ROS.

:func:`read_bag` decodes each topic with the ``rosbags`` Jazzy typestore into a
:class:`TopicSeries` (:class:`~auv_bringup.run_alignment.RunData` then aligns the contract's
topics on the odometry stamps; :mod:`auv_bringup.bag_salvage` reads a damaged MCAP).
Stamps are integer nanoseconds of simulation time: the header stamp, the ``stamp`` field [s]
of the labelled status vectors, else the recording log time.

Truncated or corrupt storage: ``rosbags`` refuses an ``.mcap`` file without its summary and
footer (a recorder that died). :func:`read_bag` then re-reads it front to back with the
``mcap`` library's non-seeking ``StreamReader`` and keeps every complete message up to the
damage, including those of a cut-off uncompressed chunk. It returns that readable prefix with
``BagContents.truncated`` set, the loss described in ``BagContents.notes``, and issues a
:class:`TruncatedBagWarning`; only a bag with nothing decodable raises :class:`BagError`.

A message that does not decode (``rosbags``' strict CDR reader) in an intact bag raises
:class:`BagError` naming the topic, its type and the count: a writer bug must not pass for
a missing topic. In a damaged bag such messages are dropped with a note.
"""

from __future__ import annotations

import collections
from collections.abc import Iterable
import contextlib
from dataclasses import dataclass, field
import functools
import json
import pathlib
from typing import Any
import warnings

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

from auv_bringup.bag_salvage import salvage_mcap
from auv_msgs_py.contract import THRUSTER_NAMES, TOPICS

__all__ = ['BagError', 'TruncatedBagWarning', 'TopicSeries', 'BagContents', 'read_bag',
           'topic_series', 'MANIFEST_TOPIC']

#: Topic carrying the run manifest (one ``std_msgs/String`` of JSON text), added by the recorder.
MANIFEST_TOPIC = TOPICS['/auv/run_manifest'].name

class BagError(Exception):
    """A bag cannot be read; the message names the path and the problem."""


class TruncatedBagWarning(UserWarning):
    """Only a readable prefix of a damaged bag was recovered."""


_typestore = functools.cache(lambda: get_typestore(Stores.ROS2_JAZZY))


@dataclass
class TopicSeries:
    """All messages of one topic, field by field, sorted by stamp.

    Attributes
    ----------
    topic, msgtype : str
        Topic name and ROS type (``pkg/msg/Type``).
    stamps, log_times : NDArray[np.int64], shape (N,)
        Sample stamps [ns] (see ``stamp_source``) and recording log times [ns].
    fields : dict[str, NDArray]
        Per-message values, first axis N. Odometry: ``eta`` (N, 5) ``[x, y, z, theta, psi]``
        [m, rad] (psi wrapped to [-pi, pi]), ``twist5`` (N, 5) (linear x, y, z, angular y, z),
        ``phi`` (N,) roll [rad], ``position`` (N, 3), ``orientation`` (N, 4) ``xyzw``.
        TwistStamped: ``twist5``, ``linear``, ``angular``. WrenchStamped: ``wrench5`` (force
        x, y, z, torque y, z), ``force``, ``torque``. JointState: ``effort`` (N, k) in
        :data:`THRUSTER_NAMES` order when the names match. Float64MultiArray: one entry per
        ``layout.dim`` label, (N,) for size-1 fields else (N, size), NaN where a message lacks
        the field. String: ``text`` (object array). Other types: stamps only.
    stamp_source : str
        ``'header'``, ``'status'`` (the ``stamp`` field), ``'clock'`` or ``'log_time'``.
    """

    topic: str
    msgtype: str
    stamps: NDArray[np.int64]
    log_times: NDArray[np.int64]
    fields: dict[str, NDArray] = field(default_factory=dict)
    stamp_source: str = 'log_time'

    def __len__(self) -> int:
        return int(self.stamps.size)

    t = property(lambda self: self.stamps.astype(np.float64) * 1e-9,
                 doc='Stamps [s], shape (N,).')


class BagContents(dict):
    """``dict[topic, TopicSeries]`` of one bag plus what is known about its completeness.

    Attributes
    ----------
    path : pathlib.Path
        The bag that was read.
    truncated, notes : bool, list[str]
        Only a readable prefix was recovered (module docstring); remarks on what was lost.
    expected_counts : dict[str, int]
        Message counts per topic in ``metadata.yaml`` (empty when unknown).
    """

    def __init__(self, path: pathlib.Path, series: dict[str, TopicSeries],
                 truncated: bool = False, notes: Iterable[str] = (),
                 expected_counts: dict[str, int] | None = None) -> None:
        super().__init__(series)
        self.path, self.truncated, self.notes = path, truncated, list(notes)
        self.expected_counts = dict(expected_counts or {})

    def manifest(self) -> dict | None:
        """The run manifest (JSON of :data:`MANIFEST_TOPIC`) as a dict, or None if absent."""
        try:
            value = json.loads(self[MANIFEST_TOPIC].fields['text'][-1])
        except (KeyError, IndexError, ValueError):
            return None
        return value if isinstance(value, dict) else {'value': value}


def _stamp(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _xyz(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


def _row(msgtype: str, msg: Any) -> tuple[int | None, str, dict]:
    """(stamp [ns] or None, stamp source, flat fields) of one deserialized message."""
    if msgtype == 'nav_msgs/msg/Odometry':
        q, tw = msg.pose.pose.orientation, msg.twist.twist
        return _stamp(msg.header.stamp), 'header', {
            'position': _xyz(msg.pose.pose.position), 'orientation': [q.x, q.y, q.z, q.w],
            'linear': _xyz(tw.linear), 'angular': _xyz(tw.angular)}
    if msgtype == 'geometry_msgs/msg/TwistStamped':
        return _stamp(msg.header.stamp), 'header', {
            'linear': _xyz(msg.twist.linear), 'angular': _xyz(msg.twist.angular)}
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        return _stamp(msg.header.stamp), 'header', {
            'force': _xyz(msg.wrench.force), 'torque': _xyz(msg.wrench.torque)}
    if msgtype == 'sensor_msgs/msg/JointState':
        names, effort = list(msg.name), np.asarray(msg.effort, dtype=float)
        if sorted(names) == sorted(THRUSTER_NAMES) and effort.size == len(names):
            effort = effort[[names.index(n) for n in THRUSTER_NAMES]]
        return _stamp(msg.header.stamp), 'header', {'effort': effort}
    if msgtype == 'std_msgs/msg/Float64MultiArray':
        data = np.asarray(msg.data, dtype=float)
        out, offset = {}, 0
        for dim in msg.layout.dim:
            out[dim.label] = data[offset:offset + dim.size]
            offset += dim.size
        stamp = out.get('stamp')
        if stamp is not None and stamp.size == 1 and np.isfinite(stamp[0]):
            return int(round(float(stamp[0]) * 1e9)), 'status', out
        return None, 'log_time', out
    if msgtype == 'std_msgs/msg/String':
        return None, 'log_time', {'text': msg.data}
    if msgtype == 'rosgraph_msgs/msg/Clock':
        return _stamp(msg.clock), 'clock', {}
    header = getattr(msg, 'header', None)
    if header is not None and hasattr(header, 'stamp'):
        return _stamp(header.stamp), 'header', {}
    return None, 'log_time', {}


def _stack(rows: list[dict], key: str) -> NDArray:
    values = [r.get(key) for r in rows]
    if any(isinstance(v, str) for v in values):
        return np.array(values, dtype=object)
    if not any(v is None for v in values):
        try:                    # the usual case, every message with the same field size
            out = np.array(values, dtype=float).reshape(len(rows), -1)
        except ValueError:      # ragged: sizes differ, filled row by row below
            pass
        else:
            return out[:, 0] if out.shape[1] == 1 else out
    size = max(np.size(v) for v in values if v is not None)
    out = np.full((len(rows), size), np.nan)
    for i, v in enumerate(values):
        if v is not None and np.size(v) == size:
            out[i] = v
    return out[:, 0] if size == 1 else out


def _euler(quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vectorised zyx Euler angles ``(phi, theta, psi)`` (N, 3) of quaternions ``xyzw`` (N, 4)."""
    norm = np.linalg.norm(quat, axis=1, keepdims=True)
    x, y, z, w = (quat / np.where(norm > 0.0, norm, np.nan)).T
    phi = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.column_stack([phi, theta, psi])


def topic_series(topic: str, msgtype: str, items: list[tuple[int, int | None, str, dict]]
                 ) -> TopicSeries:
    """Assemble decoded ``(log_time, stamp, source, row)`` items into a sorted series (the
    reader's, and :class:`auv_bringup.run_trace.RunTrace`'s for an in-memory run)."""
    log_times = np.array([it[0] for it in items], dtype=np.int64)
    stamps = np.array([it[0] if it[1] is None else it[1] for it in items], dtype=np.int64)
    sources = {it[2] if it[1] is not None else 'log_time' for it in items}
    source = sources.pop() if len(sources) == 1 else 'mixed'
    order = np.argsort(stamps, kind='stable')
    rows = [items[i][3] for i in order]
    keys = list(dict.fromkeys(k for r in rows for k in r))
    fields = {k: _stack(rows, k) for k in keys} if rows else {}
    if 'linear' in fields and 'angular' in fields:
        fields['twist5'] = np.column_stack([fields['linear'], fields['angular'][:, 1:]])
    if 'force' in fields:
        fields['wrench5'] = np.column_stack([fields['force'], fields['torque'][:, 1:]])
    if 'orientation' in fields:
        ang = _euler(np.atleast_2d(fields['orientation']))
        fields['phi'] = ang[:, 0]
        fields['eta'] = np.column_stack([fields['position'], ang[:, 1:]])
    return TopicSeries(topic, msgtype, stamps[order], log_times[order], fields, source)


def _metadata(path: pathlib.Path) -> dict:
    try:
        meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        _ = meta['relative_file_paths'], meta['storage_identifier']
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f'{path}: unreadable metadata.yaml ({type(exc).__name__}: {exc})'
                       ) from None
    return meta


def read_bag(path: str | pathlib.Path) -> BagContents:
    """Read a rosbag2 directory (or a bare ``.mcap`` file) into per-topic numpy arrays.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory with ``metadata.yaml`` (or one ``.mcap`` file).

    Returns
    -------
    BagContents
        ``dict[topic, TopicSeries]`` (absent topics are not in it) with ``truncated``,
        ``notes``, ``expected_counts``; a damaged ``.mcap`` gives its readable prefix and a
        :class:`TruncatedBagWarning`.

    Raises
    ------
    BagError
        Missing path, no ``metadata.yaml``, unreadable metadata, nothing decodable.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag (path does not exist)')
    expected: dict[str, int] = {}
    if path.is_dir():
        if not (path / 'metadata.yaml').is_file():
            found = sorted(p.name for p in path.glob('*.mcap'))
            hint = f'; it holds {found}: pass the .mcap file itself' if found else ''
            raise BagError(f'{path}: not a rosbag2 bag directory (no metadata.yaml){hint}')
        meta = _metadata(path)
        storage = meta['storage_identifier']
        files = [path / pathlib.PurePath(f).name for f in meta['relative_file_paths']]
        with contextlib.suppress(KeyError, TypeError, ValueError):
            expected = {e['topic_metadata']['name']: int(e['message_count'])
                        for e in meta.get('topics_with_message_count') or []}
        if missing := [str(f) for f in files if not f.exists()]:
            raise BagError(f'{path}: storage files listed in metadata.yaml are missing: '
                           f'{missing}')
    elif path.suffix == '.mcap':
        storage, files = 'mcap', [path]
    else:
        raise BagError(f'{path}: not a bag (expected a directory or an .mcap file)')

    notes: list[str] = []
    raw, truncated = [], False
    try:
        if path.is_dir() and str((meta.get('custom_data') or {}).get('complete')) == 'false':
            raise BagError('metadata.yaml says the recorder did not close the bag')
        with Reader(path) as reader:
            raw = [(c.topic, c.msgtype, t, d) for c, t, d in reader.messages()]
        counts = collections.Counter(m[0] for m in raw)
        if short := sorted(t for t, n in expected.items() if counts[t] < n):
            raise BagError(f'fewer messages than metadata.yaml counts on {short}')
    except Exception as exc:  # noqa: BLE001 - any storage failure triggers the salvage
        if storage != 'mcap':
            raise BagError(f'{path}: cannot read the bag ({type(exc).__name__}: {exc})'
                           ) from None
        notes.append(f'rosbags could not read the storage ({exc}); '
                     'read it front to back with the mcap stream reader instead')
        salvaged: list[tuple[str, str, int, bytes]] = []
        whole = True
        for f in files:
            try:
                messages, complete = salvage_mcap(f, notes)
            except ValueError as exc:
                raise BagError(str(exc)) from None
            salvaged, whole = salvaged + messages, whole and complete
        raw = max(raw, salvaged, key=len)
        counts = collections.Counter(m[0] for m in raw)
        truncated = not whole or any(counts[t] < n for t, n in expected.items())

    typestore = _typestore()
    decoded: dict[tuple[str, str], list] = {}
    bad: dict[str, list] = {}
    for topic, msgtype, log_time, data in raw:
        try:
            msg = typestore.deserialize_cdr(data, msgtype)
        except Exception as exc:  # noqa: BLE001 - counted; fatal below unless salvaging
            bad.setdefault(topic, [0, msgtype, exc])[0] += 1
            continue
        decoded.setdefault((topic, msgtype), []).append((log_time, *_row(msgtype, msg)))
    total = collections.Counter(m[0] for m in raw)
    if bad and not truncated:
        # A whole bag whose messages do not decode is a writer bug, not damage: say so.
        raise BagError(f'{path}: undecodable messages on '
                       + '; '.join(f'{t} ({msgtype}): {n} of {total[t]} ({exc})'
                                   for t, (n, msgtype, exc) in sorted(bad.items())))
    for topic, (n, _, err) in sorted(bad.items()):
        notes.append(f'{topic}: {n} of {total[topic]} messages could not be decoded ({err}) '
                     'and were dropped')
    if not decoded and (truncated or raw):
        raise BagError(f'{path}: {"damaged storage, " * truncated}no message could be recovered '
                       f'({"; ".join(notes)})')
    series: dict[str, TopicSeries] = {}
    for (topic, msgtype), items in decoded.items():
        if topic in series:
            notes.append(f'{topic}: several message types; kept {series[topic].msgtype}')
            continue
        series[topic] = topic_series(topic, msgtype, items)
    if truncated:
        lost = {t: n - len(series[t]) if t in series else n for t, n in expected.items()}
        if any(n > 0 for n in lost.values()):  # a provisional metadata.yaml may count less
            notes.append('messages lost per topic: '
                         + ', '.join(f'{t}: {n}' for t, n in sorted(lost.items()) if n > 0))
        warnings.warn(f'{path}: damaged bag, only the readable prefix was read: '
                      + '; '.join(notes), TruncatedBagWarning, stacklevel=2)
    return BagContents(path, series, truncated, notes, expected)
