"""Estimate of the water current from the motion the nominal model does not explain.

The NTSMC's model terms ``C(nu) nu + D(nu) nu`` (7.2c) act on the velocity relative to the
water, ``nu_r = nu - nu_c``, but the controller measures the velocity over ground (a DVL's
bottom track). In a strong current the difference is most of the force: at t = 7.8 s of
``robust_current_varying`` the vehicle moved at ``u w`` = 0.47 m^2/s^2 over ground and
``u_r w_r`` = 1.14 m^2/s^2 through the water, so the Munk moment ``(X_udot - Z_wdot) u_r w_r``
the model terms left out was 1.4 times the one they computed, more than the sliding-mode
terms and the RBF compensator make up in a transient (docs/DESIGN.md, issue 14). The
observer estimates the current ``v_c`` (NED, spatially uniform, slowly varying: the model of
the plant) from consecutive samples and hands the controller ``nu_c = [R^T v_c; 0; 0]``::

    a_meas  = (nu_n - nu_{n-1}) / dt                          measured acceleration (body)
    a_model = M^-1 (tau_{n-1} - n(eta_{n-1}, nu_r))             nu_r at the step's midpoint
              + (nu_c(eta_n) - nu_c(eta_{n-1})) / dt            the current's own rotation
    r       = clip((a_meas - a_model)[:3], +-r_max)            unexplained acceleration
    v_c    += (dt / T) R(eta_{n-1}) (m / d') r                 low-passed Newton step

with ``n`` the nominal non-inertial forces, ``m`` the translational inertia and
``d' = d_lin + 2 d_quad max(|nu_r|, v_min)`` the slope of the damping (floored, see
:class:`CurrentObserverConfig`), so ``m / d' r`` is the change of
the relative velocity that explains ``r`` (``d a_model / d nu_c = M^-1 d n / d nu_r``, whose
diagonal is ``d' / m``). ``T`` is the observer's time constant: with the nominal model right,
a constant current and ``|nu_r|`` above the floor, the estimate error decays about as
``exp(-t / T)`` (slower below the floor, where the step is smaller). ``tau_{n-1}`` is the
controller's own previous output (what the allocator is asked for). What the nominal model
gets wrong (mass and damping errors, an unmodelled force) is read as a current, bounded by
``max_speed``; the RBF compensator and the sliding-mode terms still act on the rest.

Pure numpy: :class:`CurrentObserver` is stepped by :class:`~auv_velocity_ntsmc.loop.VelocityLoop`
before the law, which then evaluates its model terms at ``nu - nu_c``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from auv_dynamics.kinematics import rotation_kernel
from auv_dynamics.model import current_body_kernel, forces_kernel, VehicleModel

__all__ = ['CurrentObserverConfig', 'CurrentObserver']


@dataclass(frozen=True)
class CurrentObserverConfig:
    """Settings of :class:`CurrentObserver`.

    Attributes
    ----------
    time_constant : float
        ``T`` [s], > 0: how fast the estimate follows the unexplained acceleration.
    max_speed : float
        Bound of the estimated current's magnitude [m/s], > 0.
    min_speed : float
        Floor of ``|nu_r|`` in the damping slope ``d'`` [m/s], > 0: near rest the slope is
        the small linear damping alone, and the Newton gain ``m / d'`` (38 s in surge for
        the Table 1 vehicle) would read every unmodelled force as a large current.
    max_residual : float
        Clip of each component of ``r`` [m/s^2], > 0 (about the thrusters' largest
        acceleration, 135 N / 219 kg): a step of the current moves the ground velocity at
        once, an acceleration spike that is kinematics, not drag, and must not be
        inverted through ``d'``.
    """

    time_constant: float = 3.0
    max_speed: float = 2.0
    min_speed: float = 0.3
    max_residual: float = 0.5

    def __post_init__(self) -> None:
        for name in ('time_constant', 'max_speed', 'min_speed', 'max_residual'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name}: expected a finite value > 0, got {value!r}')


class CurrentObserver:
    """NED current estimate of a vehicle with a known nominal model (module docstring).

    Parameters
    ----------
    nominal : VehicleModel
        The controller's model of the vehicle.
    config : CurrentObserverConfig
    """

    def __init__(self, nominal: VehicleModel, config: CurrentObserverConfig) -> None:
        self.config = config
        self._coef = nominal.coefficients
        self._m = nominal.m_diag
        self._d_lin = np.array(nominal.params.linear_damping, dtype=float)[:3]
        self._d_quad = np.array(nominal.params.quadratic_damping, dtype=float)[:3]
        self.reset()

    def reset(self) -> None:
        """Forget the estimate (zero current), the previous sample and its force."""
        self.current_ned = np.zeros(3)
        self._prev: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._tau = np.zeros(5)

    def restart(self) -> None:
        """After a gap in the samples: keep the estimate, forget the previous sample (the
        next one only starts the differences again)."""
        self._prev = None
        self._tau = np.zeros(5)

    def update(self, dt: float, eta: NDArray[np.float64],
               nu: NDArray[np.float64]) -> NDArray[np.float64]:
        """Advance the estimate with the sample ``(eta, nu)`` taken ``dt`` [s] after the
        previous one; returns ``nu_c`` (5,) [m/s] at this sample, for the law."""
        cfg = self.config
        if self._prev is not None:
            (eta0, nu0), tau0 = self._prev, self._tau
            c0, c1 = (current_body_kernel(eta0, self.current_ned),
                      current_body_kernel(eta, self.current_ned))
            nu_r0 = 0.5 * (nu0 + nu - c0 - c1)         # midpoint of the step: second order
            a_model = (tau0 - forces_kernel(self._coef, eta0, nu_r0)) / self._m \
                + (c1 - c0) / dt
            r = np.clip(((nu - nu0) / dt - a_model)[:3], -cfg.max_residual, cfg.max_residual)
            slope = self._d_lin + 2.0 * self._d_quad * np.maximum(np.abs(nu_r0[:3]),
                                                                  cfg.min_speed)
            step = rotation_kernel(float(eta0[3]), float(eta0[4])) @ (self._m[:3] / slope * r)
            current = self.current_ned + (dt / cfg.time_constant) * step
            speed = float(np.sqrt(current @ current))
            if speed > cfg.max_speed:
                current *= cfg.max_speed / speed
            self.current_ned = current
        self._prev = (eta.copy(), nu.copy())
        self._tau = np.zeros(5)                 # until applied() tells
        return current_body_kernel(eta, self.current_ned)

    def applied(self, tau: NDArray[np.float64]) -> None:
        """The force the controller asked for at the last sample [N, N m] (5,)."""
        self._tau = np.asarray(tau, dtype=float).copy()
