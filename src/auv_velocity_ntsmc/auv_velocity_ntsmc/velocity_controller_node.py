"""``velocity_controller`` node: desired body velocity -> body wrench.

Subscribes
    ``/auv/cmd_vel`` (``TwistStamped``, ``base_link_frd``) and ``/auv/odometry``.
Publishes, for every (command, odometry) pair with the same stamp (``command_mode: stamp``)
or for every odometry sample with the newest fresh command (``command_mode: latest``)
    ``/auv/wrench_cmd`` (``WrenchStamped``, ``base_link_frd`` [N, N m]) and
    ``/auv/velocity_controller/status`` (labelled ``Float64MultiArray``: stamp, velocity
    error, sliding variable, error integral, RBF disturbance estimate [N, N m], weight norm,
    saturation flags, filtered reference, water-current estimate [m/s, NED; NaN without the
    current observer], stale, roll of the sample and largest |roll| seen).

Command modes. ``stamp``: the guidance answers every odometry sample with a command of the
same stamp, so pairing by stamp makes the loop deterministic (lockstep) and adds no delay.
``latest``: any sender (the guidance, a teleop, another planner, ``ros2 topic pub``) commands
the vehicle; each odometry sample is answered with the newest command while it is younger
than ``input_timeout`` (by its stamp; a zero stamp is judged by arrival), else with a zero
wrench (``stale = 1``), which the command's deadline timer also publishes the moment it
passes. In both modes every output carries the stamp of an odometry sample (a deadline's
safe output that of the newest sample answered; none before the first), so the stamps never
go backwards. After a zero wrench the law
restarts (:meth:`~auv_velocity_ntsmc.loop.VelocityLoop.resume`): the first step is not taken
over the whole gap. With the guidance as the sender
the command used is the one answering the previous sample (one navigation period older
than in ``stamp`` mode; the MPC's command is held for ``Ts`` anyway). ``auto`` (the default)
is ``stamp`` with ``use_sim_time``, ``latest`` without; the project's launcher sets ``stamp``
in lockstep and in real time (the graph's own guidance answers every sample).

Held commands (``command_hold`` > 0, ``stamp`` mode). The MPC guidance solves every ``Ts``
and publishes the same command for every sample in between; with ``command_hold = Ts`` a
command that paired with its sample at ``t_c`` serves every later sample before
``t_c + command_hold`` at once, so on those steps the chain does not wait for the guidance
(one hop less per lockstep step). The guidance's messages for those samples still arrive:
one equal to the command held changes nothing, one that differs (an operator's mode change
between solves) is held from the next sample on. A sample at ``t_c + command_hold`` or later
waits for its own command, the next solve's. The lockstep launcher sets it when the
guidance's command is a pure hold (MPC without feed-forward or envelope); the results are
those of waiting (tested against the in-process runner). Not in real time: the velocity
controller would notice a dead guidance only after the hold.

Navigation input (:mod:`auv_msgs_py.navigation`): the odometry's frame names, the roll bound,
the odometry QoS and the navigation rate are parameters (the graph's own topics keep the
contract's frame ids). A rolled sample is projected onto the 5-DOF model in the level frame
and the wrench is rotated back into the body frame before it is published
(:func:`auv_msgs_py.geometry.body_wrench`).

Gains (``ntsmc.*``, ``smc.*``, ``pd.*``, ``rbf.gamma_w.*``, ``rbf.lambda_sigma``) can be set
while running: a candidate set is validated first (nothing changes if it is refused) and
swapped in at the next sample, keeping the controller's state.

Safe output: a malformed message is rejected and the last valid one stays in use; a sample
the law refuses gives a zero wrench. A (command, odometry) pair counts as fresh while its
data is younger than ``input_timeout`` (ROS time minus the pair's stamp, the odometry sample
time; see :class:`auv_msgs_py.input_guards.Staleness`); when the newest fresh pair passes
that age a deadline timer publishes a zero wrench with ``stale = 1``, held until fresh input
resumes. So after the guidance dies the commands still queued here cannot keep the wrench
alive: they are judged by their stamps. A pair already older than ``input_timeout`` when it
is complete counts as missing: it is not answered (throttled warning). In ``latest`` mode the
odometry has its own ``odom_timeout`` (same rule). Timeouts left at 0 are 1.7 periods of
``navigation_rate``.
"""

from __future__ import annotations

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import DEFAULT_NAMESPACE
from auv_msgs_py.diagnostics import Series
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.geometry import body_wrench
from auv_msgs_py.input_guards import InputWatchdog, RejectionLog, StampedAnswers
from auv_msgs_py.install_paths import default_config_path
from auv_msgs_py.navigation import derived_timeout, RollMonitor
from auv_msgs_py.node_main import run_node, StartupError, warm_up
from auv_msgs_py.params import declare, values
from auv_msgs_py.qos import odometry_qos, publisher, subscription
from auv_velocity_ntsmc.loop import NO_CURRENT, VelocityLoop
from auv_velocity_ntsmc.node_config import command_mode, PARAMS, settings_from_params, TUNABLE

_KEEP = 20   # unmatched samples kept while waiting for their partner


class VelocityControllerNode(Node):
    """Thin ROS wrapper of :class:`auv_velocity_ntsmc.loop.VelocityLoop`."""

    def __init__(self) -> None:
        super().__init__('velocity_controller', namespace=DEFAULT_NAMESPACE)
        declare(self, PARAMS)
        self.rejections = RejectionLog(self.get_logger())
        cfg = values(self, PARAMS)
        self.vehicle_file = cfg['vehicle_file'] or default_config_path('auv_dynamics',
                                                                       'vehicle.yaml')
        sim_time = bool(self.get_parameter('use_sim_time').value)
        try:
            self.loop = VelocityLoop(settings_from_params(cfg, self.vehicle_file))
            self.mode = command_mode(cfg, sim_time)
            odom_qos = odometry_qos(cfg['odom_qos'], sim_time)
            input_timeout = derived_timeout(cfg['input_timeout'], cfg['navigation_rate'])
            odom_timeout = derived_timeout(cfg['odom_timeout'], cfg['navigation_rate'])
        except (TypeError, ValueError) as exc:
            raise StartupError(f'velocity_controller: {exc}') from None
        self.cfg = cfg
        warm_up(self, self.loop)                    # before the first sample can arrive
        self.odom: dict[int, tuple] = {}
        self.cmd: dict[int, np.ndarray] = {}
        self.roll: dict[int, float] = {}         # stamp -> roll of the odometry sample
        self.latest: np.ndarray | None = None    # latest mode: the command in hand
        self.hold_ns = int(round(cfg['command_hold'] * 1e9)) if self.mode == 'stamp' else 0
        self.held: tuple[int, np.ndarray] | None = None   # (stamp, command) serving samples
        self.resume = False                      # latest mode: restart the law (a gap)
        self.roll_monitor = RollMonitor()
        self.pending = None                      # validated settings to swap in
        self.pub_wrench = publisher(self, 'wrench_cmd')
        self.pub_status = publisher(self, 'velocity_controller/status')
        subscription(self, 'odometry', self.on_odometry, odom_qos)
        subscription(self, 'cmd_vel', self.on_command)
        if self.mode == 'stamp':
            self.input_watch = InputWatchdog(self, input_timeout, 'command/odometry',
                                             'zero wrench', self.on_input_stale)
            self.answers = StampedAnswers(self.rejections, 'sample', self.input_watch)
            self.odom_watch = None
        else:
            self.input_watch = InputWatchdog(self, input_timeout, 'command', 'zero wrench',
                                             self.on_command_stale)
            self.odom_watch = InputWatchdog(self, odom_timeout, 'odometry', 'zero wrench',
                                            self.on_input_stale)
            self.answers = StampedAnswers(self.rejections, 'odometry', self.odom_watch)
        self.diag = NodeDiagnostics(self, 'velocity control', self.diagnostics, self.rejections)
        self.diag.add_input('command', input_timeout)
        self.diag.add_input('odometry', input_timeout if self.odom_watch is None else odom_timeout)
        self.diag_weight_norm = Series()            # RBF weight norm of each answered pair
        self.diag_saturated = Series()              # 1 per answer with a saturated DOF
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.get_logger().info(
            f"velocity controller ready: law={cfg['law']} rbf={cfg['rbf.enabled']} "
            f"command_mode={self.mode} input_timeout={input_timeout:g} s "
            f"odometry QoS={odom_qos.reliability.name.lower()} vehicle={self.vehicle_file}")

    # -- parameters -----------------------------------------------------------------------------
    def on_set_parameters(self, params) -> SetParametersResult:
        """Validate a candidate gain set without side effects; swap it in on success."""
        candidate = dict(self.cfg)
        for p in params:
            candidate[p.name] = p.value
        names = {p.name for p in params}
        try:
            input_timeout = derived_timeout(candidate['input_timeout'],
                                            candidate['navigation_rate'])
            odom_timeout = derived_timeout(candidate['odom_timeout'],
                                           candidate['navigation_rate'])
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        gains_changed = any(p.name in TUNABLE for p in params)
        if gains_changed:
            try:
                settings = settings_from_params(candidate, self.vehicle_file)
                VelocityLoop(settings)           # builds every config: full validation
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.pending = settings
        if names & {'input_timeout', 'navigation_rate'}:
            self.input_watch.set_timeout(input_timeout)
            self.diag.health.inputs['command'].set_timeout(input_timeout)
            if self.odom_watch is None:
                self.diag.health.inputs['odometry'].set_timeout(input_timeout)
        if self.odom_watch is not None and names & {'odom_timeout', 'navigation_rate'}:
            self.odom_watch.set_timeout(odom_timeout)
            self.diag.health.inputs['odometry'].set_timeout(odom_timeout)
        self.cfg = candidate
        return SetParametersResult(successful=True)

    # -- inputs ---------------------------------------------------------------------------------
    def on_odometry(self, msg: Odometry) -> None:
        cfg = self.cfg
        try:
            nav = cv.navigation_from_msg(msg, cfg['world_frame'], cfg['body_frame'],
                                         cfg['max_roll'])
        except cv.MessageError as exc:
            self.rejections.reject('odometry', exc)
            return
        self.diag.arrived('odometry', nav.ns)
        self.roll_monitor.add(nav.roll)
        if self.mode == 'latest':
            self.answer_latest(nav)
            return
        self.odom[nav.ns] = (nav.eta, nav.nu)
        self.roll[nav.ns] = nav.roll
        self.try_compute(nav.ns)

    def on_command(self, msg: TwistStamped) -> None:
        try:
            ns, v_cmd = cv.twist_from_msg(msg)
        except cv.MessageError as exc:
            self.rejections.reject('command', exc)
            return
        self.diag.arrived('command', ns if ns > 0 else None)
        if self.mode == 'latest':
            # Judged by its stamp (ROS time); an unset (zero) stamp by its arrival.
            if self.input_watch.fresh(ns if ns > 0 else None):
                self.latest = v_cmd
            return
        held, last = self.held, self.answers.last_ns
        if held is not None and last is not None and held[0] < ns <= last \
                and not np.array_equal(v_cmd, held[1]):
            self.held = (ns, v_cmd)  # answered with the held command already: from the next on
        self.cmd[ns] = v_cmd
        self.try_compute(ns)

    def answer_latest(self, nav) -> None:
        """Latest mode: answer the odometry sample with the command in hand, or zero."""
        if not self.answers.admit(nav.ns):
            return
        if self.latest is None or not self.input_watch.poll():
            self.publish_safe(nav.ns)               # no fresh command: zero wrench
            return
        if self.resume:                             # after a gap: not one step over it
            self.loop.resume(nav.nu)
            self.resume = False
        self.compute(nav.ns, nav.eta, nav.nu, self.latest, nav.roll)

    def on_command_stale(self, now_ns: int) -> None:
        """The command's deadline passed: zero wrench for the newest odometry sample."""
        self.latest = None
        self.on_input_stale(now_ns)

    def on_input_stale(self, now_ns: int) -> None:
        """A deadline passed (the pair's in ``stamp`` mode; the command's or the odometry's
        in ``latest`` mode): the safe output, stamped with the newest sample answered. Every
        output carries the stamp of an odometry sample, so the stamps never go backwards,
        even when a sample delayed past the deadline's time but still fresh is answered
        after it (a wrench stamped ``now_ns`` would make that answer go backwards at the
        allocator: seen on a loaded machine). Before the first answer there is nothing to
        answer and no output (the allocator's own wrench deadline holds zero thrust)."""
        del now_ns                                  # the deadline's time: not a sample's
        if self.answers.last_ns is not None:
            self.publish_safe(self.answers.last_ns)

    def try_compute(self, ns: int) -> None:
        held = self.held
        in_hold = (held is not None and ns in self.odom and held[0] < ns < held[0] + self.hold_ns)
        if ns not in self.odom or (ns not in self.cmd and not in_hold):
            for store in (self.odom, self.cmd, self.roll):
                while len(store) > _KEEP:
                    store.pop(min(store))
            return
        (eta, nu), roll = self.odom.pop(ns), self.roll.pop(ns)
        if ns in self.cmd:
            v_cmd = self.cmd.pop(ns)
            if self.hold_ns and not (in_hold and np.array_equal(v_cmd, held[1])):
                self.held = (ns, v_cmd)          # a new command (a solve): held from here
        else:
            v_cmd = held[1]                      # in_hold: held is set
        for store in (self.odom, self.cmd, self.roll):
            for old in [k for k in store if k < ns]:
                store.pop(old)
        if not self.answers.admit(ns):
            return
        self.compute(ns, eta, nu, v_cmd, roll)

    def compute(self, ns: int, eta, nu, v_cmd, roll: float) -> None:
        """Wrench for the sample at ``ns``; rotated into the body frame of the rolled vehicle."""
        if self.pending is not None:
            self.loop.retune(self.pending)
            self.pending = None
            self.get_logger().info('new gains in use')
        try:
            tau, status = self.loop.update(ns, eta, nu, v_cmd)
        except ValueError as exc:
            self.rejections.reject('sample (zero wrench)', exc)
            self.publish_safe(ns)
            return
        self.diag_weight_norm.add(status['rbf_weight_norm'])
        self.diag_saturated.add(float(np.any(status['saturated'])))
        tau_body = body_wrench(roll, tau)
        self.answers.send((self.pub_wrench, cv.wrench_to_msg(ns, tau_body)),  # wrench first
                          (self.pub_status, lambda: cv.status_to_msg(
                              {**status, **self.roll_monitor.fields()})))

    @property
    def stale(self) -> bool:
        """No fresh input: the command (pair) or, in latest mode, the odometry."""
        if self.mode == 'latest':
            return self.input_watch.stale or self.latest is None or self.odom_watch.stale
        return self.input_watch.stale

    def publish_safe(self, ns: int) -> None:
        """Zero wrench (the documented safe output) and a status saying why."""
        self.resume = self.mode == 'latest'
        self.pub_wrench.publish(cv.wrench_to_msg(ns, np.zeros(5)))
        nan5 = np.full(5, np.nan)
        self.pub_status.publish(cv.status_to_msg({
            'stamp': ns * 1e-9, 'error': nan5, 's': nan5, 'eps': nan5,
            'disturbance_estimate': nan5, 'rbf_weight_norm': float('nan'),
            'saturated': np.zeros(5), 'v_ref': nan5,
            'current_estimate': NO_CURRENT, 'stale': float(self.stale),
            **self.roll_monitor.fields()}))

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values (docs/DESIGN.md); levels from the inputs alone."""
        norm, saturated = self.diag_weight_norm.take(), self.diag_saturated.take()
        return {'values': {
            'law': self.cfg['law'], 'rbf enabled': bool(self.cfg['rbf.enabled']),
            'safe output (stale)': self.stale,
            'answers': self.diag_saturated.total, 'RBF weight norm': norm['last'],
            'RBF weight norm max': norm['max'], 'saturated share': saturated['mean']}}


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_velocity_ntsmc velocity_controller``."""
    return run_node(VelocityControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
