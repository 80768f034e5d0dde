"""Parameters of the ``thruster_driver`` node (spec table) and the map they define.

Pure (no rclpy). ``config/thruster_driver.yaml`` holds every parameter with its default.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from auv_dynamics.thrust_table import load_table, ThrustTable
from auv_msgs_py.config_io import load_yaml, section
from auv_msgs_py.install_paths import default_config_path
from auv_msgs_py.params import ParamSpec

from .node_config import AUTOSTART, thruster_config
from .pwm import PwmMap

__all__ = ['PARAMS', 'DEFAULT_TABLE', 'tables_from_params', 'pwm_map_from_params']

#: The table shipped with the package (share/auv_thrust_alloc/config/).
DEFAULT_TABLE = 'thrusters_t200_16v.yaml'

PARAMS = (
    ParamSpec('vehicle_file', '', 'vehicle YAML with the thruster limits (empty: '
              'share/auv_thrust_alloc/config/vehicle.yaml)', read_only=True),
    ParamSpec('table_file', '', 'thrust-vs-PWM table of every thruster (empty: share/'
              f'auv_thrust_alloc/config/{DEFAULT_TABLE})', read_only=True),
    ParamSpec('table_files', [''] * 5, 'per-thruster tables in setpoint order; an empty entry '
              'uses table_file', read_only=True),
    ParamSpec('supply_voltage', 16.0, 'supply voltage of the ESCs; every table must be made '
              'at it within voltage_tolerance [V]', (1.0, 60.0), read_only=True),
    ParamSpec('voltage_tolerance', 1.0, 'largest accepted |table voltage - supply_voltage| [V]',
              (0.0, 60.0), read_only=True),
    ParamSpec('channels', [0, 1, 2, 3, 4], 'PWM output channel of each thruster, in setpoint '
              'order [-]', read_only=True),
    ParamSpec('directions', [1, 1, 1, 1, 1], 'per thruster +1, or -1 for a thruster whose '
              'own forward thrust pushes against the setpoint axis [-]', read_only=True),
    ParamSpec('period', 0.01, 'output period [s, steady clock]', (1e-3, 1.0), read_only=True),
    ParamSpec('frequency', 50.0, 'PWM frame rate of the ESC signal [Hz]', (40.0, 500.0),
              read_only=True),
    ParamSpec('setpoint_timeout', 0.2, 'a setpoint received longer ago than this gives '
              'neutral [s, steady clock]', (1e-3, 10.0), read_only=True),
    ParamSpec('esc_init_time', 3.0, 'neutral held after configure while the ESCs initialise '
              '[s]', (0.0, 60.0), read_only=True),
    ParamSpec('slew_rate', 4000.0, 'largest pulse-width change [us/s] (neutral on kill, '
              'disarm and timeout is immediate)', (1.0, 1e6), read_only=True),
    ParamSpec('kill_topic', 'thrusters/kill', 'std_msgs/Bool kill switch (true = kill; relative '
              'names resolve in the node namespace: /auv/thrusters/kill by default), '
              'subscribed best-effort so any publisher connects', read_only=True),
    ParamSpec('backend', 'simulated', 'simulated | pca9685 (see auv_thrust_alloc.pwm_backends)',
              read_only=True),
    ParamSpec('sim_record_file', '', 'simulated backend: append every write to this file '
              '(empty: memory only)', read_only=True),
    AUTOSTART,
)


def tables_from_params(cfg: Mapping[str, Any]) -> list[ThrustTable]:
    """The five tables of the parameters, checked against the supply voltage."""
    default = cfg['table_file'] or default_config_path('auv_thrust_alloc', DEFAULT_TABLE)
    files = list(cfg['table_files'])
    if len(files) != 5:
        raise ValueError(f'table_files: expected 5 entries (one per thruster), got {len(files)}')
    cache: dict[str, ThrustTable] = {}
    tables = []
    for f in files:
        path = f or default
        if path not in cache:
            cache[path] = load_table(path)
        table = cache[path]
        if abs(table.voltage - cfg['supply_voltage']) > cfg['voltage_tolerance']:
            raise ValueError(f'{path}: table made at {table.voltage:g} V but supply_voltage is '
                             f"{cfg['supply_voltage']:g} V (tolerance "
                             f"{cfg['voltage_tolerance']:g} V): use a table for this voltage")
        tables.append(table)
    return tables


def pwm_map_from_params(cfg: Mapping[str, Any]) -> PwmMap:
    """The :class:`PwmMap` of the parameters (vehicle limits, tables, directions, slew)."""
    path = cfg['vehicle_file'] or default_config_path('auv_thrust_alloc', 'vehicle.yaml')
    try:
        geometry = thruster_config(section(load_yaml(path), 'thrusters', path))
    except (ValueError, TypeError) as exc:
        raise ValueError(f'{path}: {exc}') from None
    channels = list(cfg['channels'])
    if len(channels) != 5 or len(set(channels)) != 5 or min(channels) < 0:
        raise ValueError(f'channels: expected 5 distinct channel numbers >= 0, got {channels}')
    if len(cfg['directions']) != 5:
        raise ValueError(f"directions: expected 5 entries, got {list(cfg['directions'])}")
    return PwmMap(tables_from_params(cfg), list(cfg['directions']), geometry.t_min,
                  geometry.t_max, cfg['slew_rate'])
