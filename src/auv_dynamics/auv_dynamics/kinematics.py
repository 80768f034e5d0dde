"""5-DOF kinematics of the AUV (MODEL_SPEC section 1, paper eq. 1-2).

Conventions
-----------
* World frame {n}: NED (x north, y east, z down) [m].
* Body frame {b}: FRD (x forward, y starboard, z down), origin at the CG.
* ``eta = [x, y, z, theta, psi]`` [m, m, m, rad, rad]; roll is removed (phi = 0).
* ``nu = [u, v, w, q, r]`` [m/s, m/s, m/s, rad/s, rad/s], body frame.

``eta_dot = J(eta) nu`` with ``J = blockdiag(R(theta, psi), 1, 1/cos(theta))``.
J is singular at ``theta = +-pi/2`` (Euler-angle gimbal lock); callers guard pitch.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['rotation', 'jacobian', 'jacobian_inverse', 'ssa', 'THETA_ABORT']

#: Pitch beyond which a simulation is considered lost [rad] (85 deg, MODEL_SPEC 1.2).
THETA_ABORT = np.deg2rad(85.0)


def rotation(theta: float, psi: float) -> NDArray[np.float64]:
    """Rotation matrix body -> NED with roll = 0, ``R = Rz(psi) Ry(theta)``.

    Parameters
    ----------
    theta, psi : float
        Pitch and yaw [rad].

    Returns
    -------
    ndarray, shape (3, 3)
    """
    cth, sth = np.cos(theta), np.sin(theta)
    cps, sps = np.cos(psi), np.sin(psi)
    return np.array([
        [cps * cth, -sps, cps * sth],
        [sps * cth, cps, sps * sth],
        [-sth, 0.0, cth],
    ])


def jacobian(eta: ArrayLike) -> NDArray[np.float64]:
    """Kinematic matrix ``J(eta)`` of eq. 2 with the lost minus signs restored.

    Parameters
    ----------
    eta : array_like, shape (5,)
        ``[x, y, z, theta, psi]`` [m, m, m, rad, rad].

    Returns
    -------
    ndarray, shape (5, 5)
        ``eta_dot = J(eta) @ nu``.
    """
    eta = np.asarray(eta, dtype=float)
    theta, psi = eta[3], eta[4]
    out = np.zeros((5, 5))
    out[:3, :3] = rotation(theta, psi)
    out[3, 3] = 1.0
    out[4, 4] = 1.0 / np.cos(theta)
    return out


def jacobian_inverse(eta: ArrayLike) -> NDArray[np.float64]:
    """Exact inverse ``J^-1 = blockdiag(R^T, 1, cos(theta))`` (MODEL_SPEC 1.2).

    Parameters
    ----------
    eta : array_like, shape (5,)

    Returns
    -------
    ndarray, shape (5, 5)
    """
    eta = np.asarray(eta, dtype=float)
    theta, psi = eta[3], eta[4]
    out = np.zeros((5, 5))
    out[:3, :3] = rotation(theta, psi).T
    out[3, 3] = 1.0
    out[4, 4] = np.cos(theta)
    return out


def ssa(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Smallest signed angle: map ``angle`` [rad] into ``[-pi, pi)``."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
