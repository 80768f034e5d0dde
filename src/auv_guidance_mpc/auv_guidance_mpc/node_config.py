"""Parameters of the ``guidance`` node (spec table) and the settings they define.

Pure (no rclpy): the node declares :data:`PARAMS`; the in-process runner builds the same
:class:`~auv_guidance_mpc.loop.GuidanceSettings` from the same table.
"""

from __future__ import annotations

import numpy as np

from auv_msgs_py.navigation import navigation_params, TIMEOUT_PERIODS
from auv_msgs_py.params import ParamSpec

from .loop import GuidanceSettings
from .pd_outer import PdOuterConfig

__all__ = ['PARAMS', 'AXES', 'settings_from_params', 'PATH_STAMPS']

#: Values of ``path.stamps``: how the pose stamps of a path received at run time are read.
PATH_STAMPS = ('relative', 'absolute')

AXES = ('x', 'y', 'z', 'theta', 'psi')

PARAMS = (
    ParamSpec('method', 'mpc', "'mpc' (MPC guidance) or 'pd' (PD-PD outer loop)",
              read_only=True),
    ParamSpec('profile', 'paper', 'MPC profile: paper | improved | pso | qp', read_only=True),
    ParamSpec('prediction', '', "'' (profile default), 'frozen' (paper) or 'rollout'",
              read_only=True),
    ParamSpec('Ts', 1.0, 'MPC sampling time [s] (paper "Ts 100": 1 s, spec 5.8)',
              (0.01, 10.0), read_only=True),
    ParamSpec('gamma_x', [0.05] * 5, 'MPC position weight per DOF x, y, z, theta, psi (paper '
              '0.05) [1/m^2, 1/rad^2]', read_only=True),
    ParamSpec('compute_gap', False, 'also solve the exact QP each step and report the gap',
              read_only=True),
    ParamSpec('seed', 0, 'seed of the swarm generator [-]', (0, 2**31 - 1), read_only=True),
    ParamSpec('trajectory.kind', 'case1', 'reference: case1 | case2 | waypoints',
              read_only=True),
    ParamSpec('trajectory.times', [0.0], 'waypoints: times [s]', read_only=True),
    ParamSpec('trajectory.waypoints', [0.0] * 5,
              'waypoints: eta per time, 5 values each [m, m, m, rad, rad], concatenated',
              read_only=True),
    *(ParamSpec(f'pd.kp.{a}', 1.0, f'PD outer loop: proportional gain on {a} [1/s]',
                (0.0, 100.0), read_only=True) for a in AXES),
    *(ParamSpec(f'pd.kd.{a}', 0.2, f'PD outer loop: derivative gain on {a} [-]',
                (0.0, 100.0), read_only=True) for a in AXES),
    ParamSpec('odom_timeout', 0.0, 'odometry whose stamp is older than this counts as missing: '
              f'zero command; 0 = {TIMEOUT_PERIODS:g} navigation periods [s, ROS time]',
              (0.0, 60.0)),
    *navigation_params(),
    ParamSpec('mode', 'track', "operator mode, settable at run time: 'track' (follow the "
              "reference or the last path), 'hold' (keep the pose of the moment hold was "
              "entered), 'off' (publish no command: another sender has the vehicle)"),
    ParamSpec('path.stamps', 'relative', "pose stamps of a path on the path topic: "
              "'relative' (time after receipt, header.stamp read as a duration) or "
              "'absolute' (ROS time)", read_only=True),
    ParamSpec('feedforward', False, 'reference-velocity feed-forward between MPC solves',
              read_only=True),
    ParamSpec('envelope.pitch_max', 0.5236, 'pitch envelope on the measured pitch, 0 = off '
              '(the paper-faithful combinations); also bounds the predicted pitch [rad]',
              (0.0, 1.55), read_only=True),
    ParamSpec('envelope.pitch_rate_gain', 1.0, 'pitch envelope barrier gain: largest pitch '
              'rate towards the bound per rad of distance [1/s]', (1e-3, 100.0),
              read_only=True),
    ParamSpec('envelope.munk_max', 0.5, 'envelope bound of |u w| and |u v| (Munk moments), '
              '0 = none [m^2/s^2]', (0.0, 100.0), read_only=True),
    ParamSpec('envelope.munk_relief', 0.25, 'envelope pitch relief f: the Munk bound shrinks '
              'linearly from munk_max at |pitch| = (1 - f) pitch_max to 0 at (1 + f) '
              'pitch_max, 0 = off [-]', (0.0, 0.95), read_only=True),
    ParamSpec('envelope.heading_max', 0.7854, 'envelope heading barrier: largest heading '
              'error from the reference, 0 = off [rad]', (0.0, 3.14), read_only=True),
    ParamSpec('envelope.pitch_lead', 0.6, 'lead of the pitch barrier: it acts on pitch + '
              'lead x pitch rate, 0 = on the pitch alone [s]', (0.0, 10.0), read_only=True),
)


def settings_from_params(cfg: dict) -> GuidanceSettings:
    """:class:`GuidanceSettings` from the node's parameter values."""
    overrides = {'Ts': cfg['Ts'], 'compute_gap': cfg['compute_gap']}
    gamma_x = tuple(float(g) for g in cfg['gamma_x'])
    if gamma_x != (0.05,) * 5:          # the profiles' default stays the MpcConfig's own
        overrides['gamma_x'] = gamma_x
    if cfg['prediction']:
        overrides['prediction'] = cfg['prediction']
    trajectory = {'kind': cfg['trajectory.kind']}
    if cfg['trajectory.kind'] == 'waypoints':
        wp = np.asarray(cfg['trajectory.waypoints'], dtype=float)
        if wp.size % 5:
            raise ValueError(f'trajectory.waypoints: expected 5 values per waypoint, got '
                             f'{wp.size} values')
        trajectory.update(times=list(cfg['trajectory.times']), waypoints=wp.reshape(-1, 5))
    pd = PdOuterConfig(K_P=tuple(cfg[f'pd.kp.{a}'] for a in AXES),
                       K_D=tuple(cfg[f'pd.kd.{a}'] for a in AXES))
    return GuidanceSettings(method=cfg['method'], profile=cfg['profile'], overrides=overrides,
                            seed=cfg['seed'], trajectory=trajectory, pd=pd,
                            feedforward=bool(cfg['feedforward']),
                            pitch_max=float(cfg['envelope.pitch_max']),
                            pitch_rate_gain=float(cfg['envelope.pitch_rate_gain']),
                            munk_max=float(cfg['envelope.munk_max']),
                            munk_relief=float(cfg['envelope.munk_relief']),
                            heading_max=float(cfg['envelope.heading_max']),
                            pitch_lead=float(cfg['envelope.pitch_lead']))
