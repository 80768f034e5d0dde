"""Gaussian RBF-NN compensator of the lumped uncertainty (MODEL_SPEC section 7.3).

Network (one shared hidden layer of ``n`` Gaussians, 5 outputs)::

    z         = [ nu ./ v_max ; e ./ dv_max ]                  in R^10      (7.3, input)
    h_i(z)    = exp( -||z - c_i||^2 / (2 sigma_h^2) ),          i = 1..n    (7.3, hidden)
    Theta_hat = M_hat .* ( W_hat^T h(z) )                       [N, N m]    (7.3, output)

``W_hat`` is ``n x 5`` in acceleration units [m/s^2, rad/s^2] so one gain fits every DOF.
Adaptive law (Lyapunov-based, sigma-modification; sign of 7.3: ``e = nu - v_d`` and
``Theta`` on the left of the model)::

    w_hat_j_dot = -Gamma_j h(z) rho_j(e_j) s_j  -  lambda_sigma w_hat_j        (7.3, law)

with ``rho_j = (alpha/beta) delta_j^-1 |e_j|^(alpha/beta - 1)`` from the NTSMC (7.2). Optional
projection of each column onto ``||w_hat_j|| <= w_max``. Integrated with explicit Euler
(spec 11 step 6); a per-DOF freeze mask implements the anti-windup of 7.5.

Because ``rho_j ~ |e_j|^(2/3)`` and the terminal term keeps ``e`` very small, adaptation is
slow: a constant wrench is learned only as the integral ``eps`` hands the load over (a few
hundred seconds for 20 N in surge with the 7.4 gains), and sigma-modification leaves a bias
toward zero (tests/test_velocity_rbf.py quantifies both).

Error-driven law (``signal='error'``, an improvement over 7.3, used by the improved
combination with the NTSMC's linear zone)::

    w_hat_j_dot = -Gamma_j h(z) e_j [|e_j| < e0_j]  -  lambda_sigma w_hat_j

from ``V = 1/2 e^T e + sum_j G_j(eps_j) + 1/2 sum_j w~_j^T w~_j / Gamma_j`` with
``G_j' = g_j = K_j x + kappa_j tanh(x/gamma)``: along the NTSMC closed loop
``V_dot = -sum_j [c_j e_j phi_j(e_j) + e_j (g_j(s_j) - g_j(eps_j)) + e_j epsilon_j]`` where
both bracketed leading terms are >= 0 (``s - eps = delta^-1 sig(e)^(alpha/beta)`` has the
sign of ``e``, ``g`` increases), so the same UUB argument holds without the vanishing
``rho``. The NTSMC gates it to its linear zone ``|e_j| < e0_j``
(tests/test_velocity_improved.py measures the effect of each piece).

Centres: deterministic on the diagonal of the normalised box by default (``c_i = c_bar_i 1``,
``c_bar_i = -1 + 2 (i - 1)/(n - 1)``), or k-means on pilot samples with the width heuristic
``sigma_h = d_max / sqrt(2 n)`` (:func:`kmeans_centres`).

The output, the learning rate and the weight update are compiled (numba, ``rbf_*_kernel``),
shared by :class:`RbfCompensator` and the NTSMC's step kernel. The squared distances and the
Gaussian stay numpy's (``einsum``, ``exp``): their SIMD loops round differently from scalar
code, and keeping them keeps the results bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.cluster.vq import kmeans2

from auv_msgs_py.validation import as_dt, as_scalar, as_tuple, as_vector
from auv_velocity_ntsmc.limits import N_DOF

__all__ = ['RbfConfig', 'RbfCompensator', 'diagonal_centres', 'kmeans_centres', 'RBF_LAWS',
           'RBF_SIGNALS', 'N_INPUT']

#: Length of the network input ``z = [nu ./ v_max ; e ./ dv_max]``.
N_INPUT = 2 * N_DOF

#: Adaptive-law variants: sigma-modification, projection, or both.
RBF_LAWS = ('sigma', 'projection', 'both')

#: Learning signals ``y_j`` of the weight law ``w_j_dot = -Gamma_j h y_j``: the spec's
#: ``rho_j s_j`` (7.3) or the velocity error ``e_j`` (energy Lyapunov function, see module doc).
RBF_SIGNALS = ('rho_s', 'error')


def diagonal_centres(n: int) -> NDArray[np.float64]:
    """Deterministic centres on the diagonal of the normalised box (spec 7.3 default).

    Parameters
    ----------
    n : int
        Number of neurons (>= 1).

    Returns
    -------
    ndarray, shape (n, 10)
        Row i is ``c_bar_i * ones(10)``, ``c_bar_i = -1 + 2 i / (n - 1)`` (0-based i);
        a single neuron sits at the origin.
    """
    if int(n) != n or n < 1:
        raise ValueError(f'n: must be an integer >= 1, got {n!r}')
    c_bar = np.zeros(1) if n == 1 else np.linspace(-1.0, 1.0, int(n))
    return np.repeat(c_bar[:, None], N_INPUT, axis=1)


def kmeans_centres(samples: ArrayLike, n: int, rng: np.random.Generator, *,
                   restarts: int = 10, iterations: int = 50
                   ) -> tuple[NDArray[np.float64], float]:
    """Centres by k-means on pilot samples of ``z`` and the usual width heuristic (spec 7.3).

    Parameters
    ----------
    samples : array_like, shape (N, 10)
        Normalised network inputs ``z`` collected in a pilot run (e.g. with the PD), N >= n.
    n : int
        Number of centres.
    rng : numpy.random.Generator
        Seeded generator for the k-means++ initialisations (reproducible).
    restarts : int
        Independent k-means++ runs; the one with the smallest within-cluster sum of squares
        is kept (k-means only finds a local minimum).
    iterations : int
        Lloyd iterations per run (``scipy.cluster.vq.kmeans2``).

    Returns
    -------
    centres : ndarray, shape (n, 10)
    sigma_h : float
        ``d_max / sqrt(2 n)``, ``d_max`` the largest distance between two centres.
    """
    data = np.asarray(samples, dtype=float)
    if data.ndim != 2 or data.shape[1] != N_INPUT:
        raise ValueError(f'samples: expected shape (N, {N_INPUT}), got shape {data.shape}')
    if int(n) != n or n < 2 or data.shape[0] < n:
        raise ValueError(f'n: must be an integer in [2, N={data.shape[0]}], got {n!r}')
    if not np.all(np.isfinite(data)):
        raise ValueError('samples: entries must be finite')
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng: expected a numpy.random.Generator, got {type(rng).__name__}')
    if int(restarts) != restarts or restarts < 1 or int(iterations) != iterations \
            or iterations < 1:
        raise ValueError(f'restarts, iterations: must be integers >= 1, got {restarts!r}, '
                         f'{iterations!r}')
    best, best_sse = None, np.inf
    for _ in range(int(restarts)):
        cand, label = kmeans2(data, int(n), iter=int(iterations), minit='++', rng=rng)
        sse = float(np.sum((data - cand[label]) ** 2))
        if sse < best_sse:
            best, best_sse = cand, sse
    assert best is not None                  # restarts >= 1: the loop ran
    centres = best
    d_max = float(np.max(np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2)))
    if d_max <= 0.0:
        raise ValueError('samples: k-means returned coincident centres (degenerate data)')
    return centres, d_max / np.sqrt(2.0 * n)


@njit(cache=True)
def rbf_offsets_kernel(centres: NDArray[np.float64], scale: NDArray[np.float64],
                       nu: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.float64]:
    """``c_i - z`` for ``z = [nu ; e] .* scale``, shape (n, 10)."""
    n = centres.shape[0]
    z = np.empty(N_INPUT)
    for j in range(N_DOF):
        z[j] = nu[j] * scale[j]
        z[N_DOF + j] = e[j] * scale[N_DOF + j]
    out = np.empty((n, N_INPUT))
    for i in range(n):
        for j in range(N_INPUT):
            out[i, j] = centres[i, j] - z[j]
    return out


@njit(cache=True)
def rbf_output_kernel(m_hat: NDArray[np.float64], h: NDArray[np.float64],
                      w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Theta_hat = M_hat .* (W^T h)`` (the product by BLAS, as numpy computes it)."""
    return m_hat * (h @ w)


@njit(cache=True)
def rbf_rate_kernel(gamma: NDArray[np.float64], e: NDArray[np.float64],
                    s: NDArray[np.float64], rho: NDArray[np.float64],
                    gate: NDArray[np.bool_], error_signal: bool) -> NDArray[np.float64]:
    """``Gamma .* y``: ``Gamma .* (e where gate)`` or ``(Gamma .* rho) .* s``."""
    out = np.empty(N_DOF)
    for j in range(N_DOF):
        if error_signal:
            out[j] = gamma[j] * (e[j] if gate[j] else 0.0)
        else:
            out[j] = gamma[j] * rho[j] * s[j]
    return out


@njit(cache=True)
def rbf_update_kernel(w: NDArray[np.float64], h: NDArray[np.float64],
                      rate: NDArray[np.float64], dt: float, leak: float, project: bool,
                      w_max: float, freeze: NDArray[np.bool_]) -> NDArray[np.float64]:
    """One explicit-Euler step of the weight law (projection, freeze), new array (n, 5)."""
    n = w.shape[0]
    y = np.empty((n, N_DOF))
    for i in range(n):
        for j in range(N_DOF):
            y[i, j] = h[i] * -rate[j]
    if project:
        limit = w_max ** 2
        for j in range(N_DOF):
            norm2 = w[0, j] * w[0, j]
            wy = w[0, j] * y[0, j]
            for i in range(1, n):
                norm2 += w[i, j] * w[i, j]
                wy += w[i, j] * y[i, j]
            if norm2 >= limit and wy > 0.0:
                ratio = wy / norm2
                for i in range(n):
                    y[i, j] -= w[i, j] * ratio
    w_new = np.empty((n, N_DOF))
    for i in range(n):
        for j in range(N_DOF):
            w_new[i, j] = w[i, j] + dt * (y[i, j] - leak * w[i, j])
    if project:
        for j in range(N_DOF):
            norm2 = w_new[0, j] * w_new[0, j]
            for i in range(1, n):
                norm2 += w_new[i, j] * w_new[i, j]
            norm = math.sqrt(norm2)
            if norm > w_max:
                factor = w_max / norm
                for i in range(n):
                    w_new[i, j] *= factor
    for j in range(N_DOF):
        if freeze[j]:
            for i in range(n):
                w_new[i, j] = w[i, j]
    return w_new


@dataclass(frozen=True)
class RbfConfig:
    """Configuration of the RBF compensator (spec 7.3, defaults of 7.4).

    Attributes
    ----------
    n : int
        Hidden neurons (paper Table 2: 15).
    sigma_h : float
        Gaussian width in normalised units [-] (> 0).
    gamma_w : tuple of 5 float
        Adaptation gains ``Gamma_j`` per output column (> 0) [1/s^4: ``w`` in m/s^2,
        ``rho`` in s, ``s`` in m (rad for pitch and yaw, where ``w`` is in rad/s^2)].
    lambda_sigma : float
        Sigma-modification leakage [1/s] (>= 0; used by laws ``'sigma'`` and ``'both'``).
    law : str
        ``'sigma'`` (leakage only, default), ``'projection'`` (column norm kept
        ``<= w_max``, no leakage) or ``'both'``.
    w_max : float
        Projection radius per column [m/s^2 or rad/s^2] (> 0).
    enabled : bool
        ``False``: the controller behaves as if there were no compensator.
    signal : str
        Learning signal ``y_j`` of ``w_j_dot = -Gamma_j h y_j - lambda_sigma w_j``:
        ``'rho_s'`` (spec 7.3, default; ``Gamma`` in 1/s^4 units as above) or ``'error'``
        (``y_j = e_j``, improvement; ``Gamma`` then in 1/s^2).
    v_max : tuple of 5 float
        Velocity normaliser [m/s, rad/s] (> 0; Table 2 bounds).
    dv_max : tuple of 5 float
        Error normaliser [m/s, rad/s] (> 0; Table 2 increment bounds).
    centres : tuple of n tuples of 10 float, or None
        Explicit centres (e.g. from :func:`kmeans_centres`); ``None``: diagonal default.
    """

    n: int = 15
    sigma_h: float = 1.5
    gamma_w: tuple[float, ...] = (5.0,) * N_DOF
    lambda_sigma: float = 0.01
    law: str = 'sigma'
    w_max: float = 0.5
    enabled: bool = True
    signal: str = 'rho_s'
    v_max: tuple[float, ...] = (2.0, 2.0, 2.0, 0.5, 0.5)
    dv_max: tuple[float, ...] = (0.15, 0.1, 0.1, 0.05, 0.05)
    centres: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or int(self.n) != self.n or self.n < 1:
            raise ValueError(f'n: must be an integer >= 1, got {self.n!r}')
        object.__setattr__(self, 'n', int(self.n))
        for name, strict in (('sigma_h', True), ('lambda_sigma', False), ('w_max', True)):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), lower=0.0,
                                                     strict=strict))
        for name in ('gamma_w', 'v_max', 'dv_max'):
            object.__setattr__(self, name, as_tuple(name, getattr(self, name), N_DOF, lower=0.0,
                                                    strict=True))
        if self.law not in RBF_LAWS:
            raise ValueError(f'law: expected one of {RBF_LAWS}, got {self.law!r}')
        object.__setattr__(self, 'enabled', bool(self.enabled))
        if self.signal not in RBF_SIGNALS:
            raise ValueError(f'signal: expected one of {RBF_SIGNALS}, got {self.signal!r}')
        if self.centres is not None:
            c = np.asarray(self.centres, dtype=float)
            if c.shape != (self.n, N_INPUT) or not np.all(np.isfinite(c)):
                raise ValueError(
                    f'centres: expected finite entries of shape ({self.n}, {N_INPUT}), got '
                    f'shape {c.shape}')
            object.__setattr__(self, 'centres', tuple(tuple(float(x) for x in row) for row in c))

    @classmethod
    def from_kmeans(cls, samples: ArrayLike, rng: np.random.Generator,
                    **kwargs: Any) -> RbfConfig:
        """Config whose centres and ``sigma_h`` come from :func:`kmeans_centres`.

        ``kwargs`` are the other fields (``n`` defaults to 15).
        """
        n = kwargs.pop('n', cls.n)
        centres, sigma_h = kmeans_centres(samples, n, rng)
        return cls(n=n, sigma_h=sigma_h, centres=tuple(map(tuple, centres)), **kwargs)

    @property
    def centre_array(self) -> NDArray[np.float64]:
        """Centres as an array, shape (n, 10)."""
        if self.centres is None:
            return diagonal_centres(self.n)
        return np.array(self.centres)


class RbfCompensator:
    """State (the weights) and equations of the RBF-NN compensator (spec 7.3).

    The controller calls :meth:`features` and :meth:`output` to form ``Theta_hat`` and then
    :meth:`step` once per control step to adapt the weights.

    Parameters
    ----------
    config : RbfConfig
    m_hat : array_like, shape (5,)
        Nominal inertia diagonal ``M_hat`` [kg, kg, kg, kg m^2, kg m^2] (output scaling).
    """

    def __init__(self, config: RbfConfig, m_hat: ArrayLike) -> None:
        if not isinstance(config, RbfConfig):
            raise ValueError(f'config: expected RbfConfig, got {type(config).__name__}')
        self.config = config
        self._m = np.array(as_tuple('m_hat', m_hat, N_DOF, lower=0.0, strict=True))
        self._c = config.centre_array
        self._inv_2s2 = 1.0 / (2.0 * config.sigma_h ** 2)
        self._neg_inv_2s2 = -self._inv_2s2          # -(q) * a == q * (-a), bit for bit
        self._scale = 1.0 / np.concatenate([np.array(config.v_max), np.array(config.dv_max)])
        self._gamma = np.array(config.gamma_w)
        self._leak = config.lambda_sigma if config.law in ('sigma', 'both') else 0.0
        self._project = config.law in ('projection', 'both')
        self._error_signal = config.signal == 'error'
        self._no_freeze = np.zeros(N_DOF, dtype=bool)
        self.reset()

    def reset(self) -> None:
        """Weights back to ``W_hat(0) = 0`` (spec 7.3)."""
        self._w = np.zeros((self.config.n, N_DOF))

    @property
    def weights(self) -> NDArray[np.float64]:
        """``W_hat``, shape (n, 5) [m/s^2, rad/s^2] (a copy)."""
        return self._w.copy()

    def set_weights(self, w: ArrayLike) -> None:
        """Load weights of shape (n, 5) (e.g. from a previous run); must be finite."""
        arr = np.array(w, dtype=float, order='C')
        if arr.shape != self._w.shape or not np.all(np.isfinite(arr)):
            raise ValueError(f'w: expected finite entries of shape {self._w.shape}, '
                             f'got shape {arr.shape}')
        self._w = arr

    @property
    def weight_norm(self) -> float:
        """Frobenius norm ``||W_hat||`` [m/s^2]."""
        flat = self._w.ravel()
        return float(np.sqrt(flat @ flat))

    def features(self, nu: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.float64]:
        """Hidden-layer output ``h(z)`` for ``z = [nu ./ v_max ; e ./ dv_max]``, shape (n,).

        Parameters
        ----------
        nu : ndarray, shape (5,)
            Measured ground velocity [m/s, rad/s].
        e : ndarray, shape (5,)
            Velocity error ``nu - v_d`` [m/s, rad/s].
        """
        d = rbf_offsets_kernel(self._c, self._scale, np.ascontiguousarray(nu, dtype=float),
                               np.ascontiguousarray(e, dtype=float))
        return np.exp(np.einsum('ij,ij->i', d, d) * self._neg_inv_2s2)

    def output(self, h: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Theta_hat = M_hat .* (W_hat^T h)``, shape (5,) [N, N m]."""
        return rbf_output_kernel(self._m, np.ascontiguousarray(h, dtype=float), self._w)

    def drive(self, e: NDArray[np.float64], s: NDArray[np.float64], rho: NDArray[np.float64],
              gate: NDArray[np.bool_]) -> NDArray[np.float64]:
        """The learning signal ``y`` of the configured law, shape (5,).

        ``rho .* s`` for ``signal='rho_s'`` (7.3); for ``signal='error'``, ``e_j`` where
        ``gate_j`` and 0 elsewhere (the NTSMC gates it to its linear zone ``|e_j| < e0_j``,
        where the energy argument of the module doc holds; outside, the terminal law reaches
        the zone in finite time with the weights held). Arguments as in the NTSMC: velocity
        error [m/s, rad/s], sliding variable [m, rad], ``rho`` [s], boolean mask.
        """
        if self._error_signal:
            return np.where(gate, e, 0.0)
        return rho * s

    def _rate(self, e: NDArray[np.float64], s: NDArray[np.float64], rho: NDArray[np.float64],
              gate: NDArray[np.bool_]) -> NDArray[np.float64]:
        """``Gamma .* drive(...)``, evaluated as ``(Gamma rho) s`` for ``rho_s`` so that the
        spec law rounds exactly as before the error signal existed (the paper's rows of
        docs/RESULTS.md stay bit-identical)."""
        return rbf_rate_kernel(self._gamma, e, s, rho, np.ascontiguousarray(gate, dtype=bool),
                               self._error_signal)

    def step(self, dt: float, h: NDArray[np.float64], y: NDArray[np.float64],
             freeze: NDArray[np.bool_] | None = None) -> None:
        """Advance the weights by one explicit-Euler step of ``w_j_dot = -Gamma_j h y_j
        - lambda_sigma w_j`` (7.3; projection as configured).

        Parameters
        ----------
        dt : float
            Step [s], > 0.
        h : ndarray, shape (n,)
            Hidden-layer output at this step.
        y : ndarray, shape (5,)
            Learning signal (:meth:`drive`): ``rho_j s_j`` [m s] or ``e_j`` [m/s, rad/s].
        freeze : ndarray of bool, shape (5,), optional
            Columns left unchanged this step (anti-windup, 7.5).
        """
        freeze_mask = None
        if freeze is not None:
            freeze_mask = np.asarray(freeze, dtype=bool)
            if freeze_mask.shape != (N_DOF,):
                raise ValueError(f'freeze: expected shape ({N_DOF},), got {freeze_mask.shape}')
        h = np.asarray(h, dtype=float)
        if h.shape != (self.config.n,) or not np.isfinite(h).all():
            raise ValueError(f'h: expected finite entries of shape ({self.config.n},), got '
                             f'shape {h.shape}')
        self._update(as_dt(dt), h, self._gamma * as_vector('y', y, N_DOF), freeze_mask)

    def _update(self, dt: float, h: NDArray[np.float64], rate: NDArray[np.float64],
                freeze: NDArray[np.bool_] | None) -> None:
        """:meth:`step` without input validation, ``rate = Gamma .* y`` (:meth:`_rate`)."""
        mask = self._no_freeze if freeze is None else freeze
        self._w = rbf_update_kernel(self._w, h, np.ascontiguousarray(rate, dtype=float), dt,
                                    self._leak, self._project, self.config.w_max, mask)
