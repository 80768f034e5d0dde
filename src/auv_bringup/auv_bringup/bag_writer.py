"""Crash-tolerant writer of rosbag2 (version 9) MCAP bags from serialized CDR messages.

A bag is a directory holding ``metadata.yaml`` and one ``.mcap`` file, the layout
``ros2 bag`` and ``rosbags`` read. The MCAP file is written with the official ``mcap``
writer in small chunks that are flushed to disk as they close, so that a process killed
without warning (SIGKILL, power loss) leaves a file whose complete chunks are still readable
by a streaming reader (``mcap`` / ``ros2 bag reindex``): the loss window is bounded by
``chunk_size`` bytes plus at most ``flush_period`` seconds. ``metadata.yaml`` is written at
:meth:`BagWriter.close` (and a provisional one at open, so the directory is recognised).

Message schemas (``ros2msg`` definitions and RIHS01 type hashes) come from the Jazzy type
store of ``rosbags``; no ROS installation is needed.
"""

from __future__ import annotations

from dataclasses import dataclass
import pathlib
import time

from mcap.writer import CompressionType, Writer
from rosbags.typesys import get_typestore, Stores
import yaml

__all__ = ['BagWriter', 'TopicInfo']

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@dataclass
class TopicInfo:
    """One recorded topic: its channel and message count."""

    name: str
    type: str
    channel_id: int
    type_hash: str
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

    def add_topic(self, name: str, msgtype: str, qos: str = '') -> TopicInfo:
        """Register a topic of type ``pkg/msg/Type``; returns its info (idempotent)."""
        if name in self.topics:
            return self.topics[name]
        if msgtype not in self._schemas:
            text, _ = _TYPESTORE.generate_msgdef(msgtype, ros_version=2)
            self._schemas[msgtype] = self._writer.register_schema(
                name=msgtype, encoding='ros2msg', data=text.encode())
        channel = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[msgtype],
            metadata={'offered_qos_profiles': qos})
        info = TopicInfo(name, msgtype, channel, _TYPESTORE.hash_rihs01(msgtype))
        self.topics[name] = info
        return info

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one serialized message (CDR bytes) received at ``log_time_ns``."""
        if self.closed:
            raise RuntimeError('write on a closed bag')
        info = self.topics[topic]
        self._writer.add_message(channel_id=info.channel_id, log_time=log_time_ns,
                                 data=bytes(data), publish_time=log_time_ns,
                                 sequence=info.count)
        info.count += 1
        self.t_min = log_time_ns if self.t_min is None else min(self.t_min, log_time_ns)
        self.t_max = log_time_ns if self.t_max is None else max(self.t_max, log_time_ns)
        now = time.monotonic()
        if now - self._last_flush > self._flush_period:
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
        self._writer.finish()
        self._file.close()
        self.closed = True
        self._write_metadata()

    def _write_metadata(self) -> None:
        start = self.t_min or 0
        duration = 0 if self.t_min is None else self.t_max - self.t_min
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
                                    'offered_qos_profiles': '',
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
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
        tmp.replace(self.path / 'metadata.yaml')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
