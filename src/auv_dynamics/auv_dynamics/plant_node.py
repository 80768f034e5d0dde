"""``plant`` node: the simulated 5-DOF vehicle on the bus.

Subscribes
    ``/auv/thrusters/setpoint`` (``sensor_msgs/JointState``, effort [N]),
    ``/auv/disturbance/current`` (``TwistStamped``, NED [m/s]) and
    ``/auv/disturbance/wrench`` (``WrenchStamped``, body [N, N m]).
Publishes
    ``/auv/odometry`` (``nav_msgs/Odometry``), in lockstep mode ``/clock``, in realtime mode
    ``/auv/plant/status`` (``std_msgs/Float64MultiArray``, see below).

Modes
-----
``lockstep`` (simulation): the plant owns time. It publishes ``/clock`` and the odometry at
``t_n``, waits until the thruster setpoints stamped ``t_n`` (and, if
``lockstep.expect_disturbance``, the disturbance stamped ``t_n``) have arrived, integrates one
step and repeats. Nothing runs faster or slower than the slowest node, and a run is
deterministic. If no answer arrives for ``lockstep.resend_period`` wall seconds the odometry is
published again (consumers ignore repeated stamps). The run ends after ``duration`` seconds of
simulated time; the node then exits.

``realtime`` (hardware-in-the-loop): a timer ticks every ``dt`` of ROS time (the system
clock). The first tick publishes the initial state; every later tick integrates over the ROS
time that actually elapsed since the previous one (:meth:`Plant.advance`: ``ceil(elapsed /
dt)`` equal RK4 sub-steps of at most ``dt``) and stamps the odometry with that time, so the
recorded motion agrees with its own stamps. A tick whose interval exceeds ``dt +
realtime.overrun_margin`` is an overrun: counted in ``/auv/plant/status`` (``overruns``), a
throttled warning, and the total in the final log line. The run ends at exactly
``duration`` of ROS time after the first tick (the last step is cut there and stamped with
that instant). ``/auv/plant/status`` (labelled ``Float64MultiArray``, one per tick) names
what each step used: the stamp, the elapsed time and sub-step count, the thrust applied and
the stamp of its setpoint, the current and wrench and their stamps (stamps as ``[sec,
nanosec]``; ``-1`` when none) so that a bag can be replayed step by step. The latest
setpoints are used while their data is younger than ``input_timeout`` (ROS time minus the
setpoint's stamp, the odometry sample it answers;
:class:`auv_msgs_py.input_guards.Staleness`), otherwise zero thrust (safe output). A setpoint
already older than ``input_timeout`` on arrival is not used.

Start: the relative velocity starts from the current stamped 0 (``Plant.reset(current0=...)``),
so the odometry keeps the initial ground velocity and does not jump at the first step.

Safe behaviour: a malformed setpoint (NaN/Inf, wrong length, unknown thruster names) is
rejected with a throttled error naming the problem and the last valid setpoint stays in use.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Bool

from auv_dynamics.params import ConfigError, load_vehicle_file
from auv_dynamics.plant import PitchLimitExceeded, Plant
from auv_dynamics.plant_config import PARAMS
from auv_dynamics.thrust_table import load_table
from auv_dynamics.thrusters import thruster_geometry, ThrusterModel
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import DEFAULT_NAMESPACE
from auv_msgs_py.diagnostics import ERROR, STALL_ERROR_PERIODS, WARN
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.geometry import time_to_ns
from auv_msgs_py.input_guards import InputWatchdog, RejectionLog
from auv_msgs_py.install_paths import default_config_path
from auv_msgs_py.node_main import ends_run, run_node, RunFinished, StartupError, warm_up
from auv_msgs_py.params import declare, values
from auv_msgs_py.qos import publisher, subscription


class PlantNode(Node):
    """Thin ROS wrapper of :class:`auv_dynamics.plant.Plant`."""

    def __init__(self) -> None:
        super().__init__('plant', namespace=DEFAULT_NAMESPACE)
        declare(self, PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        cfg = values(self, PARAMS)
        if cfg['mode'] not in ('lockstep', 'realtime'):
            raise StartupError(f"mode: expected 'lockstep' or 'realtime', got {cfg['mode']!r}")
        path = cfg['vehicle_file'] or default_config_path('auv_dynamics', 'vehicle.yaml')
        try:
            params, thr = load_vehicle_file(path)
            table = (load_table(cfg['thruster_table']) if cfg['thruster_table']
                     else None)                       # optional: the thrusters' real limits
            self.thrusters = ThrusterModel(thruster_geometry(thr), table)
            self.plant = Plant(params, dt=cfg['dt'], substeps=cfg['substeps'],
                               eta0=cfg['initial_pose'], nu0=cfg['initial_velocity'])
        except (ConfigError, ValueError, TypeError) as exc:
            raise StartupError(f'plant: {exc}') from None
        self.cfg = cfg
        warm_up(self, self.plant)                   # before the first step
        self.dt_ns = time_to_ns(cfg['dt'])
        self.step_index = 0
        self.progress_every = max(1, int(round(5.0 / cfg['dt'])))   # log every 5 s sim time
        self.thrust = np.zeros(5)                   # applied: the setpoint through the model
        self.tau_thrust = np.zeros(5)               # B_T @ thrust [N, N m]
        self.thrust_ns: int | None = None           # stamp of the setpoint in use
        self.setpoint_watch = (InputWatchdog(self, cfg['input_timeout'], 'setpoint',
                                             'zero thrust (safe output)')
                               if cfg['mode'] == 'realtime' else None)
        self.current = np.zeros(3)
        self.current_ns: int | None = None
        self.wrench = np.zeros(5)
        self.wrench_ns: int | None = None
        self.started = False
        self.finished = False
        self.recorder_ready = not cfg['lockstep.wait_for_recorder']
        self.last_progress = time.monotonic()

        lockstep = cfg['mode'] == 'lockstep'
        self.diag = NodeDiagnostics(self, 'simulation', self.diagnostics, self.rejections,
                                    now_ns=(lambda: self.now_ns) if lockstep else None)
        self.diag.add_input('setpoint', cfg['input_timeout'])
        for name in ('current', 'disturbance wrench'):
            self.diag.add_input(name, cfg['input_timeout'],
                                required=lockstep and cfg['lockstep.expect_disturbance'])
        self.diag_mark = (time.monotonic(), 0.0, 0)     # (wall, sim time, step) at a report
        self.diag_step_wall = time.monotonic()          # wall time the step index last moved
        self.pub_odom = publisher(self, 'odometry')
        self.pub_clock = (publisher(self, '/clock')
                          if cfg['mode'] == 'lockstep' else None)
        subscription(self, 'thrusters/setpoint', self.on_setpoint)
        subscription(self, 'disturbance/current', self.on_current)
        subscription(self, 'disturbance/wrench', self.on_wrench)
        if cfg['mode'] == 'lockstep':
            subscription(self, 'recorder/ready', self.on_recorder_ready)
            self.create_timer(0.05, self.lockstep_watchdog)
        else:
            self.create_timer(cfg['dt'], self.realtime_tick)
        # Created in both modes (the recorder waits for a publisher of every recorded topic);
        # published in real time only (a lockstep step is dt with the inputs stamped t_n).
        self.pub_status = publisher(self, 'plant/status')
        self.rt_start_ns: int | None = None       # ROS time of the first real-time tick
        self.rt_last_ns: int | None = None        # ROS time the state is at
        self.overruns = 0
        self.max_interval_ns = 0
        self.get_logger().info(
            f"plant ready: mode={cfg['mode']} dt={cfg['dt']} s vehicle={path}")

    # -- time -----------------------------------------------------------------------------------
    @property
    def now_ns(self) -> int:
        """Simulated time of the current state [ns] (exact multiple of dt)."""
        return self.step_index * self.dt_ns

    # -- inputs ---------------------------------------------------------------------------------
    @ends_run
    def on_setpoint(self, msg) -> None:
        try:
            ns, thrust = cv.thrust_from_msg(msg)
        except cv.MessageError as exc:
            self.rejections.reject('setpoint', exc)
            return
        self.diag.arrived('setpoint', ns)
        if self.setpoint_watch is not None and not self.setpoint_watch.fresh(ns):
            return                                  # realtime: too old to apply
        self.thrust, self.tau_thrust = self.thrusters.apply(thrust)
        self.thrust_ns = ns
        self.try_advance()

    @ends_run
    def on_current(self, msg) -> None:
        try:
            ns, current = cv.current_from_msg(msg)
        except cv.MessageError as exc:
            self.rejections.reject('current', exc)
            return
        self.diag.arrived('current', ns)
        self.current, self.current_ns = current, ns
        if self.cfg['mode'] == 'lockstep' and self.step_index == 0 and ns == 0:
            # The relative velocity starts from the current of t = 0, so that the ground
            # velocity stays the initial one (no unforced jump at the first step).
            self.plant.reset(current0=current)
        self.try_advance()

    @ends_run
    def on_wrench(self, msg) -> None:
        try:
            ns, wrench = cv.wrench_from_msg(msg)
        except cv.MessageError as exc:
            self.rejections.reject('disturbance wrench', exc)
            return
        self.diag.arrived('disturbance wrench', ns)
        self.wrench, self.wrench_ns = wrench, ns
        self.try_advance()

    # -- lockstep -------------------------------------------------------------------------------
    def on_recorder_ready(self, msg: Bool) -> None:
        if msg.data and not self.recorder_ready:
            self.recorder_ready = True
            self.get_logger().info('recorder ready')

    def publish_state(self) -> None:
        state = self.plant.state
        ns = self.now_ns
        if self.pub_clock is not None:
            self.pub_clock.publish(cv.clock_msg(ns))
        self.pub_odom.publish(cv.odometry_to_msg(ns, state.eta, state.nu))
        self.last_progress = time.monotonic()

    def lockstep_watchdog(self) -> None:
        if self.finished:
            return
        if not self.started:
            if self.pub_odom.get_subscription_count() < self.cfg['lockstep.wait_subscribers']:
                self.get_logger().info('waiting for odometry subscribers', once=True)
                return
            if not self.recorder_ready:
                self.get_logger().info('waiting for the recorder', once=True)
                return
            self.started = True
            self.get_logger().info('lockstep started at t = 0')
            self.publish_state()
            return
        if time.monotonic() - self.last_progress > self.cfg['lockstep.resend_period']:
            self.get_logger().warning(
                f'no setpoint for t = {self.now_ns * 1e-9:.2f} s yet; re-sending odometry',
                throttle_duration_sec=5.0)
            self.publish_state()

    def try_advance(self) -> None:
        if self.cfg['mode'] != 'lockstep' or not self.started or self.finished:
            return
        now = self.now_ns
        if self.thrust_ns != now:
            return
        if self.cfg['lockstep.expect_disturbance'] and (
                self.current_ns != now or self.wrench_ns != now):
            return
        self.advance()
        duration = self.cfg['duration']
        if self.step_index % self.progress_every == 0:
            self.get_logger().info(f'progress: t = {self.now_ns * 1e-9:.2f} s of {duration:g} s')
        if duration > 0.0 and self.now_ns >= time_to_ns(duration):
            self.finished = True
            self.publish_state()
            self.flush()
            self.get_logger().info(f'run finished at t = {self.now_ns * 1e-9:.2f} s')
            raise RunFinished(0)
        self.publish_state()

    def flush(self, timeout: float = 5.0) -> None:
        """Wait until every subscriber acknowledged the last messages (reliable QoS)."""
        for pub in (self.pub_odom, self.pub_clock):
            if pub is not None and not pub.wait_for_all_acked(Duration(seconds=timeout)):
                self.get_logger().warning(f'{pub.topic_name}: not all subscribers acknowledged')

    def advance(self) -> None:
        try:
            self.plant.step(self.tau_thrust, self.current, self.wrench)
        except (PitchLimitExceeded, FloatingPointError) as exc:
            self.get_logger().fatal(f'simulation lost: {exc}')
            raise RunFinished(1) from None
        self.step_index += 1

    # -- realtime -------------------------------------------------------------------------------
    @ends_run
    def realtime_tick(self) -> None:
        """Integrate over the ROS time elapsed since the last tick; publish the state."""
        now = self.get_clock().now().nanoseconds
        if self.rt_start_ns is None:                # first tick: the initial state, now
            self.rt_start_ns = self.rt_last_ns = now
            self.publish_realtime(now, 0.0, 0, used=False)
            return
        duration_ns = time_to_ns(self.cfg['duration'])
        last = duration_ns > 0 and now >= self.rt_start_ns + duration_ns
        target = self.rt_start_ns + duration_ns if last else now
        elapsed_ns = target - self.rt_last_ns
        if elapsed_ns <= 0:
            self.get_logger().warning(f'ROS time did not advance ({elapsed_ns} ns since the '
                                      'last tick): tick skipped', throttle_duration_sec=1.0)
            return
        if not self.setpoint_watch.poll(now):
            self.thrust, self.tau_thrust = np.zeros(5), np.zeros(5)
            self.thrust_ns = None
        margin = self.cfg['realtime.overrun_margin']
        if elapsed_ns > self.dt_ns + time_to_ns(margin) and not last:
            self.overruns += 1
            self.get_logger().warning(
                f'overrun: {elapsed_ns * 1e-6:.1f} ms since the last tick (dt '
                f"{self.cfg['dt'] * 1e3:g} ms + margin {margin * 1e3:g} ms); "
                f'{self.overruns} so far', throttle_duration_sec=1.0)
        elapsed = elapsed_ns / 1e9
        try:
            self.plant.advance(elapsed, self.tau_thrust, self.current, self.wrench)
        except (PitchLimitExceeded, FloatingPointError) as exc:
            self.get_logger().fatal(f'simulation lost: {exc}')
            raise RunFinished(1) from None
        self.rt_last_ns = target
        self.max_interval_ns = max(self.max_interval_ns, elapsed_ns)
        self.publish_realtime(target, elapsed, max(1, -(-elapsed_ns // self.dt_ns)))
        if last:
            self.flush()
            self.get_logger().info(
                f'run finished after {self.plant.t:.3f} s of ROS time; {self.overruns} '
                f"overrun(s) (interval > dt + {self.cfg['realtime.overrun_margin'] * 1e3:g} ms), "
                f'longest interval {self.max_interval_ns * 1e-6:.1f} ms')
            raise RunFinished(0)

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values and problems (docs/DESIGN.md)."""
        wall, sim = time.monotonic(), self.plant.t
        wall0, sim0, step0 = self.diag_mark
        if self.step_index != step0:
            self.diag_step_wall = wall
        self.diag_mark = (wall, sim, self.step_index)
        problems = []
        if self.cfg['mode'] == 'lockstep' and not self.finished:
            waited, period = wall - self.diag_step_wall, self.cfg['lockstep.resend_period']
            if not self.started:
                problems.append((WARN, 'waiting to start (subscribers, recorder)'))
            elif waited > STALL_ERROR_PERIODS * period:
                problems.append((ERROR, f'lockstep stalled: no answer for t = {sim:.2f} s '
                                        f'for {waited:.1f} s'))
            elif waited > period:
                problems.append((WARN, f'lockstep waiting {waited:.1f} s for t = {sim:.2f} s'))
        return {'values': {
            'mode': self.cfg['mode'], 'sim time [s]': sim, 'steps': self.step_index,
            'real-time factor': (sim - sim0) / (wall - wall0) if wall > wall0 else float('nan'),
            'zero thrust (stale)': bool(self.setpoint_watch is not None
                                        and self.setpoint_watch.stale)},
            'problems': problems}

    def publish_realtime(self, ns: int, elapsed: float, substeps: int, used: bool = True
                         ) -> None:
        """Odometry at ``ns`` and the status naming what the step to it used (``used``
        False: the initial state, no step; only its held ``current`` is meaningful)."""
        state = self.plant.state
        thrust_ns, current_ns, wrench_ns = ((self.thrust_ns, self.current_ns, self.wrench_ns)
                                            if used else (None, None, None))
        self.pub_odom.publish(cv.odometry_to_msg(ns, state.eta, state.nu))
        self.pub_status.publish(cv.status_to_msg({
            'stamp': _sec_nsec(ns), 'elapsed': elapsed, 'substeps': substeps,
            'overruns': self.overruns, 'thrust': self.thrust,
            'setpoint_stamp': _sec_nsec(thrust_ns),
            'current': self.plant.current_ned, 'current_stamp': _sec_nsec(current_ns),
            'wrench': self.wrench, 'wrench_stamp': _sec_nsec(wrench_ns)}))


def _sec_nsec(ns: int | None) -> list[float]:
    """``[sec, nanosec]`` of a stamp (exact in float64); ``[-1, -1]`` for none."""
    return [-1.0, -1.0] if ns is None else [float(ns // 1_000_000_000),
                                             float(ns % 1_000_000_000)]


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_dynamics plant``."""
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

