"""First-order prefilter of the held guidance command (spec 5.9).

The NTSMC needs ``v_d_dot``; the guidance holds its command over ``Ts``, so the velocity
controller filters the held command and differentiates the filter (docs/DESIGN.md,
"Prefilter").
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_msgs_py.validation import as_dt, as_scalar, as_vector

from .limits import N_DOF

__all__ = ['CommandPrefilter']


class CommandPrefilter:
    """First-order prefilter of the zero-order-held velocity command (spec 5.9).

    ``T_f v_df_dot = v_d - v_df``, discretised exactly for a command held over each step::

        v_df(t + dt) = v_d + (v_df(t) - v_d) exp(-dt / T_f)

    :meth:`step` returns the filter output at the current instant and its derivative for the
    command now applied, ``v_df_dot = (v_d - v_df) / T_f``, then advances the state by ``dt``
    (output first, update after: the same order as the controllers, spec 11). From
    ``reset(0)`` a unit step held from t = 0 gives ``v_df(n dt) = 1 - exp(-n dt / T_f)``
    exactly. ``T_f = 0`` passes the command through with zero derivative (raw ZOH).

    Parameters
    ----------
    T_f : float
        Time constant [s] (>= 0; default 0.25 s = Ts / 4).
    """

    def __init__(self, T_f: float = 0.25) -> None:
        self.T_f = as_scalar('T_f', T_f, lower=0.0)
        self._v = np.zeros(N_DOF)

    def reset(self, v0: ArrayLike = (0.0,) * N_DOF) -> None:
        """Set the filter state to ``v0`` (5,) [m/s, rad/s] (e.g. the measured velocity)."""
        self._v = as_vector('v0', v0, N_DOF)

    @property
    def state(self) -> NDArray[np.float64]:
        """Current filter output ``v_df``, shape (5,) (a copy)."""
        return self._v.copy()

    def step(self, dt: float, v_d: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Filter the held command over one step.

        Parameters
        ----------
        dt : float
            Time to the next call [s], > 0.
        v_d : array_like, shape (5,)
            Held command [m/s, rad/s].

        Returns
        -------
        v_df, v_df_dot : ndarray, shape (5,)
            Filtered command [m/s, rad/s] and its derivative [m/s^2, rad/s^2] at this instant.
        """
        dt = as_dt(dt)
        v_d = as_vector('v_d', v_d, N_DOF)
        if self.T_f == 0.0:
            self._v = v_d.copy()
            return v_d, np.zeros(N_DOF)
        v_df = self._v.copy()
        v_df_dot = (v_d - v_df) / self.T_f
        self._v = v_d + (v_df - v_d) * math.exp(-dt / self.T_f)
        return v_df, v_df_dot
