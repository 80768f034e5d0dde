"""Conditional anti-windup of the sliding-mode laws (spec 7.5).

:func:`windup_freeze` decides per DOF whether the error integral (and the RBF column) is
frozen; :func:`windup_integral` is the conditional integration itself, the one
implementation of both sliding-mode controllers: ``eps`` held where frozen, else advanced by
explicit Euler ``eps + dt e``, then clamped to ``+-eps_max``. Their compiled scalar rules
(:func:`freeze_kernel`, :func:`integral_kernel`, numba) are what the NTSMC's step kernel
calls; the SMC calls the array form.
"""

from __future__ import annotations

from numba import njit
import numpy as np
from numpy.typing import NDArray

__all__ = ['FREEZE_TOL', 'windup_freeze', 'windup_integral', 'freeze_kernel',
           'freeze_array_kernel', 'integral_kernel', 'integral_array_kernel']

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


@njit(cache=True)
def integral_kernel(eps: float, e: float, dt: float, eps_max: float, excess: float,
                    check_applied: bool, applied_excess: float) -> tuple[bool, float]:
    """One DOF of :func:`windup_integral`: ``(frozen, eps_next)``."""
    frozen = freeze_kernel(excess, e)
    if check_applied:
        frozen = frozen | freeze_kernel(applied_excess, e)
    grown = eps if frozen else eps + dt * e
    return frozen, min(max(grown, -eps_max), eps_max)


@njit(cache=True)
def integral_array_kernel(eps: NDArray[np.float64], e: NDArray[np.float64], dt: float,
                          eps_max: NDArray[np.float64], excess: NDArray[np.float64],
                          check_applied: bool, applied_excess: NDArray[np.float64]
                          ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """:func:`integral_kernel` over 1-D arrays of one size."""
    freeze, out = np.empty(eps.size, dtype=np.bool_), np.empty(eps.size)
    for j in range(eps.size):
        freeze[j], out[j] = integral_kernel(eps[j], e[j], dt, eps_max[j], excess[j],
                                            check_applied, applied_excess[j])
    return freeze, out


def windup_integral(eps: NDArray[np.float64], e: NDArray[np.float64], dt: float,
                    eps_max: NDArray[np.float64], excess: NDArray[np.float64],
                    applied_excess: NDArray[np.float64] | None = None
                    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Conditional integration of the velocity error with clamp (spec 7.5).

    Parameters
    ----------
    eps : ndarray, shape (5,)
        Error integral now [m, rad].
    e : ndarray, shape (5,)
        Velocity error ``nu - v_d`` [m/s, rad/s].
    dt : float
        Step [s].
    eps_max : ndarray, shape (5,)
        Clamp ``|eps| <= eps_max`` [m, rad].
    excess : ndarray, shape (5,)
        ``tau_c - tau``: the control law's output beyond the force box [N, N m].
    applied_excess : ndarray, shape (5,), optional
        The previous command minus what the allocator achieved for it [N, N m]; a DOF is also
        frozen by this excess (:func:`windup_freeze` on it).

    Returns
    -------
    freeze : ndarray of bool, shape (5,)
        The DOFs held (the same mask freezes the RBF columns).
    eps_next : ndarray, shape (5,)
        ``eps`` where frozen, else ``eps + dt e``; clamped to ``+-eps_max``.
    """
    check = applied_excess is not None
    return integral_array_kernel(
        np.ascontiguousarray(eps, dtype=float), np.ascontiguousarray(e, dtype=float),
        float(dt), np.ascontiguousarray(eps_max, dtype=float),
        np.ascontiguousarray(excess, dtype=float), check,
        np.ascontiguousarray(applied_excess if check else excess, dtype=float))
