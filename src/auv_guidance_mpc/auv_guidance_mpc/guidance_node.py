"""``guidance`` node: MPC (APSO / PSO / exact QP) or PD outer loop -> desired body velocity.

Subscribes
    ``/auv/odometry`` (``nav_msgs/Odometry``); ``/auv/guidance/path`` (``nav_msgs/Path``):
    a new timed path while running (below).
Publishes, for every odometry sample, stamped with the sample's stamp
    ``/auv/cmd_vel`` (``TwistStamped``, ``base_link_frd``): the desired velocity
    ``v_d = v(k-1) + dv*(k|k)``, solved every ``Ts`` of ROS time and held in between;
    ``/auv/guidance/reference`` (``Odometry``: pose = ``eta_d`` in ``odom_ned``; twist =
    ``eta_dot_d``, linear x/y/z and angular y/z = theta_dot, psi_dot, child frame
    ``reference``);
    ``/auv/guidance/status`` (labelled ``Float64MultiArray``, fields
    :data:`auv_guidance_mpc.loop.STATUS_FIELDS`, then ``mode`` (0 track, 1 hold, 2 off),
    ``roll`` and ``max_abs_roll`` [rad]: the roll the 5-DOF projection dropped).

Operator control: the ``mode`` parameter (``track`` / ``hold`` / ``off``) can be set while
running. ``off`` publishes no command and no reference (only the status), so a teleop or
another planner commands the velocity controller alone (its ``command_mode: latest``);
``hold`` keeps the pose of the last sample before hold was entered; back in ``track`` the
reference continues on its own time axis.

Paths at run time: a ``nav_msgs/Path`` in the world frame (``world_frame``; pose frames empty
or the same) whose pose stamps are the times to reach them: ``path.stamps: relative``
(default: ``header.stamp`` of each pose read as the time after receipt, i.e. after the last
odometry sample) or ``absolute`` (ROS time). Every time must be after receipt and strictly
increasing; poses finite, plausible, roll within ``max_roll``. The reference then runs from
the current state (pose and velocity, C1) through the poses and holds the last one. A path
that fails any check is refused with a message naming the problem and the reference in use
is kept.

Navigation input (:mod:`auv_msgs_py.navigation`): the odometry's frame names, roll bound,
odometry QoS and navigation rate (the default ``odom_timeout`` is 1.7 of its periods) are
parameters; the graph's own topics keep the contract's frame ids.

Safe output: a malformed odometry message (NaN, wrong frame, roll) is rejected and the last
command stays; a sample the guidance law refuses (e.g. pitch beyond the model) gives a zero
velocity command and ``success = 0``. Odometry counts as fresh while its data is younger
than ``odom_timeout`` (ROS time minus the sample's stamp, see
:class:`auv_msgs_py.input_guards.Staleness`); when the newest fresh sample passes that age
a deadline timer publishes a zero command with ``stale = 1``, held until fresh odometry
resumes. A sample already older than ``odom_timeout`` when it is processed counts as
missing: it is not answered (throttled warning).
"""

from __future__ import annotations

from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_guidance_mpc.loop import GuidanceLoop, MODES, STATUS_FIELDS
from auv_guidance_mpc.node_config import PARAMS, PATH_STAMPS, settings_from_params
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import DEFAULT_NAMESPACE
from auv_msgs_py.diagnostics import Series, SOLVE_TIME_WARN_FRACTION, Threshold, WARN
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.input_guards import InputWatchdog, RejectionLog, StampedAnswers
from auv_msgs_py.navigation import derived_timeout, RollMonitor
from auv_msgs_py.node_main import run_node, StartupError, warm_up
from auv_msgs_py.params import declare, values
from auv_msgs_py.qos import odometry_qos, publisher, subscription

#: Topic of the paths given at run time, and its QoS (reliable: a path must not be lost).
PATH_TOPIC = 'guidance/path'
PATH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class GuidanceNode(Node):
    """Thin ROS wrapper of :class:`auv_guidance_mpc.loop.GuidanceLoop`."""

    def __init__(self) -> None:
        super().__init__('guidance', namespace=DEFAULT_NAMESPACE)
        declare(self, PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        cfg = values(self, PARAMS)
        sim_time = bool(self.get_parameter('use_sim_time').value)
        try:
            self.loop = GuidanceLoop(settings_from_params(cfg))
            self.loop.set_mode(cfg['mode'])
            odom_qos = odometry_qos(cfg['odom_qos'], sim_time)
            odom_timeout = derived_timeout(cfg['odom_timeout'], cfg['navigation_rate'])
            if cfg['path.stamps'] not in PATH_STAMPS:
                raise ValueError(f"path.stamps: expected one of {PATH_STAMPS}, got "
                                 f"{cfg['path.stamps']!r}")
        except (TypeError, ValueError) as exc:
            raise StartupError(f'guidance: {exc}') from None
        self.cfg = cfg
        warm_up(self, self.loop)                    # before the first sample can arrive
        self.roll_monitor = RollMonitor()
        self.pub_cmd = publisher(self, 'cmd_vel')
        self.pub_ref = publisher(self, 'guidance/reference')
        self.pub_status = publisher(self, 'guidance/status')
        subscription(self, 'odometry', self.on_odometry, odom_qos)
        self.create_subscription(Path, PATH_TOPIC, self.on_path, PATH_QOS)
        self.odom_watch = InputWatchdog(self, odom_timeout, 'odometry',
                                        'zero velocity command', self.publish_safe)
        self.answers = StampedAnswers(self.rejections, 'odometry', self.odom_watch)
        self.diag = NodeDiagnostics(self, 'guidance', self.diagnostics, self.rejections)
        self.diag.add_input('odometry', odom_timeout)
        self.diag_solve = Series()                  # solve time [s] of each solve
        self.diag_failures = 0                      # solves that reported no success
        self.diag_last: dict = {}                   # status of the last solve
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.get_logger().info(f"guidance ready: method={cfg['method']} "
                               f"profile={cfg['profile']} Ts={cfg['Ts']} s "
                               f"trajectory={cfg['trajectory.kind']} mode={cfg['mode']} "
                               f'odom_timeout={odom_timeout:g} s '
                               f'odometry QoS={odom_qos.reliability.name.lower()}')

    def on_set_parameters(self, params):
        from rcl_interfaces.msg import SetParametersResult

        candidate = {**self.cfg, **{p.name: p.value for p in params}}
        if candidate['mode'] not in MODES:
            return SetParametersResult(successful=False, reason=(
                f"mode: expected one of {MODES}, got {candidate['mode']!r}"))
        try:
            timeout = derived_timeout(candidate['odom_timeout'], candidate['navigation_rate'])
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        names = {p.name for p in params}
        if names & {'odom_timeout', 'navigation_rate'}:
            self.odom_watch.set_timeout(timeout)
            self.diag.health.inputs['odometry'].set_timeout(timeout)
        if candidate['mode'] != self.loop.mode:
            self.loop.set_mode(candidate['mode'])
            self.get_logger().info(f"mode {candidate['mode']}")
        self.cfg = candidate
        return SetParametersResult(successful=True)

    def on_path(self, msg: Path) -> None:
        """A new timed path: validated, then followed from the current state."""
        try:
            stamps, poses = cv.path_from_msg(msg, self.cfg['world_frame'],
                                             self.cfg['max_roll'])
            path = self.loop.set_path(stamps, poses,
                                      absolute=self.cfg['path.stamps'] == 'absolute')
        except (cv.MessageError, ValueError) as exc:
            self.rejections.reject('path (the reference in use is kept)', exc)
            return
        self.get_logger().info(f'new path: {len(poses)} poses until t = '
                               f'{path.times[-1]:.2f} s (reference time), mode '
                               f'{self.loop.mode}')

    def status_extra(self) -> dict[str, float]:
        """Node-level status fields: mode and the roll the projection dropped."""
        return {'mode': float(MODES.index(self.loop.mode)), **self.roll_monitor.fields()}

    def on_odometry(self, msg: Odometry) -> None:
        cfg = self.cfg
        try:
            nav = cv.navigation_from_msg(msg, cfg['world_frame'], cfg['body_frame'],
                                         cfg['max_roll'])
        except cv.MessageError as exc:
            self.rejections.reject('odometry', exc)
            return
        self.roll_monitor.add(nav.roll)
        ns, eta, nu = nav.ns, nav.eta, nav.nu
        self.diag.arrived('odometry', ns)
        if not self.answers.admit(ns):
            return
        if self.loop.mode == 'off':
            self.loop.observe(ns, eta, nu)
            self.answers.send((self.pub_status, cv.status_to_msg(
                {**dict.fromkeys(STATUS_FIELDS, float('nan')), 'stamp': ns * 1e-9,
                 'solved': 0.0, 'stale': 0.0, **self.status_extra()})))
            return
        try:
            out = self.loop.update(ns, eta, nu)
        except ValueError as exc:
            self.rejections.reject('sample (zero command)', exc)
            self.publish_safe(ns, success=0.0)
            return
        if out.status['solved'] == 1.0:
            self.diag_solve.add(out.status['solve_time_s'])
            self.diag_failures += out.status['success'] != 1.0
            self.diag_last = out.status
        self.answers.send(          # the command first; the rest built after it went out
            (self.pub_cmd, cv.twist_to_msg(ns, out.v_cmd)),
            (self.pub_ref, lambda: cv.odometry_to_msg(ns, out.eta_ref, out.eta_dot_ref,
                                                      child_frame_id='reference')),
            (self.pub_status, lambda: cv.status_to_msg({**out.status, **self.status_extra()})))
        self.loop.draw_next()       # the next solve's random draw, now that the answer is out

    def publish_safe(self, ns: int, success: float = 1.0) -> None:
        """Zero velocity command (the documented safe output) with a status saying why; in
        mode ``off`` only the status (another sender has the vehicle)."""
        if self.loop.mode != 'off':
            self.pub_cmd.publish(cv.twist_to_msg(ns, np.zeros(5)))
        status = dict.fromkeys(STATUS_FIELDS, float('nan'))
        status.update(stamp=ns * 1e-9, solved=0.0, success=success,
                      stale=float(self.odom_watch.stale), **self.status_extra())
        self.pub_status.publish(cv.status_to_msg(status))

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values, thresholds and problems (docs/DESIGN.md)."""
        solve, last = self.diag_solve.take(), self.diag_last
        nan = float('nan')
        budget = self.odom_watch.policy.timeout * 1e3   # the derived odometry timeout
        problems = [] if last.get('success', 1.0) == 1.0 else [
            (WARN, f"last solve unsuccessful (constraint violation "
                   f"{last.get('constraint_violation', nan):.3g})")]
        return {'values': {
            'method': self.cfg['method'], 'profile': self.cfg['profile'],
            'safe output (stale)': self.odom_watch.stale, 'solves': self.diag_solve.total,
            'failed solves': self.diag_failures,
            'solve time [ms]': solve['last'] * 1e3, 'solve time max [ms]': solve['max'] * 1e3,
            'solve time budget [ms]': budget * SOLVE_TIME_WARN_FRACTION,
            'optimality gap': last.get('gap', nan), 'cost': last.get('cost', nan),
            'iterations': last.get('iterations', nan),
            'evaluations': last.get('n_evaluations', nan),
            'constraint violation': last.get('constraint_violation', nan)},
            'thresholds': [Threshold('solve time max [ms]',
                                     warn=budget * SOLVE_TIME_WARN_FRACTION, error=budget,
                                     what='solve time over budget')],
            'problems': problems}


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_guidance_mpc guidance``."""
    return run_node(GuidanceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
