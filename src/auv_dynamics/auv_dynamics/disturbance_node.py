"""``disturbance`` node: publishes the ocean current and disturbance wrench it injects.

Publishes
    ``/auv/disturbance/current`` (``TwistStamped``, linear = NED current [m/s], frame
    ``odom_ned``) and ``/auv/disturbance/wrench`` (``WrenchStamped``, body [N, N m]).

The truth is on the bus (and so in every bag), which lets estimators such as the RBF
compensator be scored offline against what was injected.

Modes: ``lockstep`` answers every ``/clock`` tick ``t_n`` with the disturbance at ``t_n``
(stamped ``t_n``; the plant waits for it); ``realtime`` publishes at ``rate`` on the node
clock, with ``t`` measured from the node's start.
"""

from __future__ import annotations

from geometry_msgs.msg import TwistStamped, WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from auv_dynamics.disturbance import make_disturbance
from auv_msgs_py import conversions as cv
from auv_msgs_py.node_runtime import RejectionLog, run_node, StartupError
from auv_msgs_py.params import declare, ParamSpec, values
from auv_msgs_py.qos import qos_for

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
        raise StartupError(f'kind: unknown disturbance kind {kind!r}; '
                           f'allowed: {sorted(_KIND_KEYS)}')
    spec = {'kind': kind, **{k: cfg[k] for k in _KIND_KEYS[kind]}}
    starts, durations, wrenches = (cfg['pulses.start'], cfg['pulses.duration'],
                                   cfg['pulses.wrench'])
    pulses = [(s, d, wrenches[5 * i:5 * i + 5]) for i, (s, d) in
              enumerate(zip(starts, durations, strict=False)) if s >= 0.0]
    if len(starts) != len(durations) or (pulses and len(wrenches) != 5 * len(starts)):
        raise StartupError('pulses: start, duration and wrench (5 per pulse) must agree in '
                           f'length, got {len(starts)}, {len(durations)}, {len(wrenches)}')
    if pulses or kind == 'pulses':
        spec['pulses'] = pulses
    return spec


class DisturbanceNode(Node):
    """Thin ROS wrapper of :mod:`auv_dynamics.disturbance`."""

    def __init__(self) -> None:
        super().__init__('disturbance')
        declare(self, PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        cfg = values(self, PARAMS)
        try:
            self.model = make_disturbance(spec_from_params(cfg))
        except (TypeError, ValueError) as exc:
            raise StartupError(f'disturbance: {exc}') from None
        self.pub_current = self.create_publisher(
            TwistStamped, '/auv/disturbance/current', qos_for('/auv/disturbance/current'))
        self.pub_wrench = self.create_publisher(
            WrenchStamped, '/auv/disturbance/wrench', qos_for('/auv/disturbance/wrench'))
        if cfg['mode'] == 'lockstep':
            self.create_subscription(Clock, '/clock', self.on_clock, qos_for('/clock'))
        elif cfg['mode'] == 'realtime':
            self.start_ns = self.get_clock().now().nanoseconds
            self.create_timer(1.0 / cfg['rate'], self.on_timer)
        else:
            raise StartupError(f"mode: expected 'lockstep' or 'realtime', got {cfg['mode']!r}")
        self.get_logger().info(f"disturbance ready: kind={cfg['kind']} mode={cfg['mode']}")

    def publish_at(self, stamp_ns: int, t: float) -> None:
        sample = self.model.sample(t)
        self.pub_current.publish(cv.current_to_msg(stamp_ns, sample.current_ned))
        self.pub_wrench.publish(cv.wrench_to_msg(stamp_ns, sample.wrench))

    def on_clock(self, msg: Clock) -> None:
        ns = cv.stamp_to_ns(msg.clock)
        try:
            self.publish_at(ns, ns * 1e-9)
        except ValueError as exc:  # e.g. a Gauss-Markov query going back in time
            self.rejections.reject(f'clock tick {ns} ns', exc)

    def on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        self.publish_at(now, (now - self.start_ns) * 1e-9)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_dynamics disturbance``."""
    return run_node(DisturbanceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
