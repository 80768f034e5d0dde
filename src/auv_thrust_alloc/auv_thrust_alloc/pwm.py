"""Setpoints [N] -> ESC pulse widths [us] of the five thrusters (pure numpy, no rclpy).

A :class:`PwmMap` applies five :class:`auv_dynamics.thrust_table.ThrustTable` (one per
thruster, in setpoint order) with a direction per thruster and a slew limit on the pulse; it
is the whole mapping the ``thruster_driver`` node runs, so the node stays a thin wrapper.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from auv_dynamics.thrust_table import ThrustTable

__all__ = ['PwmMap', 'slew']


def slew(previous: ArrayLike, target: ArrayLike, max_step: float) -> np.ndarray:
    """``target`` approached from ``previous`` by at most ``max_step`` (>= 0) per element."""
    previous = np.asarray(previous, dtype=float)
    step = np.clip(np.asarray(target, dtype=float) - previous, -max_step, max_step)
    return previous + step


class PwmMap:
    """Setpoints in N of the five thrusters -> pulse widths [us] on their channels.

    Parameters
    ----------
    tables : sequence of ThrustTable
        One per thruster, in setpoint order.
    directions : sequence of float
        +1 or -1 per thruster: the sign of the thruster's own thrust (the table's) for a
        positive setpoint, -1 for a thruster mounted or propped backwards.
    t_min, t_max : sequence of float
        The vehicle's thrust limits per thruster [N] (``vehicle.yaml``); the map saturates
        to the intersection of these and what each table can give.
    slew_rate : float
        Largest pulse change per second [us/s] (> 0; ``inf``: none).
    """

    def __init__(self, tables: Sequence[ThrustTable], directions: Sequence[float],
                 t_min: Sequence[float], t_max: Sequence[float], slew_rate: float) -> None:
        n = len(tables)
        if not (len(directions) == len(t_min) == len(t_max) == n):
            raise ValueError(f'tables, directions and limits need one entry per thruster '
                             f'({n}), got {len(directions)}, {len(t_min)}, {len(t_max)}')
        if any(d not in (1, -1, 1.0, -1.0) for d in directions):
            raise ValueError(f'directions must be +1 or -1, got {list(directions)}')
        if not slew_rate > 0:
            raise ValueError(f'slew_rate must be > 0 us/s, got {slew_rate!r}')
        self.tables = tuple(tables)
        self.directions = np.asarray(directions, dtype=float)
        table_lo = np.array([t.limits[0] if d > 0 else -t.limits[1]
                             for t, d in zip(self.tables, self.directions, strict=True)])
        table_hi = np.array([t.limits[1] if d > 0 else -t.limits[0]
                             for t, d in zip(self.tables, self.directions, strict=True)])
        self.lo = np.maximum(np.asarray(t_min, dtype=float), table_lo)
        self.hi = np.minimum(np.asarray(t_max, dtype=float), table_hi)
        if np.any(self.lo > 0) or np.any(self.hi < 0):
            raise ValueError('thrust limits must include zero')
        self.slew_rate = float(slew_rate)
        self.neutral = np.array([t.neutral for t in self.tables])
        self.pulses = self.neutral.copy()
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def target(self, setpoint: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(pulses [us], saturated flags) for ``setpoint`` [N], without the slew limit."""
        sp = np.asarray(setpoint, dtype=float)
        if self._cache is not None and np.array_equal(sp, self._cache[0]):
            return self._cache[1], self._cache[2]    # setpoints repeat between ticks
        clipped = np.clip(sp, self.lo, self.hi)
        own = clipped * self.directions
        pulses = np.array([t.pwm_for(v) for t, v in zip(self.tables, own, strict=True)])
        self._cache = (sp.copy(), pulses, clipped != sp)
        return pulses, clipped != sp

    def thrust_of(self, pulses: Iterable[float]) -> np.ndarray:
        """The setpoint-frame thrust [N] the pulses give (the tables forward)."""
        return self.directions * np.array([t.thrust_at_scalar(p)
                                           for t, p in zip(self.tables, pulses, strict=True)])

    def step(self, setpoint: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt`` [s] towards ``setpoint``: (pulses, thrust applied, saturated)."""
        goal, saturated = self.target(setpoint)
        self.pulses = slew(self.pulses, goal, self.slew_rate * max(dt, 0.0))
        return self.pulses.copy(), self.thrust_of(self.pulses), saturated

    def neutral_now(self) -> np.ndarray:
        """Go to neutral at once (kill, disarm, stale input); the pulses sent."""
        self.pulses = self.neutral.copy()
        return self.pulses.copy()
