"""Thrust <-> PWM pulse width of one ESC-driven thruster (pure numpy/scipy, no rclpy).

A :class:`ThrustTable` holds one thruster's measured (or published) thrust [N] against the
pulse width [us] of its ESC at one supply voltage. Between the points it is interpolated
monotonically (``pchip``: scipy's ``PchipInterpolator``, which keeps monotone data monotone
and flat segments flat; or ``linear``). The table defines:

- the **dead band**: the pulses around ``neutral`` (1500 us) where the thrust is zero;
- the **limits**: the thrust at the ends of the table (asymmetric: a propeller pushes less
  in reverse);
- the **inverse**: the pulse that gives a thrust; zero gives ``neutral``, a positive thrust a
  pulse above the upper dead-band edge, a negative one below the lower edge, so that
  ``thrust(pwm(t)) == t`` for every thrust within the limits and ``pwm(thrust(p)) == p`` for
  every pulse outside the dead band.

It is part of the thruster model: the simulated plant passes its setpoints through a table
(:func:`through_table`, :class:`auv_dynamics.thrusters.ThrusterModel`) to see the thrusters'
real limits, and the ``thruster_driver`` (``auv_thrust_alloc.pwm``) maps setpoints to pulses
with it.

Table file format (``config/thrusters_t200_16v.yaml``)::

    thruster_table:
      name: free text
      voltage: 16.0             # [V]
      interpolation: pchip      # or linear
      pwm: [1100, ..., 1900]    # [us], strictly increasing
      thrust: [-40.2, ..., 51.5]  # [N], non-decreasing, 0 on the dead band only
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import PchipInterpolator

__all__ = ['NEUTRAL_US', 'ThrustTable', 'table_from_mapping', 'load_table', 'through_table']

#: Stop pulse of a bidirectional ESC [us].
NEUTRAL_US = 1500.0

_INTERPOLATIONS = ('pchip', 'linear')


@dataclass(frozen=True)
class ThrustTable:
    """Thrust [N] of one thruster against its ESC pulse width [us], at ``voltage`` [V].

    Parameters
    ----------
    pwm : sequence of float
        Pulse widths [us], strictly increasing, at least 3 points, containing ``neutral``.
    thrust : sequence of float
        Thrust at each pulse [N]: non-decreasing, zero on one interval around ``neutral``
        (the dead band, at least the neutral point), strictly increasing outside it,
        negative below it and positive above it.
    voltage : float
        Supply voltage the table holds for [V] (> 0).
    interpolation : str
        ``'pchip'`` (monotone cubic) or ``'linear'``.
    name : str
        For messages.
    neutral : float
        Stop pulse [us].
    """

    pwm: np.ndarray
    thrust: np.ndarray
    voltage: float
    interpolation: str = 'pchip'
    name: str = 'thruster table'
    neutral: float = NEUTRAL_US
    _curve: Any = field(init=False, repr=False, compare=False)
    _knots: Any = field(init=False, repr=False, compare=False)
    _values: Any = field(init=False, repr=False, compare=False)
    _coeffs: Any = field(init=False, repr=False, compare=False)
    _band: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.pwm, dtype=float)
        t = np.asarray(self.thrust, dtype=float)
        where = self.name
        if p.ndim != 1 or t.shape != p.shape or p.size < 3:
            raise ValueError(f'{where}: pwm and thrust must be lists of the same length >= 3, '
                             f'got {p.shape} and {t.shape}')
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(t))):
            raise ValueError(f'{where}: pwm and thrust must be finite numbers')
        if np.any(np.diff(p) <= 0):
            raise ValueError(f'{where}: pwm must be strictly increasing [us]')
        if np.any(np.diff(t) < 0):
            i = int(np.argmax(np.diff(t) < 0))
            raise ValueError(f'{where}: thrust must not decrease with pwm (falls from '
                             f'{t[i]:g} N at {p[i]:g} us to {t[i + 1]:g} N at {p[i + 1]:g} us)')
        if self.interpolation not in _INTERPOLATIONS:
            raise ValueError(f'{where}: interpolation {self.interpolation!r}, expected one of '
                             f'{_INTERPOLATIONS}')
        if not (isinstance(self.voltage, (int, float)) and self.voltage > 0):
            raise ValueError(f'{where}: voltage must be > 0 V, got {self.voltage!r}')
        hits = np.flatnonzero(p == self.neutral)
        if hits.size != 1 or t[hits[0]] != 0.0:
            raise ValueError(f'{where}: the table needs the neutral pulse {self.neutral:g} us '
                             'with zero thrust')
        zero = np.flatnonzero(t == 0.0)
        if zero.size != zero[-1] - zero[0] + 1:
            raise ValueError(f'{where}: zero thrust must form one dead band around neutral')
        if zero[0] == 0 or zero[-1] == p.size - 1:
            raise ValueError(f'{where}: the table needs reverse and forward thrust beyond the '
                             'dead band')
        object.__setattr__(self, 'pwm', p)
        object.__setattr__(self, 'thrust', t)
        object.__setattr__(self, 'voltage', float(self.voltage))
        curve = PchipInterpolator(p, t, extrapolate=False) if self.interpolation == 'pchip' \
            else None
        object.__setattr__(self, '_curve', curve)
        # plain-float copies for the per-tick scalar path (numpy calls cost ~10 us each)
        object.__setattr__(self, '_knots', [float(v) for v in p])
        object.__setattr__(self, '_values', [float(v) for v in t])
        object.__setattr__(self, '_coeffs', None if curve is None else curve.c.T.tolist())
        object.__setattr__(self, '_band', (float(p[zero[0]]), float(p[zero[-1]])))

    @property
    def dead_band(self) -> tuple[float, float]:
        """Pulses [us] between which the thrust is zero (edges included)."""
        return self._band

    @property
    def pwm_range(self) -> tuple[float, float]:
        """Shortest and longest pulse of the table [us]."""
        return float(self.pwm[0]), float(self.pwm[-1])

    @property
    def limits(self) -> tuple[float, float]:
        """Largest reverse (negative) and forward thrust the table can give [N]."""
        return float(self.thrust[0]), float(self.thrust[-1])

    def thrust_at(self, pwm: ArrayLike) -> np.ndarray:
        """Thrust [N] at pulse width(s) ``pwm`` [us]; pulses beyond the table are clipped to
        it (an ESC saturates)."""
        p = np.clip(np.asarray(pwm, dtype=float), self.pwm[0], self.pwm[-1])
        if self._curve is None:
            return np.interp(p, self.pwm, self.thrust)
        i = np.clip(np.searchsorted(self.pwm, p, side='right') - 1, 0, self.pwm.size - 2)
        c = self._curve.c[:, i]                  # the cubic of each point's segment
        dx = p - self.pwm[i]
        out = ((c[0] * dx + c[1]) * dx + c[2]) * dx + c[3]
        lo, hi = self.dead_band
        return np.where((p >= lo) & (p <= hi), 0.0, out)   # exactly zero on the dead band

    def thrust_at_scalar(self, pwm: float) -> float:
        """:meth:`thrust_at` of one pulse, in plain floats (the driver's per-tick path)."""
        knots = self._knots
        p = min(max(float(pwm), knots[0]), knots[-1])
        lo, hi = self._band
        if lo <= p <= hi:
            return 0.0
        i = min(max(bisect.bisect_right(knots, p) - 1, 0), len(knots) - 2)
        dx = p - knots[i]
        if self._coeffs is None:
            v0, v1 = self._values[i], self._values[i + 1]
            return v0 + (v1 - v0) * dx / (knots[i + 1] - knots[i])
        c0, c1, c2, c3 = self._coeffs[i]
        return ((c0 * dx + c1) * dx + c2) * dx + c3

    def saturate(self, thrust: ArrayLike) -> np.ndarray:
        """``thrust`` [N] clipped to what the table can give."""
        return np.clip(np.asarray(thrust, dtype=float), *self.limits)

    def pwm_for(self, thrust: ArrayLike) -> np.ndarray | float:
        """Pulse width(s) [us] giving ``thrust`` [N] (saturated to :attr:`limits` first).

        Zero thrust gives ``neutral``; a thrust of either sign gives a pulse outside the
        dead band, on its own branch of the curve (which is strictly monotone there).
        """
        t = np.asarray(thrust, dtype=float)
        if t.ndim == 0:
            return self.pwm_for_scalar(float(t))
        return np.array([self.pwm_for_scalar(float(v)) for v in t.ravel()]).reshape(t.shape)

    def pwm_for_scalar(self, thrust: float) -> float:
        """:meth:`pwm_for` of one thrust, in plain floats (the driver's per-tick path)."""
        values, knots = self._values, self._knots
        target = min(max(thrust, values[0]), values[-1])
        if target == 0.0:
            return float(self.neutral)
        if target > 0.0:
            j = min(bisect.bisect_left(values, target) - 1, len(values) - 2)
        else:
            j = max(bisect.bisect_right(values, target) - 1, 0)
        v0, v1 = values[j], values[j + 1]      # v0 < target <= v1 (or v0 <= target < v1)
        h = knots[j + 1] - knots[j]
        if target == v0:
            return knots[j]
        if target == v1:
            return knots[j + 1]
        guess = h * (target - v0) / (v1 - v0)
        if self._coeffs is None:
            return knots[j] + guess
        return knots[j] + _cubic_root(self._coeffs[j], target, h, guess)

def _cubic_root(c: Sequence[float], target: float, h: float, d: float) -> float:
    """The root in [0, h] of ``((c0 d + c1) d + c2) d + c3 = target`` on a segment where the
    cubic is increasing and brackets the target: safeguarded Newton (bisection fallback)."""
    c0, c1, c2, c3 = c
    a, b = 0.0, h
    for _ in range(100):
        f = ((c0 * d + c1) * d + c2) * d + c3 - target
        if abs(f) <= 1e-13 * (1.0 + abs(target)):
            return d
        if f > 0.0:
            b = d
        else:
            a = d
        slope = (3.0 * c0 * d + 2.0 * c1) * d + c2
        step = d - f / slope if slope > 0.0 else -1.0
        d = step if a < step < b else 0.5 * (a + b)
        if b - a <= 1e-12 * h:
            break
    return d


def table_from_mapping(data: Mapping[str, Any], source: str) -> ThrustTable:
    """:class:`ThrustTable` from the ``thruster_table`` section of a table file."""
    allowed = {'name', 'voltage', 'interpolation', 'pwm', 'thrust', 'neutral'}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f'{source}: unknown key(s) {unknown}; allowed: {sorted(allowed)}')
    missing = sorted({'voltage', 'pwm', 'thrust'} - set(data))
    if missing:
        raise ValueError(f'{source}: missing key(s) {missing}')
    try:
        pwm = [float(v) for v in data['pwm']]
        thrust = [float(v) for v in data['thrust']]
        voltage = float(data['voltage'])
    except (TypeError, ValueError):
        raise ValueError(f'{source}: pwm, thrust and voltage must be numbers') from None
    return ThrustTable(np.array(pwm), np.array(thrust), voltage,
                       str(data.get('interpolation', 'pchip')),
                       f'{source} ({data.get("name", "thruster table")})',
                       float(data.get('neutral', NEUTRAL_US)))


def load_table(path: str) -> ThrustTable:
    """Read a table file (YAML with a ``thruster_table`` section); errors name the file."""
    from auv_msgs_py.config_io import load_yaml, section

    return table_from_mapping(section(load_yaml(path), 'thruster_table', str(path)), str(path))


def through_table(table: ThrustTable, thrust: ArrayLike) -> np.ndarray:
    """The thrust [N] a thruster of ``table`` gives for the setpoints ``thrust`` (each
    mapped to its pulse and back): what a simulated plant applies to see the thrusters' real
    limits. Within the table's limits this is the setpoint itself."""
    return np.array([table.thrust_at_scalar(table.pwm_for_scalar(float(v)))
                     for v in np.asarray(thrust, dtype=float)])
