"""``thruster_driver`` node: thrust setpoints [N] -> ESC pulse widths [us] (docs/DRIVERS.md).

An example of a real driver for five ESC-driven thrusters (T200 class): the contract of the
``mock_driver`` plus what hardware needs.

Subscribes
    ``/auv/thrusters/setpoint`` (``JointState``, effort [N]); ``/auv/armed`` (``Bool``,
    latched); the kill switch ``kill_topic`` (``std_msgs/Bool``, true = kill; best effort,
    so a reliable or best-effort publisher connects).
Publishes, every ``period`` (steady clock)
    ``/auv/thrusters/applied`` (``JointState``, effort = the thrust the pulses give by the
    table [N]) and ``/auv/thrusters/driver_status`` (labelled ``Float64MultiArray``:
    ``stamp, pulse_us[5], thrust[5], saturated[5], active, armed, killed, initialising,
    stale, backend_error``).

Each tick sends, on ``channels``, neutral (1500 us) unless the node is active, armed, not
killed, past the ESC start-up time and holds a setpoint younger than ``setpoint_timeout``;
then the setpoint, saturated to the vehicle's limits and what the tables give, mapped
through the thrust-vs-PWM table of each thruster (with its ``direction``) and slew-limited
(:class:`auv_thrust_alloc.pwm.PwmMap`). Kill, disarm, deactivate and a stale setpoint go
to neutral at once. After a kill the driver stays neutral until the kill is released
(``false``) **and** a new ``true`` arrives on ``/auv/armed`` (re-arm through the
allocator's ``~/arm``).

Lifecycle (:mod:`auv_thrust_alloc.managed_node`): ``configure`` loads vehicle file and tables,
opens the backend and writes neutral (the ESC start-up time starts); ``activate`` follows
armed setpoints (an ``armed`` true counts only while active: arm last); ``deactivate``
writes neutral and disarms; ``cleanup`` / ``shutdown`` / process end write neutral and
close the backend.
"""

from __future__ import annotations

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray

from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import THRUSTER_NAMES
from auv_msgs_py.input_guards import InputWatchdog, RejectionLog
from auv_msgs_py.node_main import run_node
from auv_msgs_py.qos import publisher, qos_for, subscription
from auv_thrust_alloc.driver_config import PARAMS, pwm_map_from_params
from auv_thrust_alloc.managed_node import ManagedNode
from auv_thrust_alloc.pwm_backends import make_backend

#: Driver status topic (telemetry beside ``/auv/thrusters/applied``).
STATUS_TOPIC = 'thrusters/driver_status'

#: The kill switch subscription: best effort connects to every publisher.
KILL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


class ThrusterDriverNode(ManagedNode):
    """Setpoints in N to pulses through :class:`~auv_thrust_alloc.pwm.PwmMap` and a backend."""

    def __init__(self) -> None:
        super().__init__('thruster_driver', PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.map = None
        self.backend = None
        self.armed = False
        self.killed = False
        self.backend_error = False
        self.setpoint = np.zeros(5)
        self.watch: InputWatchdog | None = None
        self.start()

    # -- lifecycle ------------------------------------------------------------------------
    def configure(self, cfg: dict) -> None:
        """Tables and limits, backend open at neutral; the ESC start-up time starts."""
        self.map = pwm_map_from_params(cfg)
        self.cfg = cfg
        self.channels = [int(c) for c in cfg['channels']]
        self.armed = False
        self.killed = False
        self.setpoint = np.zeros(5)
        backend = make_backend(cfg['backend'], cfg['sim_record_file'])
        backend.open(self.channels, cfg['frequency'])         # NotImplementedError: failure
        backend.write(self.channels, self.map.neutral_now())  # the ESCs see neutral from now
        self.backend = backend
        self.init_until = self.steady.now().nanoseconds + int(cfg['esc_init_time'] * 1e9)
        self.last_tick = None
        self.pub = self.own(publisher(self, 'thrusters/applied'))
        self.pub_status = self.own(self.create_publisher(Float64MultiArray, STATUS_TOPIC,
                                                         qos_for('thrusters/applied')))
        self.own(subscription(self, 'thrusters/setpoint', self.on_setpoint))
        self.own(subscription(self, 'armed', self.on_armed))
        self.own(self.create_subscription(Bool, cfg['kill_topic'], self.on_kill, KILL_QOS))
        self.watch = InputWatchdog(self, cfg['setpoint_timeout'], 'setpoint', 'neutral',
                                   lambda now_ns: self.tick(), clock=self.steady)
        self.own(self.watch._timer)  # noqa: SLF001 (released with the outputs)
        self.own(self.create_timer(cfg['period'], self.tick, clock=self.steady))
        self.tick()                                              # neutral at once
        lo, hi = self.map.lo, self.map.hi
        self.get_logger().info(
            f"thruster driver configured: backend {cfg['backend']}, channels {self.channels}, "
            f'limits {np.round(lo, 2).tolist()} .. {np.round(hi, 2).tolist()} N, neutral '
            f"for {cfg['esc_init_time']:g} s while the ESCs start")

    def deactivate(self) -> None:
        self.armed = False
        self.tick()

    def release(self) -> None:
        self._close_backend()
        self.watch = None
        self.armed = False

    def _close_backend(self) -> None:
        backend, self.backend = self.backend, None
        if backend is None:
            return
        try:
            backend.write(self.channels, self.map.neutral_now())
        finally:
            backend.close()

    # -- inputs ---------------------------------------------------------------------------
    def on_armed(self, msg: Bool) -> None:
        if msg.data and not self.active:
            self.get_logger().warning('armed ignored: the driver is not active')
        elif msg.data and self.killed:
            self.get_logger().warning('armed ignored: the kill switch is on')
        self.armed = bool(msg.data) and self.active and not self.killed
        self.get_logger().info('armed' if self.armed else 'disarmed: neutral')
        self.tick()

    def on_kill(self, msg: Bool) -> None:
        if bool(msg.data) == self.killed:
            return
        self.killed = bool(msg.data)
        if self.killed:
            self.armed = False
            self.get_logger().error('KILL switch: neutral; release it and re-arm to resume')
        else:
            self.get_logger().warning('kill switch released: neutral until re-armed')
        self.tick()

    def on_setpoint(self, msg: JointState) -> None:
        thrust = self.thrust_setpoint(msg)
        if thrust is None:
            return
        self.setpoint = thrust
        self.watch.fresh()                          # judged by arrival

    # -- output ---------------------------------------------------------------------------
    def tick(self) -> None:
        if self.backend is None:
            return
        now = self.steady.now().nanoseconds
        dt = 0.0 if self.last_tick is None else (now - self.last_tick) * 1e-9
        self.last_tick = now
        fresh = self.watch is not None and self.watch.poll()
        initialising = now < self.init_until
        run = self.active and self.armed and not self.killed and fresh and not initialising
        if run:
            pulses, applied, saturated = self.map.step(self.setpoint, dt)
        else:
            pulses, applied, saturated = self.map.neutral_now(), np.zeros(5), np.zeros(5)
        try:
            self.backend.write(self.channels, pulses)
            self.backend_error = False
        except OSError as exc:
            self.backend_error = True
            self.get_logger().error(f'PWM backend write failed: {exc}',
                                    throttle_duration_sec=1.0)
        stamp = self.get_clock().now().nanoseconds
        self.pub.publish(cv.thrust_to_msg(stamp, applied, THRUSTER_NAMES))
        self.pub_status.publish(cv.status_to_msg({
            'stamp': stamp * 1e-9, 'pulse_us': pulses, 'thrust': applied,
            'saturated': np.asarray(saturated, dtype=float), 'active': float(self.active),
            'armed': float(self.armed), 'killed': float(self.killed),
            'initialising': float(initialising), 'stale': float(not fresh),
            'backend_error': float(self.backend_error)}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_thrust_alloc thruster_driver``."""
    return run_node(ThrusterDriverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
