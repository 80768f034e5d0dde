"""Outer loop of the PD-PD baseline: position PD to a body velocity command (MODEL_SPEC 8.1).

Continuous law, evaluated at every inner step::

    e_eta     = eta_d - eta                 (yaw error through ssa)
    e_eta_dot = eta_d_dot - J(eta) nu
    v_d       = clip( J^-1(eta) [K_P e_eta + K_D e_eta_dot], -v_max, v_max )

There is no explicit feed-forward: the reference rate enters only through ``K_D e_eta_dot``,
so a ramp is tracked with a steady lag of ``speed / K_P``, which is part of why PD-PD is the
weakest of the paper's three methods.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.kinematics import jacobian, jacobian_inverse, ssa
from auv_msgs_py.validation import as_tuple, as_vector

from .trajectories import Trajectory

__all__ = ['PdOuterConfig', 'PdOuterLoop']


@dataclass(frozen=True)
class PdOuterConfig:
    """Gains and limits of the PD outer loop, per axis (x, y, z, theta, psi).

    Attributes
    ----------
    K_P : tuple of 5 float
        Proportional gains [1/s], >= 0 (spec default 1).
    K_D : tuple of 5 float
        Derivative gains [-], >= 0 (spec default 0.2).
    v_max : tuple of 5 float
        Command bound ``|v_d| <= v_max`` [m/s, m/s, m/s, rad/s, rad/s], > 0.
    """

    K_P: tuple[float, ...] = (1.0,) * 5
    K_D: tuple[float, ...] = (0.2,) * 5
    v_max: tuple[float, ...] = (2.0, 2.0, 2.0, 0.5, 0.5)

    def __post_init__(self) -> None:
        for name, strict in (('K_P', False), ('K_D', False), ('v_max', True)):
            object.__setattr__(self, name, as_tuple(name, getattr(self, name), 5, lower=0.0,
                                                    strict=strict))


class PdOuterLoop:
    """Stateless PD position loop with the ``step``/``reset`` interface of the guidance laws.

    Parameters
    ----------
    config : PdOuterConfig
    """

    def __init__(self, config: PdOuterConfig | None = None) -> None:
        config = PdOuterConfig() if config is None else config
        if not isinstance(config, PdOuterConfig):
            raise ValueError(f'config: expected a PdOuterConfig, got {type(config).__name__}')
        self.config = config
        self._kp = np.asarray(config.K_P)
        self._kd = np.asarray(config.K_D)
        self._vmax = np.asarray(config.v_max)
        self._vmin = -self._vmax

    def reset(self) -> None:
        """No internal state (kept for the common controller interface)."""

    def step(self, t: float, eta: ArrayLike, nu: ArrayLike,
             reference: Trajectory) -> NDArray[np.float64]:
        """Velocity command of spec 8.1.

        Parameters
        ----------
        t : float
            Time [s].
        eta : array_like, shape (5,)
            Measured ``[x, y, z, theta, psi]`` [m, rad]; psi may be wrapped.
        nu : array_like, shape (5,)
            Measured body velocity [m/s, rad/s].
        reference : Trajectory

        Returns
        -------
        ndarray, shape (5,)
            ``v_d`` [m/s, m/s, m/s, rad/s, rad/s], inside ``[-v_max, v_max]``.
        """
        if not (isinstance(t, (int, float, np.integer, np.floating)) and math.isfinite(t)):
            raise ValueError(f't: expected a finite time [s], got {t!r}')
        if not callable(getattr(reference, 'eta_dot', None)):
            raise ValueError('reference: expected a Trajectory with eta(t) and eta_dot(t)')
        if isinstance(reference, Trajectory):
            eta_d, eta_dot_d = reference.eta_and_rate(float(t))
        else:
            eta_d, eta_dot_d = reference.eta(float(t)), reference.eta_dot(float(t))
        return self.command(eta, nu, eta_d, eta_dot_d)

    def command(self, eta: ArrayLike, nu: ArrayLike, eta_d: NDArray[np.float64],
                eta_dot_d: NDArray[np.float64]) -> NDArray[np.float64]:
        """The law of spec 8.1 for the reference ``eta_d``, ``eta_dot_d`` (5,) at the sample
        time (what :meth:`step` evaluates; :class:`~auv_guidance_mpc.loop.GuidanceLoop`
        passes the values it has already evaluated). Arguments as :meth:`step`.
        """
        eta = as_vector('eta', eta, 5)
        nu = as_vector('nu', nu, 5)
        if abs(eta[3]) >= 0.5 * math.pi:
            raise ValueError(f'eta: pitch must satisfy |theta| < pi/2, got {eta[3]}')
        err = eta_d - eta
        err[4] = ssa(err[4])
        err_dot = eta_dot_d - jacobian(eta) @ nu
        v_d = jacobian_inverse(eta) @ (self._kp * err + self._kd * err_dot)
        return np.minimum(np.maximum(v_d, self._vmin), self._vmax)    # np.clip, fewer calls
