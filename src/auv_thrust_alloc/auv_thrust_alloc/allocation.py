"""Thrust allocation of the five-thruster AUV (MODEL_SPEC section 4, paper eq. 7).

The thrusters, their order ``T = [T_x, T_y1, T_y2, T_z1, T_z2]`` [N], the geometry and
``tau = B_T T`` are those of :mod:`auv_dynamics.thrusters` (spec 4.1), where the plant's
thruster model lives; this module inverts ``B_T`` (``det B_T = -4 l_y l_z``, spec 4.2).

Each thruster saturates at ``[t_min, t_max]`` (paper: [-90, 135] N). Three ways to map a
requested ``tau`` onto the box (spec 4.4 step 2):

* ``'clip'``     elementwise clip of ``B_T^-1 tau``;
* ``'scale'``    largest ``s in [0, 1]`` with ``s B_T^-1 tau`` inside the box, so the achieved
  wrench ``s tau`` is parallel to the request;
* ``'priority'`` per thruster pair the moment is kept exact (when feasible) and the force is
  sacrificed first; the surge thrust is clipped.

A failed thruster (``enabled[i] = False``) is held at zero by giving it the limits [0, 0];
the allocation is then degraded (the reachable wrenches span only 4 dimensions) and the result
says so.

The mapping is a compiled kernel (numba, :func:`allocate_kernel`); :meth:`ThrustAllocator.allocate`
validates the request in Python first.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.thrusters import allocation_matrix, check_arm, T_MAX, T_MIN, ThrusterGeometry
from auv_msgs_py.contract import THRUSTER_NAMES
from auv_msgs_py.validation import as_vector

__all__ = [
    'MODES', 'ThrusterConfig', 'AllocationResult', 'ThrustAllocator',
    'allocation_inverse',
]

#: Saturation modes accepted by :class:`ThrusterConfig`.
MODES = ('clip', 'scale', 'priority')

_N = len(THRUSTER_NAMES)

#: Slack when deciding whether a thrust is at or beyond a limit [N].
_LIMIT_TOL = 1e-9


def allocation_inverse(l_y: float = 0.8, l_z: float = 0.8) -> NDArray[np.float64]:
    """Closed-form inverse ``B_T^-1`` of spec 4.2 (no numerical inversion).

    Parameters
    ----------
    l_y, l_z : float
        Longitudinal arms of the sway and heave thruster pairs [m], both > 0.

    Returns
    -------
    ndarray, shape (5, 5)
        ``T = B_T^-1 @ tau``: ``T_x = X``, ``T_y1,2 = Y/2 +- N/(2 l_y)``,
        ``T_z1,2 = Z/2 -+ M/(2 l_z)``.

    Raises
    ------
    ValueError
        If an arm is not finite and > 0 (singular allocation matrix).
    """
    l_y, l_z = check_arm('l_y', l_y), check_arm('l_z', l_z)
    ky, kz = 0.5 / l_y, 0.5 / l_z
    return np.array([
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.5, 0.0, 0.0, ky],
        [0.0, 0.5, 0.0, 0.0, -ky],
        [0.0, 0.0, 0.5, -kz, 0.0],
        [0.0, 0.0, 0.5, kz, 0.0],
    ])


@dataclass(frozen=True)
class ThrusterConfig:
    """Thruster geometry, limits and saturation mode (spec 2.7, 4.3, 4.4).

    Sequences are stored as tuples, in the order of :data:`THRUSTER_NAMES`.

    Attributes
    ----------
    l_y : float
        Arm of the sway pair, thrusters at ``x = +-l_y`` [m], > 0.
    l_z : float
        Arm of the heave pair, thrusters at ``x = +-l_z`` [m], > 0.
    t_min, t_max : tuple of float, length 5
        Thrust limits [N], ``t_min[i] < 0 < t_max[i]``.
    mode : str
        ``'clip'``, ``'scale'`` or ``'priority'`` (see the module docstring).
    enabled : tuple of bool, length 5
        ``False`` marks a failed thruster: its thrust is held at 0 (limits [0, 0]).
    """

    l_y: float = 0.8
    l_z: float = 0.8
    t_min: tuple[float, ...] = (T_MIN,) * _N
    t_max: tuple[float, ...] = (T_MAX,) * _N
    mode: str = 'priority'
    enabled: tuple[bool, ...] = (True,) * _N

    def __post_init__(self) -> None:
        geometry = ThrusterGeometry(self.l_y, self.l_z, self.t_min, self.t_max)  # validates
        for name in ('l_y', 'l_z', 't_min', 't_max'):
            object.__setattr__(self, name, getattr(geometry, name))
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')
        enabled = tuple(self.enabled)
        if len(enabled) != _N or not all(isinstance(e, bool | np.bool_) for e in enabled):
            raise ValueError(
                f'enabled must be {_N} booleans, one per thruster {THRUSTER_NAMES}, '
                f'got {self.enabled!r}')
        object.__setattr__(self, 'enabled', tuple(bool(e) for e in enabled))


@dataclass(frozen=True, eq=False)
class AllocationResult:
    """Outcome of :meth:`ThrustAllocator.allocate`.

    Attributes
    ----------
    thrust : ndarray, shape (5,)
        Saturated thrust set-points ``T`` [N], order of :data:`THRUSTER_NAMES`.
    tau_requested : ndarray, shape (5,)
        Requested wrench ``tau_c`` [N, N, N, N m, N m].
    tau_achieved : ndarray, shape (5,)
        ``B_T @ thrust``, the wrench actually applied ``tau_a`` [N, N, N, N m, N m].
    shortfall : ndarray, shape (5,)
        ``tau_requested - tau_achieved`` [N, N, N, N m, N m] (anti-windup input, spec 4.4).
    saturated : ndarray of bool, shape (5,)
        Thrusters sitting at a limit because ``B_T^-1 tau_requested`` was outside it.
    scale : float
        Direction-preserving factor ``s`` of ``'scale'`` mode [-], 1.0 in the other modes.
    degraded : bool
        True when at least one thruster is disabled (reachable wrenches span 4 dimensions).
    """

    thrust: NDArray[np.float64]
    tau_requested: NDArray[np.float64]
    tau_achieved: NDArray[np.float64]
    shortfall: NDArray[np.float64]
    saturated: NDArray[np.bool_]
    scale: float
    degraded: bool


@njit(cache=True)
def _pair(force: float, d: float, lo0: float, lo1: float, hi0: float,
          hi1: float) -> tuple[float, float]:
    """Moment-priority saturation of one thruster pair ``T_1 = c + d``, ``T_2 = c - d``.

    ``d`` (the differential thrust that makes the moment [N]) is clipped to the range in
    which some ``c`` keeps both thrusts inside ``[lo, hi]``; then the common part ``c`` [N]
    (``force = 2 c``) is clipped to what is left. With equal limits ``[t_min, t_max]`` this is
    spec 4.4: ``|d| <= (t_max - t_min)/2``, ``c in [t_min + |d|, t_max - |d|]``.
    """
    d = min(max(d, 0.5 * (lo0 - hi1)), 0.5 * (hi0 - lo1))
    c_lo = max(lo0 - d, lo1 + d)
    c_hi = min(hi0 - d, hi1 + d)
    c = min(max(0.5 * force, c_lo), c_hi)
    return c + d, c - d


_MODE_CODES = {mode: i for i, mode in enumerate(MODES)}


@njit(cache=True)
def allocate_kernel(B: NDArray[np.float64], B_inv: NDArray[np.float64],
                    lo: NDArray[np.float64], hi: NDArray[np.float64],
                    enabled: NDArray[np.bool_], mode: int, l_y: float, l_z: float,
                    tau: NDArray[np.float64]):
    """Saturated thrusts for ``tau`` (mode 0 clip, 1 scale, 2 priority).

    Returns ``thrust, tau_achieved, saturated, scale`` (see :class:`AllocationResult`).
    """
    raw = B_inv @ tau                     # through BLAS, as numpy's matmul computed it
    thrust = np.empty(_N)
    scale = 1.0
    if mode == 0:
        for i in range(_N):
            thrust[i] = min(max(raw[i], lo[i]), hi[i])
    elif mode == 1:
        # the share of a disabled thruster is dropped first (it cannot be delivered)
        kept = np.empty(_N)
        for i in range(_N):
            kept[i] = raw[i] if enabled[i] else 0.0
            ratio = 1.0
            if kept[i] > hi[i]:
                ratio = hi[i] / kept[i]
            elif kept[i] < lo[i]:
                ratio = lo[i] / kept[i]
            scale = min(scale, ratio)
        for i in range(_N):
            thrust[i] = scale * kept[i]
    else:
        thrust[0] = min(max(tau[0], lo[0]), hi[0])
        # Sway pair: Y = T_y1 + T_y2 = 2c, N = l_y (T_y1 - T_y2) = 2 l_y d.
        thrust[1], thrust[2] = _pair(tau[1], tau[4] / (2.0 * l_y), lo[1], lo[2], hi[1], hi[2])
        # Heave pair: Z = T_z1 + T_z2 = 2c, M = l_z (T_z2 - T_z1) = -2 l_z d.
        thrust[3], thrust[4] = _pair(tau[2], -tau[3] / (2.0 * l_z), lo[3], lo[4], hi[3], hi[4])
    saturated = np.empty(_N, dtype=np.bool_)
    for i in range(_N):
        # Guard against rounding by an ulp at the limits (a no-op otherwise).
        thrust[i] = min(max(thrust[i], lo[i]), hi[i])
        outside = raw[i] < lo[i] - _LIMIT_TOL or raw[i] > hi[i] + _LIMIT_TOL
        at_limit = thrust[i] <= lo[i] + _LIMIT_TOL or thrust[i] >= hi[i] - _LIMIT_TOL
        saturated[i] = outside and at_limit
    return thrust, B @ thrust, saturated, scale


class ThrustAllocator:
    """Map a requested wrench onto the five saturating thrusters (spec 4.4 step 2).

    Parameters
    ----------
    config : ThrusterConfig, optional
        Geometry, limits, mode and enabled mask; the defaults of spec 2.7 / 4.3 if omitted.

    Notes
    -----
    Stateless: ``allocate`` depends only on its argument and the config. To change the
    config, build a new allocator.
    """

    def __init__(self, config: ThrusterConfig | None = None) -> None:
        self._config = ThrusterConfig() if config is None else config
        cfg = self._config
        self._B = allocation_matrix(cfg.l_y, cfg.l_z)
        self._B_inv = allocation_inverse(cfg.l_y, cfg.l_z)
        self._enabled = np.array(cfg.enabled, dtype=bool)
        self._lower = np.where(self._enabled, cfg.t_min, 0.0)
        self._upper = np.where(self._enabled, cfg.t_max, 0.0)
        self._degraded = not bool(np.all(self._enabled))

    @property
    def config(self) -> ThrusterConfig:
        """The configuration in use."""
        return self._config

    @property
    def matrix(self) -> NDArray[np.float64]:
        """``B_T``, shape (5, 5) (a copy)."""
        return self._B.copy()

    @property
    def lower(self) -> NDArray[np.float64]:
        """Effective lower thrust limits [N], shape (5,); 0 for disabled thrusters."""
        return self._lower.copy()

    @property
    def upper(self) -> NDArray[np.float64]:
        """Effective upper thrust limits [N], shape (5,); 0 for disabled thrusters."""
        return self._upper.copy()

    def warm_up(self) -> None:
        """Load the compiled allocation kernel (numba's on-disk cache, read at its first
        call) before the first wrench: one allocation of a zero wrench (stateless)."""
        self.allocate(np.zeros(_N))

    def allocate(self, tau: ArrayLike) -> AllocationResult:
        """Allocate and saturate a requested wrench.

        Parameters
        ----------
        tau : array_like, shape (5,)
            Requested wrench ``[X, Y, Z, M, N]`` [N, N, N, N m, N m], finite.

        Returns
        -------
        AllocationResult
            Thrusts [N] within the effective limits and the wrench they produce.

        Raises
        ------
        ValueError
            If ``tau`` does not have shape (5,) or has non-finite entries.
        """
        tau = as_vector('tau', tau, _N, unit='N, N, N, N m, N m')
        cfg = self._config
        thrust, achieved, saturated, scale = allocate_kernel(
            self._B, self._B_inv, self._lower, self._upper, self._enabled,
            _MODE_CODES[cfg.mode], cfg.l_y, cfg.l_z, tau)
        return AllocationResult(
            thrust=thrust, tau_requested=tau, tau_achieved=achieved,
            shortfall=tau - achieved, saturated=saturated, scale=scale,
            degraded=self._degraded)
