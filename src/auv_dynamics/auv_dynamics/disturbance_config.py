"""Parameters of the ``disturbance`` node (spec table) and the model spec they define.

Pure (no rclpy): the node declares :data:`PARAMS`; the in-process runner uses the same table.
"""

from __future__ import annotations

from auv_msgs_py.params import ParamSpec

__all__ = ['PARAMS', 'spec_from_params']

PARAMS = (
    ParamSpec('mode', 'lockstep', "'lockstep' (answer /clock ticks) or 'realtime'",
              read_only=True),
    ParamSpec('rate', 100.0, 'realtime: publish rate [Hz]', (0.1, 1000.0), read_only=True),
    ParamSpec('kind', 'none',
              'none | random | wave | wave_current | constant | gauss_markov | pulses',
              read_only=True),
    ParamSpec('seed', 0, 'seed of the random and Gauss-Markov currents [-]', (0, 2**31 - 1),
              read_only=True),
    ParamSpec('amplitude', 0.1, 'random: upper bound of U[0, a]; wave: sine amplitude [m/s]',
              (0.0, 5.0), read_only=True),
    ParamSpec('period', 0.1, 'random / gauss_markov: sample-and-hold period [s]',
              (1e-3, 100.0), read_only=True),
    ParamSpec('omega', 0.39269908169872414, 'wave: angular frequency (paper pi/8) [rad/s]',
              (1e-4, 100.0), read_only=True),
    ParamSpec('offset', 0.1, 'wave: constant part of the current [m/s]', (-5.0, 5.0),
              read_only=True),
    ParamSpec('velocity', [0.0, 0.0, 0.0], 'constant: NED current [m/s]', read_only=True),
    ParamSpec('mean', [0.0, 0.0, 0.0], 'gauss_markov: mean NED current [m/s]', read_only=True),
    ParamSpec('sigma', [0.05, 0.05, 0.05], 'gauss_markov: stationary std per axis [m/s]',
              read_only=True),
    ParamSpec('tau', 10.0, 'gauss_markov: correlation time [s]', (1e-3, 1e5), read_only=True),
    ParamSpec('pulses.start', [-1.0], 'wrench pulses: start times, -1 = none [s]',
              read_only=True),
    ParamSpec('pulses.duration', [0.0], 'wrench pulses: durations [s]', read_only=True),
    ParamSpec('pulses.wrench', [0.0] * 5,
              'wrench pulses: 5 values [N, N, N, N m, N m] per pulse, concatenated',
              read_only=True),
)

_KIND_KEYS = {
    'none': (), 'pulses': (),
    'random': ('amplitude', 'period', 'seed'),
    'wave': ('amplitude', 'omega', 'offset'), 'wave_current': ('amplitude', 'omega', 'offset'),
    'constant': ('velocity',),
    'gauss_markov': ('mean', 'sigma', 'tau', 'period', 'seed'),
}


def spec_from_params(cfg: dict) -> dict:
    """Disturbance spec mapping (for :func:`make_disturbance`) from the node's parameters."""
    kind = cfg['kind']
    if kind not in _KIND_KEYS:
        raise ValueError(f'kind: unknown disturbance kind {kind!r}; '
                           f'allowed: {sorted(_KIND_KEYS)}')
    spec = {'kind': kind, **{k: cfg[k] for k in _KIND_KEYS[kind]}}
    starts, durations, wrenches = (cfg['pulses.start'], cfg['pulses.duration'],
                                   cfg['pulses.wrench'])
    pulses = [(s, d, wrenches[5 * i:5 * i + 5]) for i, (s, d) in
              enumerate(zip(starts, durations, strict=False)) if s >= 0.0]
    if len(starts) != len(durations) or (pulses and len(wrenches) != 5 * len(starts)):
        raise ValueError('pulses: start, duration and wrench (5 per pulse) must agree in '
                           f'length, got {len(starts)}, {len(durations)}, {len(wrenches)}')
    if pulses or kind == 'pulses':
        spec['pulses'] = pulses
    return spec
