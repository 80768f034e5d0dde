"""Sweep files (``config/sweeps/*.yaml``): validated, expanded into run points, hashed.

A sweep names scenarios, controller combinations, seeds, fixed settings and axes::

    name: robustness
    scenarios: [case1_none]
    controllers: [pd_pd, mpc_apso_ntsmc]
    seeds: [0, 1, 2]                 # or {start: 0, count: 10}
    mae_from: 20.0                   # start of the error window [s]
    fixed:                           # settings applied to every point
      duration: 60.0
      current.kind: constant
    axes:                            # grid axes: Cartesian product
      current.direction_deg: {grid: [0, 45, 90, 135, 180, 225, 270, 315]}
      model_error.added_mass_scale: {uniform: [0.7, 1.3]}   # random axes: sampled
    samples: {count: 10, seed: 1}    # draws of the random axes (numpy default_rng(seed))
    compare: {baseline: pd_pd}       # paired tests against this controller (default: all pairs)

Settings (for ``fixed`` and ``axes``; units SI, angles of ``current.direction_deg`` in deg):

* ``model_error.added_mass_scale``, ``model_error.damping_scale``: nominal model factors;
* ``current.kind`` (``scenario`` | ``none`` | ``constant`` | ``wave`` | ``gauss_markov``),
  ``current.speed`` [m/s], ``current.direction_deg`` (horizontal, towards, from north
  clockwise: constant and gauss_markov only), ``current.amplitude`` and ``current.omega``
  (wave), ``current.sigma``, ``current.tau``, ``current.period`` (gauss_markov);
* ``initial_offset.{x, y, z, theta, psi}``: added to the scenario's initial pose [m, rad];
* ``duration`` [s];
* ``velocity_controller.<parameter>``, ``guidance.<parameter>``: any declared numeric
  parameter of those nodes (``ntsmc.k.surge``, ``pd.kp.x``, ...), within its declared range.

Every point is resolved (scenario file, controller, settings, node parameters) when the file
is loaded, so a bad file is refused before anything runs; errors name the file and the key.
A point's key is the SHA-256 of its resolved inputs (:func:`point_key`), independent of the
order of the points, the output folder and the machine's paths.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import dataclasses
from dataclasses import dataclass
import functools
import hashlib
import itertools
import json
import math
import pathlib
from typing import Any

import numpy as np

from auv_bringup.scenario import (
    config_dir,
    Controller,
    load_controller,
    load_scenario,
    node_parameters,
    Scenario,
)
from auv_guidance_mpc.node_config import PARAMS as GUIDANCE_PARAMS
from auv_msgs_py.config_io import ConfigError, load_yaml
from auv_velocity_ntsmc.node_config import PARAMS as VELOCITY_PARAMS

__all__ = ['SweepSpec', 'RunPoint', 'Axis', 'load_sweep', 'list_sweeps', 'resolve_point',
           'point_key', 'SETTING_KEYS', 'CURRENT_KINDS', 'gain_specs', 'check_setting',
           'NODE_PARAMS']

_TOP_KEYS = {'name', 'description', 'scenarios', 'controllers', 'seeds', 'mae_from', 'fixed',
             'axes', 'samples', 'compare', 'tune'}
CURRENT_KINDS = ('scenario', 'none', 'constant', 'wave', 'gauss_markov')
_POSE = ('x', 'y', 'z', 'theta', 'psi')
#: Settings other than node parameters: key -> (low, high) of a number.
SETTING_KEYS: dict[str, tuple[float, float]] = {
    'model_error.added_mass_scale': (0.1, 10.0),
    'model_error.damping_scale': (0.1, 10.0),
    'current.speed': (0.0, 5.0),
    'current.direction_deg': (-360.0, 360.0),
    'current.amplitude': (0.0, 5.0),
    'current.omega': (1e-4, 100.0),
    'current.sigma': (0.0, 5.0),
    'current.tau': (1e-3, 1e5),
    'current.period': (1e-3, 100.0),
    'duration': (0.01, 1e6),
    **{f'initial_offset.{a}': (-1e3, 1e3) for a in _POSE},
}
#: Node parameters a sweep must not set directly (they come from the scenario / settings).
_STRUCTURAL = {'dt', 'seed', 'vehicle_file', 'model_error.added_mass_scale',
               'model_error.damping_scale', 'Ts', 'input_timeout', 'odom_timeout'}
NODE_PARAMS = {'velocity_controller': VELOCITY_PARAMS, 'guidance': GUIDANCE_PARAMS}


@functools.cache
def _gain_specs() -> tuple[tuple[str, tuple[float, float]], ...]:
    out = []
    for node, specs in NODE_PARAMS.items():
        for s in specs:
            numeric = isinstance(s.default, (int, float)) and not isinstance(s.default, bool)
            if numeric and s.name not in _STRUCTURAL and s.range is not None:
                out.append((f'{node}.{s.name}', (float(s.range[0]), float(s.range[1]))))
    return tuple(out)


def gain_specs() -> dict[str, tuple[float, float]]:
    """Tunable node parameters: ``'<node>.<name>'`` -> declared (low, high)."""
    return dict(_gain_specs())


@dataclass(frozen=True)
class Axis:
    """One varied setting: ``grid`` (values), ``uniform`` (low, high), ``normal`` (mean, std)
    or ``choice`` (values, drawn at random)."""

    key: str
    kind: str
    values: tuple[Any, ...]

    @property
    def random(self) -> bool:
        """Whether the axis is sampled (not a grid)."""
        return self.kind != 'grid'


@dataclass(frozen=True)
class RunPoint:
    """One run of a sweep: what a worker needs to run it (picklable, small)."""

    index: int
    key: str
    scenario: str
    controller: str
    seed: int
    settings: tuple[tuple[str, Any], ...]
    mae_from: float

    @property
    def condition(self) -> tuple:
        """Everything but the controller: the pairing key of a paired comparison."""
        return (self.scenario, self.seed, self.settings)


@dataclass(frozen=True)
class SweepSpec:
    """A loaded, validated sweep file; :attr:`points` are its runs in a fixed order."""

    name: str
    description: str
    source: str
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    mae_from: float
    fixed: dict[str, Any]
    axes: tuple[Axis, ...]
    samples: int
    sample_seed: int
    baseline: str | None
    points: tuple[RunPoint, ...]
    varied: tuple[str, ...]
    raw: dict[str, Any] = dataclasses.field(compare=False, default_factory=dict)


def list_sweeps() -> list[str]:
    """Names of the shipped sweep files."""
    return sorted(p.stem for p in (config_dir() / 'sweeps').glob('*.yaml'))


def _path(name_or_path: str) -> pathlib.Path:
    path = pathlib.Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        return path
    return config_dir() / 'sweeps' / f'{name_or_path}.yaml'


def _names(src: str, key: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ConfigError(f'{src}: {key}: expected a non-empty list of names, got {value!r}')
    if len(set(value)) != len(value):
        raise ConfigError(f'{src}: {key}: duplicate names in {value!r}')
    return tuple(value)


def _seeds(src: str, value: Any) -> tuple[int, ...]:
    def ok(v: object) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**31

    if isinstance(value, Mapping):
        if set(value) - {'start', 'count'} or 'count' not in value:
            raise ConfigError(f'{src}: seeds: expected a list or {{start, count}}, '
                              f'got {dict(value)!r}')
        start, count = value.get('start', 0), value['count']
        if not (ok(start) and ok(count) and count >= 1):
            raise ConfigError(f'{src}: seeds: start and count must be integers >= 0 (count '
                              f'>= 1), got {dict(value)!r}')
        return tuple(range(start, start + count))
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value or not all(ok(v) for v in value):
        raise ConfigError(f'{src}: seeds: expected integers in [0, 2^31), got {value!r}')
    if len(set(value)) != len(value):
        raise ConfigError(f'{src}: seeds: duplicate seeds in {value!r}')
    return tuple(value)


def check_setting(src: str, key: str, value: Any) -> Any:
    """A setting's value, checked (numbers finite and in range, kinds known)."""
    where = f'{src}: {key}'
    if key == 'current.kind':
        if value not in CURRENT_KINDS:
            raise ConfigError(f'{where}: expected one of {CURRENT_KINDS}, got {value!r}')
        return value
    if key in SETTING_KEYS:
        low, high = SETTING_KEYS[key]
    elif key in gain_specs():
        low, high = gain_specs()[key]
    else:
        node = key.split('.', 1)[0]
        if node in NODE_PARAMS:
            raise ConfigError(f'{where}: not a tunable {node} parameter; tunable: '
                              f'{", ".join(k for k in gain_specs() if k.startswith(node))}')
        raise ConfigError(f'{where}: unknown setting; allowed: current.kind, '
                          f'{", ".join(SETTING_KEYS)}, velocity_controller.<parameter>, '
                          'guidance.<parameter>')
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise ConfigError(f'{where}: expected a number in [{low:g}, {high:g}], got {value!r}')
    return float(value)


def _axis(src: str, key: str, body: Any) -> Axis:
    where = f'{src}: axes.{key}'
    if not isinstance(body, Mapping) or len(body) != 1:
        raise ConfigError(f'{where}: expected one of {{grid: [...]}}, {{uniform: [low, high]}},'
                          f' {{normal: [mean, std]}}, {{choice: [...]}}, got {body!r}')
    (kind, values), = body.items()
    if kind not in ('grid', 'uniform', 'normal', 'choice'):
        raise ConfigError(f'{where}: unknown axis kind {kind!r}; allowed: grid, uniform, '
                          'normal, choice')
    if not isinstance(values, list) or not values:
        raise ConfigError(f'{where}.{kind}: expected a non-empty list, got {values!r}')
    if kind in ('grid', 'choice'):
        return Axis(key, kind, tuple(check_setting(f'{where}.{kind}', key, v) for v in values))
    if key == 'current.kind':
        raise ConfigError(f'{where}: current.kind takes grid or choice, not {kind}')
    if len(values) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                   and math.isfinite(v) for v in values):
        raise ConfigError(f'{where}.{kind}: expected two finite numbers, got {values!r}')
    a, b = float(values[0]), float(values[1])
    if kind == 'uniform':
        if a > b:
            raise ConfigError(f'{where}.uniform: low {a} > high {b}')
        check_setting(f'{where}.uniform', key, a)
        check_setting(f'{where}.uniform', key, b)
    elif b < 0.0:
        raise ConfigError(f'{where}.normal: std must be >= 0, got {b}')
    return Axis(key, kind, (a, b))


def _draw(axis: Axis, rng: np.random.Generator) -> Any:
    if axis.kind == 'uniform':
        return float(rng.uniform(*axis.values))
    if axis.kind == 'normal':
        return float(rng.normal(*axis.values))
    return axis.values[int(rng.integers(len(axis.values)))]


def _current(src: str, scenario: Scenario, s: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario's disturbance spec with the ``current.*`` settings applied."""
    kind = s.get('current.kind', 'scenario')
    given = sorted(k for k in s if k.startswith('current.') and k != 'current.kind')
    if kind == 'scenario':
        if given:
            raise ConfigError(f'{src}: {given[0]}: needs current.kind (constant, wave or '
                              'gauss_markov)')
        return dict(scenario.disturbance)
    allowed = {'none': set(), 'constant': {'current.speed', 'current.direction_deg'},
               'wave': {'current.speed', 'current.amplitude', 'current.omega'},
               'gauss_markov': {'current.speed', 'current.direction_deg', 'current.sigma',
                                'current.tau', 'current.period'}}[kind]
    bad = [k for k in given if k not in allowed]
    if bad:
        raise ConfigError(f'{src}: {bad[0]}: not a setting of current.kind {kind!r} '
                          f'(allowed: {", ".join(sorted(allowed)) or "none"})')
    speed = s.get('current.speed', 0.0)
    psi = math.radians(s.get('current.direction_deg', 0.0))
    # + 0.0 turns -0.0 into 0.0, so equal currents give equal keys
    horizontal = [speed * math.cos(psi) + 0.0, speed * math.sin(psi) + 0.0, 0.0]
    if kind == 'none':
        return {'kind': 'none'}
    if kind == 'constant':
        return {'kind': 'constant', 'velocity': horizontal}
    if kind == 'wave':      # the paper's wave: offset + amplitude sin(omega t) on every axis
        return {'kind': 'wave', 'offset': speed, 'amplitude': s.get('current.amplitude', 0.1),
                'omega': s.get('current.omega', math.pi / 8.0)}
    return {'kind': 'gauss_markov', 'mean': horizontal,
            'sigma': s.get('current.sigma', 0.05), 'tau': s.get('current.tau', 10.0),
            'period': s.get('current.period', 0.1), 'seed': scenario.seed}


def resolve_point(scenario_name: str, controller_name: str, seed: int,
                  settings: Mapping[str, Any], src: str = 'sweep', cache: dict | None = None
                  ) -> tuple[Scenario, Controller, dict[str, dict[str, Any]]]:
    """Scenario, controller and node-parameter overrides of one point.

    ``cache`` (a dict kept by the caller) saves re-reading the same files.

    Raises
    ------
    ConfigError
        A setting does not apply (message names ``src`` and the key).
    """
    cache = {} if cache is None else cache
    if ('s', scenario_name) not in cache:
        cache['s', scenario_name] = load_scenario(scenario_name)
    if ('c', controller_name) not in cache:
        cache['c', controller_name] = load_controller(controller_name)
    scenario = dataclasses.replace(cache['s', scenario_name], seed=seed)
    controller = cache['c', controller_name]
    s = dict(settings)
    changes: dict[str, Any] = {}
    for key, field in (('model_error.added_mass_scale', 'added_mass_scale'),
                       ('model_error.damping_scale', 'damping_scale'),
                       ('duration', 'duration')):
        if key in s:
            changes[field] = s[key]
    offsets = [s.get(f'initial_offset.{a}', 0.0) for a in _POSE]
    if any(offsets):
        changes['eta0'] = tuple(e + o for e, o in zip(scenario.eta0, offsets, strict=True))
    changes['disturbance'] = _current(src, scenario, s)
    scenario = dataclasses.replace(scenario, **changes)
    if scenario.duration < scenario.dt:
        raise ConfigError(f'{src}: duration: {scenario.duration} s is shorter than the step')
    overrides: dict[str, dict[str, Any]] = {}
    for key, value in s.items():
        node, _, name = key.partition('.')
        if node in NODE_PARAMS:
            overrides.setdefault(node, {})[name] = value
    try:
        from auv_bringup.scenario import check_specs

        check_specs(scenario)
        params = node_parameters(scenario, controller)
    except ConfigError as exc:
        raise ConfigError(f'{src}: {scenario_name} / {controller_name}: {exc}') from None
    if overrides:
        _check_gains(src, controller_name, params, overrides, cache)
    return scenario, controller, overrides


def _check_gains(src: str, controller_name: str, params: dict[str, dict[str, Any]],
                 overrides: dict[str, dict[str, Any]], cache: dict) -> None:
    """Build the guidance and velocity settings with the gains, as the runner will: a gain
    inside its declared range that the law still refuses (e.g. a PD gain of 0, which must be
    > 0) is refused here, before anything runs."""
    from auv_bringup.inprocess import with_defaults
    from auv_guidance_mpc.node_config import settings_from_params as guidance_settings
    from auv_msgs_py.install_paths import default_config_path
    from auv_velocity_ntsmc.node_config import settings_from_params as velocity_settings

    memo = ('g', controller_name, json.dumps(overrides, sort_keys=True))
    if memo in cache:
        return
    for node, build in (('velocity_controller', velocity_settings),
                        ('guidance', guidance_settings)):
        if node not in overrides:
            continue
        cfg = with_defaults(NODE_PARAMS[node], {**params[node], **overrides[node]})
        args = (cfg['vehicle_file'] or default_config_path('auv_dynamics', 'vehicle.yaml'),
                ) if node == 'velocity_controller' else ()
        try:
            build(cfg, *args)
        except ValueError as exc:
            keys = ', '.join(f'{node}.{k}' for k in sorted(overrides[node]))
            raise ConfigError(f'{src}: {keys} (controller {controller_name}): {exc}') from None
    cache[memo] = True


@functools.lru_cache(maxsize=64)
def _file_digest(path: str) -> str:
    try:
        return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()
    except OSError:
        return 'missing'


def point_key(scenario: Scenario, controller: Controller,
              overrides: Mapping[str, Mapping[str, Any]], mae_from: float) -> str:
    """SHA-256 (first 16 hex digits) of a run's resolved inputs.

    The scenario enters by value (trajectory, disturbance, initial state, duration, step,
    seed, model error, and the vehicle file by content), not by its file name or path.
    """
    spec = dataclasses.asdict(scenario)
    for k in ('source', 'description', 'name'):
        spec.pop(k, None)
    spec['vehicle'] = _file_digest(scenario.vehicle)   # cached: one read per file
    payload = {'scenario': scenario.name, 'scenario_spec': spec,
               'controller': dataclasses.asdict(controller),
               'overrides': {n: dict(sorted(v.items())) for n, v in sorted(overrides.items())},
               'mae_from': float(mae_from)}
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _expand(src: str, scenarios: Sequence[str], controllers: Sequence[str],
            seeds: Sequence[int], fixed: Mapping[str, Any], axes: Sequence[Axis], samples: int,
            sample_seed: int, mae_from: float) -> tuple[RunPoint, ...]:
    grid = [a for a in axes if not a.random]
    rand = [a for a in axes if a.random]
    rng = np.random.default_rng(sample_seed)
    draws = [{a.key: _draw(a, rng) for a in rand} for _ in range(samples if rand else 1)]
    conditions = []
    for combo in itertools.product(*(a.values for a in grid)):
        for draw in draws:
            conditions.append({**fixed, **dict(zip((a.key for a in grid), combo,
                                                   strict=True)), **draw})
    points: list[RunPoint] = []
    seen: set[str] = set()
    cache: dict = {}
    for scenario in scenarios:
        for cond in conditions:
            for seed in seeds:
                for ctrl in controllers:
                    settings = tuple(sorted(cond.items()))
                    sc, co, ov = resolve_point(scenario, ctrl, seed, cond, src, cache)
                    key = point_key(sc, co, ov, mae_from)
                    if key in seen:      # e.g. every direction of a zero current: run once
                        continue
                    seen.add(key)
                    points.append(RunPoint(len(points), key, scenario, ctrl, seed, settings,
                                           mae_from))
    return tuple(points)


def load_sweep(name_or_path: str) -> SweepSpec:
    """Load and expand a sweep file by name (``config/sweeps/<name>.yaml``) or path.

    Raises
    ------
    ConfigError
        Unknown file, malformed YAML, an unknown or bad key, a scenario or controller that
        does not exist, a setting that does not apply; the message names the file and key.
    """
    path = _path(name_or_path)
    if not path.exists():
        raise ConfigError(f'unknown sweep {name_or_path!r}: no file {path}; '
                          f'shipped: {", ".join(list_sweeps())}')
    data = load_yaml(path)
    src = str(path)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f'{src}: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}')
    for key in ('scenarios', 'controllers'):
        if key not in data:
            raise ConfigError(f'{src}: missing key {key!r}')
    scenarios = _names(src, 'scenarios', data['scenarios'])
    controllers = _names(src, 'controllers', data['controllers'])
    for name in scenarios:
        try:
            load_scenario(name)
        except ConfigError as exc:
            raise ConfigError(f'{src}: scenarios: {exc}') from None
    for name in controllers:
        try:
            load_controller(name)
        except ConfigError as exc:
            raise ConfigError(f'{src}: controllers: {exc}') from None
    seeds = _seeds(src, data.get('seeds', [0]))
    mae_from = data.get('mae_from', 20.0)
    if isinstance(mae_from, bool) or not isinstance(mae_from, (int, float)) \
            or not 0.0 <= mae_from < 1e6:
        raise ConfigError(f'{src}: mae_from: expected a number >= 0 [s], got {mae_from!r}')
    fixed_raw = data.get('fixed', {}) or {}
    axes_raw = data.get('axes', {}) or {}
    for key, value in (('fixed', fixed_raw), ('axes', axes_raw)):
        if not isinstance(value, Mapping):
            raise ConfigError(f'{src}: {key}: expected a mapping, got {value!r}')
    fixed = {k: check_setting(f'{src}: fixed', k, v) for k, v in fixed_raw.items()}
    both = sorted(set(fixed) & set(axes_raw))
    if both:
        raise ConfigError(f'{src}: axes.{both[0]}: also in fixed; give it once')
    axes = tuple(_axis(src, k, v) for k, v in axes_raw.items())
    samples_raw = data.get('samples', {}) or {}
    if not isinstance(samples_raw, Mapping) or set(samples_raw) - {'count', 'seed'}:
        raise ConfigError(f'{src}: samples: expected {{count, seed}}, got {samples_raw!r}')
    count, sample_seed = samples_raw.get('count', 1), samples_raw.get('seed', 0)
    for k, v in (('count', count), ('seed', sample_seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if k == 'count' else 0):
            raise ConfigError(f'{src}: samples.{k}: expected an integer >= '
                              f'{1 if k == "count" else 0}, got {v!r}')
    if any(a.random for a in axes) and 'count' not in samples_raw:
        raise ConfigError(f'{src}: samples.count: required with random axes')
    compare = data.get('compare', {}) or {}
    if not isinstance(compare, Mapping) or set(compare) - {'baseline'}:
        raise ConfigError(f'{src}: compare: expected {{baseline: <controller>}}')
    baseline = compare.get('baseline')
    if baseline is not None and baseline not in controllers:
        raise ConfigError(f'{src}: compare.baseline: {baseline!r} is not in controllers')
    points = _expand(src, scenarios, controllers, seeds, fixed, axes, count, sample_seed,
                     float(mae_from))
    varied = tuple(a.key for a in axes)
    return SweepSpec(str(data.get('name', path.stem)), str(data.get('description', '')), src,
                     scenarios, controllers, seeds, float(mae_from), fixed, axes, count,
                     sample_seed, baseline, points, varied, raw=data)
