"""``mock_driver`` node: a thruster driver that meets the contract of docs/DRIVERS.md.

It stands where a real driver will: it applies nothing physical, but does everything a
driver must (and publishes what it would apply), so the contract can be tested, and a real
driver can be checked by the same test (``tests/test_driver_conformance.py``).

Subscribes ``/auv/thrusters/setpoint`` (``JointState``, effort [N]) and ``/auv/armed``
(``Bool``, latched). Publishes ``/auv/thrusters/applied`` (``JointState``) every
``period`` seconds: zero while not armed or when the last valid setpoint arrived more than
``setpoint_timeout`` ago; else the last valid setpoint clamped to the thruster limits. The
timeout is judged by arrival on the steady clock (the same
:class:`auv_msgs_py.input_guards.Staleness` policy without stamps): a driver need not share
the controllers' clock. When it passes, the zero is published at once, not at the next tick.

A managed (lifecycle) node like the allocator (:mod:`auv_thrust_alloc.managed_node`):
``configure`` reads the limits and opens the outputs (zero thrust published at once),
``activate`` starts following armed setpoints, ``deactivate`` publishes zero at once and
disarms; an ``armed`` true counts only while active, so after (re-)activation the driver
stays at zero until the next ``true`` (arm last). ``cleanup`` / ``shutdown`` release. With
``autostart`` (default) it configures and activates itself.
"""

from __future__ import annotations

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from auv_msgs_py import conversions as cv
from auv_msgs_py.config_io import ConfigError, load_yaml, section
from auv_msgs_py.contract import THRUSTER_NAMES
from auv_msgs_py.diagnostics import WARN
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.input_guards import InputWatchdog, RejectionLog
from auv_msgs_py.install_paths import default_config_path
from auv_msgs_py.node_main import run_node
from auv_msgs_py.params import ParamSpec
from auv_msgs_py.qos import publisher, subscription
from auv_thrust_alloc.managed_node import ManagedNode
from auv_thrust_alloc.node_config import AUTOSTART, thruster_config

PARAMS = (
    ParamSpec('vehicle_file', '', 'vehicle YAML with the thruster limits (empty: '
              'share/auv_thrust_alloc/config/vehicle.yaml)', read_only=True),
    ParamSpec('period', 0.01, 'output period [s, wall clock]', (1e-3, 1.0), read_only=True),
    ParamSpec('setpoint_timeout', 0.2, 'a setpoint received longer ago than this gives zero '
              'thrust [s, steady clock]', (1e-3, 10.0), read_only=True),
    AUTOSTART,
)


class MockDriverNode(ManagedNode):
    """Applies (publishes) setpoints under the driver contract."""

    def __init__(self) -> None:
        super().__init__('mock_driver', PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        self.armed = False
        self.setpoint = np.zeros(5)
        self.setpoint_watch: InputWatchdog | None = None
        self.diag: NodeDiagnostics | None = None
        self.start()

    def configure(self, cfg: dict) -> None:
        """Read the limits, open the outputs at zero thrust."""
        path = cfg['vehicle_file'] or default_config_path('auv_thrust_alloc', 'vehicle.yaml')
        try:
            geometry = thruster_config(section(load_yaml(path), 'thrusters', path))
        except (ConfigError, ValueError, TypeError) as exc:
            raise ConfigError(f'mock_driver: {path}: {exc}') from None
        self.cfg = cfg
        self.lo, self.hi = np.asarray(geometry.t_min), np.asarray(geometry.t_max)
        self.armed = False
        self.setpoint = np.zeros(5)
        self.pub = self.own(publisher(self, 'thrusters/applied'))
        self.own(subscription(self, 'thrusters/setpoint', self.on_setpoint))
        self.own(subscription(self, 'armed', self.on_armed))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.setpoint_watch = InputWatchdog(self, cfg['setpoint_timeout'], 'setpoint',
                                            'zero thrust', lambda now_ns: self.tick(),
                                            clock=steady)
        self.own(self.setpoint_watch._timer)  # noqa: SLF001 (released with the outputs)
        self.own(self.create_timer(cfg['period'], self.tick, clock=steady))
        if self.diag is None:                # /diagnostics lives as long as the process
            self.diag = NodeDiagnostics(self, 'thruster driver', self.diagnostics,
                                        self.rejections)
            self.diag.add_input('setpoint', cfg['setpoint_timeout'])   # judged by arrival
        self.tick()                                 # zero thrust at once
        self.get_logger().info('mock driver configured (not armed)')

    def deactivate(self) -> None:
        self.armed = False
        self.tick()

    def release(self) -> None:
        self.setpoint_watch = None
        self.armed = False

    def on_armed(self, msg: Bool) -> None:
        if msg.data and not self.active:
            self.get_logger().warning('armed ignored: the driver is not active')
        self.armed = bool(msg.data) and self.active
        self.get_logger().info('armed' if self.armed else 'disarmed: zero thrust')
        self.tick()

    def on_setpoint(self, msg: JointState) -> None:
        thrust = self.thrust_setpoint(msg)
        if thrust is None:
            return
        self.setpoint = np.clip(thrust, self.lo, self.hi)
        self.setpoint_watch.fresh()                 # judged by arrival
        self.diag.arrived('setpoint')

    def tick(self) -> None:
        fresh = self.setpoint_watch is not None and self.setpoint_watch.poll()
        applied = self.setpoint if (self.active and self.armed and fresh) else np.zeros(5)
        self.pub.publish(cv.thrust_to_msg(self.get_clock().now().nanoseconds, applied,
                                          THRUSTER_NAMES))

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values and problems (docs/DESIGN.md)."""
        if self.setpoint_watch is None or not self.active:
            return {'values': {'lifecycle state': self.state_label, 'armed': self.armed},
                    'problems': [(WARN, f'{self.state_label}: applying zero thrust')]}
        return {'values': {'armed': self.armed, 'zero thrust (stale)': self.setpoint_watch.stale},
                'problems': [] if self.armed else [(WARN, 'not armed: applying zero thrust')]}

    def close(self) -> None:
        """On shutdown (called by :func:`run_node`): zero thrust applied and delivered, then
        the lifecycle's release (:meth:`ManagedNode.close`)."""
        if self.active and self.context.ok():
            self.active = False
            self.deactivate()                       # disarmed: the tick applies zero
            self.pub.wait_for_all_acked(Duration(seconds=0.2))
        super().close()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_thrust_alloc mock_driver``."""
    return run_node(MockDriverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
