"""Fossen 5-DOF equations of motion of the AUV (paper eq. 3-6, MODEL_SPEC sections 2-3).

With a spatially uniform, irrotational ocean current the model is (MODEL_SPEC eq. 3.1)::

    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau + tau_d
    nu      = nu_r + nu_c,     nu_c = [R^T(theta, psi) v_c^n ; 0 ; 0]
    eta_dot = J(eta) nu

``nu_r`` is the velocity relative to the water, ``nu`` the velocity over ground (what a DVL
measures and what the controllers see), ``v_c^n`` the NED current [m/s].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.kinematics import jacobian, rotation
from auv_dynamics.params import VehicleParams

__all__ = ['VehicleModel']


class VehicleModel:
    """Evaluates M, C(nu), D(nu), g(eta) and the state derivative for one parameter set.

    Parameters
    ----------
    params : VehicleParams
        Vehicle data; the controllers build their own instance from their nominal parameters.
    """

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self._m_diag = params.inertia_diagonal
        self._m_inv_diag = 1.0 / self._m_diag
        self._d_lin = np.asarray(params.linear_damping)
        self._d_quad = np.asarray(params.quadratic_damping)
        a_u, a_v, a_w = params.added_mass[:3]
        m = params.mass
        if params.coriolis == 'rigid_only':
            a_u = a_v = a_w = 0.0
        # Coefficients of C(nu) (MODEL_SPEC 2.4): m_11, m_22, m_33 of the translational block.
        self._c11, self._c22, self._c33 = m + a_u, m + a_v, m + a_w
        self._munk = params.coriolis != 'no_munk'
        self._a_u, self._a_v, self._a_w = a_u, a_v, a_w
        self._b = params.buoyancy
        self._x_b, _, self._z_b = params.r_b

    # -- matrices ------------------------------------------------------------------------------
    @property
    def M(self) -> NDArray[np.float64]:
        """Inertia matrix ``M = M_RB + M_A`` (diagonal, SPD), shape (5, 5)."""
        return np.diag(self._m_diag)

    @property
    def m_diag(self) -> NDArray[np.float64]:
        """Diagonal of M, shape (5,) [kg, kg, kg, kg m^2, kg m^2]."""
        return self._m_diag.copy()

    def C(self, nu: ArrayLike) -> NDArray[np.float64]:
        """Coriolis-centripetal matrix ``C_RB(nu) + C_A(nu)`` (MODEL_SPEC 2.4), shape (5, 5).

        Skew-symmetric for ``coriolis in ('full', 'rigid_only')``; for ``'no_munk'`` the pitch
        and yaw rows of C_A are removed (paper-literal +-20 N m configuration, spec 2.9).
        """
        u, v, w, _, _ = np.asarray(nu, dtype=float)
        m = self.params.mass
        c = np.zeros((5, 5))
        c[0, 3], c[0, 4] = self._c33 * w, -self._c22 * v
        c[1, 4] = self._c11 * u
        c[2, 3] = -self._c11 * u
        if self._munk:
            c[3, 0], c[3, 2] = -self._c33 * w, self._c11 * u
            c[4, 0], c[4, 1] = self._c22 * v, -self._c11 * u
        else:  # rigid-body rows only
            c[3, 0], c[3, 2] = -m * w, m * u
            c[4, 0], c[4, 1] = m * v, -m * u
        return c

    def D(self, nu: ArrayLike) -> NDArray[np.float64]:
        """Linear + quadratic damping ``D(nu) = diag(d_lin + d_quad |nu|)``, shape (5, 5)."""
        return np.diag(self._d_lin + self._d_quad * np.abs(np.asarray(nu, dtype=float)))

    def g(self, eta: ArrayLike) -> NDArray[np.float64]:
        """Restoring forces ``[0, 0, 0, -B(z_B sin th + x_B cos th), 0]`` (spec 2.6), (5,)."""
        theta = float(np.asarray(eta, dtype=float)[3])
        out = np.zeros(5)
        out[3] = -self._b * (self._z_b * np.sin(theta) + self._x_b * np.cos(theta))
        return out

    def coriolis_force(self, nu: ArrayLike) -> NDArray[np.float64]:
        """``C(nu) nu`` without forming the matrix, shape (5,)."""
        u, v, w, q, r = np.asarray(nu, dtype=float)
        out = np.empty(5)
        out[0] = self._c33 * w * q - self._c22 * v * r
        out[1] = self._c11 * u * r
        out[2] = -self._c11 * u * q
        if self._munk:
            out[3] = (self._a_u - self._a_w) * u * w
            out[4] = (self._a_v - self._a_u) * u * v
        else:  # the rigid-body rows of C(nu) nu cancel exactly
            out[3] = out[4] = 0.0
        return out

    def n(self, eta: ArrayLike, nu: ArrayLike) -> NDArray[np.float64]:
        """Non-inertial forces ``C(nu) nu + D(nu) nu + g(eta)``, shape (5,)."""
        nu = np.asarray(nu, dtype=float)
        damping = (self._d_lin + self._d_quad * np.abs(nu)) * nu
        return self.coriolis_force(nu) + damping + self.g(eta)

    def inverse_dynamics(self, eta: ArrayLike, nu: ArrayLike,
                         nu_dot: ArrayLike) -> NDArray[np.float64]:
        """Generalised force ``tau = M nu_dot + C nu + D nu + g`` (no current), shape (5,)."""
        return self._m_diag * np.asarray(nu_dot, dtype=float) + self.n(eta, nu)

    # -- state-space form ---------------------------------------------------------------------
    @staticmethod
    def current_body(eta: ArrayLike, current_ned: ArrayLike) -> NDArray[np.float64]:
        """Current velocity in the body frame ``nu_c = [R^T v_c^n; 0; 0]``, shape (5,)."""
        eta = np.asarray(eta, dtype=float)
        out = np.zeros(5)
        out[:3] = rotation(eta[3], eta[4]).T @ np.asarray(current_ned, dtype=float)
        return out

    def state_derivative(self, x: ArrayLike, tau: ArrayLike,
                         current_ned: ArrayLike = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
        """Derivative of the state ``x = [eta; nu_r]`` (10,) for a held ``tau`` and current.

        Parameters
        ----------
        x : array_like, shape (10,)
            ``[eta, nu_r]``: pose [m, rad] and water-relative body velocity [m/s, rad/s].
        tau : array_like, shape (5,)
            Total generalised force on the vehicle (thrusters + disturbance) [N, N m].
        current_ned : array_like, shape (3,)
            Ocean current in NED [m/s].

        Returns
        -------
        ndarray, shape (10,)
            ``[J(eta) nu, M^-1 (tau - C(nu_r) nu_r - D(nu_r) nu_r - g(eta))]``.
        """
        x = np.asarray(x, dtype=float)
        eta, nu_r = x[:5], x[5:]
        nu = nu_r + self.current_body(eta, current_ned)
        out = np.empty(10)
        out[:5] = jacobian(eta) @ nu
        out[5:] = self._m_inv_diag * (np.asarray(tau, dtype=float) - self.n(eta, nu_r))
        return out

    def energy(self, eta: ArrayLike, nu_r: ArrayLike) -> float:
        """Total mechanical energy ``1/2 nu_r^T M nu_r + U(theta)`` [J] (spec 2.8)."""
        theta = float(np.asarray(eta, dtype=float)[3])
        nu_r = np.asarray(nu_r, dtype=float)
        potential = self._b * (self._z_b * np.cos(theta) - self._x_b * np.sin(theta))
        return 0.5 * float(nu_r @ (self._m_diag * nu_r)) + potential
