"""Linear sliding-mode velocity control with integral surface, the MPC-PSO-SMC baseline (8.2).

Per DOF (elementwise, ``j = u, v, w, q, r``)::

    e     = nu - v_d,          eps = integral e dt      (clamped, anti-windup of 7.5)   (8.2a)
    s     = e + Lambda_s .* eps                                                          (8.2b)
    tau_c = M_hat .* [ v_d_dot - Lambda_s .* e - K .* s - kappa .* sat(s ./ phi) ]
            + C_hat(nu) nu + D_hat(nu) nu + g_hat(eta)                                   (8.2c)
    s_dot = -K .* s - kappa .* sat(s ./ phi) - M_hat^-1 Theta_tilde                      (8.2d)

Same nominal model and same anti-windup as the NTSMC, no compensator. With an exact model,
outside the boundary layer ``|s| > phi`` the surface is reached in finite time; inside it
``s`` decays with rate ``K + kappa/phi`` and, on the surface, ``e = -Lambda_s eps`` decays
exponentially with rate ``Lambda_s``: the velocity error goes as
``exp(-min(Lambda_s, K + kappa/phi) t)`` and reaches zero only asymptotically (contrast with
the terminal surface of :mod:`auv_velocity_ntsmc.ntsmc`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.model import VehicleModel
from auv_msgs_py.validation import as_scalar, as_tuple
from auv_velocity_ntsmc.limits import N_DOF, step_inputs, TauLimits, VelocityControlResult
from auv_velocity_ntsmc.windup import windup_integral

__all__ = ['SmcConfig', 'SmcController']


@dataclass(frozen=True)
class SmcConfig:
    """Gains of the linear SMC (spec 8.2, defaults of section 11).

    Attributes
    ----------
    Lambda_s : tuple of 5 float
        Surface slope [1/s] (> 0).
    K : tuple of 5 float
        Linear reaching gain [1/s] (> 0).
    kappa : tuple of 5 float
        Robust gain [m/s^2, rad/s^2] (>= 0).
    phi : float
        Boundary-layer width of ``sat(s/phi)`` [m/s, rad/s] (> 0).
    eps_max : tuple of 5 float
        Clamp of the error integral [m, m, m, rad, rad] (>= 0; 0 disables the integral).
    limits : TauLimits
        Output box (spec 4.4 step 1).
    """

    Lambda_s: tuple[float, ...] = (1.0,) * N_DOF
    K: tuple[float, ...] = (1.0,) * N_DOF
    kappa: tuple[float, ...] = (0.05, 0.05, 0.05, 0.02, 0.02)
    phi: float = 0.02
    eps_max: tuple[float, ...] = (1.0, 1.0, 1.0, 0.3, 0.3)
    limits: TauLimits = field(default_factory=TauLimits)

    def __post_init__(self) -> None:
        for name, strict in (('Lambda_s', True), ('K', True), ('kappa', False),
                             ('eps_max', False)):
            object.__setattr__(self, name, as_tuple(name, getattr(self, name), N_DOF, lower=0.0,
                                                    strict=strict))
        object.__setattr__(self, 'phi', as_scalar('phi', self.phi, lower=0.0, strict=True))
        if not isinstance(self.limits, TauLimits):
            raise ValueError(f'limits: expected TauLimits, got {type(self.limits).__name__}')

    @property
    def boundary_layer_rate(self) -> NDArray[np.float64]:
        """``K + kappa/phi`` [1/s], the decay rate of ``s`` inside the boundary layer."""
        return np.array(self.K) + np.array(self.kappa) / self.phi


class SmcController:
    """Linear integral sliding-mode velocity controller (spec 8.2).

    Parameters
    ----------
    config : SmcConfig
    nominal : VehicleModel
        The controller's nominal model (``M_hat``, ``n_hat``).
    """

    def __init__(self, config: SmcConfig, nominal: VehicleModel) -> None:
        if not isinstance(config, SmcConfig):
            raise ValueError(f'config: expected SmcConfig, got {type(config).__name__}')
        if not isinstance(nominal, VehicleModel):
            raise ValueError(f'nominal: expected VehicleModel, got {type(nominal).__name__}')
        self.config = config
        self.nominal = nominal
        self._m = nominal.m_diag
        self._lam = np.array(config.Lambda_s)
        self._k = np.array(config.K)
        self._kappa = np.array(config.kappa)
        self._eps_max = np.array(config.eps_max)
        self.reset()

    def reset(self) -> None:
        """``eps = 0``; forget the previous output."""
        self._eps = np.zeros(N_DOF)
        self._tau_prev: NDArray[np.float64] | None = None

    @property
    def eps(self) -> NDArray[np.float64]:
        """Integral of the velocity error, shape (5,) [m, rad] (a copy)."""
        return self._eps.copy()

    def step(self, dt: float, eta: ArrayLike, nu: ArrayLike, v_d: ArrayLike,
             v_d_dot: ArrayLike, tau_applied: ArrayLike | None = None
             ) -> VelocityControlResult:
        """Compute the generalised force for this step, then advance ``eps``.

        Parameters
        ----------
        dt : float
            Time to the next call [s], > 0.
        eta : array_like, shape (5,)
            Measured pose [m, rad].
        nu : array_like, shape (5,)
            Measured ground velocity [m/s, rad/s].
        v_d, v_d_dot : array_like, shape (5,)
            Desired velocity [m/s, rad/s] and its derivative [m/s^2, rad/s^2].
        tau_applied : array_like, shape (5,), optional
            Force the allocator achieved for the previous step's ``tau`` [N, N m]; refines
            the anti-windup freeze as in :meth:`NtsmcController.step`.

        Returns
        -------
        VelocityControlResult
            ``disturbance_estimate`` zeros and ``rbf_weight_norm`` 0 (no compensator).
        """
        dt, eta, nu, v_d, v_d_dot, tau_applied = step_inputs(
            dt, eta, nu, v_d, v_d_dot, tau_applied)
        cfg = self.config
        eps = self._eps
        e = nu - v_d                                                      # (8.2a)
        s = e + self._lam * eps                                           # (8.2b)
        sat = np.minimum(np.maximum(s / cfg.phi, -1.0), 1.0)
        accel = v_d_dot - self._lam * e - self._k * s - self._kappa * sat
        tau_c = self._m * accel + self.nominal.n(eta, nu)                 # (8.2c)
        tau, saturated = cfg.limits.clip(tau_c)
        applied_excess = (self._tau_prev - tau_applied
                          if tau_applied is not None and self._tau_prev is not None else None)
        _, self._eps = windup_integral(eps, e, dt, self._eps_max, tau_c - tau,     # (7.5)
                                       applied_excess)
        self._tau_prev = tau
        return VelocityControlResult(
            tau=tau, tau_unsaturated=tau_c, e=e, s=s, eps=eps.copy(),
            disturbance_estimate=np.zeros(N_DOF), rbf_weight_norm=0.0, saturated=saturated)
