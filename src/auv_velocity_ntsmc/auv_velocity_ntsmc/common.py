"""Pieces shared by the velocity controllers (MODEL_SPEC sections 4.4, 5.9, 7.2, 7.5).

* :class:`TauLimits`: the generalised-force box of step 1 of the allocation procedure (4.4),
  with the moment bounds of section 2.9 (+-100 N m default, +-20 N m paper-literal preset).
* :class:`VelocityControlResult`: what every velocity controller's ``step`` returns.
* :class:`CommandPrefilter`: the first-order prefilter of the held guidance command (5.9).
* :func:`step_inputs`, the validation of a ``step``'s arguments (:mod:`auv_msgs_py.validation`),
  the sign-preserving power ``sig(x)^a`` of section 0, and the conditional anti-windup freeze
  of section 7.5.

DOF order everywhere: ``(surge, sway, heave, pitch, yaw) = (u, v, w, q, r)``; forces [N],
moments [N m], velocities [m/s, rad/s]. Nothing here reads a clock or imports ROS.

``sig`` and the freeze rule are compiled (numba, ``*_kernel``); the controllers' step kernels
call the same scalar functions.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_msgs_py.validation import as_dt, as_scalar, as_tuple, as_vector

__all__ = [
    'N_DOF', 'TauLimits', 'VelocityControlResult', 'CommandPrefilter', 'step_inputs', 'sig',
    'windup_freeze', 'FREEZE_TOL',
]

#: Number of controlled degrees of freedom (u, v, w, q, r).
N_DOF = 5

#: Threshold on ``|tau_a - tau_c|`` above which a DOF counts as saturated (spec 7.5) [N, N m].
FREEZE_TOL = 1e-6


# -- step arguments ----------------------------------------------------------------------------
def step_inputs(dt: Any, eta: ArrayLike, nu: ArrayLike, v_d: ArrayLike, v_d_dot: ArrayLike,
                tau_applied: ArrayLike | None = None
                ) -> tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                           NDArray[np.float64], NDArray[np.float64] | None]:
    """Validate the arguments of a velocity controller's ``step`` (see there for meaning).

    Returns ``(dt, eta, nu, v_d, v_d_dot, tau_applied)`` as a float and (5,) arrays
    (``tau_applied`` stays ``None`` when not given). Raises ``ValueError`` naming the first
    offending argument.
    """
    return (as_dt(dt), as_vector('eta', eta, N_DOF), as_vector('nu', nu, N_DOF),
            as_vector('v_d', v_d, N_DOF), as_vector('v_d_dot', v_d_dot, N_DOF),
            None if tau_applied is None else as_vector('tau_applied', tau_applied, N_DOF))


# -- small maths ---------------------------------------------------------------------------------
def sig(x: NDArray[np.float64], a: float) -> NDArray[np.float64]:
    """Sign-preserving power ``sig(x)^a = |x|^a sign(x)`` (spec section 0), elementwise.

    Real for every real ``x`` and ``a > 0``; ``sig(0)^a = 0``.
    """
    arr = np.ascontiguousarray(x, dtype=float)
    return sig_array_kernel(arr.ravel(), float(a)).reshape(arr.shape)


@njit(cache=True)
def sig_kernel(x: float, a: float) -> float:
    """Compiled scalar ``|x|^a sign(x)`` (:func:`sig`)."""
    sign = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    return abs(x) ** a * sign


@njit(cache=True)
def sig_array_kernel(x: NDArray[np.float64], a: float) -> NDArray[np.float64]:
    """:func:`sig_kernel` over a 1-D array."""
    out = np.empty(x.size)
    for i in range(x.size):
        out[i] = sig_kernel(x[i], a)
    return out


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


# -- force box -----------------------------------------------------------------------------------
_TAU_MAX = (135.0, 270.0, 270.0, 100.0, 100.0)
_TAU_MIN = (-90.0, -180.0, -180.0, -100.0, -100.0)


@dataclass(frozen=True)
class TauLimits:
    """Box on the generalised force (spec 4.4 step 1, Table 2 with the 2.9 resolution).

    Attributes
    ----------
    tau_max : tuple of 5 float
        Upper bounds ``(X, Y, Z, M, N)`` [N, N, N, N m, N m]; default
        ``(135, 270, 270, 100, 100)``: thruster-pair limits for the forces and the widened
        +-100 N m moments of spec 2.9 option 1.
    tau_min : tuple of 5 float
        Lower bounds [N, N, N, N m, N m]; default ``(-90, -180, -180, -100, -100)``.
    """

    tau_max: tuple[float, ...] = _TAU_MAX
    tau_min: tuple[float, ...] = _TAU_MIN

    def __post_init__(self) -> None:
        hi = as_tuple('tau_max', self.tau_max, N_DOF)
        lo = as_tuple('tau_min', self.tau_min, N_DOF)
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ValueError(
                f'tau_min: every entry must be < tau_max, got tau_min={list(lo)}, '
                f'tau_max={list(hi)}')
        object.__setattr__(self, 'tau_max', hi)
        object.__setattr__(self, 'tau_min', lo)
        # Cached arrays for the hot path (not fields: eq/hash/repr use the tuples only).
        object.__setattr__(self, '_hi', np.array(hi))
        object.__setattr__(self, '_lo', np.array(lo))

    @classmethod
    def paper_literal(cls) -> TauLimits:
        """Table 2 as printed: moments +-20 N m (feasible only without Munk moments, 2.9)."""
        return cls(tau_max=(135.0, 270.0, 270.0, 20.0, 20.0),
                   tau_min=(-90.0, -180.0, -180.0, -20.0, -20.0))

    @property
    def upper(self) -> NDArray[np.float64]:
        """``tau_max`` as an array, shape (5,) [N, N m]."""
        return np.array(self.tau_max)

    @property
    def lower(self) -> NDArray[np.float64]:
        """``tau_min`` as an array, shape (5,) [N, N m]."""
        return np.array(self.tau_min)

    def clip(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Clip ``tau`` (5,) to the box; return the clipped force and the saturated mask."""
        hi, lo = self._hi, self._lo  # type: ignore[attr-defined]  # set in __post_init__
        return np.minimum(np.maximum(tau, lo), hi), (tau > hi) | (tau < lo)


# -- result --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VelocityControlResult:
    """Output and internals of one velocity-controller step (what a node publishes).

    All vectors have shape (5,) in the order (u, v, w, q, r). State-like fields (``eps``,
    ``disturbance_estimate``, ``rbf_weight_norm``) are the values *used* to compute ``tau``
    at this step, i.e. before the step's own update.

    Attributes
    ----------
    tau : ndarray
        Commanded generalised force after the box [N, N m].
    tau_unsaturated : ndarray
        Control law output before the box [N, N m].
    e : ndarray
        Velocity error ``nu - v_d`` [m/s, rad/s].
    s : ndarray
        Sliding variable (units of ``eps``, [m, rad] for the NTSMC; [m/s, rad/s] for the
        linear SMC); zeros for the PD.
    eps : ndarray
        Integral of the velocity error [m, rad]; zeros for the PD.
    disturbance_estimate : ndarray
        Compensator output ``Theta_hat`` [N, N m]: the force the controller **adds** to
        cancel the lumped uncertainty; for an external wrench ``tau_d`` acting on the plant
        the ideal value is ``-tau_d``. Zeros without RBF.
    rbf_weight_norm : float
        Frobenius norm of the RBF weight matrix [m/s^2]; 0 without RBF.
    saturated : ndarray of bool
        DOFs where ``tau_unsaturated`` left the box.
    """

    tau: NDArray[np.float64]
    tau_unsaturated: NDArray[np.float64]
    e: NDArray[np.float64]
    s: NDArray[np.float64]
    eps: NDArray[np.float64]
    disturbance_estimate: NDArray[np.float64]
    rbf_weight_norm: float
    saturated: NDArray[np.bool_]


# -- prefilter -----------------------------------------------------------------------------------
class CommandPrefilter:
    """First-order prefilter of the zero-order-held velocity command (spec 5.9).

    ``T_f v_df_dot = v_d - v_df``, discretised exactly for a command held over each step::

        v_df(t + dt) = v_d + (v_df(t) - v_d) exp(-dt / T_f)

    :meth:`step` returns the filter output at the current instant and its derivative for the
    command now applied, ``v_df_dot = (v_d - v_df) / T_f``, then advances the state by ``dt``
    (output first, update after: the same order as the controllers, spec 11). From
    ``reset(0)`` a unit step held from t = 0 gives ``v_df(n dt) = 1 - exp(-n dt / T_f)``
    exactly. ``T_f = 0`` passes the command through with zero derivative (raw ZOH).

    Parameters
    ----------
    T_f : float
        Time constant [s] (>= 0; default 0.25 s = Ts / 4).
    """

    def __init__(self, T_f: float = 0.25) -> None:
        self.T_f = as_scalar('T_f', T_f, lower=0.0)
        self._v = np.zeros(N_DOF)

    def reset(self, v0: ArrayLike = (0.0,) * N_DOF) -> None:
        """Set the filter state to ``v0`` (5,) [m/s, rad/s] (e.g. the measured velocity)."""
        self._v = as_vector('v0', v0, N_DOF)

    @property
    def state(self) -> NDArray[np.float64]:
        """Current filter output ``v_df``, shape (5,) (a copy)."""
        return self._v.copy()

    def step(self, dt: float, v_d: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Filter the held command over one step.

        Parameters
        ----------
        dt : float
            Time to the next call [s], > 0.
        v_d : array_like, shape (5,)
            Held command [m/s, rad/s].

        Returns
        -------
        v_df, v_df_dot : ndarray, shape (5,)
            Filtered command [m/s, rad/s] and its derivative [m/s^2, rad/s^2] at this instant.
        """
        dt = as_dt(dt)
        v_d = as_vector('v_d', v_d, N_DOF)
        if self.T_f == 0.0:
            self._v = v_d.copy()
            return v_d, np.zeros(N_DOF)
        v_df = self._v.copy()
        v_df_dot = (v_d - v_df) / self.T_f
        self._v = v_d + (v_df - v_d) * math.exp(-dt / self.T_f)
        return v_df, v_df_dot
