"""Parameters of the ``velocity_controller`` node (spec table) and the settings they define.

Pure (no rclpy): the node declares :data:`PARAMS`; the in-process runner builds the same
:class:`~auv_velocity_ntsmc.loop.VelocitySettings` from the same table. Per-DOF gains are
named per axis (``ntsmc.delta.surge``), as auv_controllers does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from auv_dynamics.params import DOF_NAMES, load_vehicle_file
from auv_msgs_py.navigation import navigation_params, TIMEOUT_PERIODS
from auv_msgs_py.params import ParamSpec

from .current_observer import CurrentObserverConfig
from .limits import TauLimits
from .loop import LAWS, VelocitySettings
from .ntsmc import NtsmcConfig
from .pd_inner import PdConfig
from .rbf import RbfConfig
from .smc import SmcConfig

__all__ = ['PARAMS', 'DOFS', 'TUNABLE', 'settings_from_params', 'rbf_config',
           'IMPROVED_NTSMC', 'IMPROVED_RBF', 'COMMAND_MODES', 'command_mode']

#: Values of ``command_mode``: ``stamp`` pairs each command with the odometry sample of the
#: same stamp (lockstep: deterministic, no delay); ``latest`` answers every odometry sample
#: with the newest fresh command, whoever sent it (real time, hardware, teleop); ``auto`` is
#: ``stamp`` with ``use_sim_time`` and ``latest`` without.
COMMAND_MODES = ('auto', 'stamp', 'latest')

DOFS = DOF_NAMES                  # parameter suffixes: ntsmc.k.surge ... ntsmc.k.yaw
#: Range of the gains the laws require strictly positive.
_POSITIVE = (1e-6, 1e4)
_UNITS = {'force': ('N', 'N', 'N', 'N m', 'N m'), 'acc': ('m/s^2',) * 3 + ('rad/s^2',) * 2}


def _per_dof(prefix: str, defaults: tuple[float, ...], what: str, units: tuple[str, ...],
             rng: tuple[float, float] = (0.0, 1e4), read_only: bool = False
             ) -> tuple[ParamSpec, ...]:
    return tuple(ParamSpec(f'{prefix}.{d}', float(v), f'{what} ({d}) [{u}]', rng, read_only)
                 for d, v, u in zip(DOFS, defaults, units, strict=True))


_SM, _PD, _LIM = SmcConfig(), PdConfig(), TauLimits()
#: Node defaults of the NTSMC and its compensator: the improved velocity loop (linear zone,
#: error-driven RBF law, docs/DESIGN.md), which does not drive the thrusters at the Nyquist
#: rate. The library defaults (and config/controllers.yaml for the paper's combinations)
#: keep the spec 7.4 design.
IMPROVED_NTSMC = NtsmcConfig(linear_zone=0.5)
IMPROVED_RBF = RbfConfig(signal='error', gamma_w=(20.0,) * 5)
_NT, _RB = IMPROVED_NTSMC, IMPROVED_RBF

PARAMS = (
    ParamSpec('law', 'ntsmc', 'velocity law: ntsmc (paper) | smc | pd', read_only=True),
    ParamSpec('vehicle_file', '', 'vehicle YAML of the nominal model (empty: '
              'share/auv_dynamics/config/vehicle.yaml)', read_only=True),
    ParamSpec('model_error.added_mass_scale', 1.0,
              'nominal added mass = true added mass x this [-]', (0.1, 10.0), read_only=True),
    ParamSpec('model_error.damping_scale', 1.0,
              'nominal damping = true damping x this [-]', (0.1, 10.0), read_only=True),
    ParamSpec('prefilter_tf', 0.25, 'time constant of the command prefilter, 0 = off [s]',
              (0.0, 10.0), read_only=True),
    ParamSpec('dt', 0.01, 'step assumed for the first sample [s]', (1e-4, 1.0),
              read_only=True),
    ParamSpec('command_mode', 'auto', "which command answers an odometry sample: 'stamp' (the "
              "command of the same stamp: lockstep, deterministic), 'latest' (the newest "
              "fresh command of any sender: real time, teleop) or 'auto' (stamp with "
              'use_sim_time, else latest)', read_only=True),
    ParamSpec('command_hold', 0.0, 'stamp mode: a command serves the odometry samples up to '
              "this long after its stamp without waiting for theirs (the MPC guidance's Ts "
              'when its command is held between solves: the lockstep launcher sets it); 0 = '
              'every sample waits for the command of its stamp [s, ROS time]', (0.0, 100.0),
              read_only=True),
    ParamSpec('input_timeout', 0.0, 'stamp mode: a command/odometry pair older than this, '
              'latest mode: a command older than this, counts as missing: zero wrench; 0 = '
              f'{TIMEOUT_PERIODS:g} navigation periods [s, ROS time]', (0.0, 60.0)),
    ParamSpec('odom_timeout', 0.0, 'latest mode: odometry older than this counts as missing: '
              f'zero wrench; 0 = {TIMEOUT_PERIODS:g} navigation periods [s, ROS time]',
              (0.0, 60.0)),
    *navigation_params(),
    *_per_dof('tau_max', _LIM.tau_max, 'output box, upper', _UNITS['force'], (-1e4, 1e4),
              True),
    *_per_dof('tau_min', _LIM.tau_min, 'output box, lower', _UNITS['force'], (-1e4, 1e4),
              True),
    ParamSpec('ntsmc.alpha', _NT.alpha, 'NTSMC power numerator alpha (odd) [-]', (1, 99),
              read_only=True),
    ParamSpec('ntsmc.beta', _NT.beta, 'NTSMC power denominator beta (odd) [-]', (1, 99),
              read_only=True),
    *_per_dof('ntsmc.delta', _NT.delta, 'NTSMC surface gain delta (> 0)',
              ('m^(a/b-1) s^(-a/b)',) * 3 + ('rad^(a/b-1) s^(-a/b)',) * 2, _POSITIVE),
    *_per_dof('ntsmc.k', _NT.K, 'NTSMC linear reaching gain K (> 0)', ('1/s^2',) * 5,
              _POSITIVE),
    *_per_dof('ntsmc.kappa', _NT.kappa, 'NTSMC robust gain kappa', _UNITS['acc']),
    ParamSpec('ntsmc.gamma', _NT.gamma, 'NTSMC boundary layer of tanh(s/gamma) [m]',
              (1e-6, 10.0)),
    ParamSpec('ntsmc.linear_zone', _NT.linear_zone, 'discrete gain of the linear zone of '
              "sig(e)^(2-alpha/beta) near e = 0 (0 = the paper's pure power law; 0.5 removes "
              'the sampled-data chatter) [-]', (0.0, 1.99)),
    *_per_dof('ntsmc.eps_max', _NT.eps_max, 'anti-windup clamp of the error integral',
              ('m', 'm', 'm', 'rad', 'rad'), (1e-6, 1e3)),
    *_per_dof('smc.lambda', _SM.Lambda_s, 'SMC surface gain Lambda (> 0)', ('1/s',) * 5,
              _POSITIVE),
    *_per_dof('smc.k', _SM.K, 'SMC linear reaching gain K (> 0)', ('1/s',) * 5, _POSITIVE),
    *_per_dof('smc.kappa', _SM.kappa, 'SMC robust gain kappa', _UNITS['acc']),
    ParamSpec('smc.phi', _SM.phi, 'SMC boundary layer of sat(s/phi) [m/s]', (1e-6, 10.0)),
    *_per_dof('pd.kp', _PD.K_Pv, 'velocity PD proportional gain (> 0)',
              ('N s/m',) * 3 + ('N m s/rad',) * 2, _POSITIVE),
    *_per_dof('pd.kd', _PD.K_Dv, 'velocity PD derivative gain',
              ('N s^2/m',) * 3 + ('N m s^2/rad',) * 2),
    ParamSpec('rbf.enabled', True, 'RBF-NN compensator on (NTSMC only)', read_only=True),
    ParamSpec('rbf.n', _RB.n, 'RBF hidden neurons [-]', (1, 200), read_only=True),
    ParamSpec('rbf.sigma_h', _RB.sigma_h, 'RBF Gaussian width (normalised input) [-]; '
              'ignored with k-means centres (width from the centres)', (1e-3, 100.0),
              read_only=True),
    ParamSpec('rbf.centres', 'diagonal', "RBF centres: 'diagonal' (15 points on the "
              "diagonal of the normalised box, spec 7.3) or 'kmeans' (k-means over the "
              'operating envelope, as the paper)', read_only=True),
    ParamSpec('rbf.seed', 0, 'seed of the k-means envelope samples [-]', (0, 2**31 - 1),
              read_only=True),
    ParamSpec('rbf.law', _RB.law, 'RBF weight bound: sigma | projection | both',
              read_only=True),
    ParamSpec('rbf.signal', _RB.signal, "RBF learning signal: 'rho_s' (spec 7.3, rho s) or "
              "'error' (velocity error e; energy Lyapunov function, docs/DESIGN.md)",
              read_only=True),
    *_per_dof('rbf.gamma_w', _RB.gamma_w, 'RBF adaptation gain Gamma',
              ('1/s^4 with rbf.signal rho_s, 1/s^2 with error',) * 5),
    ParamSpec('rbf.lambda_sigma', _RB.lambda_sigma, 'RBF sigma-modification leakage [1/s]',
              (0.0, 100.0)),
    ParamSpec('current_observer.time_constant', 0.0, 'time constant of the water-current '
              "estimate the NTSMC's model terms use (ntsmc only; 0 = off: the terms at the "
              'ground velocity, spec 7.5; the improved combination: '
              f'{CurrentObserverConfig().time_constant:g}) [s]', (0.0, 1e3), read_only=True),
    ParamSpec('current_observer.max_speed', CurrentObserverConfig().max_speed,
              'bound of the estimated current [m/s]', (1e-3, 20.0), read_only=True),
)

#: Parameters that may change while the node runs (gains; swapped in after validation).
TUNABLE = tuple(p.name for p in PARAMS if not p.read_only and p.name not in (
    'input_timeout', 'odom_timeout', 'navigation_rate'))


def command_mode(cfg: dict[str, Any], sim_time: bool) -> str:
    """The command mode in use: ``cfg['command_mode']`` with ``auto`` resolved.

    Raises
    ------
    ValueError
        Unknown mode.
    """
    mode = cfg['command_mode']
    if mode not in COMMAND_MODES:
        raise ValueError(f'command_mode: expected one of {COMMAND_MODES}, got {mode!r}')
    if mode == 'auto':
        return 'stamp' if sim_time else 'latest'
    return mode


def _vec(cfg: dict[str, Any], prefix: str) -> tuple[float, ...]:
    return tuple(float(cfg[f'{prefix}.{d}']) for d in DOFS)


def rbf_config(cfg: dict[str, Any]) -> RbfConfig:
    """The RBF compensator's configuration; k-means centres are fitted to samples spread
    uniformly over the operating envelope (the normalised input box, |z_i| <= 1)."""
    common = dict(n=cfg['rbf.n'], law=cfg['rbf.law'], gamma_w=_vec(cfg, 'rbf.gamma_w'),
                  lambda_sigma=cfg['rbf.lambda_sigma'], enabled=bool(cfg['rbf.enabled']),
                  signal=cfg['rbf.signal'])
    if cfg['rbf.centres'] == 'diagonal':
        return RbfConfig(sigma_h=cfg['rbf.sigma_h'], **common)
    if cfg['rbf.centres'] != 'kmeans':
        raise ValueError(f"rbf.centres: expected 'diagonal' or 'kmeans', got "
                         f"{cfg['rbf.centres']!r}")
    rng = np.random.default_rng(cfg['rbf.seed'])
    samples = rng.uniform(-1.0, 1.0, size=(2000, 10))
    return RbfConfig.from_kmeans(samples, rng, **common)


def settings_from_params(cfg: dict[str, Any], vehicle_file: str) -> VelocitySettings:
    """:class:`VelocitySettings` from the node's parameter values.

    Raises
    ------
    ValueError
        An invalid combination (the message names the parameter).
    """
    if cfg['law'] not in LAWS:
        raise ValueError(f"law: expected one of {LAWS}, got {cfg['law']!r}")
    truth, _ = load_vehicle_file(vehicle_file)
    nominal = truth.with_model_error(cfg['model_error.added_mass_scale'],
                                     cfg['model_error.damping_scale'])
    limits = TauLimits(tau_max=_vec(cfg, 'tau_max'), tau_min=_vec(cfg, 'tau_min'))
    return VelocitySettings(
        law=cfg['law'], nominal=nominal, limits=limits,
        ntsmc=NtsmcConfig(alpha=cfg['ntsmc.alpha'], beta=cfg['ntsmc.beta'],
                          delta=_vec(cfg, 'ntsmc.delta'), K=_vec(cfg, 'ntsmc.k'),
                          kappa=_vec(cfg, 'ntsmc.kappa'), gamma=cfg['ntsmc.gamma'],
                          eps_max=_vec(cfg, 'ntsmc.eps_max'), limits=limits,
                          linear_zone=cfg['ntsmc.linear_zone']),
        smc=SmcConfig(Lambda_s=_vec(cfg, 'smc.lambda'), K=_vec(cfg, 'smc.k'),
                      kappa=_vec(cfg, 'smc.kappa'), phi=cfg['smc.phi'], limits=limits),
        pd=PdConfig(K_Pv=_vec(cfg, 'pd.kp'), K_Dv=_vec(cfg, 'pd.kd'), limits=limits),
        rbf=rbf_config(cfg),
        prefilter_tf=cfg['prefilter_tf'], dt=cfg['dt'],
        current_observer=None if cfg['current_observer.time_constant'] == 0.0 else
        CurrentObserverConfig(float(cfg['current_observer.time_constant']),
                              float(cfg['current_observer.max_speed'])))
