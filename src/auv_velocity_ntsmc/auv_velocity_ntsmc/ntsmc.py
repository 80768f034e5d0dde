"""Non-singular terminal sliding-mode velocity control with RBF compensation (MODEL_SPEC 7.2).

The velocity loop is treated as a second-order system in the integral of the velocity error
(after Feng, Yu & Man 2002), all operations elementwise over ``j = u, v, w, q, r``::

    e     = nu - v_d,        eps = integral e dt     (eps(0) = 0, clamped, 7.5)      (7.2a)
    s     = eps + delta^-1 .* sig(e)^(alpha/beta)                                    (7.2b)
    tau_c = M_hat .* [ v_d_dot - (beta/alpha) delta .* sig(e)^(2 - alpha/beta)
                       - K .* s - kappa .* tanh(s ./ gamma) ]
            + C_hat(nu) nu + D_hat(nu) nu + g_hat(eta) + Theta_hat                   (7.2c)
    rho   = (alpha/beta) delta^-1 .* |e|^(alpha/beta - 1)                            (7.2d)
    s_dot = -rho .* [ K .* s + kappa .* tanh(s ./ gamma) + M_hat^-1 Theta_tilde ]     (7.2e)

with ``alpha, beta`` odd and ``1 < alpha/beta < 2``: every power is positive (non-singular)
and the law is continuous. On ``s = 0``: ``eps_dot = -sig(delta eps)^(beta/alpha)``, so
``eps`` and then ``e`` reach 0 in the finite time
``t_f = alpha/(alpha - beta) delta^(-beta/alpha) |eps(t_r)|^(1 - beta/alpha)``.

The labels (7.2a)-(7.2e) are this module's names for the unnumbered equations of spec 7.2.
The nominal terms ``C_hat, D_hat`` are evaluated at the measured ground velocity (7.5); the
difference to the water-relative velocity of the truth is part of ``Theta``. With a current
estimate (``step(..., current_body=nu_c)``, the improved velocity loop's
:class:`~auv_velocity_ntsmc.current_observer.CurrentObserver`) they are evaluated at
``nu - nu_c`` instead; the rate of ``nu_c`` in the body frame stays in ``Theta``. ``Theta_hat``
comes from :class:`~auv_velocity_ntsmc.rbf.RbfCompensator` (7.3) when configured.

Discrete time (``step`` with ``dt``): the output at ``t_n`` uses the state at ``t_n``; ``eps``
and the weights are then advanced by explicit Euler (spec 11, steps 4 and 6). Because
``sig(e)^(2 - alpha/beta)`` has unbounded slope at ``e = 0``, the sampled loop cannot settle
at ``e = 0``: it keeps a period-2 (for some biases irregular) oscillation of amplitude up to
about ``(2 dt c / 3)^(3/2)``, ``c = (beta/alpha) delta`` (for alpha/beta = 5/3; irregular
orbits reach ~1.2 times that): 7.2e-4 m/s in surge and 2.5e-4 rad/s in yaw at dt = 0.01 s
with the 7.4 gains, i.e. a force chatter of about +-20 N in surge at the Nyquist rate.
Finite-time convergence holds down to that floor (tests/test_velocity_ntsmc.py measures it).

Anti-windup (7.5): ``eps`` is clamped to ``+-eps_max`` and, per DOF, frozen (together with
the RBF column) while the box output differs from the law (or the allocator reports a
deficit, see ``tau_applied``) and ``e_j`` would push the law further out.

The law is compiled (numba): :func:`surface_kernel` (7.2a-b) and :func:`law_kernel` (7.2c-e,
box, anti-windup, the Euler updates and the RBF step), with ``tanh`` and the RBF's Gaussian
from numpy in between (numpy's SIMD loops round differently from scalar libm; keeping them
keeps the results bit for bit). :meth:`NtsmcController.step` validates its inputs in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.model import forces_kernel, VehicleModel
from auv_msgs_py.validation import as_scalar, as_tuple
from auv_velocity_ntsmc.limits import N_DOF, step_inputs, TauLimits, VelocityControlResult
from auv_velocity_ntsmc.rbf import (
    rbf_output_kernel,
    rbf_rate_kernel,
    rbf_update_kernel,
    RbfCompensator,
    RbfConfig,
)
from auv_velocity_ntsmc.sig import sig_kernel
from auv_velocity_ntsmc.windup import integral_kernel

__all__ = ['NtsmcConfig', 'NtsmcController']


@njit(cache=True)
def surface_kernel(nu: NDArray[np.float64], v_d: NDArray[np.float64], eps: NDArray[np.float64],
                   p: float, delta: NDArray[np.float64], gamma: float
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``e = nu - v_d`` (7.2a), ``s = eps + delta^-1 sig(e)^p`` (7.2b) and ``s / gamma``."""
    e, s, arg = np.empty(N_DOF), np.empty(N_DOF), np.empty(N_DOF)
    for j in range(N_DOF):
        e[j] = nu[j] - v_d[j]
        s[j] = eps[j] + sig_kernel(e[j], p) / delta[j]
        arg[j] = s[j] / gamma
    return e, s, arg


@njit(cache=True)
def rho_kernel(e: NDArray[np.float64], p: float,
               delta: NDArray[np.float64]) -> NDArray[np.float64]:
    """``rho = p delta^-1 |e|^(p - 1)`` (7.2d), ``p = alpha / beta``."""
    out = np.empty(N_DOF)
    for j in range(N_DOF):
        out[j] = p / delta[j] * abs(e[j]) ** (p - 1.0)
    return out


@njit(cache=True)
def zone_edge_kernel(delta: NDArray[np.float64], p: float, r: float,
                     dt: float) -> NDArray[np.float64]:
    """Half-width ``e0 = (r / (dt c))^(-1/(p - 1))``, ``c = delta / p``; zeros for ``r = 0``."""
    out = np.zeros(N_DOF)
    if r != 0.0:
        for j in range(N_DOF):
            out[j] = (r / (dt * (delta[j] / p))) ** (-1.0 / (p - 1.0))
    return out


@njit(cache=True)
def terminal_kernel(e: NDArray[np.float64], e0: NDArray[np.float64], p: float,
                    linear: bool) -> NDArray[np.float64]:
    """``sig(e)^(2 - p)``, the line ``e0^(1 - p) e`` for ``|e| < e0`` when ``linear``."""
    out = np.empty(N_DOF)
    for j in range(N_DOF):
        power = sig_kernel(e[j], 2.0 - p)
        if linear:
            line = e0[j] ** (1.0 - p) * e[j]
            out[j] = line if abs(e[j]) < e0[j] else power
        else:
            out[j] = power
    return out


@njit(cache=True)
def law_kernel(coef: NDArray[np.float64], gains: NDArray[np.float64], p: float, r: float,
               dt: float, eta: NDArray[np.float64], nu: NDArray[np.float64],
               v_d_dot: NDArray[np.float64], e: NDArray[np.float64], s: NDArray[np.float64],
               tanh_s: NDArray[np.float64], eps: NDArray[np.float64],
               check_applied: bool, tau_prev: NDArray[np.float64],
               tau_applied: NDArray[np.float64], has_rbf: bool, h: NDArray[np.float64],
               w: NDArray[np.float64], rbf_gamma: NDArray[np.float64], leak: float,
               project: bool, w_max: float, error_signal: bool):
    """Force (7.2c) with ``Theta_hat``, box, freeze (7.5), then Euler updates of eps, W.

    ``gains`` rows: M_hat, delta, K, kappa, eps_max, tau_min, tau_max (5 each).
    Returns ``tau, tau_c, theta_hat, ||W||, saturated, eps_next, W_next``.
    """
    m, delta, k, kappa = gains[0], gains[1], gains[2], gains[3]
    eps_max, lo, hi = gains[4], gains[5], gains[6]
    e0 = zone_edge_kernel(delta, p, r, dt)
    term = terminal_kernel(e, e0, p, r != 0.0)
    forces = forces_kernel(coef, eta, nu)
    tau_c = np.empty(N_DOF)
    for j in range(N_DOF):
        accel = (v_d_dot[j] - (1.0 / p) * delta[j] * term[j] - k[j] * s[j]
                 - kappa[j] * tanh_s[j])
        tau_c[j] = m[j] * accel + forces[j]
    theta_hat = np.zeros(N_DOF)
    w_norm = 0.0
    if has_rbf:
        theta_hat = rbf_output_kernel(m, h, w)
        flat = w.ravel()
        w_norm = math.sqrt(flat @ flat)
        tau_c = tau_c + theta_hat
    tau, saturated = np.empty(N_DOF), np.empty(N_DOF, dtype=np.bool_)
    freeze, eps_next = np.empty(N_DOF, dtype=np.bool_), np.empty(N_DOF)
    for j in range(N_DOF):
        tau[j] = min(max(tau_c[j], lo[j]), hi[j])
        saturated[j] = tau_c[j] > hi[j] or tau_c[j] < lo[j]
        freeze[j], eps_next[j] = integral_kernel(eps[j], e[j], dt, eps_max[j],     # (7.5)
                                                 tau_c[j] - tau[j], check_applied,
                                                 tau_prev[j] - tau_applied[j])
    w_next = w
    if has_rbf:
        gate = np.empty(N_DOF, dtype=np.bool_)
        for j in range(N_DOF):
            gate[j] = abs(e[j]) < e0[j]
        rate = rbf_rate_kernel(rbf_gamma, e, s, rho_kernel(e, p, delta), gate, error_signal)
        w_next = rbf_update_kernel(w, h, rate, dt, leak, project, w_max, freeze)
    return tau, tau_c, theta_hat, w_norm, saturated, eps_next, w_next


@dataclass(frozen=True)
class NtsmcConfig:
    """Gains of the NTSMC (spec 7.2, defaults of 7.4) and its anti-windup (7.5).

    Attributes
    ----------
    alpha, beta : int
        Odd positive integers with ``1 < alpha/beta < 2`` (default 5/3).
    delta : tuple of 5 float
        Surface weights ``delta_j > 0`` [m^(alpha/beta - 1) s^(-alpha/beta); rad for pitch, yaw].
    K : tuple of 5 float
        Linear reaching gain [1/s^2] (> 0; 7.4: 1).
    kappa : tuple of 5 float
        Robust (boundary-layer) gain [m/s^2, rad/s^2] (>= 0).
    gamma : float
        Boundary-layer width of ``tanh(s/gamma)`` [m, rad] (> 0).
    eps_max : tuple of 5 float
        Clamp of the error integral [m, m, m, rad, rad] (>= 0; 0 disables the integral, so
        ``s = delta^-1 sig(e)^(alpha/beta)``, used to isolate the compensator in tests).
    limits : TauLimits
        Output box (spec 4.4 step 1).
    linear_zone : float
        Improvement over the paper (0 = off, the pure power law of 7.2). With ``r > 0`` the
        term ``sig(e)^(2 - alpha/beta)`` is replaced, for ``|e_j| < e0_j``, by the line
        ``e0_j^(1 - alpha/beta) e_j`` through the same end points, with ``e0_j`` chosen so
        that the sampled linear loop has the discrete gain ``dt c_j k_j = r``
        (``c = (beta/alpha) delta``, ``k = e0^(1 - alpha/beta)``). The unbounded slope at
        ``e = 0`` is what makes the sampled law chatter; ``r = 0.5`` gives a well damped
        linear tail (``e0`` = 3.7 mm/s in surge at dt = 0.01 s), finite-time reaching
        outside it. In (0, 2): 2 is the stability limit of the sampled line.
    """

    alpha: int = 5
    beta: int = 3
    delta: tuple[float, ...] = (2.0, 2.0, 2.0, 1.0, 1.0)
    K: tuple[float, ...] = (1.0,) * N_DOF
    kappa: tuple[float, ...] = (0.05, 0.05, 0.05, 0.02, 0.02)
    gamma: float = 0.02
    eps_max: tuple[float, ...] = (1.0, 1.0, 1.0, 0.3, 0.3)
    limits: TauLimits = field(default_factory=TauLimits)
    linear_zone: float = 0.0

    def __post_init__(self) -> None:
        for name in ('alpha', 'beta'):
            val = getattr(self, name)
            try:
                ok = (not isinstance(val, bool) and float(val).is_integer() and val >= 1)
            except (TypeError, ValueError, OverflowError):
                ok = False
            if not ok:
                raise ValueError(f'{name}: must be a positive odd integer, got {val!r}')
            if int(val) % 2 == 0:
                raise ValueError(f'{name}: must be odd (e^(alpha/beta) real), got {int(val)}')
            object.__setattr__(self, name, int(val))
        ratio = self.alpha / self.beta
        if not 1.0 < ratio < 2.0:
            raise ValueError(
                f'alpha/beta: must lie in (1, 2) for a non-singular terminal surface, got '
                f'{self.alpha}/{self.beta} = {ratio:.4g}')
        for name, strict in (('delta', True), ('K', True), ('kappa', False), ('eps_max', False)):
            object.__setattr__(self, name, as_tuple(name, getattr(self, name), N_DOF, lower=0.0,
                                                    strict=strict))
        object.__setattr__(self, 'gamma', as_scalar('gamma', self.gamma, lower=0.0, strict=True))
        if not isinstance(self.limits, TauLimits):
            raise ValueError(f'limits: expected TauLimits, got {type(self.limits).__name__}')
        lz = self.linear_zone
        if not (isinstance(lz, (int, float)) and not isinstance(lz, bool) and 0.0 <= lz < 2.0):
            raise ValueError(f'linear_zone: expected a discrete gain in [0, 2) (0 = off), '
                             f'got {lz!r}')
        object.__setattr__(self, 'linear_zone', float(lz))

    @property
    def ratio(self) -> float:
        """``alpha / beta`` in (1, 2)."""
        return self.alpha / self.beta


class NtsmcController:
    """NTSMC velocity controller of spec 7.2 with optional RBF compensator (7.3).

    Parameters
    ----------
    config : NtsmcConfig
    nominal : VehicleModel
        The controller's own (nominal) model: ``M_hat``, ``n_hat = C nu + D nu + g``.
    rbf : RbfConfig or None
        Compensator configuration; ``None`` or ``enabled=False``: ``Theta_hat = 0``. With
        ``signal='error'`` the weights adapt only inside the linear zone ``|e_j| < e0_j``
        (:meth:`zone_edge`), so that signal needs ``linear_zone > 0`` (``ValueError``).
    """

    def __init__(self, config: NtsmcConfig, nominal: VehicleModel,
                 rbf: RbfConfig | None = None) -> None:
        if not isinstance(config, NtsmcConfig):
            raise ValueError(f'config: expected NtsmcConfig, got {type(config).__name__}')
        if not isinstance(nominal, VehicleModel):
            raise ValueError(f'nominal: expected VehicleModel, got {type(nominal).__name__}')
        if rbf is not None and not isinstance(rbf, RbfConfig):
            raise ValueError(f'rbf: expected RbfConfig or None, got {type(rbf).__name__}')
        self.config = config
        self.nominal = nominal
        self._m = nominal.m_diag
        self._p = config.ratio                      # alpha / beta
        self._delta = np.array(config.delta)
        self._k = np.array(config.K)
        self._kappa = np.array(config.kappa)
        self._eps_max = np.array(config.eps_max)
        lim = config.limits
        self._gains = np.array([self._m, self._delta, self._k, self._kappa, self._eps_max,
                                lim.tau_min, lim.tau_max], dtype=float)
        self._no_rbf = (np.zeros(1), np.zeros((1, N_DOF)), np.zeros(N_DOF), 0.0, False, 1.0,
                        False)
        self._rbf = (RbfCompensator(rbf, self._m)
                     if rbf is not None and rbf.enabled else None)
        if self._rbf is not None and self._rbf.config.signal == 'error' \
                and config.linear_zone == 0.0:
            raise ValueError("rbf.signal: 'error' learns inside the linear zone of the terminal "
                             'term; it needs ntsmc.linear_zone > 0 (0 given)')
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """``eps = 0`` and RBF weights ``= 0`` (spec 7.2, 7.3)."""
        self._eps = np.zeros(N_DOF)
        self._tau_prev: NDArray[np.float64] | None = None
        if self._rbf is not None:
            self._rbf.reset()

    @property
    def eps(self) -> NDArray[np.float64]:
        """Integral of the velocity error, shape (5,) [m, rad] (a copy)."""
        return self._eps.copy()

    @property
    def rbf(self) -> RbfCompensator | None:
        """The compensator (weights, features), or ``None``."""
        return self._rbf

    # -- surface -------------------------------------------------------------------------------
    def sliding_variable(self, e: NDArray[np.float64],
                         eps: NDArray[np.float64]) -> NDArray[np.float64]:
        """``s = eps + delta^-1 .* sig(e)^(alpha/beta)`` (7.2b), shape (5,) [m, rad]."""
        e = np.ascontiguousarray(e, dtype=float)
        return surface_kernel(e, np.zeros(N_DOF), np.ascontiguousarray(eps, dtype=float),
                              self._p, self._delta, 1.0)[1]

    def rho(self, e: NDArray[np.float64]) -> NDArray[np.float64]:
        """``rho = (alpha/beta) delta^-1 .* |e|^(alpha/beta - 1) >= 0`` (7.2d), shape (5,)."""
        return rho_kernel(np.ascontiguousarray(e, dtype=float), self._p, self._delta)

    def zone_edge(self, dt: float) -> NDArray[np.float64]:
        """Half-width ``e0`` of the linear zone for the step ``dt`` [m/s, rad/s], shape (5,);
        zeros when ``linear_zone = 0``. ``k = e0^(1 - alpha/beta) = r / (dt c)``."""
        return zone_edge_kernel(self._delta, self._p, self.config.linear_zone, float(dt))

    def _terminal(self, e: NDArray[np.float64], e0: NDArray[np.float64]) -> NDArray[np.float64]:
        """``sig(e)^(2 - alpha/beta)``, the line ``e0^(1 - alpha/beta) e`` for ``|e| < e0``."""
        return terminal_kernel(np.ascontiguousarray(e, dtype=float),
                               np.ascontiguousarray(e0, dtype=float), self._p,
                               self.config.linear_zone != 0.0)

    # -- runtime -------------------------------------------------------------------------------
    def step(self, dt: float, eta: ArrayLike, nu: ArrayLike, v_d: ArrayLike,
             v_d_dot: ArrayLike, tau_applied: ArrayLike | None = None,
             current_body: NDArray[np.float64] | None = None) -> VelocityControlResult:
        """Compute the generalised force for this step, then advance ``eps`` and the weights.

        Parameters
        ----------
        dt : float
            Time to the next call [s] (the inner-loop step h, spec 11), > 0.
        eta : array_like, shape (5,)
            Measured pose ``[x, y, z, theta, psi]`` [m, rad] (for ``g_hat``).
        nu : array_like, shape (5,)
            Measured ground velocity ``[u, v, w, q, r]`` [m/s, rad/s].
        v_d : array_like, shape (5,)
            Desired velocity (prefiltered command, 5.9) [m/s, rad/s].
        v_d_dot : array_like, shape (5,)
            Its derivative [m/s^2, rad/s^2].
        tau_applied : array_like, shape (5,), optional
            Force the allocator achieved for the previous step's ``tau`` [N, N m]. When
            given, DOF j also counts as saturated when it differs from that ``tau`` by more
            than 1e-6 (thruster saturation, spec 4.4 step 4; one step late, since the
            allocator runs after this call). Default ``None``: the box saturation alone.
        current_body : ndarray, shape (5,), optional
            Estimated water current in the body frame ``nu_c`` [m/s] (finite; from
            :class:`~auv_velocity_ntsmc.current_observer.CurrentObserver`): the model terms
            ``C_hat, D_hat`` are then evaluated at ``nu - nu_c``. Default ``None``: at
            ``nu`` (spec 7.5).

        Returns
        -------
        VelocityControlResult
        """
        dt, eta, nu, v_d, v_d_dot, tau_applied = step_inputs(
            dt, eta, nu, v_d, v_d_dot, tau_applied)
        cfg, rbf = self.config, self._rbf
        eps = self._eps
        e, s, arg = surface_kernel(nu, v_d, eps, self._p, self._delta, cfg.gamma)  # (7.2a-b)
        check = tau_applied is not None and self._tau_prev is not None
        prev = self._tau_prev if self._tau_prev is not None else nu    # dummies when
        applied = tau_applied if tau_applied is not None else nu          # not checked
        if rbf is not None:
            h = rbf.features(nu, e)
            w, leak, project, error_signal = rbf._w, rbf._leak, rbf._project, rbf._error_signal
            rbf_gamma, w_max = rbf._gamma, rbf.config.w_max
        else:
            h, w, rbf_gamma, leak, project, w_max, error_signal = self._no_rbf
        nu_model = nu if current_body is None else nu - current_body
        tau, tau_c, theta_hat, w_norm, saturated, eps_next, w_next = law_kernel(
            self.nominal._coef, self._gains, self._p, cfg.linear_zone, dt, eta, nu_model,
            v_d_dot, e, s, np.tanh(arg), eps, check, prev, applied, rbf is not None, h, w,
            rbf_gamma, leak, project, w_max, error_signal)
        self._tau_prev = tau
        self._eps = eps_next
        if rbf is not None:
            rbf._w = w_next
        return VelocityControlResult(
            tau=tau, tau_unsaturated=tau_c, e=e, s=s, eps=eps.copy(),
            disturbance_estimate=theta_hat, rbf_weight_norm=w_norm, saturated=saturated)
