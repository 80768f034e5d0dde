"""Crash-tolerant writer of rosbag2 (version 9) MCAP bags from serialized CDR messages.

A bag is a directory holding ``metadata.yaml`` and one ``.mcap`` file, the layout
``ros2 bag`` and ``rosbags`` read. The MCAP file is written with the official ``mcap``
writer in small chunks that are flushed to disk as they close, so that a process killed
without warning (SIGKILL, power loss) leaves a file whose complete chunks are still readable
by a streaming reader (``mcap`` / ``ros2 bag reindex``): the loss window is bounded by
``chunk_size`` bytes plus at most ``flush_period`` seconds. ``metadata.yaml`` is written at
:meth:`BagWriter.close` (and a provisional one at open, so the directory is recognised).

What ``ros2 bag`` (rosbag2 0.26, Jazzy) needs, and where its rules are
(``../shared/reference/rosbag2/``):

* ``metadata.yaml`` version 9 with every key ``convert<BagMetadata>::decode`` reads for that
  version (``yaml.hpp``), each topic's ``offered_qos_profiles`` a YAML *sequence* of QoS
  mappings with the version-9 policy strings (``convert<rclcpp::QoS>::encode``, ``qos.cpp``);
* each MCAP channel's metadata ``offered_qos_profiles`` (the same profiles as the YAML text
  ``serialize_rclcpp_qos_vector`` dumps) and ``topic_type_hash``
  (``MCAPStorage::create_topic``, ``mcap_storage.cpp``), and at close a ``rosbag2`` MCAP
  metadata record with the serialized bag metadata (``MCAPStorage::update_metadata``);
* ``starting_time`` and ``duration`` spanning the log times of the messages written
  (``MCAPStorage::write``: ``duration = max(duration, t - starting_time)``).

Message schemas (``ros2msg`` definitions and RIHS01 type hashes) come from the Jazzy type
store of ``rosbags``; no ROS installation is needed. :func:`cdr_bytes` serializes a message
object (rclpy or rosbags) to canonical CDR: exact length and zeroed padding, which
``rclpy.serialization.serialize_message`` does not give (see its docstring).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
import pathlib
import time
from typing import Any

from mcap.writer import CompressionType, Writer
import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Nodetype
from rosbags.typesys import get_typestore, Stores
import yaml

__all__ = ['BagWriter', 'TopicInfo', 'offered_qos', 'offered_profiles', 'qos_yaml',
           'cdr_bytes', 'RMW_DURATION_INFINITE_NS']

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: ``RMW_DURATION_INFINITE`` [ns] (``{sec: 9223372036, nsec: 854775807}`` in a bag).
RMW_DURATION_INFINITE_NS = 2**63 - 1


def _rmw_time(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def _policy(value: Any, what: str) -> str:
    """rmw's version-9 string of a policy (``rmw_qos_*_policy_to_str``), e.g. ``keep_last``."""
    name = getattr(value, 'name', value)
    if not isinstance(name, str):
        raise ValueError(f'{what}: expected a QoS policy enum or its name, got {value!r}')
    return name.lower()


def _duration_ns(value: Any) -> int:
    return int(getattr(value, 'nanoseconds', value))


def offered_qos(profile: Any) -> dict:
    """The version-9 ``offered_qos_profiles`` entry of an offered QoS profile.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile or alike
        Needs ``history``, ``depth``, ``reliability``, ``durability``, ``deadline``,
        ``lifespan``, ``liveliness``, ``liveliness_lease_duration`` (durations with
        ``nanoseconds``) and ``avoid_ros_namespace_conventions``.

    Returns
    -------
    dict
        The mapping ``convert<rclcpp::QoS>::encode`` (rosbag2 ``qos.cpp``) writes for
        version 9, keys in its order. Defaults are resolved the way the middleware offers
        them on the wire (what ``get_publishers_info_by_topic`` reports): an unspecified
        (0) deadline, lifespan or lease duration is ``RMW_DURATION_INFINITE``, a
        ``system_default`` liveliness ``automatic``. History and depth, which discovery does
        not carry, are the publisher's own.
    """
    def duration(value: Any) -> dict[str, int]:
        ns = _duration_ns(value)
        return _rmw_time(RMW_DURATION_INFINITE_NS if ns == 0 else ns)

    liveliness = _policy(profile.liveliness, 'liveliness')
    return {
        'history': _policy(profile.history, 'history'),
        'depth': int(profile.depth),
        'reliability': _policy(profile.reliability, 'reliability'),
        'durability': _policy(profile.durability, 'durability'),
        'deadline': duration(profile.deadline),
        'lifespan': duration(profile.lifespan),
        'liveliness': 'automatic' if liveliness == 'system_default' else liveliness,
        'liveliness_lease_duration': duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def offered_profiles(qos: Iterable[Any]) -> list[dict]:
    """:func:`offered_qos` of each profile in ``qos``; an entry it made passes as a copy."""
    return [dict(q) if isinstance(q, dict) else offered_qos(q) for q in qos]


def qos_yaml(profiles: list[dict]) -> str:
    """``offered_qos_profiles`` as the text rosbag2 puts in an MCAP channel's metadata.

    ``serialize_rclcpp_qos_vector`` (``qos.cpp``) is ``YAML::Dump`` of the sequence: block
    style, two-space indentation, no trailing newline; an empty list dumps as ``[]``.
    """
    if not profiles:
        return '[]'
    lines = []
    for entry in profiles:
        first = True
        for key, value in entry.items():
            lead = '- ' if first else '  '
            first = False
            if isinstance(value, dict):
                lines.append(f'{lead}{key}:')
                lines.extend(f'    {k}: {v}' for k, v in value.items())
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines)


_NUMPY = {'bool': np.bool_, 'byte': np.uint8, 'octet': np.uint8, 'char': np.uint8,
          'int8': np.int8, 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
          'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
          'float32': np.float32, 'float64': np.float64}
_CONVERTERS: dict[str, Callable[[Any], Any]] = {}


def _numeric_array(dtype: type[np.generic]) -> Callable[[Any], NDArray[Any]]:
    def convert(value: Any) -> NDArray[Any]:
        if isinstance(value, (bytes, bytearray)):
            return np.frombuffer(value, dtype=np.uint8).astype(dtype)
        return np.asarray(value, dtype=dtype)
    return convert


def _scalar(kind: str) -> Callable[[Any], Any] | None:
    if kind in ('byte', 'octet', 'char', 'uint8', 'int8'):
        return lambda v: v[0] if isinstance(v, (bytes, bytearray)) else v
    return None


def _converter(msgtype: str) -> Callable[[Any], Any]:
    """A function ``message object -> rosbags message of msgtype`` (cached per type)."""
    if msgtype in _CONVERTERS:
        return _CONVERTERS[msgtype]
    msgdef = _TYPESTORE.get_msgdef(msgtype)
    parts: list[tuple[str, Callable[[Any], Any] | None]] = []
    fields: list[tuple[str, tuple[Any, Any]]] = msgdef.fields  # (kind, kind-dependent sub)
    for name, (kind, sub) in fields:
        if kind == Nodetype.NAME:
            parts.append((name, _converter(sub)))
        elif kind == Nodetype.BASE:
            parts.append((name, _scalar(sub[0])))
        else:  # ARRAY or SEQUENCE of (element kind, element type)
            (elem_kind, elem), _ = sub
            if elem_kind == Nodetype.BASE and elem[0] != 'string':
                parts.append((name, _numeric_array(_NUMPY[elem[0]])))
            elif elem_kind == Nodetype.BASE:
                parts.append((name, list))
            else:
                inner = _converter(elem)

                def each(v: Any, f: Callable[[Any], Any] = inner) -> list[Any]:
                    return [f(x) for x in v]
                parts.append((name, each))
    cls = msgdef.cls

    def convert(msg: Any) -> Any:
        return cls(**{n: getattr(msg, n) if f is None else f(getattr(msg, n))
                      for n, f in parts})
    _CONVERTERS[msgtype] = convert
    return convert


def cdr_bytes(msg: Any, msgtype: str) -> bytes:
    """Canonical little-endian CDR of a message: exact length, padding bytes zero.

    ``rclpy.serialization.serialize_message`` cannot be used for a bag: with Fast DDS
    (``rmw_fastrtps_cpp`` ``rmw_serialize``) it returns a buffer of the *estimated* size
    (``getEstimatedSerializedSize``) allocated without initialisation, so a message with
    empty ``float64[]`` sequences (a ``JointState`` with only ``effort``: 164 bytes of CDR)
    comes back 172 bytes long with 8 bytes of garbage at the end, and every alignment gap
    holds garbage too; ``rosbags`` refuses such a message and the bytes differ from run to
    run. Here the fields are copied into the ``rosbags`` Jazzy type (``msgtype``) and
    serialized by its CDR serializer.

    Parameters
    ----------
    msg : object
        An rclpy message (or any object with the fields of ``msgtype``).
    msgtype : str
        ``pkg/msg/Type``.
    """
    return bytes(_TYPESTORE.serialize_cdr(_converter(msgtype)(msg), msgtype))


@dataclass
class TopicInfo:
    """One recorded topic: its channel and message count."""

    name: str
    type: str
    channel_id: int
    type_hash: str
    qos: list[dict]
    count: int = 0


class BagWriter:
    """Append serialized messages to a new rosbag2 MCAP bag directory.

    Parameters
    ----------
    path : path-like
        Bag directory to create (must not exist).
    chunk_size : int
        MCAP chunk size [bytes]; a smaller chunk shortens the loss window after a crash.
    flush_period : float
        Longest time between flushes of the file buffer to the OS [s, wall clock].
    compression : str
        ``'zstd'`` or ``'none'``.
    """

    def __init__(self, path: str | pathlib.Path, chunk_size: int = 64 * 1024,
                 flush_period: float = 0.2, compression: str = 'zstd') -> None:
        self.path = pathlib.Path(path)
        if self.path.exists():
            raise FileExistsError(f'bag directory {self.path} exists already')
        if compression not in ('zstd', 'none'):
            raise ValueError(f"compression: expected 'zstd' or 'none', got {compression!r}")
        self.path.mkdir(parents=True)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self._file = open(self.mcap_path, 'wb')  # noqa: SIM115 (closed in close())
        self._writer = Writer(
            self._file, chunk_size=chunk_size,
            compression=CompressionType.ZSTD if compression == 'zstd' else CompressionType.NONE)
        self._writer.start(profile='ros2', library='auv_bringup')
        self._compression = compression
        self._flush_period = flush_period
        self._last_flush = time.monotonic()
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        self.t_min: int | None = None
        self.t_max: int | None = None
        self.closed = False
        self._write_metadata()

    def add_topic(self, name: str, msgtype: str, qos: Iterable[Any] = ()) -> TopicInfo:
        """Register a topic of type ``pkg/msg/Type``; returns its info (idempotent).

        ``qos``: the profiles offered by the topic's publishers, each an rclpy ``QoSProfile``
        (or alike, see :func:`offered_qos`) or an entry :func:`offered_qos` made.
        """
        if name in self.topics:
            return self.topics[name]
        profiles = offered_profiles(qos)
        if msgtype not in self._schemas:
            text, _ = _TYPESTORE.generate_msgdef(msgtype, ros_version=2)
            self._schemas[msgtype] = self._writer.register_schema(
                name=msgtype, encoding='ros2msg', data=text.encode())
        type_hash = _TYPESTORE.hash_rihs01(msgtype)
        channel = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[msgtype],
            metadata={'offered_qos_profiles': qos_yaml(profiles), 'topic_type_hash': type_hash})
        info = TopicInfo(name, msgtype, channel, type_hash, profiles)
        self.topics[name] = info
        return info

    def write_message(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Append a message object (serialized with :func:`cdr_bytes`)."""
        self.write(topic, log_time_ns, cdr_bytes(msg, self.topics[topic].type))

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized message (CDR bytes) received at ``log_time_ns``."""
        if self.closed:
            raise RuntimeError('write on a closed bag')
        info = self.topics[topic]
        self._writer.add_message(info.channel_id, log_time_ns, bytes(data), log_time_ns,
                                 info.count)
        info.count += 1
        if self.t_min is None or log_time_ns < self.t_min:
            self.t_min = log_time_ns
        if self.t_max is None or log_time_ns > self.t_max:
            self.t_max = log_time_ns
        if time.monotonic() - self._last_flush > self._flush_period:
            self.flush()

    def flush(self) -> None:
        """Push the file buffer to the OS (complete chunks survive a crash)."""
        if self.closed:
            return
        self._file.flush()
        self._last_flush = time.monotonic()

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.count for t in self.topics.values())

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``."""
        if self.closed:
            return
        self.closed = True
        # As MCAPStorage::update_metadata: the bag metadata also inside the MCAP file.
        self._writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            self._info(), sort_keys=False)})
        self._writer.finish()
        self._file.close()
        self._write_metadata()

    def _info(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping (version 9)."""
        start = self.t_min or 0
        duration = 0 if self.t_min is None or self.t_max is None else self.t_max - self.t_min
        count = self.message_count
        info = {
            'version': 9,
            'storage_identifier': 'mcap',
            'relative_file_paths': [self.mcap_path.name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': t.type_hash},
                 'message_count': t.count}
                for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': self.mcap_path.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': count}],
            'custom_data': {'complete': 'true' if self.closed else 'false'},
            'ros_distro': 'jazzy',
        }
        return info

    def _write_metadata(self) -> None:
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': self._info()},
                                      sort_keys=False))
        tmp.replace(self.path / 'metadata.yaml')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
