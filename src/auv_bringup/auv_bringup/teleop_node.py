"""``teleop`` node: a joystick (``sensor_msgs/Joy``) -> ``cmd_vel``, with a deadman.

Subscribes
    ``/joy`` (``sensor_msgs/Joy``, as the ``joy`` driver publishes it; best effort, so it
    matches reliable and best-effort drivers).
Publishes, every ``1 / rate`` s while a command is due
    ``/auv/cmd_vel`` (``TwistStamped``, ``body_frame``, stamped with the node's ROS time):
    the mapped stick deflections while the deadman button is held and the joystick is
    fresh; zero for ``stop_time`` after that; then nothing (:mod:`auv_bringup.teleop`).

Use with the velocity controller in ``command_mode: latest`` and ``input_timeout`` above the
command period (e.g. 0.2 s at 20 Hz), and the guidance in ``mode: off`` (or not running):
take over with ``mode:=off``, hand back with ``mode:=track`` or ``hold``. A malformed joystick
message (missing axis, NaN) is refused with a throttled message and changes nothing.
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Joy

from auv_bringup.teleop import Deadman, DOFS, TeleopConfig
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import BODY_FRAME, DEFAULT_NAMESPACE
from auv_msgs_py.input_guards import RejectionLog
from auv_msgs_py.node_main import run_node, StartupError
from auv_msgs_py.params import declare, ParamSpec, values
from auv_msgs_py.qos import publisher

_D = TeleopConfig()
_UNITS = ('m/s', 'm/s', 'm/s', 'rad/s', 'rad/s')

#: Parameters of the ``teleop`` node.
PARAMS = (
    ParamSpec('rate', 20.0, 'publishing rate of cmd_vel [Hz]', (1.0, 200.0), read_only=True),
    *(ParamSpec(f'axis.{d}', a, f'Joy axis index of {d} (-1: unused) [-]', (-1, 63),
                read_only=True) for d, a in zip(DOFS, _D.axes, strict=True)),
    *(ParamSpec(f'scale.{d}', s, f'{d} command at full deflection [{u}]', (-10.0, 10.0),
                read_only=True) for d, s, u in zip(DOFS, _D.scales, _UNITS, strict=True)),
    ParamSpec('deadman_button', _D.deadman_button, 'Joy button that must be held (-1: none, '
              'the joystick stream is the deadman) [-]', (-1, 63), read_only=True),
    ParamSpec('deadzone', _D.deadzone, 'stick deflection counted as zero [-]', (0.0, 0.99),
              read_only=True),
    ParamSpec('joy_timeout', _D.joy_timeout, 'a joystick message older than this no longer '
              'commands [s]', (0.01, 10.0), read_only=True),
    ParamSpec('stop_time', _D.stop_time, 'zero command after the deadman ends, then silence '
              '[s]', (0.01, 10.0), read_only=True),
    ParamSpec('body_frame', BODY_FRAME, 'frame_id of the command', read_only=True),
)

JOY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.VOLATILE)


class TeleopNode(Node):
    """Thin ROS wrapper of :class:`auv_bringup.teleop.Deadman`."""

    def __init__(self) -> None:
        super().__init__('teleop', namespace=DEFAULT_NAMESPACE)
        declare(self, PARAMS)
        cfg = values(self, PARAMS)
        try:
            self.teleop = Deadman(TeleopConfig(
                axes=tuple(cfg[f'axis.{d}'] for d in DOFS),
                scales=tuple(cfg[f'scale.{d}'] for d in DOFS),
                deadman_button=cfg['deadman_button'], deadzone=cfg['deadzone'],
                joy_timeout=cfg['joy_timeout'], stop_time=cfg['stop_time']))
        except ValueError as exc:
            raise StartupError(f'teleop: {exc}') from None
        self.frame = cfg['body_frame']
        self.rejections = RejectionLog(self.get_logger())
        self.pub = publisher(self, 'cmd_vel')
        self.create_subscription(Joy, '/joy', self.on_joy, JOY_QOS)
        self.create_timer(1.0 / cfg['rate'], self.tick)
        self.get_logger().info(f"teleop ready: {cfg['rate']:g} Hz, deadman button "
                               f"{cfg['deadman_button']}")

    def now(self) -> int:
        return self.get_clock().now().nanoseconds

    def on_joy(self, msg: Joy) -> None:
        try:
            self.teleop.joy(self.now() * 1e-9, list(msg.axes), list(msg.buttons))
        except ValueError as exc:
            self.rejections.reject('joy', exc)

    def tick(self) -> None:
        ns = self.now()
        nu = self.teleop.command(ns * 1e-9)
        if nu is not None:
            self.pub.publish(cv.twist_to_msg(ns, nu, self.frame))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_bringup teleop``."""
    return run_node(TeleopNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
