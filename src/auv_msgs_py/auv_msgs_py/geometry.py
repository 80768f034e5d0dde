"""Pure-numpy attitude conversions used at the message interface (no ROS import).

The 5-DOF libraries use Euler angles ``(theta, psi)`` with roll = 0 (zyx convention,
``R = Rz(psi) Ry(theta)``); messages use unit quaternions ``(x, y, z, w)``.
"""

from __future__ import annotations

import math

__all__ = ['euler_to_quaternion', 'quaternion_to_euler', 'time_to_ns', 'ns_to_time']


def euler_to_quaternion(theta: float, psi: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of roll 0, pitch ``theta``, yaw ``psi`` [rad]."""
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (-sp * st, cp * st, sp * ct, cp * ct)


def quaternion_to_euler(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """zyx Euler angles ``(phi, theta, psi)`` [rad] of a quaternion (normalised first).

    Raises
    ------
    ValueError
        The quaternion is not finite or has (near) zero norm.
    """
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f'quaternion ({x}, {y}, {z}, {w}) is not a valid rotation')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    theta = math.asin(s)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def time_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (rounded), the exact key used for lockstep stamps."""
    return int(round(t * 1e9))


def ns_to_time(ns: int) -> float:
    """Integer nanoseconds -> seconds."""
    return ns * 1e-9
