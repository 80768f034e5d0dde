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

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from auv_dynamics.disturbance import make_disturbance
from auv_dynamics.disturbance_config import PARAMS, spec_from_params
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import DEFAULT_NAMESPACE
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.input_guards import RejectionLog
from auv_msgs_py.node_main import run_node, StartupError
from auv_msgs_py.params import declare, values
from auv_msgs_py.qos import publisher, subscription


class DisturbanceNode(Node):
    """Thin ROS wrapper of :mod:`auv_dynamics.disturbance`."""

    def __init__(self) -> None:
        super().__init__('disturbance', namespace=DEFAULT_NAMESPACE)
        declare(self, PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        cfg = values(self, PARAMS)
        try:
            self.model = make_disturbance(spec_from_params(cfg))
        except (TypeError, ValueError) as exc:
            raise StartupError(f'disturbance: {exc}') from None
        self.pub_current = publisher(self, 'disturbance/current')
        self.pub_wrench = publisher(self, 'disturbance/wrench')
        self.diag = NodeDiagnostics(self, 'disturbance', self.diagnostics, self.rejections)
        self.diag_samples = 0
        self.cfg = cfg
        if cfg['mode'] == 'lockstep':
            self.diag.add_input('clock', 1.0)       # the plant's ticks (lockstep only)
            subscription(self, '/clock', self.on_clock)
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
        self.diag_samples += 1

    def on_clock(self, msg: Clock) -> None:
        ns = cv.stamp_to_ns(msg.clock)
        self.diag.arrived('clock', ns)
        try:
            self.publish_at(ns, ns * 1e-9)
        except ValueError as exc:  # e.g. a Gauss-Markov query going back in time
            self.rejections.reject(f'clock tick {ns} ns', exc)

    def on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        self.publish_at(now, (now - self.start_ns) * 1e-9)

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values (docs/DESIGN.md)."""
        return {'values': {'mode': self.cfg['mode'], 'kind': self.cfg['kind'],
                           'samples published': self.diag_samples}}


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_dynamics disturbance``."""
    return run_node(DisturbanceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
