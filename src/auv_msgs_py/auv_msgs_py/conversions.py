"""numpy <-> message conversions of the graph, with validation.

Every ``*_from_msg`` function raises :class:`MessageError` with a message that names the
problem (NaN, wrong length, unknown names, wrong frame); the nodes catch it, log it
throttled and keep their last valid input. Stamps are integer nanoseconds.
"""

from __future__ import annotations

import array
from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from numpy.typing import ArrayLike, NDArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from auv_msgs_py.contract import BODY_FRAME, THRUSTER_NAMES, WORLD_FRAME
from auv_msgs_py.geometry import euler_to_quaternion, level_twist, quaternion_to_euler
from auv_msgs_py.navigation import MAX_ROLL  # noqa: F401 (default bound of max_roll, re-exported)
from auv_msgs_py.validation import as_vector, check_bound

__all__ = [
    'MessageError', 'stamp_to_ns', 'ns_to_stamp', 'clock_msg', 'Navigation',
    'odometry_to_msg', 'odometry_from_msg', 'navigation_from_msg', 'navigation_from_values',
    'odometry_values', 'odometry_roundtrip', 'OdometryValues', 'twist_to_msg',
    'twist_from_msg',
    'wrench_to_msg', 'wrench_from_msg', 'thrust_to_msg', 'thrust_from_msg',
    'status_to_msg', 'status_from_msg', 'current_to_msg', 'current_from_msg',
    'path_to_msg', 'path_from_msg',
]

#: Plausibility bounds: values beyond them are not a state or a command of this vehicle
#: (top speed 2.6 m/s, thrusters 135 N) but a fault, and are rejected.
MAX_POSITION = 1e5        # [m]
MAX_SPEED = 20.0          # [m/s]
MAX_RATE = 10.0           # [rad/s]
MAX_FORCE = 1e4           # [N] and [N m]


class MessageError(ValueError):
    """A message cannot be used: the text says which field and why."""


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def clock_msg(ns: int) -> Clock:
    """``rosgraph_msgs/Clock`` at ``ns``."""
    return Clock(clock=ns_to_stamp(ns))


def _finite(name: str, values: ArrayLike, n: int) -> NDArray[np.float64]:
    return as_vector(name, values, n, error=MessageError)


def _bounded(name: str, values: NDArray[np.float64], limit: float, unit: str
             ) -> NDArray[np.float64]:
    """The plausibility bound ``|value| <= limit`` of a decoded field."""
    return check_bound(name, values, limit, unit=unit, error=MessageError)


def _finite_values(name: str, values: Sequence[float], n: int) -> list[float]:
    """:func:`_finite` for a few scalars (message fields), without numpy's per-call cost;
    a bad field is reported by :func:`_finite` (the one message form)."""
    vals = list(map(float, values))
    if len(vals) != n or not all(map(math.isfinite, vals)):
        _finite(name, vals, n)          # raises, naming the shape or the first bad index
    return vals


def _bounded_values(name: str, values: Sequence[float], limit: float, unit: str) -> None:
    """:func:`_bounded` for a few finite scalars (the message form of :func:`_bounded`)."""
    if values and max(map(abs, values)) > limit:
        _bounded(name, np.asarray(values, dtype=float), limit, unit)     # raises


def _check_frame(name: str, got: str, expected: str) -> None:
    if got != expected:
        raise MessageError(f'{name}: frame_id {got!r}, expected {expected!r}')


# -- odometry ---------------------------------------------------------------------------------
def odometry_to_msg(ns: int, eta: ArrayLike, nu: ArrayLike, frame_id: str = WORLD_FRAME,
                    child_frame_id: str = BODY_FRAME) -> Odometry:
    """5-DOF state -> ``nav_msgs/Odometry``.

    Parameters
    ----------
    ns : int
        Stamp [ns].
    eta : array_like, shape (5,)
        ``[x, y, z, theta, psi]`` in ``odom_ned`` [m, rad] (psi may be unwrapped; the
        quaternion wraps it).
    nu : array_like, shape (5,)
        ``[u, v, w, q, r]`` in ``base_link_frd`` [m/s, rad/s]; roll rate p = 0.
    """
    position, quaternion, twist = odometry_values(eta, nu)
    msg = Odometry()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pos = msg.pose.pose.position
    pos.x, pos.y, pos.z = position
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = twist[:3]
    t.angular.x, t.angular.y, t.angular.z = twist[3:]
    return msg


#: Position, quaternion ``(x, y, z, w)`` and 6-DOF twist ``[u, v, w, p, q, r]`` of an
#: odometry message, as Python floats (what the message fields hold).
OdometryValues = tuple[tuple[float, float, float], tuple[float, float, float, float],
                       tuple[float, float, float, float, float, float]]


def odometry_values(eta: ArrayLike, nu: ArrayLike) -> OdometryValues:
    """The numbers :func:`odometry_to_msg` puts into a message (the one formula of both the
    graph's messages and :func:`odometry_roundtrip`): position, the quaternion of
    ``(theta, psi)`` with roll 0, and the twist with roll rate 0."""
    e = np.asarray(eta, dtype=float).tolist()
    n = np.asarray(nu, dtype=float).tolist()
    return ((e[0], e[1], e[2]), euler_to_quaternion(e[3], e[4]),
            (n[0], n[1], n[2], 0.0, n[3], n[4]))


def odometry_roundtrip(ns: int, eta: ArrayLike, nu: ArrayLike,
                       max_roll: float = MAX_ROLL) -> Navigation:
    """What a node reads from the odometry message of ``(eta, nu)`` at ``ns``, without
    building the message: :func:`odometry_values` then :func:`navigation_from_values`, the
    same two steps as ``navigation_from_msg(odometry_to_msg(ns, eta, nu))``, bit for bit
    (the quaternion rounding included). Used by the in-process runner.

    Raises
    ------
    MessageError
        As :func:`navigation_from_msg`.
    """
    return navigation_from_values(ns, *odometry_values(eta, nu), max_roll=max_roll)


@dataclass(frozen=True)
class Navigation:
    """One odometry sample projected onto the 5-DOF model.

    Attributes
    ----------
    ns : int
        Stamp [ns].
    eta : ndarray, shape (5,)
        ``[x, y, z, theta, psi]`` [m, rad]: position in the world frame and the zyx Euler
        pitch and yaw (psi wrapped to [-pi, pi]).
    nu : ndarray, shape (5,)
        ``[u, v, w, q, r]`` [m/s, rad/s] in the level frame (the body frame with its roll
        undone, :func:`auv_msgs_py.geometry.level_twist`).
    roll, roll_rate : float
        What the projection dropped: zyx roll ``phi`` [rad] and body roll rate ``p`` [rad/s].
    """

    ns: int
    eta: NDArray[np.float64]
    nu: NDArray[np.float64]
    roll: float
    roll_rate: float


def navigation_from_msg(msg: Odometry, frame_id: str = WORLD_FRAME,
                        child_frame_id: str = BODY_FRAME,
                        max_roll: float = MAX_ROLL) -> Navigation:
    """``nav_msgs/Odometry`` of a vehicle that may roll -> :class:`Navigation`.

    The quaternion's zyx Euler angles ``(phi, theta, psi)`` are extracted with the roll
    present; ``theta``, ``psi`` are the model's attitude. The twist (body frame, roll rate
    ``p`` included) is rotated into the level frame, so the 5-DOF kinematics reproduce the
    vehicle's NED velocity and pitch and yaw rates exactly; ``phi`` and ``p`` are dropped
    (docs/DESIGN.md, "Navigation input": what that leaves out of the dynamics).

    Raises
    ------
    MessageError
        Wrong frames, NaN/Inf, implausible values, an invalid quaternion, or
        ``|roll| > max_roll``.
    """
    _check_frame('odometry header', msg.header.frame_id, frame_id)
    _check_frame('odometry child', msg.child_frame_id, child_frame_id)
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return navigation_from_values(stamp_to_ns(msg.header.stamp), (p.x, p.y, p.z),
                                  (q.x, q.y, q.z, q.w),
                                  (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z), max_roll)


def navigation_from_values(ns: int, position: Sequence[float], quaternion: Sequence[float],
                           twist: Sequence[float], max_roll: float = MAX_ROLL) -> Navigation:
    """The checks and the projection of :func:`navigation_from_msg` on the field values of
    an odometry message (frames already checked): ``position (3,)`` [m], ``quaternion
    (x, y, z, w)``, body ``twist [u, v, w, p, q, r]`` [m/s, rad/s].

    Raises
    ------
    MessageError
        NaN/Inf, implausible values, an invalid quaternion or ``|roll| > max_roll``.
    """
    pos = _finite_values('odometry position', position, 3)
    _bounded_values('odometry position', pos, MAX_POSITION, 'm')
    quat = _finite_values('odometry orientation', quaternion, 4)
    try:
        phi, theta, psi = quaternion_to_euler(*quat)
    except ValueError as exc:
        raise MessageError(f'odometry orientation: {exc}') from None
    if abs(phi) > max_roll:
        raise MessageError(f'odometry orientation: roll {phi:.4f} rad beyond the '
                           f'{max_roll:g} rad bound of the 5-DOF model (max_roll)')
    nu6 = _finite_values('odometry twist', twist, 6)
    _bounded_values('odometry twist linear', nu6[:3], MAX_SPEED, 'm/s')
    _bounded_values('odometry twist angular', nu6[3:], MAX_RATE, 'rad/s')
    nu = np.array(level_twist(phi, nu6))
    eta = np.array([pos[0], pos[1], pos[2], theta, psi])
    return Navigation(ns, eta, nu, float(phi), nu6[3])


def odometry_from_msg(msg: Odometry, frame_id: str = WORLD_FRAME,
                      child_frame_id: str = BODY_FRAME, max_roll: float = MAX_ROLL
                      ) -> tuple[int, NDArray[np.float64], NDArray[np.float64]]:
    """``nav_msgs/Odometry`` -> ``(ns, eta (5,), nu (5,))``; psi wrapped to [-pi, pi].

    :func:`navigation_from_msg` without the dropped roll.

    Raises
    ------
    MessageError
        Wrong frames, NaN/Inf, an invalid quaternion or a roll beyond ``max_roll``.
    """
    nav = navigation_from_msg(msg, frame_id, child_frame_id, max_roll)
    return nav.ns, nav.eta, nav.nu


# -- timed paths ------------------------------------------------------------------------------
def path_to_msg(stamps_ns: Sequence[int], poses: ArrayLike,
                frame_id: str = WORLD_FRAME) -> Path:
    """Timed 5-DOF poses -> ``nav_msgs/Path``: pose ``k`` stamped ``stamps_ns[k]`` with
    position and the quaternion of ``(theta, psi)`` (roll 0)."""
    msg = Path()
    msg.header.frame_id = frame_id
    for ns, eta in zip(stamps_ns, np.asarray(poses, dtype=float), strict=True):
        pose = PoseStamped()
        pose.header.stamp = ns_to_stamp(ns)
        pose.header.frame_id = frame_id
        p, q = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z = float(eta[0]), float(eta[1]), float(eta[2])
        q.x, q.y, q.z, q.w = euler_to_quaternion(float(eta[3]), float(eta[4]))
        msg.poses.append(pose)
    return msg


def path_from_msg(msg: Path, frame_id: str = WORLD_FRAME, max_roll: float = MAX_ROLL
                  ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``nav_msgs/Path`` -> ``(stamps_ns (K,), poses (K, 5))``.

    Each pose's stamp is its time (how it is read, relative or absolute, is the receiver's
    convention); the attitude is the zyx pitch and yaw of its quaternion (wrapped yaw).

    Raises
    ------
    MessageError
        Wrong frame (the path's header, or a pose's when it is not empty), no poses, NaN/Inf,
        implausible positions, invalid quaternions, roll beyond ``max_roll``; the message
        names the pose.
    """
    _check_frame('path', msg.header.frame_id, frame_id)
    if not msg.poses:
        raise MessageError('path: no poses')
    stamps = np.empty(len(msg.poses), dtype=np.int64)
    poses = np.empty((len(msg.poses), 5))
    for k, pose in enumerate(msg.poses):
        where = f'path pose {k}'
        if pose.header.frame_id not in ('', frame_id):
            _check_frame(where, pose.header.frame_id, frame_id)
        p, q = pose.pose.position, pose.pose.orientation
        pos = _bounded(where, _finite(f'{where} position', (p.x, p.y, p.z), 3),
                       MAX_POSITION, 'm')
        try:
            phi, theta, psi = quaternion_to_euler(*_finite(f'{where} orientation',
                                                           (q.x, q.y, q.z, q.w), 4))
        except ValueError as exc:
            raise MessageError(f'{where} orientation: {exc}') from None
        if abs(phi) > max_roll:
            raise MessageError(f'{where} orientation: roll {phi:.4f} rad beyond the '
                               f'{max_roll:g} rad bound')
        stamps[k] = stamp_to_ns(pose.header.stamp)
        poses[k] = (pos[0], pos[1], pos[2], theta, psi)
    return stamps, poses


# -- 5-DOF twist and wrench -------------------------------------------------------------------
def _set_twist5(twist: Any, nu: NDArray[np.float64]) -> None:
    twist.linear.x, twist.linear.y, twist.linear.z = float(nu[0]), float(nu[1]), float(nu[2])
    twist.angular.x, twist.angular.y, twist.angular.z = 0.0, float(nu[3]), float(nu[4])


def _get_twist6(name: str, twist: Any) -> NDArray[np.float64]:
    vals = _finite(name, (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x,
                          twist.angular.y, twist.angular.z), 6)
    _bounded(f'{name} linear', vals[:3], MAX_SPEED, 'm/s')
    _bounded(f'{name} angular', vals[3:], MAX_RATE, 'rad/s')
    return vals


def _get_twist5(name: str, twist: Any) -> NDArray[np.float64]:
    return _get_twist6(name, twist)[[0, 1, 2, 4, 5]]


def twist_to_msg(ns: int, nu: ArrayLike, frame_id: str = BODY_FRAME) -> TwistStamped:
    """Body velocity ``[u, v, w, q, r]`` [m/s, rad/s] -> ``TwistStamped`` (roll rate 0)."""
    msg = TwistStamped()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    _set_twist5(msg.twist, np.asarray(nu, dtype=float))
    return msg


def twist_from_msg(msg: TwistStamped,
                   frame_id: str = BODY_FRAME) -> tuple[int, NDArray[np.float64]]:
    """``TwistStamped`` -> ``(ns, nu (5,))``; the roll rate is ignored."""
    _check_frame('twist', msg.header.frame_id, frame_id)
    return stamp_to_ns(msg.header.stamp), _get_twist5('twist', msg.twist)


def current_to_msg(ns: int, current_ned: ArrayLike) -> TwistStamped:
    """NED current [m/s] -> ``TwistStamped`` in ``odom_ned`` (angular part zero)."""
    c = np.asarray(current_ned, dtype=float)
    return twist_to_msg(ns, [c[0], c[1], c[2], 0.0, 0.0], frame_id=WORLD_FRAME)


def current_from_msg(msg: TwistStamped) -> tuple[int, NDArray[np.float64]]:
    """``TwistStamped`` in ``odom_ned`` -> ``(ns, current_ned (3,))``."""
    ns, v = twist_from_msg(msg, frame_id=WORLD_FRAME)
    return ns, v[:3]


def wrench_to_msg(ns: int, tau: ArrayLike, frame_id: str = BODY_FRAME) -> WrenchStamped:
    """``tau = [X, Y, Z, M, N]`` [N, N m] -> ``WrenchStamped`` (roll moment 0)."""
    tau = np.asarray(tau, dtype=float)
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = float(tau[0]), float(tau[1]), float(tau[2])
    t.x, t.y, t.z = 0.0, float(tau[3]), float(tau[4])
    return msg


def wrench_from_msg(msg: WrenchStamped,
                    frame_id: str = BODY_FRAME) -> tuple[int, NDArray[np.float64]]:
    """``WrenchStamped`` -> ``(ns, tau (5,))``; the roll moment is ignored."""
    _check_frame('wrench', msg.header.frame_id, frame_id)
    f, t = msg.wrench.force, msg.wrench.torque
    vals = _bounded('wrench', _finite('wrench', (f.x, f.y, f.z, t.x, t.y, t.z), 6),
                    MAX_FORCE, 'N (N m)')
    return stamp_to_ns(msg.header.stamp), vals[[0, 1, 2, 4, 5]]


# -- thrusters --------------------------------------------------------------------------------
def thrust_to_msg(ns: int, thrust: ArrayLike,
                  names: Sequence[str] = THRUSTER_NAMES) -> JointState:
    """Thrust per thruster [N] -> ``JointState`` (``name`` + ``effort``)."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = BODY_FRAME
    msg.name = list(names)
    msg.effort = [float(x) for x in np.asarray(thrust, dtype=float)]
    return msg


def thrust_from_msg(msg: JointState, names: Sequence[str] = THRUSTER_NAMES
                    ) -> tuple[int, NDArray[np.float64]]:
    """``JointState`` -> ``(ns, thrust (n,))`` in the order of ``names``.

    The message may list the thrusters in any order, but exactly the expected set.
    """
    got = list(msg.name)
    if len(got) != len(msg.effort):
        raise MessageError(f'thrust setpoint: {len(got)} names but {len(msg.effort)} efforts')
    unknown = sorted(set(got) - set(names))
    missing = sorted(set(names) - set(got))
    if unknown or missing or len(got) != len(names):
        raise MessageError(f'thrust setpoint: unknown thrusters {unknown}, missing {missing} '
                           f'(expected {list(names)})')
    effort = _bounded('thrust setpoint effort',
                      _finite('thrust setpoint effort', msg.effort, len(names)), MAX_FORCE, 'N')
    index = {n: i for i, n in enumerate(got)}
    return stamp_to_ns(msg.header.stamp), np.array([effort[index[n]] for n in names])


# -- labelled status vectors ------------------------------------------------------------------
def status_to_msg(fields: dict[str, float | ArrayLike]) -> Float64MultiArray:
    """Labelled numeric status -> ``Float64MultiArray``.

    Each entry becomes one ``layout.dim`` (``label`` = field name, ``size`` = number of
    values); the values are concatenated in ``data``. Vector fields keep their length.
    A node publishes the same fields at every step, so the layout is built once per set of
    (name, size) pairs and shared by the messages that have it: treat ``msg.layout`` as
    read-only.
    """
    data = array.array('d')
    sizes = []
    for value in fields.values():
        if isinstance(value, (float, int)):        # numpy's float64 and bool included
            data.append(value)
            sizes.append(1)
        else:
            arr = np.asarray(value, dtype=float).ravel()
            data.frombytes(arr.tobytes())
            sizes.append(arr.size)
    key = tuple(zip(fields, sizes, strict=True))
    layout = _STATUS_LAYOUTS.get(key)
    if layout is None:
        if len(_STATUS_LAYOUTS) >= 64:          # a few shapes per node; bounded anyway
            _STATUS_LAYOUTS.clear()
        layout = _STATUS_LAYOUTS[key] = MultiArrayLayout(dim=[
            MultiArrayDimension(label=name, size=size, stride=size) for name, size in key])
    return Float64MultiArray(layout=layout, data=data)


_STATUS_LAYOUTS: dict[tuple[tuple[str, int], ...], MultiArrayLayout] = {}


def status_from_msg(msg: Float64MultiArray) -> dict[str, NDArray[np.float64]]:
    """Inverse of :func:`status_to_msg` (NaN allowed: statuses report missing values)."""
    out: dict[str, NDArray[np.float64]] = {}
    data = np.asarray(msg.data, dtype=float)
    offset = 0
    for dim in msg.layout.dim:
        if offset + dim.size > data.size:
            raise MessageError(f'status: field {dim.label!r} runs past the end of data')
        out[dim.label] = data[offset:offset + dim.size].copy()
        offset += dim.size
    return out
