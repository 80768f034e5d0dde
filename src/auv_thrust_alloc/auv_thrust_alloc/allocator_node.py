"""``allocator`` node: body wrench -> five thruster setpoints.

Subscribes
    ``/auv/wrench_cmd`` (``geometry_msgs/WrenchStamped``, ``base_link_frd`` [N, N m]).
Publishes
    ``/auv/thrusters/setpoint`` (``sensor_msgs/JointState``: ``name`` in the fixed order
    ``surge, sway_fwd, sway_aft, heave_fwd, heave_aft``, ``effort`` [N]), one message per
    wrench, with the wrench's stamp;
    ``/auv/thrusters/status`` (labelled ``Float64MultiArray``: stamp, achieved wrench,
    shortfall, saturation flags, scale, armed, stale, degraded, and ``latency`` [s]: ROS time
    at the setpoints' publication minus the stamp of the odometry sample they answer, in real
    time; NaN under sim time and for a safe output);
    ``/auv/armed`` (``std_msgs/Bool``, latched).
Service
    ``~/arm`` (``std_srvs/SetBool``): thrust stays zero until armed (refused while inactive).

A managed (lifecycle) node, :mod:`auv_thrust_alloc.managed_node`: ``configure`` loads the vehicle
file and opens the outputs disarmed, ``activate`` arms when ``auto_arm`` is set (else
``~/arm`` does), ``deactivate`` publishes zero thrust and disarms, ``cleanup`` / ``shutdown``
release. A wrench arriving while the node is not active is dropped: only zero thrust ever
leaves an inactive node. With ``autostart`` (default) it configures and activates itself.

Safe output: zero thrust while disarmed, and once the newest valid wrench is older than
``wrench_timeout``: its age is ROS time minus its stamp (the odometry sample it answers; see
:class:`auv_msgs_py.input_guards.Staleness`), and a deadline timer publishes the zero
setpoints when it passes. A wrench already older than ``wrench_timeout`` when it is
processed counts as missing (no setpoint, throttled warning). A malformed wrench is
rejected with a throttled error naming the problem; the last valid one stays in use. On
shutdown (SIGINT, SIGTERM, the death of the launcher) a zero setpoint is published, and
acknowledged by the subscribers, before the node exits (not under sim time).
"""

from __future__ import annotations

import math

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.duration import Duration
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from auv_msgs_py import conversions as cv
from auv_msgs_py.config_io import ConfigError, load_yaml, section
from auv_msgs_py.contract import THRUSTER_NAMES
from auv_msgs_py.diagnostics import SATURATION_WARN_SHARE, Series, Threshold, WARN
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.input_guards import InputWatchdog, RejectionLog
from auv_msgs_py.install_paths import default_config_path
from auv_msgs_py.node_main import run_node, warm_up
from auv_msgs_py.qos import publisher, subscription
from auv_thrust_alloc.managed_node import ManagedNode
from auv_thrust_alloc.node_config import allocator_from_params, PARAMS, status_fields

#: Longest wait at shutdown for every setpoint subscriber to acknowledge the zero thrust [s].
#: A driver acknowledges within milliseconds; a subscriber starved by a loaded machine took
#: longer than 0.2 s (the zero was then lost with the exiting process in a loaded test run).
SHUTDOWN_ACK_TIMEOUT = 1.0


class AllocatorNode(ManagedNode):
    """Thin ROS wrapper of :class:`auv_thrust_alloc.allocation.ThrustAllocator`."""

    def __init__(self) -> None:
        super().__init__('allocator', PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        self.allocator = None
        self.cfg = {}
        self.armed = False
        self.last_stamp: int | None = None           # stamp of the last valid wrench
        self.wrench_watch: InputWatchdog | None = None
        self.diag: NodeDiagnostics | None = None
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.start()

    def configure(self, cfg: dict) -> None:
        """Load the vehicle file, open the outputs disarmed."""
        path = cfg['vehicle_file'] or default_config_path('auv_thrust_alloc', 'vehicle.yaml')
        try:
            thr = section(load_yaml(path), 'thrusters', path)
            self.allocator = allocator_from_params(cfg, thr)
        except (ConfigError, ValueError, TypeError) as exc:
            raise ConfigError(f'allocator: {path}: {exc}') from None
        warm_up(self, self.allocator)                # before the first wrench
        self.cfg = cfg
        self.armed = False
        self.last_stamp = None
        self.pub_setpoint = self.own(publisher(self, 'thrusters/setpoint'))
        self.pub_status = self.own(publisher(self, 'thrusters/status'))
        self.pub_armed = self.own(publisher(self, 'armed'))
        self.own(subscription(self, 'wrench_cmd', self.on_wrench))
        self.own(self.create_service(SetBool, '~/arm', self.on_arm))
        self.wrench_watch = InputWatchdog(self, cfg['wrench_timeout'], 'wrench',
                                          'zero thrust (safe output)', self.publish_zero)
        self.own(self.wrench_watch._timer)  # noqa: SLF001 (released with the node's outputs)
        if self.diag is None:                # /diagnostics lives as long as the process
            self.diag = NodeDiagnostics(self, 'thrust allocation', self.diagnostics,
                                        self.rejections)
            self.diag.add_input('wrench', cfg['wrench_timeout'])
        else:
            self.diag.health.inputs['wrench'].set_timeout(cfg['wrench_timeout'])
        self.diag_saturated = Series()                  # 1 per allocation saturating a thruster
        self.diag_saturations = np.zeros(5, dtype=int)  # allocations saturating each thruster
        self.diag_latency = Series()                    # [s] odometry stamp -> setpoints sent
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self.publish_armed()
        self.get_logger().info(f"allocator configured: saturation={cfg['saturation']} "
                               f'vehicle={path}')

    def activate(self) -> None:
        if self.cfg['auto_arm']:
            self.set_armed(True)

    def deactivate(self) -> None:
        self.publish_zero(self.get_clock().now().nanoseconds)
        self.set_armed(False)

    def release(self) -> None:
        self.wrench_watch = None
        self.allocator = None
        self.armed = False

    def on_set_parameters(self, params):
        from rcl_interfaces.msg import SetParametersResult

        for p in params:
            if p.name == 'wrench_timeout':
                self.cfg = {**self.cfg, 'wrench_timeout': p.value}
                if self.wrench_watch is not None:
                    self.wrench_watch.set_timeout(p.value)
                if self.diag is not None:
                    self.diag.health.inputs['wrench'].set_timeout(p.value)
        return SetParametersResult(successful=True)

    def set_armed(self, armed: bool) -> None:
        """Arm or disarm; publishes ``/auv/armed``."""
        self.armed = bool(armed)
        self.publish_armed()
        self.get_logger().info('armed' if self.armed else 'disarmed: thrust held at zero')

    def publish_armed(self) -> None:
        self.pub_armed.publish(Bool(data=self.armed))

    def on_arm(self, request, response):
        if request.data and not self.active:
            response.success = False
            response.message = f'not armed: the node is {self.state_label}, not active'
            self.get_logger().warning(response.message)
            return response
        self.set_armed(request.data)
        if not self.armed:
            self.publish(self.get_clock().now().nanoseconds, np.zeros(5), None)
        response.success = True
        response.message = 'armed' if self.armed else 'disarmed: thrust held at zero'
        return response

    def on_wrench(self, msg: WrenchStamped) -> None:
        if not self.active:
            self.get_logger().warning('not active: wrench ignored, thrust held at zero',
                                      throttle_duration_sec=5.0)
            return
        try:
            ns, tau = cv.wrench_from_msg(msg)
        except cv.MessageError as exc:
            self.rejections.reject('wrench', exc)
            return
        if self.last_stamp is not None and ns < self.last_stamp:
            self.rejections.reject('wrench', cv.MessageError(
                f'stamp went backwards ({ns} ns after {self.last_stamp} ns)'))
            return
        self.last_stamp = ns
        self.diag.arrived('wrench', ns)
        if not self.wrench_watch.fresh(ns):
            return                                  # too old to act on: as if missing
        result = self.allocator.allocate(tau)
        self.diag_saturated.add(float(result.saturated.any()))
        self.diag_saturations += result.saturated.astype(int)
        thrust = result.thrust if self.armed else np.zeros(5)
        if not self.armed:
            self.get_logger().warning('not armed: thrust held at zero', once=True)
        self.publish(ns, thrust, result)

    def publish(self, ns: int, thrust: np.ndarray, result) -> None:
        setpoint = cv.thrust_to_msg(ns, thrust, THRUSTER_NAMES)
        latency = math.nan              # what the chain cost this sample, up to this publish
        if result is not None and not self.sim_time:
            latency = (self.get_clock().now().nanoseconds - ns) * 1e-9
            self.diag_latency.add(latency)
        self.pub_setpoint.publish(setpoint)
        self.pub_status.publish(cv.status_to_msg(status_fields(
            ns, thrust, result, self.allocator, self.armed, self.wrench_watch.stale, latency)))

    def publish_zero(self, now_ns: int) -> None:
        """The safe output: zero thrust stamped ``now_ns``, status ``stale``."""
        self.publish(now_ns, np.zeros(5), None)

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values, thresholds and problems (docs/DESIGN.md)."""
        if self.allocator is None or not self.active:
            return {'values': {'lifecycle state': self.state_label, 'armed': self.armed},
                    'problems': [(WARN, f'{self.state_label}: thrust held at zero')]}
        period = self.diag_saturated.take()
        problems = [] if self.armed else [(WARN, 'not armed: thrust held at zero')]
        if not all(self.allocator.config.enabled):
            problems.append((WARN, 'degraded: a thruster is disabled'))
        latency = self.diag_latency.take()     # real time only: none under sim time
        timing = {} if self.sim_time else {'latency mean [ms]': latency['mean'] * 1e3,
                                           'latency max [ms]': latency['max'] * 1e3}
        return {'values': {
            'armed': self.armed, 'safe output (stale)': self.wrench_watch.stale,
            'saturation': self.cfg['saturation'], 'allocations': self.diag_saturated.total,
            'saturated share': period['mean'],
            **timing,
            **{f'saturations {name}': int(n)
               for name, n in zip(THRUSTER_NAMES, self.diag_saturations, strict=True)}},
            'thresholds': [Threshold('saturated share', warn=SATURATION_WARN_SHARE,
                                     what='thrust saturation share')],
            'problems': problems}

    def close(self) -> None:
        """On shutdown (called by :func:`run_node`): zero thrust, delivered before exit, then
        the lifecycle's release (:meth:`ManagedNode.close`).

        Not under sim time: a lockstep simulation has no hardware to hold, and its recorded
        run stays exactly as it was.
        """
        if self.active and self.context.ok():
            self.active = False
            if not self.sim_time:
                self.deactivate()                   # zero thrust, disarmed
                if self.pub_setpoint.wait_for_all_acked(
                        Duration(seconds=SHUTDOWN_ACK_TIMEOUT)):
                    self.get_logger().info('shutdown: zero thrust published and acknowledged')
                else:
                    self.get_logger().warning(
                        'shutdown: zero thrust published, not acknowledged by every '
                        f'subscriber within {SHUTDOWN_ACK_TIMEOUT:g} s')
        super().close()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_thrust_alloc allocator``."""
    return run_node(AllocatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
