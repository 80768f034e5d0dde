"""Conditional anti-windup of the sliding-mode laws (spec 7.5).

:func:`windup_freeze` decides per DOF whether the error integral (and the RBF column) is
frozen; :func:`freeze_kernel` is its compiled scalar rule (numba), which the controllers'
step kernels call.
"""

from __future__ import annotations

from numba import njit
import numpy as np
from numpy.typing import NDArray

__all__ = ['FREEZE_TOL', 'windup_freeze', 'freeze_kernel', 'freeze_array_kernel']

#: Threshold on ``|tau_a - tau_c|`` above which a DOF counts as saturated (spec 7.5) [N, N m].
FREEZE_TOL = 1e-6


@njit(cache=True)
def freeze_kernel(excess: float, e: float) -> bool:
    """Compiled scalar rule of :func:`windup_freeze`."""
    return abs(excess) > FREEZE_TOL and excess * e < 0.0


@njit(cache=True)
def freeze_array_kernel(excess: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.bool_]:
    """:func:`freeze_kernel` over two 1-D arrays of one size."""
    out = np.empty(excess.size, dtype=np.bool_)
    for i in range(excess.size):
        out[i] = freeze_kernel(excess[i], e[i])
    return out


def windup_freeze(excess: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Per-DOF freeze mask of the conditional anti-windup (spec 7.5).

    DOF j is frozen while its applied force differs from the commanded one
    (``|tau_c,j - tau_a,j| > 1e-6``) **and** integrating ``e_j`` would push the command
    further beyond what is applied. In the sliding-mode laws ``tau_c`` decreases when ``eps``
    grows (``eps_dot = e``), and the compensator output moves with ``-rho s``, which has the
    sign of ``-e`` in the reaching phase; so the excess ``tau_c - tau_a`` grows when
    ``(tau_c - tau_a) * e < 0``. The same mask freezes ``eps`` and the RBF column (7.5).

    Parameters
    ----------
    excess : ndarray, shape (5,)
        ``tau_c - tau_a``: commanded minus applied generalised force [N, N m].
    e : ndarray, shape (5,)
        Velocity error ``nu - v_d`` [m/s, rad/s].

    Returns
    -------
    ndarray of bool, shape (5,)
    """
    excess = np.ascontiguousarray(excess, dtype=float)
    e = np.ascontiguousarray(e, dtype=float)
    e = np.ascontiguousarray(np.broadcast_to(e, excess.shape))
    return freeze_array_kernel(excess.ravel(), e.ravel()).reshape(excess.shape)
