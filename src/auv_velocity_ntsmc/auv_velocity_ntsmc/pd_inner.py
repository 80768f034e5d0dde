"""Velocity PD without model compensation, the inner loop of the PD-PD baseline (spec 8.1).

Per DOF (elementwise)::

    e_v       = v_d - nu                                                   (8.1a)
    tau_c     = K_Pv .* e_v + K_Dv .* e_v_dot_f                            (8.1b)
    e_v_dot_f = dirty derivative of e_v:  s / (T_d s + 1),  T_d = 0.05 s   (8.1c)

The dirty derivative keeps a filter state ``x`` with ``T_d x_dot = e_v - x`` and outputs
``e_v_dot_f = (e_v - x) / T_d``; ``x`` is advanced with the exact discretisation for ``e_v``
held over the step. After :meth:`VelocityPdController.reset` the first call initialises
``x = e_v`` (no derivative kick from the initial error).

Without integral action the steady error is not zero: at a constant command ``v_d`` the
equilibrium solves ``K_Pv e_v = D(nu) nu + g`` with ``nu = v_d - e_v``. The result reports
``e = nu - v_d = -e_v`` (the convention of the other controllers) and zeros for ``s``,
``eps`` and ``disturbance_estimate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_msgs_py.validation import as_scalar, as_tuple
from auv_velocity_ntsmc.limits import N_DOF, step_inputs, TauLimits, VelocityControlResult

__all__ = ['PdConfig', 'VelocityPdController']


@dataclass(frozen=True)
class PdConfig:
    """Gains of the velocity PD (spec 8.1, defaults of section 11).

    Attributes
    ----------
    K_Pv : tuple of 5 float
        Proportional gain [N/(m/s), N m/(rad/s)] (> 0).
    K_Dv : tuple of 5 float
        Derivative gain [N/(m/s^2), N m/(rad/s^2)] (>= 0).
    T_d : float
        Time constant of the dirty derivative [s] (> 0).
    limits : TauLimits
        Output box (spec 4.4 step 1).
    """

    K_Pv: tuple[float, ...] = (400.0, 600.0, 600.0, 150.0, 150.0)
    K_Dv: tuple[float, ...] = (20.0, 30.0, 30.0, 5.0, 5.0)
    T_d: float = 0.05
    limits: TauLimits = field(default_factory=TauLimits)

    def __post_init__(self) -> None:
        for name, strict in (('K_Pv', True), ('K_Dv', False)):
            object.__setattr__(self, name, as_tuple(name, getattr(self, name), N_DOF, lower=0.0,
                                                    strict=strict))
        object.__setattr__(self, 'T_d', as_scalar('T_d', self.T_d, lower=0.0, strict=True))
        if not isinstance(self.limits, TauLimits):
            raise ValueError(f'limits: expected TauLimits, got {type(self.limits).__name__}')


class VelocityPdController:
    """Velocity PD of spec 8.1 (no model, no integral); same interface as the SMCs.

    Parameters
    ----------
    config : PdConfig
    """

    def __init__(self, config: PdConfig) -> None:
        if not isinstance(config, PdConfig):
            raise ValueError(f'config: expected PdConfig, got {type(config).__name__}')
        self.config = config
        self._kp = np.array(config.K_Pv)
        self._kd = np.array(config.K_Dv)
        self.reset()

    def reset(self) -> None:
        """Forget the derivative-filter state (re-initialised from the next error)."""
        self._x: NDArray[np.float64] | None = None

    def step(self, dt: float, eta: ArrayLike, nu: ArrayLike, v_d: ArrayLike,
             v_d_dot: ArrayLike, tau_applied: ArrayLike | None = None
             ) -> VelocityControlResult:
        """Compute ``tau`` for this step, then advance the derivative filter by ``dt``.

        Parameters
        ----------
        dt : float
            Time to the next call [s], > 0.
        eta : array_like, shape (5,)
            Measured pose [m, rad] (validated, unused: no model).
        nu : array_like, shape (5,)
            Measured ground velocity [m/s, rad/s].
        v_d : array_like, shape (5,)
            Desired velocity [m/s, rad/s].
        v_d_dot : array_like, shape (5,)
            Validated, unused (spec 8.1 has no feed-forward).
        tau_applied : array_like, shape (5,), optional
            Validated, unused (no integral state to protect).

        Returns
        -------
        VelocityControlResult
        """
        dt, _, nu, v_d, _, _ = step_inputs(dt, eta, nu, v_d, v_d_dot, tau_applied)
        e_v = v_d - nu                                                    # (8.1a)
        x = e_v.copy() if self._x is None else self._x
        T_d = self.config.T_d
        e_v_dot_f = (e_v - x) / T_d                                       # (8.1c)
        tau_c = self._kp * e_v + self._kd * e_v_dot_f                     # (8.1b)
        tau, saturated = self.config.limits.clip(tau_c)
        self._x = e_v + (x - e_v) * math.exp(-dt / T_d)
        zeros = np.zeros(N_DOF)
        return VelocityControlResult(
            tau=tau, tau_unsaturated=tau_c, e=-e_v, s=zeros, eps=zeros.copy(),
            disturbance_estimate=zeros.copy(), rbf_weight_norm=0.0, saturated=saturated)
