"""The force box and the step interface shared by the velocity controllers (spec 4.4, 2.9).

* :class:`TauLimits`: the generalised-force box of step 1 of the allocation procedure (4.4),
  with the moment bounds of section 2.9 (+-100 N m default, +-20 N m paper-literal preset).
* :class:`VelocityControlResult`: what every velocity controller's ``step`` returns.
* :func:`step_inputs`: the validation of a ``step``'s arguments
  (:mod:`auv_msgs_py.validation`).

DOF order everywhere: ``(surge, sway, heave, pitch, yaw) = (u, v, w, q, r)``; forces [N],
moments [N m], velocities [m/s, rad/s]. Nothing here reads a clock or imports ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_msgs_py.validation import as_dt, as_tuple, as_vector

__all__ = ['N_DOF', 'TauLimits', 'VelocityControlResult', 'step_inputs']

#: Number of controlled degrees of freedom (u, v, w, q, r).
N_DOF = 5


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
