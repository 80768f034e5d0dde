"""Scenario and controller-combination files (``config/scenarios/*.yaml``,
``config/controllers.yaml``): safe-loaded, validated, with errors that name the key.

A scenario fixes the world (reference, disturbance, initial state, duration, step, seed,
model mismatch); a controller combination fixes the guidance and velocity laws. Together
they give the parameters of every node (:func:`node_parameters`), which the launcher writes
to parameter files and the in-process runner turns into the same library objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
import pathlib
from typing import Any

from auv_msgs_py.config_io import ConfigError, load_yaml
from auv_msgs_py.install_paths import repo_root
from auv_velocity_ntsmc.node_config import DOFS

__all__ = ['Scenario', 'Controller', 'load_scenario', 'load_controller', 'list_scenarios',
           'list_controllers', 'node_parameters', 'check_specs', 'config_dir',
           'PAPER_SCENARIOS', 'PAPER_CONTROLLERS']

PAPER_SCENARIOS = ('case1_none', 'case1_random', 'case1_wave',
                   'case2_none', 'case2_random', 'case2_wave')
PAPER_CONTROLLERS = ('pd_pd', 'mpc_pso_smc', 'mpc_apso_ntsmc')

_SCENARIO_KEYS = {'name', 'description', 'trajectory', 'disturbance', 'initial_state',
                  'duration', 'dt', 'seed', 'model_error', 'vehicle'}

#: Output boxes a controller combination may name (``velocity: {limits: ...}``) [N, N m].
LIMITS = {
    'default': None,
    'paper_literal': {'tau_max.pitch': 20.0, 'tau_max.yaw': 20.0,
                      'tau_min.pitch': -20.0, 'tau_min.yaw': -20.0},
    # the heave pair's whole differential authority, 2 l_z (t_max - t_min) / 2 = 180 N m
    # (the allocator's priority mode keeps the moment and gives up heave force first)
    'wide_pitch': {'tau_max.pitch': 180.0, 'tau_min.pitch': -180.0},
}


def config_dir() -> pathlib.Path:
    """``config/`` of the checkout, else ``share/auv_bringup/config`` of the install."""
    root = repo_root()
    if root is not None and (root / 'config' / 'controllers.yaml').exists():
        return root / 'config'
    from ament_index_python.packages import get_package_share_directory

    return pathlib.Path(get_package_share_directory('auv_bringup')) / 'config'


@dataclass(frozen=True)
class Scenario:
    """One simulated experiment (units: m, rad, s).

    Attributes
    ----------
    name : str
    trajectory, disturbance : dict
        Specs for ``make_trajectory`` / ``make_disturbance``.
    eta0, nu0 : tuple of 5 float
        Initial pose in ``odom_ned`` and velocity over ground in ``base_link_frd``.
    duration, dt : float
        Simulated time and plant / inner-loop step [s].
    seed : int
        Seed of the swarm and of the random current (when the disturbance gives none).
    added_mass_scale, damping_scale : float
        Nominal model = truth with these factors (1.0: exact model).
    vehicle : str
        Vehicle file (absolute path; default ``config/vehicle.yaml``), for the plant's truth
        and the controllers' nominal model alike.
    source : str
        The file it came from.
    """

    name: str
    trajectory: Mapping[str, Any]
    disturbance: Mapping[str, Any]
    eta0: tuple[float, ...] = (0.0, 10.0, 0.0, 0.0, 0.0)
    nu0: tuple[float, ...] = (0.0,) * 5
    duration: float = 100.0
    dt: float = 0.01
    seed: int = 0
    added_mass_scale: float = 1.0
    damping_scale: float = 1.0
    vehicle: str = ''
    source: str = ''
    description: str = field(default='', compare=False)

    @property
    def steps(self) -> int:
        """Number of plant steps."""
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class Controller:
    """A guidance + velocity-controller combination."""

    name: str
    guidance: Mapping[str, Any]
    velocity: Mapping[str, Any]


def _number(where: str, value: Any, low: float, high: float) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f'{where}: expected a number, got {value!r}') from None
    if not (math.isfinite(out) and low <= out <= high):
        raise ConfigError(f'{where}: expected a number in [{low}, {high}], got {value!r}')
    return out


def _vector(where: str, value: Any) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != 5:
        raise ConfigError(f'{where}: expected a list of 5 numbers, got {value!r}')
    return tuple(_number(f'{where}[{i}]', v, -1e6, 1e6) for i, v in enumerate(value))


def _resolve(name_or_path: str, sub: str) -> pathlib.Path:
    path = pathlib.Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        return path
    return config_dir() / sub / f'{name_or_path}.yaml'


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


def load_scenario(name_or_path: str) -> Scenario:
    """Load a scenario by name (``config/scenarios/<name>.yaml``) or path.

    Raises
    ------
    ConfigError
        Unknown scenario, malformed YAML, unknown keys, out-of-range values; the message
        starts with the file and names the key.
    """
    path = _resolve(name_or_path, 'scenarios')
    if not path.exists():
        raise ConfigError(f'unknown scenario {name_or_path!r}: no file {path}; '
                          f'shipped: {", ".join(list_scenarios())}')
    data = load_yaml(path)
    src = str(path)
    unknown = sorted(set(data) - _SCENARIO_KEYS)
    if unknown:
        raise ConfigError(f'{src}: unknown key(s) {unknown}; allowed: {sorted(_SCENARIO_KEYS)}')
    for key in ('trajectory', 'disturbance'):
        if not isinstance(data.get(key), Mapping) or 'kind' not in data[key]:
            raise ConfigError(f'{src}: {key}: expected a mapping with a kind, '
                              f'got {data.get(key)!r}')
    init = data.get('initial_state', {}) or {}
    if not isinstance(init, Mapping) or set(init) - {'eta', 'nu'}:
        raise ConfigError(f'{src}: initial_state: expected a mapping with eta and nu')
    err = data.get('model_error', {}) or {}
    if not isinstance(err, Mapping) or set(err) - {'added_mass_scale', 'damping_scale'}:
        raise ConfigError(f'{src}: model_error: allowed keys added_mass_scale, damping_scale')
    seed = data.get('seed', 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f'{src}: seed: expected an integer >= 0, got {seed!r}')
    dt = _number(f'{src}: dt', data.get('dt', 0.01), 1e-4, 0.1)
    duration = _number(f'{src}: duration', data.get('duration', 100.0), dt, 1e6)
    scenario = Scenario(
        name=str(data.get('name', path.stem)),
        trajectory=dict(data['trajectory']),
        disturbance=dict(data['disturbance']),
        eta0=_vector(f'{src}: initial_state.eta', init.get('eta', [0.0, 10.0, 0, 0, 0])),
        nu0=_vector(f'{src}: initial_state.nu', init.get('nu', [0.0] * 5)),
        duration=duration, dt=dt, seed=seed,
        added_mass_scale=_number(f'{src}: model_error.added_mass_scale',
                                 err.get('added_mass_scale', 1.0), 0.1, 10.0),
        damping_scale=_number(f'{src}: model_error.damping_scale',
                              err.get('damping_scale', 1.0), 0.1, 10.0),
        vehicle=_vehicle_file(src, data.get('vehicle', 'vehicle.yaml')),
        source=src, description=str(data.get('description', '')))
    check_specs(scenario)
    return scenario


def _vehicle_file(src: str, name: Any) -> str:
    if not isinstance(name, str) or not name:
        raise ConfigError(f'{src}: vehicle: expected a file name, got {name!r}')
    path = pathlib.Path(name)
    if not path.is_absolute():
        path = config_dir() / path
    if not path.exists():
        raise ConfigError(f'{src}: vehicle: no file {path}')
    return str(path)


def check_specs(scenario: Scenario) -> None:
    """Build the trajectory and disturbance of ``scenario`` once, so that a bad spec fails at
    load time (ConfigError naming the key); also used by the sweep files' validation."""
    from auv_dynamics.disturbance import make_disturbance
    from auv_guidance_mpc.trajectories import make_trajectory

    for key, factory, spec in (('trajectory', make_trajectory, scenario.trajectory),
                               ('disturbance', make_disturbance,
                                _disturbance_spec(scenario))):
        try:
            factory(dict(spec))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f'{scenario.source}: {key}: {exc}') from None


def _disturbance_spec(scenario: Scenario) -> dict[str, Any]:
    spec = dict(scenario.disturbance)
    if spec['kind'] in ('random', 'gauss_markov'):
        spec.setdefault('seed', scenario.seed)
    return spec


def list_controllers() -> list[str]:
    """Names of the controller combinations in ``config/controllers.yaml``."""
    return sorted(load_yaml(config_dir() / 'controllers.yaml'))


def load_controller(name: str) -> Controller:
    """A controller combination of ``config/controllers.yaml`` by name."""
    path = config_dir() / 'controllers.yaml'
    table = load_yaml(path)
    if name not in table:
        raise ConfigError(f'unknown controller {name!r}; known: {", ".join(sorted(table))}')
    entry = table[name]
    if not isinstance(entry, Mapping) or set(entry) != {'guidance', 'velocity'}:
        raise ConfigError(f'{path}: {name}: expected exactly the keys guidance and velocity')
    return Controller(name, dict(entry['guidance']), dict(entry['velocity']))


def node_parameters(scenario: Scenario, controller: Controller,
                    mode: str = 'lockstep') -> dict[str, dict[str, Any]]:
    """ROS parameters of every node for ``scenario`` + ``controller`` (``ros__parameters``)."""
    traj = dict(scenario.trajectory)
    guid = dict(controller.guidance)
    method = guid.pop('method', 'mpc')
    g = {'method': method, 'seed': scenario.seed, 'trajectory.kind': traj['kind']}
    if method == 'mpc':
        g['profile'] = guid.pop('profile', 'paper')
        for key in ('prediction', 'Ts', 'compute_gap', 'feedforward', 'gamma_x'):
            if key in guid:
                g[key] = guid.pop(key)
    for key in ('pitch_max', 'pitch_rate_gain', 'munk_max', 'munk_relief', 'heading_max',
                'pitch_lead'):
        if key in guid:                                          # the envelope, any method
            g[f'envelope.{key}'] = float(guid.pop(key))
    if traj['kind'] == 'waypoints':
        g['trajectory.times'] = [float(t) for t in traj['times']]
        g['trajectory.waypoints'] = [float(v) for row in traj['waypoints'] for v in row]
    if guid:
        raise ConfigError(f'controller {controller.name}: guidance keys {sorted(guid)} have '
                          'no guidance-node parameter')
    vel = dict(controller.velocity)
    v = {'law': vel.pop('law', 'ntsmc'), 'rbf.enabled': bool(vel.pop('rbf', False)),
         'model_error.added_mass_scale': scenario.added_mass_scale,
         'model_error.damping_scale': scenario.damping_scale,
         'prefilter_tf': float(vel.pop('prefilter_tf', 0.0 if method == 'pd' else 0.25)),
         'dt': scenario.dt, 'vehicle_file': scenario.vehicle}
    limits = vel.pop('limits', 'default')
    if limits not in LIMITS:
        raise ConfigError(f'controller {controller.name}: limits: expected one of '
                          f'{sorted(LIMITS)}, got {limits!r}')
    v.update(LIMITS[limits] or {})
    if 'current_observer' in vel:
        v['current_observer.time_constant'] = float(vel.pop('current_observer'))
    if 'rbf_centres' in vel:
        v['rbf.centres'] = vel.pop('rbf_centres')
    if 'linear_zone' in vel:
        v['ntsmc.linear_zone'] = float(vel.pop('linear_zone'))
    if 'rbf_signal' in vel:
        v['rbf.signal'] = str(vel.pop('rbf_signal'))
    if 'rbf_gamma' in vel:
        gamma = float(vel.pop('rbf_gamma'))
        v.update({f'rbf.gamma_w.{d}': gamma for d in DOFS})
    if vel:
        raise ConfigError(f'controller {controller.name}: velocity keys {sorted(vel)} have '
                          'no velocity-controller parameter')
    dist = _disturbance_spec(scenario)
    d: dict[str, Any] = {'mode': mode, 'kind': dist.pop('kind')}
    pulses = dist.pop('pulses', None) or []
    for key, value in dist.items():
        d[key] = [float(x) for x in value] if isinstance(value, (list, tuple)) else value
    if pulses:
        d['pulses.start'] = [float(p[0]) for p in pulses]
        d['pulses.duration'] = [float(p[1]) for p in pulses]
        d['pulses.wrench'] = [float(x) for p in pulses for x in p[2]]
    return {
        'plant': {'mode': mode, 'dt': scenario.dt, 'duration': scenario.duration,
                  'initial_pose': list(scenario.eta0), 'initial_velocity': list(scenario.nu0),
                  'vehicle_file': scenario.vehicle},
        'disturbance': d,
        'guidance': g,
        'velocity_controller': v,
        'allocator': {'auto_arm': True, 'vehicle_file': scenario.vehicle},
    }
