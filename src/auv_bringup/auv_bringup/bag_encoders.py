"""Canonical CDR of the in-process runner's messages, encoded from their numbers.

The in-process runner records about eleven messages per 10 ms step. Building each as an rclpy
message, copying it into a ``rosbags`` message (:func:`auv_bringup.bag_writer.cdr_bytes`) and
serializing that costs about 90 us a message, seven times the run itself. The encoders here
write the same bytes with one precompiled :class:`struct.Struct` per message layout: the
constant parts (frame ids, thruster names, status labels) are laid out once, the numbers
packed at every call.

Each encoder has the signature of one builder of :mod:`auv_msgs_py.conversions` (keyed by it
in :data:`ENCODERS`, as :data:`auv_bringup.run_trace.ROWS` keys its rows) and returns
``cdr_bytes(builder(*args), msgtype)``, byte for byte: tests/test_bag_encoders.py requires it
for every builder on random numbers and on frame ids of every length modulo 8 (the
alignment), and requires the bag of an in-process run to hold exactly the bytes the message
path gives. The numbers are those the builder puts into the message (Python floats of the
same float64 values); a builder that changes without its encoder fails there.

CDR as ``rosbags`` (and ROS 2's Fast CDR) writes it: little-endian encapsulation header
``00 01 00 00``, then each field at an offset (counted from the end of that header) aligned
to its size, padding bytes zero, strings as ``uint32`` length with the NUL, sequences as
``uint32`` count then the elements.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import struct
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import BODY_FRAME, THRUSTER_NAMES, WORLD_FRAME

__all__ = ['ENCODERS', 'encode_clock', 'encode_odometry', 'encode_twist', 'encode_current',
           'encode_wrench', 'encode_thrust', 'encode_status']

#: Encapsulation header of little-endian plain CDR (``CDR_LE``).
_CDR_LE = b'\x00\x01\x00\x00'

_NS = 1_000_000_000


class _Layout:
    """A CDR message layout as a :mod:`struct` format, built field by field.

    The compiled struct's first argument is the encapsulation header, then one per field in
    order (a string field takes its length and its bytes); the builder of each layout below
    collects its constant arguments as it goes.
    """

    def __init__(self) -> None:
        self._fmt: list[str] = []
        self._pos = 0                    # offset after the encapsulation header

    def _align(self, size: int) -> None:
        pad = -self._pos % size
        if pad:
            self._fmt.append(f'{pad}x')
            self._pos += pad

    def scalar(self, code: str, count: int = 1) -> _Layout:
        """``count`` values of ``struct`` code ``code`` (``i``, ``I``, ``d``), aligned."""
        size = struct.calcsize(f'<{code}')
        self._align(size)
        self._fmt.append(f'{count}{code}')
        self._pos += size * count
        return self

    def zeros(self, count: int) -> _Layout:
        """``count`` float64 zeros (pad bytes: the zero double is eight zero bytes)."""
        self._align(8)
        self._fmt.append(f'{8 * count}x')
        self._pos += 8 * count
        return self

    def string(self, text: str) -> bytes:
        """A string field; returns the bytes (with the NUL) to pass after its length."""
        data = text.encode() + b'\x00'
        self.scalar('I')
        self._fmt.append(f'{len(data)}s')
        self._pos += len(data)
        return data

    def compile(self) -> struct.Struct:
        """The struct of the message, encapsulation header first."""
        return struct.Struct('<4s' + ''.join(self._fmt))


def _header(layout: _Layout, frame_id: str) -> tuple[Any, ...]:
    """``std_msgs/Header``: stamp (``int32 sec``, ``uint32 nanosec``) then the frame id; the
    constants after the stamp."""
    layout.scalar('i').scalar('I')
    data = layout.string(frame_id)
    return (len(data), data)


_CLOCK = struct.Struct('<4siI')


def encode_clock(ns: int) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.clock_msg`."""
    sec, nsec = divmod(int(ns), _NS)
    return _CLOCK.pack(_CDR_LE, sec, nsec)


_CACHE: dict[tuple[Any, ...], tuple[struct.Struct, tuple[Any, ...]]] = {}


def _odometry_layout(frame_id: str, child_frame_id: str
                     ) -> tuple[struct.Struct, tuple[Any, ...]]:
    key = ('odometry', frame_id, child_frame_id)
    if key not in _CACHE:
        lay = _Layout()
        head = _header(lay, frame_id)
        child = lay.string(child_frame_id)
        lay.scalar('d', 7).zeros(36).scalar('d', 6).zeros(36)
        _CACHE[key] = (lay.compile(),
                       (*head, len(child), child))
    return _CACHE[key]


def encode_odometry(ns: int, eta: ArrayLike, nu: ArrayLike, frame_id: str = WORLD_FRAME,
                    child_frame_id: str = BODY_FRAME) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.odometry_to_msg` (covariances zero)."""
    st, consts = _odometry_layout(frame_id, child_frame_id)
    position, quaternion, twist = cv.odometry_values(eta, nu)
    sec, nsec = divmod(int(ns), _NS)
    return st.pack(_CDR_LE, sec, nsec, *consts, *position, *quaternion, *twist)


def _stamped6(ns: int, frame_id: str, values: tuple[float, ...]) -> bytes:
    """``TwistStamped`` / ``WrenchStamped`` (the same layout): header, then six float64."""
    key = ('stamped6', frame_id)
    if key not in _CACHE:
        lay = _Layout()
        head = _header(lay, frame_id)
        lay.scalar('d', 6)
        _CACHE[key] = (lay.compile(), head)
    st, consts = _CACHE[key]
    sec, nsec = divmod(int(ns), _NS)
    return st.pack(_CDR_LE, sec, nsec, *consts, *values)


def encode_twist(ns: int, nu: ArrayLike, frame_id: str = BODY_FRAME) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.twist_to_msg` (roll rate 0)."""
    u, v, w, q, r = np.asarray(nu, dtype=float).tolist()
    return _stamped6(ns, frame_id, (u, v, w, 0.0, q, r))


def encode_current(ns: int, current_ned: ArrayLike) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.current_to_msg` (angular part zero)."""
    x, y, z = np.asarray(current_ned, dtype=float).tolist()
    return _stamped6(ns, WORLD_FRAME, (x, y, z, 0.0, 0.0, 0.0))


def encode_wrench(ns: int, tau: ArrayLike, frame_id: str = BODY_FRAME) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.wrench_to_msg` (roll moment 0)."""
    x, y, z, m, n = np.asarray(tau, dtype=float).tolist()
    return _stamped6(ns, frame_id, (x, y, z, 0.0, m, n))


def _thrust_layout(names: tuple[str, ...], size: int) -> tuple[struct.Struct, tuple[Any, ...]]:
    """``JointState``: header, ``name`` (strings), empty ``position`` and ``velocity``, then
    ``effort`` of ``size`` float64."""
    key = ('thrust', names, size)
    if key not in _CACHE:
        lay = _Layout()
        consts: list[Any] = list(_header(lay, BODY_FRAME))
        lay.scalar('I')
        consts.append(len(names))
        for name in names:
            data = lay.string(name)
            consts += [len(data), data]
        lay.scalar('I').scalar('I').scalar('I')       # position, velocity empty; effort count
        consts += [0, 0, size]
        if size:
            lay.scalar('d', size)
        _CACHE[key] = (lay.compile(), tuple(consts))
    return _CACHE[key]


def encode_thrust(ns: int, thrust: ArrayLike, names: Sequence[str] = THRUSTER_NAMES) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.thrust_to_msg`."""
    effort = np.asarray(thrust, dtype=float).ravel().tolist()
    st, consts = _thrust_layout(tuple(names), len(effort))
    sec, nsec = divmod(int(ns), _NS)
    return st.pack(_CDR_LE, sec, nsec, *consts, *effort)


def _status_layout(key: tuple[tuple[str, int], ...]) -> tuple[struct.Struct, tuple[Any, ...]]:
    """``Float64MultiArray``: one ``layout.dim`` per field (label, size, stride = size),
    ``data_offset`` 0, then the concatenated values."""
    if key not in _CACHE:
        lay = _Layout()
        lay.scalar('I')
        consts: list[Any] = [len(key)]
        total = 0
        for label, size in key:
            data = lay.string(label)
            lay.scalar('I', 2)
            consts += [len(data), data, size, size]
            total += size
        lay.scalar('I').scalar('I')                    # data_offset, data count
        consts += [0, total]
        if total:
            lay.scalar('d', total)
        _CACHE[key] = (lay.compile(),
                       (_CDR_LE, *consts))
    return _CACHE[key]


def encode_status(fields: Mapping[str, Any]) -> bytes:
    """CDR of :func:`auv_msgs_py.conversions.status_to_msg`."""
    key = []
    data: list[float] = []
    for name, value in fields.items():
        if type(value) is float:                     # the common case, without numpy
            key.append((name, 1))
            data.append(value)
        else:
            # a vector's own values (struct converts bools and integers as float() does)
            vals = (value.tolist() if type(value) is np.ndarray and value.ndim == 1
                    else np.asarray(value, dtype=float).reshape(-1).tolist())
            key.append((name, len(vals)))
            data += vals
    st, consts = _status_layout(tuple(key))
    return st.pack(*consts, *data)


#: The encoder of each message builder the in-process runner records with.
ENCODERS: dict[Callable[..., Any], Callable[..., bytes]] = {
    cv.clock_msg: encode_clock, cv.odometry_to_msg: encode_odometry,
    cv.twist_to_msg: encode_twist, cv.current_to_msg: encode_current,
    cv.wrench_to_msg: encode_wrench, cv.thrust_to_msg: encode_thrust,
    cv.status_to_msg: encode_status,
}
