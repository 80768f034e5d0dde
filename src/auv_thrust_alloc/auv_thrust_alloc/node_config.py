"""Parameters of the ``allocator`` node (spec table) and the allocator they define.

Pure (no rclpy): the node declares :data:`PARAMS`; the in-process runner uses the same table.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

import numpy as np

from auv_dynamics.thrusters import thruster_geometry
from auv_msgs_py.params import ParamSpec

from .allocation import AllocationResult, ThrustAllocator, ThrusterConfig

__all__ = ['AUTOSTART', 'PARAMS', 'allocator_from_params', 'thruster_config', 'status_fields']

#: Declared by every managed node of the package (:mod:`auv_thrust_alloc.managed_node`).
AUTOSTART = ParamSpec('autostart', True, 'configure and activate at start-up (no lifecycle '
                      'manager); false: stay unconfigured until <node>/change_state',
                      read_only=True)

PARAMS = (
    ParamSpec('vehicle_file', '', 'vehicle YAML with the thruster geometry '
              '(empty: share/auv_thrust_alloc/config/vehicle.yaml)', read_only=True),
    ParamSpec('saturation', 'priority', 'clip | scale (direction-preserving) | priority '
              '(moments first, MODEL_SPEC 4.4)', read_only=True),
    ParamSpec('enabled', [True] * 5, 'thrusters in service, in setpoint order; a disabled '
              'thruster is held at 0 N and the status reports degraded authority',
              read_only=True),
    ParamSpec('auto_arm', False, 'arm when activated (simulation); a vehicle arms via ~/arm',
              read_only=True),
    AUTOSTART,
    ParamSpec('wrench_timeout', 0.5, 'a wrench whose stamp is older than this counts as missing: '
              'zero thrust [s, ROS time]', (1e-3, 60.0)),
)


def thruster_config(thrusters: Mapping[str, Any], **kwargs: Any) -> ThrusterConfig:
    """:class:`ThrusterConfig` from the ``thrusters`` section of ``vehicle.yaml`` (read by
    :func:`auv_dynamics.thrusters.thruster_geometry`) and the allocator's own settings."""
    geometry = thruster_geometry(thrusters)
    return ThrusterConfig(geometry.l_y, geometry.l_z, geometry.t_min, geometry.t_max, **kwargs)


def allocator_from_params(cfg: Mapping[str, Any],
                          thrusters: Mapping[str, Any]) -> ThrustAllocator:
    """The allocator the node's parameters and the vehicle's thruster section define."""
    return ThrustAllocator(thruster_config(thrusters, mode=cfg['saturation'],
                                           enabled=tuple(cfg['enabled'])))


def status_fields(ns: int, thrust: np.ndarray, result: AllocationResult | None,
                  allocator: ThrustAllocator, armed: bool, stale: bool,
                  latency: float = math.nan) -> dict[str, Any]:
    """Labelled fields of ``/auv/thrusters/status`` for the thrusts sent at ``ns`` [ns].

    ``result`` is None when the thrusts are a safe output (zero) rather than an allocation.
    ``latency`` [s]: ROS time at the publication of these setpoints minus ``ns`` (the stamp
    of the odometry sample they answer), measured by the allocator in real time; NaN under
    simulated time (a lockstep or in-process run has no wall-clock latency) and for a safe
    output.
    """
    nan5 = np.full(5, np.nan)
    return {
        'stamp': ns * 1e-9,
        'thrust': thrust,
        'tau_requested': nan5 if result is None else result.tau_requested,
        'tau_achieved': allocator.matrix @ thrust,
        'shortfall': nan5 if result is None else result.shortfall,
        'saturated': np.zeros(5) if result is None else result.saturated.astype(float),
        'scale': 1.0 if result is None else result.scale,
        'armed': float(armed),
        'stale': float(stale),
        'degraded': float(not all(allocator.config.enabled)),
        'latency': latency,
    }
