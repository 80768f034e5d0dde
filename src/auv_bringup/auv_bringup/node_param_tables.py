"""Where each node's parameter spec table lives (pure: no rclpy import).

``NODE_TABLES[node] = (package, specs)``; used to generate ``config/<node>.yaml``, to
check it, and by the in-process runner's defaults.
"""

from __future__ import annotations

from auv_bringup.recorder_config import PARAMS as RECORDER
from auv_dynamics.disturbance_config import PARAMS as DISTURBANCE
from auv_dynamics.plant_config import PARAMS as PLANT
from auv_guidance_mpc.node_config import PARAMS as GUIDANCE
from auv_thrust_alloc.node_config import PARAMS as ALLOCATOR
from auv_velocity_ntsmc.node_config import PARAMS as VELOCITY

__all__ = ['NODE_TABLES']

NODE_TABLES = {
    'plant': ('auv_dynamics', PLANT),
    'disturbance': ('auv_dynamics', DISTURBANCE),
    'guidance': ('auv_guidance_mpc', GUIDANCE),
    'velocity_controller': ('auv_velocity_ntsmc', VELOCITY),
    'allocator': ('auv_thrust_alloc', ALLOCATOR),
    'recorder': ('auv_bringup', RECORDER),
}
