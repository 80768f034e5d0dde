"""A :class:`~auv_bringup.bag_writer.BagWriter` in a child process: recording on the other core.

The in-process runner records about eleven messages per 10 ms step. Their CDR is cheap
(:mod:`auv_bringup.bag_encoders`), but the ``mcap`` writer is pure Python, several
microseconds a message (record framing, message index, statistics, chunk compression).
:class:`BagWriterProcess` has the writer's interface and hands the serialized messages in
batches to a ``BagWriter`` in a child process, which writes them while the run goes on; the
run pays for a 14-byte frame header a message, and a thread of its own puts the batches into
the pipe (the write releases the GIL), so the run does not wait for the child's start (about
half a second of imports) or for a slow disk. ``make bench`` measures the gain in one run:
``inprocess_recording_wall_s_per_100s`` against the ``BagWriter`` in the run's process and
against a writer that discards (README, Performance).

The bag is the one ``BagWriter`` writes: the child calls the same methods in the same order
with the same bytes, so the files are identical byte for byte (tests/test_bag_process.py);
the MCAP chunks do not depend on timing, only on the bytes.

What happens when something fails:

* the parent ends (returns, raises, is killed): the child reads to the end of its input,
  writes every message of every batch it received in full and closes the bag (summary,
  ``metadata.yaml`` complete). What is lost is what had not reached the pipe: the messages
  not yet batched (``batch`` messages or ``flush_period`` seconds of wall clock, whichever is
  less, as ``BagWriter``'s own window) and the batches queued for the pipe: at most one
  once the child is up (it writes faster than the run makes messages), up to
  :data:`QUEUED_BATCHES` while it starts.
* the child ends (killed, disk full): the next :meth:`BagWriterProcess.write` that sends, or
  :meth:`~BagWriterProcess.close`, raises ``RuntimeError`` naming the bag, the child's exit
  status and the last line of its error output. What it had written stays readable as after
  any crash of a ``BagWriter`` (complete chunks; ``ros2 bag reindex``).
* ``SIGINT`` (Ctrl-C reaches the whole process group): the child ignores it and finishes
  when the parent closes the bag or ends.

The child is started with :mod:`subprocess`, not :mod:`multiprocessing`, so that daemonic
pool workers (Dask's) may record too; it runs the parent's interpreter with the parent's
``sys.path``. On its standard input, frames of a kind byte and a ``uint64`` payload length
(little-endian): ``T`` a topic (its ``add_topic`` arguments, pickled), ``W`` a batch of
messages (each ``uint16`` topic number in order of registration, ``uint64`` log time [ns],
``uint32`` length, the CDR bytes), ``C`` the end; it answers ``C`` with one line on its
standard output once the bag is closed.
"""

from __future__ import annotations

from collections.abc import Iterable
import os
import pathlib
import pickle
import queue
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any, BinaryIO, IO

from auv_bringup.bag_writer import BagWriter, cdr_bytes, offered_profiles

__all__ = ['BagWriterProcess', 'serve']

#: How long :meth:`BagWriterProcess.close` waits for the child to finish the bag [s].
CLOSE_TIMEOUT = 120.0

#: Batches that may wait for the pipe before :meth:`BagWriterProcess.write` waits too (the
#: child needs about 0.6 s to start: 0.1 s of a run would fill the pipe's 64 KiB).
QUEUED_BATCHES = 256

_FRAME = struct.Struct('<cQ')           # kind, payload length
_MESSAGE = struct.Struct('<HQI')        # topic number, log time [ns], length of the CDR
_CLOSED = b'closed\n'                   # the child's answer to C


class BagWriterProcess:
    """Write a rosbag2 MCAP bag through a :class:`~auv_bringup.bag_writer.BagWriter` in a
    child process.

    Parameters
    ----------
    path : path-like
        Bag directory to create (must not exist).
    batch : int
        Messages sent to the child at a time (>= 1).
    flush_period : float
        Longest wall-clock time a written message waits in the parent [s] (> 0); also the
        child's ``BagWriter`` flush period.
    **writer_options
        ``chunk_size`` and ``compression`` of :class:`~auv_bringup.bag_writer.BagWriter`.
    """

    def __init__(self, path: str | pathlib.Path, batch: int = 512, flush_period: float = 0.2,
                 **writer_options: Any) -> None:
        self.path = pathlib.Path(path)
        if int(batch) != batch or batch < 1:
            raise ValueError(f'batch: expected an integer >= 1, got {batch!r}')
        if not flush_period > 0.0:
            raise ValueError(f'flush_period: expected a time > 0 s, got {flush_period!r}')
        unknown = set(writer_options) - {'chunk_size', 'compression'}
        if unknown:
            raise TypeError(f'BagWriterProcess: unknown writer options {sorted(unknown)}')
        if self.path.exists():          # as BagWriter, before a process is started
            raise FileExistsError(f'bag directory {self.path} exists already')
        self._batch_size = int(batch)
        self._flush_period = float(flush_period)
        self._types: dict[str, str] = {}
        self._numbers: dict[str, int] = {}
        self._pending: list[bytes] = []         # frame header and CDR of each message
        self._last_send = time.monotonic()
        self.message_count = 0
        self.closed = False
        self._errors = tempfile.TemporaryFile()      # noqa: SIM115 (closed in _finish())
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        options = dict(writer_options, flush_period=self._flush_period)
        self._proc = subprocess.Popen(
            [sys.executable, '-m', 'auv_bringup.bag_process', str(self.path), repr(options)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._errors, env=env)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._pipe: IO[bytes] = self._proc.stdin
        self._answer: IO[bytes] = self._proc.stdout
        # The pipe is written by a thread, so that the run does not wait for the child's
        # start or for a slow disk; the writes release the GIL.
        self._queue: queue.Queue[bytes | None] = queue.Queue(QUEUED_BATCHES)
        self._broken = False
        self._sender = threading.Thread(target=self._drain, daemon=True,
                                        name=f'bag writer {self.path.name}')
        self._sender.start()

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self._proc.pid

    def add_topic(self, name: str, msgtype: str, qos: Iterable[Any] = ()) -> None:
        """Register a topic (:meth:`BagWriter.add_topic <auv_bringup.bag_writer.BagWriter.
        add_topic>`; idempotent)."""
        if name in self._types:
            return
        if len(self._numbers) > 0xFFFF:
            raise ValueError(f'bag {self.path}: more than 65536 topics')
        self.flush()                                 # the messages before it, in order
        self._send(b'T', pickle.dumps((name, msgtype, offered_profiles(qos))))
        self._numbers[name] = len(self._numbers)
        self._types[name] = msgtype

    def write_message(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Append a message object (serialized here with ``cdr_bytes``)."""
        self.write(topic, log_time_ns, cdr_bytes(msg, self._msgtype(topic)))

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one serialized message (CDR bytes) received at ``log_time_ns``."""
        if self.closed:
            raise RuntimeError('write on a closed bag')
        number = self._numbers.get(topic)
        if number is None:
            raise self._unknown(topic)
        data = bytes(data)
        self._pending += (_MESSAGE.pack(number, log_time_ns, len(data)), data)
        self.message_count += 1
        if (len(self._pending) >= 2 * self._batch_size
                or time.monotonic() - self._last_send > self._flush_period):
            self.flush()

    def flush(self) -> None:
        """Send the messages written so far to the child."""
        if self._pending and not self.closed:
            batch, self._pending = b''.join(self._pending), []
            self._send(b'W', batch)
        self._last_send = time.monotonic()

    def drain(self) -> None:
        """Wait until every batch sent so far is in the pipe (the messages not yet sent stay:
        :meth:`flush` sends them)."""
        self._queue.join()

    def close(self) -> None:
        """Send what is left, let the child finish the bag and wait for it."""
        if self.closed:
            return
        try:
            self.flush()
            self._send(b'C', b'')
        finally:
            self._stop_sender()
            try:
                self._pipe.close()
            except (BrokenPipeError, ValueError):
                pass                                 # the child has ended: _finish says how
            ready, _, _ = select.select([self._answer], [], [], CLOSE_TIMEOUT)
            if ready:
                self._answer.readline()              # the bag is closed (or the child ended)
            status, message = self._finish()
        if status != 0:
            raise RuntimeError(f'bag {self.path}: its writer process ended with status '
                               f'{status}{message}')

    def _msgtype(self, topic: str) -> str:
        if topic not in self._types:
            raise self._unknown(topic)
        return self._types[topic]

    def _unknown(self, topic: str) -> KeyError:
        return KeyError(f'{topic}: not a topic of bag {self.path} (add_topic first)')

    def _send(self, kind: bytes, payload: bytes) -> None:
        if self._broken:                             # the child has ended
            self._stop_sender()
            status, message = self._finish()
            raise RuntimeError(f'bag {self.path}: its writer process ended with status '
                               f'{status} before the bag was closed; the messages it had '
                               f'are in the bag{message}')
        self._queue.put(_FRAME.pack(kind, len(payload)) + payload)

    def _drain(self) -> None:
        """The sender thread: frames to the pipe until ``None``; after a failed write
        (the child has ended) the frames are dropped and ``_broken`` tells ``_send``."""
        while True:
            frame = self._queue.get()
            try:
                if frame is None:
                    return
                if not self._broken:
                    self._pipe.write(frame)
                    self._pipe.flush()
            except (BrokenPipeError, ValueError):
                self._broken = True
            finally:
                self._queue.task_done()

    def _stop_sender(self) -> None:
        if self._sender.is_alive():
            self._queue.put(None)
            self._sender.join()

    def _finish(self) -> tuple[int, str]:
        """Wait for the child (killed after :data:`CLOSE_TIMEOUT`); its status and the last
        line of its error output (': ...' or '')."""
        self.closed = True
        try:
            status = self._proc.wait(timeout=CLOSE_TIMEOUT)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            status = self._proc.wait()
        self._answer.close()
        if self._errors.closed:
            return status, ''
        self._errors.seek(0)
        lines = self._errors.read().decode(errors='replace').strip().splitlines()
        self._errors.close()
        return status, f': {lines[-1]}' if lines else ''

    def __enter__(self) -> BagWriterProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve(path: str, options: dict[str, Any], source: BinaryIO, answer: BinaryIO) -> int:
    """The child: write the frames arriving on ``source`` to a ``BagWriter``, until ``C`` or
    the end of ``source`` (a frame cut short is dropped whole); returns the message count."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent decides when the bag ends
    writer = BagWriter(path, **options)
    topics: list[str] = []
    unpack = _MESSAGE.unpack_from
    try:
        while True:
            head = source.read(_FRAME.size)
            if len(head) < _FRAME.size:
                break                                # the parent has ended
            kind, size = _FRAME.unpack(head)
            payload = source.read(size)
            if len(payload) < size or kind == b'C':
                break                                # died mid-frame, or the end
            if kind == b'T':
                name, msgtype, qos = pickle.loads(payload)
                writer.add_topic(name, msgtype, qos)
                topics.append(name)
                continue
            pos, view = 0, memoryview(payload)
            while pos < size:
                number, ns, length = unpack(payload, pos)
                pos += _MESSAGE.size
                writer.write(topics[number], ns, view[pos:pos + length])
                pos += length
    finally:
        writer.close()
    try:
        answer.write(_CLOSED)
        answer.flush()
    except OSError:                                  # the parent has gone
        pass
    return writer.message_count


def main() -> None:
    import ast

    path, options = sys.argv[1], ast.literal_eval(sys.argv[2])
    serve(path, options, sys.stdin.buffer, sys.stdout.buffer)


if __name__ == '__main__':
    main()
