"""Ocean-current and wrench disturbances (MODEL_SPEC section 3, paper section 4).

A disturbance model maps simulation time ``t`` [s] (``t >= 0``) to a
:class:`DisturbanceSample`:

* ``current_ned``, shape (3,): water velocity ``v_c^n`` in NED [m/s]; the plant turns it into
  ``nu_c = [R^T(theta, psi) v_c^n; 0; 0]`` and integrates the relative-velocity model (3.1);
* ``wrench``, shape (5,): an extra body wrench ``[X, Y, Z, M, N]`` [N, N, N, N m, N m]
  (test pulses; the paper's disturbances are currents only).

Models of the paper (spec 3.1, 3.3): :class:`RandomCurrent` (``0.1 rand(1)`` per axis, held
for 0.1 s) and :class:`WaveCurrent` (``0.1 sin(pi/8 t) + 0.1``). Added for testing:
:class:`ConstantCurrent`, :class:`GaussMarkovCurrent`, :class:`WrenchPulses`, and their sum
:class:`CompositeDisturbance`. Build one from a config mapping with :func:`make_disturbance`.

Every model except :class:`GaussMarkovCurrent` is a pure function of ``t`` (random values
are functions of ``(seed, k)``), so a run is reproducible whatever the query order.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_msgs_py.validation import as_scalar, as_tuple, as_vector

__all__ = [
    'DisturbanceSample', 'DisturbanceModel', 'NoDisturbance', 'RandomCurrent', 'WaveCurrent',
    'ConstantCurrent', 'GaussMarkovCurrent', 'WrenchPulses', 'CompositeDisturbance',
    'make_disturbance', 'hold_index',
]

#: Slack of the hold index ``floor(t / period + eps)`` [-]: ``t = k * period`` lands in ``k``.
_INDEX_EPS = 1e-9

#: Gauss-Markov steps drawn per batch when a query skips many samples.
_GM_BATCH = 4096


# --- validation helpers ----------------------------------------------------------------

def _seed(value: Any) -> int:
    """A seed for ``numpy.random.default_rng``: an integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f'seed must be an integer >= 0, got {value!r}')
    return int(value)


def _time(t: float) -> float:
    """Query time [s], finite and >= 0."""
    return as_scalar('t', t, lower=0.0, unit='s')


def hold_index(t: float, period: float) -> int:
    """Index ``k = floor(t / period + 1e-9)`` of the zero-order-hold interval holding ``t``.

    Parameters
    ----------
    t : float
        Time [s], >= 0.
    period : float
        Hold period [s], > 0.

    Returns
    -------
    int
        ``k`` such that ``t`` lies in ``[k period, (k + 1) period)`` (up to the 1e-9 slack
        that puts ``t = k * period`` computed in floating point into interval ``k``).
    """
    return int(math.floor(t / period + _INDEX_EPS))


# --- samples and the model interface ---------------------------------------------------

@dataclass(frozen=True, eq=False)
class DisturbanceSample:
    """Disturbance at one instant; arrays are read-only copies.

    Attributes
    ----------
    current_ned : ndarray, shape (3,)
        Water velocity in NED ``[v_N, v_E, v_D]`` [m/s].
    wrench : ndarray, shape (5,)
        Body wrench ``[X, Y, Z, M, N]`` [N, N, N, N m, N m].
    """

    current_ned: NDArray[np.float64]
    wrench: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name, n in (('current_ned', 3), ('wrench', 5)):
            arr = as_vector(name, getattr(self, name), n)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def zero(cls) -> DisturbanceSample:
        """No current and no wrench."""
        return cls(np.zeros(3), np.zeros(5))

    def __add__(self, other: DisturbanceSample) -> DisturbanceSample:
        return DisturbanceSample(self.current_ned + other.current_ned,
                                 self.wrench + other.wrench)


class DisturbanceModel(abc.ABC):
    """Interface of all disturbance models."""

    @abc.abstractmethod
    def sample(self, t: float) -> DisturbanceSample:
        """Disturbance at time ``t`` [s] (finite, >= 0).

        Raises
        ------
        ValueError
            If ``t`` is negative or not finite.
        """

    def reset(self) -> None:  # noqa: B027 (an optional hook, not abstract)
        """Return to the initial state (a no-op for the stateless models)."""


# --- current models ----------------------------------------------------------------------

@dataclass(frozen=True)
class NoDisturbance(DisturbanceModel):
    """Still water and no wrench."""

    def sample(self, t: float) -> DisturbanceSample:
        _time(t)
        return DisturbanceSample.zero()


@dataclass(frozen=True)
class RandomCurrent(DisturbanceModel):
    """Paper's random current ``0.1 rand(1)`` per NED axis, zero-order held (spec 3.1, 3.3).

    For hold interval ``k = hold_index(t, period)`` each axis is ``amplitude * U`` with ``U``
    uniform on [0, 1) drawn from ``numpy.random.default_rng([seed, k])``: a pure function of
    ``(seed, k)``, independent of query order.

    Attributes
    ----------
    amplitude : float
        Upper bound of the uniform draw [m/s], >= 0 (mean ``amplitude / 2``).
    period : float
        Hold period ``T_hold`` [s], > 0.
    seed : int
        Seed, >= 0.
    """

    amplitude: float = 0.1
    period: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'amplitude',
                           as_scalar('amplitude', self.amplitude, lower=0.0, unit='m/s'))
        object.__setattr__(self, 'period',
                           as_scalar('period', self.period, lower=0.0, strict=True, unit='s'))
        object.__setattr__(self, 'seed', _seed(self.seed))

    def sample(self, t: float) -> DisturbanceSample:
        k = hold_index(_time(t), self.period)
        rng = np.random.default_rng([self.seed, k])
        return DisturbanceSample(self.amplitude * rng.random(3), np.zeros(5))


@dataclass(frozen=True)
class WaveCurrent(DisturbanceModel):
    """Paper's wave current ``amplitude sin(omega t) + offset`` on each NED axis (spec 3.1).

    Attributes
    ----------
    amplitude : float
        Amplitude [m/s], >= 0.
    omega : float
        Angular frequency [rad/s], > 0 (paper: pi/8, period 16 s).
    offset : float
        Mean value [m/s].
    """

    amplitude: float = 0.1
    omega: float = math.pi / 8.0
    offset: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, 'amplitude',
                           as_scalar('amplitude', self.amplitude, lower=0.0, unit='m/s'))
        object.__setattr__(self, 'omega',
                           as_scalar('omega', self.omega, lower=0.0, strict=True, unit='rad/s'))
        object.__setattr__(self, 'offset', as_scalar('offset', self.offset, unit='m/s'))

    def sample(self, t: float) -> DisturbanceSample:
        value = self.amplitude * math.sin(self.omega * _time(t)) + self.offset
        return DisturbanceSample(np.full(3, value), np.zeros(5))


@dataclass(frozen=True)
class ConstantCurrent(DisturbanceModel):
    """Constant NED current.

    Attributes
    ----------
    velocity : tuple of float, length 3
        ``[v_N, v_E, v_D]`` [m/s].
    """

    velocity: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, 'velocity', as_tuple('velocity', self.velocity, 3, unit='m/s'))

    def sample(self, t: float) -> DisturbanceSample:
        _time(t)
        return DisturbanceSample(np.array(self.velocity), np.zeros(5))


class GaussMarkovCurrent(DisturbanceModel):
    """First-order Gauss-Markov current per NED axis, sampled exactly every ``period``.

    ``x_0 = mean`` and ``x_{k+1} = mean + a (x_k - mean) + sigma sqrt(1 - a^2) n_k`` with
    ``a = exp(-period / tau)`` and ``n_k ~ N(0, I_3)`` drawn in sequence from
    ``numpy.random.default_rng(seed)``; ``x_k`` is held on ``[k period, (k + 1) period)``.
    The stationary standard deviation is ``sigma`` and the lag-one autocorrelation ``a``.

    The state advances with time, so queries must be non-decreasing in ``t`` until
    :meth:`reset`; the values do not depend on which times were queried on the way.

    Parameters
    ----------
    mean : float or array_like, shape (3,)
        Mean current [m/s].
    sigma : float or array_like, shape (3,)
        Stationary standard deviation [m/s], >= 0.
    tau : float
        Correlation time [s], > 0.
    period : float
        Sample (hold) period [s], > 0.
    seed : int
        Seed, >= 0.
    """

    def __init__(self, mean: ArrayLike = 0.0, sigma: ArrayLike = 0.05, tau: float = 10.0,
                 period: float = 0.1, seed: int = 0) -> None:
        self._mean = np.array(as_tuple('mean', mean, 3, allow_scalar=True, unit='m/s'))
        self._sigma = np.array(
            as_tuple('sigma', sigma, 3, allow_scalar=True, lower=0.0, unit='m/s'))
        self._tau = as_scalar('tau', tau, lower=0.0, strict=True, unit='s')
        self._period = as_scalar('period', period, lower=0.0, strict=True, unit='s')
        self._seed = _seed(seed)
        self._a = math.exp(-self._period / self._tau)
        self._gain = self._sigma * math.sqrt(1.0 - self._a ** 2)  # noise std per step [m/s]
        self.reset()

    def __repr__(self) -> str:
        return (f'GaussMarkovCurrent(mean={self._mean.tolist()}, sigma={self._sigma.tolist()}, '
                f'tau={self._tau}, period={self._period}, seed={self._seed})')

    @property
    def mean(self) -> NDArray[np.float64]:
        """Mean current [m/s], shape (3,)."""
        return self._mean.copy()

    @property
    def sigma(self) -> NDArray[np.float64]:
        """Stationary standard deviation [m/s], shape (3,)."""
        return self._sigma.copy()

    @property
    def tau(self) -> float:
        """Correlation time [s]."""
        return self._tau

    @property
    def period(self) -> float:
        """Sample (hold) period [s]."""
        return self._period

    @property
    def seed(self) -> int:
        """Seed of the generator."""
        return self._seed

    @property
    def a(self) -> float:
        """Discrete pole ``exp(-period / tau)`` = lag-one autocorrelation [-]."""
        return self._a

    def reset(self) -> None:
        """Reseed, return to ``x_0 = mean`` and accept any next query time."""
        self._rng = np.random.default_rng(self._seed)
        self._k = 0
        self._dev = np.zeros(3)  # x_k - mean [m/s], kept so that values are query-independent
        self._last_t: float | None = None

    def sample(self, t: float) -> DisturbanceSample:
        """Current at ``t`` [s].

        Raises
        ------
        ValueError
            If ``t`` is negative, not finite, or earlier than the previous query since the
            last :meth:`reset`.
        """
        t = _time(t)
        if self._last_t is not None and t < self._last_t:
            raise ValueError(f't must be non-decreasing between reset() calls [s], '
                             f'got t = {t} after t = {self._last_t}')
        self._last_t = t
        steps = hold_index(t, self._period) - self._k
        while steps > 0:
            batch = min(steps, _GM_BATCH)
            for noise in self._rng.standard_normal((batch, 3)):
                self._dev = self._a * self._dev + self._gain * noise
            self._k += batch
            steps -= batch
        return DisturbanceSample(self._mean + self._dev, np.zeros(5))


# --- wrench pulses and composition ---------------------------------------------------------

def _pulse(index: int, pulse: Any) -> tuple[float, float, tuple[float, ...]]:
    """Normalise ``(t_start, duration, wrench)`` or a mapping with those keys."""
    name = f'pulses[{index}]'
    if isinstance(pulse, Mapping):
        keys = {'t_start', 'duration', 'wrench'}
        if set(pulse) != keys:
            raise ValueError(f'{name} must have exactly the keys {sorted(keys)}, '
                             f'got {sorted(pulse)}')
        pulse = (pulse['t_start'], pulse['duration'], pulse['wrench'])
    if isinstance(pulse, str | bytes) or not isinstance(pulse, Sequence) or len(pulse) != 3:
        raise ValueError(f'{name} must be (t_start, duration, wrench), got {pulse!r}')
    return (as_scalar(f'{name}.t_start', pulse[0], lower=0.0, unit='s'),
            as_scalar(f'{name}.duration', pulse[1], lower=0.0, strict=True, unit='s'),
            as_tuple(f'{name}.wrench', pulse[2], 5, unit='N, N, N, N m, N m'))


@dataclass(frozen=True)
class WrenchPulses(DisturbanceModel):
    """Rectangular body-wrench pulses, summed where they overlap; no current.

    Attributes
    ----------
    pulses : tuple of (t_start, duration, wrench)
        ``wrench`` (length 5) [N, N, N, N m, N m] acts on ``[t_start, t_start + duration)``;
        ``t_start >= 0`` [s], ``duration > 0`` [s]. Mappings with those keys are accepted.
    """

    pulses: tuple[tuple[float, float, tuple[float, ...]], ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.pulses, str | bytes | Mapping) or not isinstance(
                self.pulses, Sequence):
            raise ValueError(f'pulses must be a sequence of pulses, got {self.pulses!r}')
        object.__setattr__(self, 'pulses',
                           tuple(_pulse(i, p) for i, p in enumerate(self.pulses)))

    def sample(self, t: float) -> DisturbanceSample:
        t = _time(t)
        wrench = np.zeros(5)
        for t_start, duration, value in self.pulses:
            if t_start <= t < t_start + duration:
                wrench += value
        return DisturbanceSample(np.zeros(3), wrench)


@dataclass(frozen=True)
class CompositeDisturbance(DisturbanceModel):
    """Sum of several models: currents and wrenches add.

    Attributes
    ----------
    models : tuple of DisturbanceModel
        The parts; :meth:`reset` resets each.
    """

    models: tuple[DisturbanceModel, ...] = ()

    def __post_init__(self) -> None:
        models = tuple(self.models)
        for i, model in enumerate(models):
            if not isinstance(model, DisturbanceModel):
                raise TypeError(f'models[{i}] must be a DisturbanceModel, got {model!r}')
        object.__setattr__(self, 'models', models)

    def sample(self, t: float) -> DisturbanceSample:
        total = DisturbanceSample.zero()
        for model in self.models:
            total = total + model.sample(t)
        return total

    def reset(self) -> None:
        for model in self.models:
            model.reset()


# --- factory -----------------------------------------------------------------------------

#: Disturbance kinds: model class (None: no current), accepted keys besides 'kind' and
#: 'pulses', and the keys that must be given.
_KINDS: dict[str, tuple[type[DisturbanceModel] | None, tuple[str, ...], tuple[str, ...]]] = {
    'none': (None, (), ()),
    'random': (RandomCurrent, ('amplitude', 'period', 'seed'), ()),
    'wave': (WaveCurrent, ('amplitude', 'omega', 'offset'), ()),
    'wave_current': (WaveCurrent, ('amplitude', 'omega', 'offset'), ()),
    'constant': (ConstantCurrent, ('velocity',), ('velocity',)),
    'gauss_markov': (GaussMarkovCurrent, ('mean', 'sigma', 'tau', 'period', 'seed'), ()),
    'pulses': (None, (), ('pulses',)),
}


def make_disturbance(spec: Mapping[str, Any]) -> DisturbanceModel:
    """Build a disturbance model from a config mapping.

    Parameters
    ----------
    spec : mapping
        ``'kind'`` (required) is one of ``none, random, wave, wave_current`` (alias of
        ``wave``), ``constant, gauss_markov, pulses``; the other keys are the arguments of
        that model (omitted ones take the model's defaults; ``constant`` needs
        ``velocity``). An optional ``'pulses'`` list (see :class:`WrenchPulses`) can be added
        to any kind and is required by ``kind = 'pulses'``. Example:
        ``{'kind': 'random', 'amplitude': 0.1, 'period': 0.1, 'seed': 3}``.

    Returns
    -------
    DisturbanceModel
        The current model, a :class:`WrenchPulses`, or their :class:`CompositeDisturbance`.

    Raises
    ------
    ValueError
        For a missing or unknown kind, an unknown key (the message lists the allowed ones),
        or an argument out of range.
    """
    if not isinstance(spec, Mapping):
        raise TypeError(f'spec must be a mapping, got {type(spec).__name__}')
    kinds = ', '.join(_KINDS)
    if 'kind' not in spec:
        raise ValueError(f"spec needs the key 'kind' (one of: {kinds})")
    kind = spec['kind']
    if not isinstance(kind, str) or kind not in _KINDS:
        raise ValueError(f'unknown disturbance kind {kind!r}; allowed kinds: {kinds}')
    cls, keys, required = _KINDS[kind]
    allowed = ('kind', *keys, 'pulses')
    unknown = [key for key in spec if key not in allowed]
    if unknown:
        raise ValueError(f'unknown key(s) {", ".join(map(repr, unknown))} for disturbance '
                         f'kind {kind!r}; allowed keys: {", ".join(allowed)}')
    for key in required:
        if key not in spec:
            raise ValueError(f'disturbance kind {kind!r} needs the key {key!r}')
    parts: list[DisturbanceModel] = []
    if cls is not None:
        parts.append(cls(**{key: spec[key] for key in keys if key in spec}))
    if spec.get('pulses') is not None:
        pulses = WrenchPulses(spec['pulses'])
        if pulses.pulses or kind == 'pulses':
            parts.append(pulses)
    if not parts:
        return NoDisturbance()
    return parts[0] if len(parts) == 1 else CompositeDisturbance(tuple(parts))
