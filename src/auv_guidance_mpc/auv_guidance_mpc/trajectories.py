"""Reference trajectories ``eta_d(t)`` of the guidance loop (MODEL_SPEC section 9).

Every trajectory gives the generalised position ``eta_d = [x, y, z, theta, psi]``
[m, m, m, rad, rad] in NED and its first two time derivatives, analytically. Yaw is
**unwrapped** (the helix reaches ``psi_d = 10 rad`` at t = 100 s); consumers that compare it
with a wrapped measurement use ``ssa`` (see :mod:`auv_guidance_mpc.mpc`).

All evaluators accept a scalar time ``t`` [s] (returning shape (5,)) or a 1-D array of
times (returning shape (N, 5)).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

__all__ = ['Trajectory', 'Case1Helix', 'Case2Curve', 'WaypointSpline', 'make_trajectory',
           'TRAJECTORY_KINDS']

#: Values accepted for ``spec['kind']`` by :func:`make_trajectory`.
TRAJECTORY_KINDS = ('case1', 'case2', 'waypoints')


class Trajectory:
    """Base class: scalar/array dispatch around three vectorised evaluators.

    Subclasses implement ``_eta``, ``_eta_dot`` and ``_eta_ddot`` for a 1-D float array of
    times, shape (N,), returning shape (N, 5).
    """

    def eta(self, t: ArrayLike) -> NDArray[np.float64]:
        """Reference position ``eta_d(t)`` [m, m, m, rad, rad].

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time [s].

        Returns
        -------
        ndarray, shape (5,) for scalar ``t``, else (N, 5)
        """
        return self._dispatch(self._eta, t)

    def eta_dot(self, t: ArrayLike) -> NDArray[np.float64]:
        """Reference rate ``d eta_d / dt`` [m/s, m/s, m/s, rad/s, rad/s]; shapes as :meth:`eta`."""
        return self._dispatch(self._eta_dot, t)

    def eta_ddot(self, t: ArrayLike) -> NDArray[np.float64]:
        """Reference acceleration ``d^2 eta_d / dt^2`` [m/s^2, rad/s^2]; shapes as :meth:`eta`."""
        return self._dispatch(self._eta_ddot, t)

    def eta_and_rate(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(eta_d(t), eta_dot_d(t))`` for one scalar time [s], shapes (5,): the values of
        :meth:`eta` and :meth:`eta_dot` bit for bit, from one evaluation (what the loops
        call at every step).

        Raises
        ------
        ValueError
            ``t`` is not a finite real number.
        """
        if not (isinstance(t, (int, float, np.integer, np.floating)) and math.isfinite(t)):
            raise ValueError('t: times must be finite')
        eta, rate = self._eta_rate(np.array([t], dtype=float))
        return eta[0], rate[0]

    def _eta_rate(self, t: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(_eta(t), _eta_dot(t))``; subclasses share work between the two."""
        return self._eta(t), self._eta_dot(t)

    @staticmethod
    def _dispatch(fun: Callable[[NDArray[np.float64]], NDArray[np.float64]],
                  t: ArrayLike) -> NDArray[np.float64]:
        if isinstance(t, float | int):      # a Python scalar: the per-step call of the loops
            if not math.isfinite(t):
                raise ValueError('t: times must be finite')
            return fun(np.array([t], dtype=float))[0]
        arr = np.asarray(t, dtype=float)
        if arr.ndim > 1:
            raise ValueError(f't: expected a scalar or shape (N,), got shape {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise ValueError('t: times must be finite')
        if arr.ndim == 0:
            return fun(arr.reshape(1))[0]
        return fun(arr)

    def _eta(self, t: NDArray[np.float64]) -> NDArray[np.float64]:  # pragma: no cover
        raise NotImplementedError

    def _eta_dot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:  # pragma: no cover
        raise NotImplementedError

    def _eta_ddot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:  # pragma: no cover
        raise NotImplementedError


class Case1Helix(Trajectory):
    """Case 1, the sinking helix of spec 9.1 (minus sign of ``y_d`` restored)::

        eta_d(t) = [10 sin(0.1 t), 10 - 10 cos(0.1 t), 0.25 t, 0.002 t, 0.1 t]

    A circle of radius 10 m about (x, y) = (0, 10) m, sinking 0.25 m/s, nose-up pitch ramp
    0.002 rad/s, heading ``psi_d = 0.1 t`` tangent to the circle (unwrapped).
    """

    _RATE = np.array([0.0, 0.0, 0.25, 0.002, 0.1])

    def _eta_rate(self, t: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        arg = 0.1 * t
        sin, cos = np.sin(arg), np.cos(arg)
        rate = np.tile(self._RATE, (t.size, 1))
        rate[:, 0] = cos
        rate[:, 1] = sin
        return self._position(t, sin, cos), rate

    def _position(self, t: NDArray[np.float64], sin: NDArray[np.float64],
                  cos: NDArray[np.float64]) -> NDArray[np.float64]:
        eta = t[:, None] * self._RATE
        eta[:, 0] = 10.0 * sin
        eta[:, 1] = 10.0 - 10.0 * cos
        return eta

    def _eta(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        arg = 0.1 * t                   # the position alone (the MPC's preview): no rate
        return self._position(t, np.sin(arg), np.cos(arg))

    def _eta_dot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._eta_rate(t)[1]

    def _eta_ddot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros((t.size, 5))
        out[:, 0] = -0.1 * np.sin(0.1 * t)
        out[:, 1] = 0.1 * np.cos(0.1 * t)
        return out


class Case2Curve(Trajectory):
    """Case 2, the "complex curve" of spec 9.2::

        eta_d(t) = [2 sin(0.1 t) + 2 sin(0.3 t), 2 sin(0.05 t) + 2 sin(0.15 t),
                    0.1 t, 0.001 t, sin(0.015 pi t)]
    """

    _W = 0.015 * np.pi  # yaw frequency [rad/s]

    def _eta(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.stack([2.0 * np.sin(0.1 * t) + 2.0 * np.sin(0.3 * t),
                         2.0 * np.sin(0.05 * t) + 2.0 * np.sin(0.15 * t),
                         0.1 * t, 0.001 * t, np.sin(self._W * t)], axis=1)

    def _eta_dot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        one = np.ones_like(t)
        return np.stack([0.2 * np.cos(0.1 * t) + 0.6 * np.cos(0.3 * t),
                         0.1 * np.cos(0.05 * t) + 0.3 * np.cos(0.15 * t),
                         0.1 * one, 0.001 * one, self._W * np.cos(self._W * t)], axis=1)

    def _eta_ddot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        zero = np.zeros_like(t)
        return np.stack([-0.02 * np.sin(0.1 * t) - 0.18 * np.sin(0.3 * t),
                         -0.005 * np.sin(0.05 * t) - 0.045 * np.sin(0.15 * t),
                         zero, zero, -self._W ** 2 * np.sin(self._W * t)], axis=1)


class WaypointSpline(Trajectory):
    """Cubic spline through timed waypoints, clamped (zero velocity) at both ends.

    Before ``times[0]`` the first waypoint and after ``times[-1]`` the last waypoint is
    held (zero rate and acceleration). Yaw is interpolated as given: the user supplies it
    unwrapped (a jump of 2 pi between waypoints is a full turn).

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing, finite waypoint times [s], K >= 2.
    waypoints : array_like, shape (K, 5)
        ``eta`` at each time [m, m, m, rad, rad], finite.
    """

    def __init__(self, times: ArrayLike, waypoints: ArrayLike) -> None:
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f'times: expected shape (K,) with K >= 2, got shape {t.shape}')
        if not np.all(np.isfinite(t)):
            raise ValueError('times: all entries must be finite')
        if np.any(np.diff(t) <= 0.0):
            raise ValueError(f'times: must be strictly increasing, got {t.tolist()}')
        wp = np.asarray(waypoints, dtype=float)
        if wp.shape != (t.size, 5):
            raise ValueError(f'waypoints: expected shape ({t.size}, 5) to match times, '
                             f'got shape {wp.shape}')
        if not np.all(np.isfinite(wp)):
            raise ValueError('waypoints: all entries must be finite (no NaN/inf)')
        self.times = t
        self.waypoints = wp
        self._spline = CubicSpline(t, wp, axis=0, bc_type='clamped')
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def _eval(self, fun: Callable[[NDArray[np.float64]], NDArray[np.float64]],
              t: NDArray[np.float64], hold: bool) -> NDArray[np.float64]:
        tc = np.clip(t, self.times[0], self.times[-1])
        out = fun(tc)
        if not hold:
            out[(t < self.times[0]) | (t > self.times[-1])] = 0.0
        return out

    def _eta(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._eval(self._spline, t, hold=True)

    def _eta_dot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._eval(self._d1, t, hold=False)

    def _eta_ddot(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._eval(self._d2, t, hold=False)


def make_trajectory(spec: Mapping[str, Any]) -> Trajectory:
    """Build a trajectory from a plain mapping (e.g. node parameters or YAML).

    Parameters
    ----------
    spec : mapping
        ``{'kind': 'case1' | 'case2' | 'waypoints', 'times': [...], 'waypoints': [[...]]}``.
        ``times`` [s] and ``waypoints`` (K x 5, or flat with 5 K numbers, row-major) are
        required for ``'waypoints'``; for the analytic cases they must be absent or empty.

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        Unknown kind or keys, missing or malformed waypoint data.
    """
    if not isinstance(spec, Mapping):
        raise ValueError(f'spec: expected a mapping, got {type(spec).__name__}')
    unknown = set(spec) - {'kind', 'times', 'waypoints'}
    if unknown:
        raise ValueError(f'spec: unknown keys {sorted(unknown)}; '
                         "allowed are 'kind', 'times', 'waypoints'")
    kind = spec.get('kind')
    if kind not in TRAJECTORY_KINDS:
        raise ValueError(f'kind: expected one of {TRAJECTORY_KINDS}, got {kind!r}')
    times, waypoints = spec.get('times'), spec.get('waypoints')
    if kind != 'waypoints':
        for name, val in (('times', times), ('waypoints', waypoints)):
            if val is not None and np.size(val) > 0:
                raise ValueError(f"{name}: only valid for kind 'waypoints', got it for {kind!r}")
        return Case1Helix() if kind == 'case1' else Case2Curve()
    if times is None or waypoints is None:
        raise ValueError("times, waypoints: both are required for kind 'waypoints'")
    try:
        t = np.asarray(times, dtype=float)
        wp = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'times, waypoints: expected numbers ({exc})') from exc
    if wp.ndim == 1 and t.ndim == 1 and wp.size == 5 * t.size:
        wp = wp.reshape(t.size, 5)
    return WaypointSpline(t, wp)
