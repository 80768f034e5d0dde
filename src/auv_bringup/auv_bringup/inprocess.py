"""In-process runner: the same library objects as the node graph, wired without DDS.

Each step does exactly what the lockstep graph does, in the same order and through the same
message conversions (the odometry a controller sees went through a quaternion, as on the
bus), so a scenario gives the same numbers in both modes (tested to 1e-9):

1. the plant state at ``t_n`` goes through the numbers of an ``Odometry`` message and is read
   back as a node reads it (:func:`auv_msgs_py.conversions.odometry_roundtrip`: the same
   formulas as the message conversion, without building the message object);
2. the disturbance model is sampled at ``t_n``;
3. :class:`~auv_guidance_mpc.loop.GuidanceLoop` answers the odometry;
4. :class:`~auv_velocity_ntsmc.loop.VelocityLoop` answers (command, odometry);
5. the allocator turns the wrench into thrusts; the plant clips them to the thruster limits
   and integrates one step with the current and wrench of ``t_n`` (after the last state the
   chain still answers, as in the graph, and the plant stops).

Every message the graph would publish, ``/clock`` included, is written to a rosbag2 MCAP bag
(log time = stamp; the manifest and the latched armed flag at 0, as the lockstep recorder
logs them before the first tick), with the QoS the graph's publishers offer, in canonical
CDR (the bags are byte-reproducible) encoded from the numbers by
:mod:`auv_bringup.bag_encoders`: the bytes :func:`auv_bringup.bag_writer.cdr_bytes` gives
for the message the graph's builder makes, without building it (tested byte for byte), so
the offline analysis is the same for both modes. The bag is written by a ``BagWriter`` in a
child process (:mod:`auv_bringup.bag_process`: the same bytes, on the other core), so the
run waits for the writer only at its end. With ``trace=True`` the same messages
are kept in memory instead, as the bag reader would decode them
(:class:`auv_bringup.run_trace.RunTrace`, equal to the bag read back, tested bit for bit):
what a sweep point analyses when it keeps no bag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import pathlib
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from std_msgs.msg import Bool, String

from auv_bringup.bag_encoders import ENCODERS
from auv_bringup.bag_io import BagContents
from auv_bringup.bag_process import BagWriterProcess
from auv_bringup.run_trace import RunTrace
from auv_dynamics.disturbance import make_disturbance
from auv_dynamics.disturbance_config import PARAMS as DIST_PARAMS
from auv_dynamics.disturbance_config import spec_from_params
from auv_dynamics.params import load_vehicle_file
from auv_dynamics.plant import PitchLimitExceeded, Plant
from auv_dynamics.plant_config import PARAMS as PLANT_PARAMS
from auv_dynamics.thrust_table import load_table
from auv_dynamics.thrusters import thruster_geometry, ThrusterModel
from auv_guidance_mpc.loop import GuidanceLoop, MODES
from auv_guidance_mpc.node_config import PARAMS as GUIDANCE_PARAMS
from auv_guidance_mpc.node_config import settings_from_params as guidance_settings
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import RECORDED_TOPICS, TOPICS, WORLD_FRAME
from auv_msgs_py.install_paths import default_config_path
from auv_msgs_py.navigation import RollMonitor
from auv_msgs_py.params import ParamSpec
from auv_msgs_py.qos import qos_for
from auv_thrust_alloc.allocation import AllocationResult
from auv_thrust_alloc.node_config import allocator_from_params, status_fields
from auv_thrust_alloc.node_config import PARAMS as ALLOC_PARAMS
from auv_velocity_ntsmc.loop import VelocityLoop
from auv_velocity_ntsmc.node_config import PARAMS as VELOCITY_PARAMS
from auv_velocity_ntsmc.node_config import settings_from_params as velocity_settings

__all__ = ['InProcessRun', 'run_inprocess', 'with_defaults']

# The bag's topic names, from the contract table (a rename there fails here, at import).
(CLOCK, ODOM, CURRENT, WRENCH_DIST, CMD_VEL, REFERENCE, GUIDANCE_STATUS, WRENCH_CMD,
 VELOCITY_STATUS, SETPOINT, THRUSTER_STATUS, MANIFEST, ARMED, DIAGNOSTICS) = (
    TOPICS[n].name for n in (
        '/clock', '/auv/odometry', '/auv/disturbance/current', '/auv/disturbance/wrench',
        '/auv/cmd_vel', '/auv/guidance/reference', '/auv/guidance/status', '/auv/wrench_cmd',
        '/auv/velocity_controller/status', '/auv/thrusters/setpoint', '/auv/thrusters/status',
        '/auv/run_manifest', '/auv/armed', '/diagnostics'))


def with_defaults(specs: tuple[ParamSpec, ...], overrides: dict[str, Any]) -> dict[str, Any]:
    """Parameter values as a node would hold them: spec defaults overlaid with overrides."""
    names = {s.name for s in specs}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f'unknown parameter(s) {unknown}')
    return {**{s.name: s.default for s in specs}, **overrides}


@dataclass
class InProcessRun:
    """Outcome of an in-process run."""

    bag: pathlib.Path | None
    steps: int
    wall_s: float
    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    lost: str = ''
    trace: BagContents | None = None    # the recorded topics, with ``trace=True``


def run_inprocess(params: dict[str, dict[str, Any]], bag: str | pathlib.Path | None,
                  manifest: str | None = None,
                  progress: Callable[[float], None] | None = None,
                  trace: bool = False,
                  bag_writer: Callable[[pathlib.Path], Any] = BagWriterProcess
                  ) -> InProcessRun:
    """Run the cascade for ``params`` (per node, as :func:`scenario.node_parameters` gives).

    Parameters
    ----------
    params : dict
        ``{'plant': {...}, 'disturbance': {...}, 'guidance': {...},
        'velocity_controller': {...}, 'allocator': {...}}`` ROS parameter values.
    bag : path or None
        Bag directory to write (None: record nothing, e.g. for benchmarks).
    manifest : str, optional
        JSON text written as ``/auv/run_manifest``.
    progress : callable, optional
        Called with the fraction done (0..1) every simulated second.
    trace : bool
        Keep what the bag would hold in memory (``InProcessRun.trace``), with or without a
        bag.
    bag_writer : callable
        Makes the bag's writer from its path (``add_topic``, ``write_message``, ``write``,
        ``close`` as :class:`~auv_bringup.bag_writer.BagWriter`); the bench passes one that
        discards the bytes, to time the runner's own share of the recording.
    """
    plant_cfg = with_defaults(PLANT_PARAMS, params['plant'])
    vehicle_file = plant_cfg['vehicle_file'] or default_config_path('auv_dynamics',
                                                                    'vehicle.yaml')
    truth, thrusters = load_vehicle_file(vehicle_file)
    plant = Plant(truth, dt=plant_cfg['dt'], substeps=plant_cfg['substeps'],
                  eta0=plant_cfg['initial_pose'], nu0=plant_cfg['initial_velocity'])
    table = load_table(plant_cfg['thruster_table']) if plant_cfg['thruster_table'] else None
    thruster_model = ThrusterModel(thruster_geometry(thrusters), table)
    disturbance = make_disturbance(spec_from_params(with_defaults(DIST_PARAMS,
                                                                  params['disturbance'])))
    guidance = GuidanceLoop(guidance_settings(with_defaults(GUIDANCE_PARAMS,
                                                            params['guidance'])))
    vel_cfg = with_defaults(VELOCITY_PARAMS, params['velocity_controller'])
    velocity = VelocityLoop(velocity_settings(vel_cfg, vel_cfg['vehicle_file'] or vehicle_file))
    alloc_cfg = with_defaults(ALLOC_PARAMS, params.get('allocator', {}))
    allocator = allocator_from_params(alloc_cfg, thrusters)
    armed = bool(alloc_cfg['auto_arm'])

    dt_ns = int(round(plant_cfg['dt'] * 1e9))
    steps = int(round(plant_cfg['duration'] / plant_cfg['dt']))
    writer = None if bag is None else bag_writer(pathlib.Path(bag))
    memory = RunTrace() if trace else None
    if writer is not None:
        for name in RECORDED_TOPICS:
            if name != DIAGNOSTICS:     # no nodes: no node health
                writer.add_topic(name, TOPICS[name].type, [qos_for(name)])
        if manifest is not None:
            writer.write_message(MANIFEST, 0, String(data=manifest))
        writer.write_message(ARMED, 0, Bool(data=armed))
    if memory is not None:
        if manifest is not None:
            memory.add_text(MANIFEST, 0, manifest)
        memory.add_text(ARMED, 0)

    def record(topic: str, ns: int, make: Callable[..., Any], *args: Any) -> None:
        """Write the CDR of ``make(*args)`` to the bag (encoded from the numbers,
        :mod:`auv_bringup.bag_encoders`) and its numbers to the trace; nothing is built when
        not recording."""
        if writer is not None:
            writer.write(topic, ns, ENCODERS[make](*args))
        if memory is not None:
            memory.add(topic, ns, make, *args)

    # node-level status fields the guidance and velocity nodes add (mode, the roll their
    # projection dropped: none here, the plant has no roll), so both modes' bags agree
    roll = RollMonitor().fields()

    def guidance_status(status: dict) -> dict:
        return {**status, 'mode': float(MODES.index(guidance.mode)), **roll}

    def velocity_status(status: dict) -> dict:
        return {**status, **roll}

    def thruster_status(ns: int, thrust: NDArray[np.float64],
                        result: AllocationResult | None) -> dict:
        return status_fields(ns, thrust, result, allocator, armed, False)

    recording = writer is not None or memory is not None

    t_log, eta_log, nu_log = [], [], []
    lost = ''
    wall0 = time.perf_counter()
    try:
        for n in range(steps + 1):
            ns = n * dt_ns
            if n == 0:
                state = plant.state     # later steps: the state plant.step returned
            record(CLOCK, ns, cv.clock_msg, ns)
            record(ODOM, ns, cv.odometry_to_msg, ns, state.eta, state.nu)
            nav = cv.odometry_roundtrip(ns, state.eta, state.nu)   # what the nodes read
            eta, nu = nav.eta, nav.nu
            t_log.append(ns * 1e-9)
            eta_log.append(eta)
            nu_log.append(nu)
            sample = disturbance.sample(ns * 1e-9)
            if n == 0:           # relative velocity from the current of t = 0 (as the plant
                plant.reset(current0=sample.current_ned)  # node does): nu(0) over ground
            record(CURRENT, ns, cv.current_to_msg, ns, sample.current_ned)
            record(WRENCH_DIST, ns, cv.wrench_to_msg, ns, sample.wrench)
            out = guidance.update(ns, eta, nu)
            record(CMD_VEL, ns, cv.twist_to_msg, ns, out.v_cmd)
            record(REFERENCE, ns, cv.odometry_to_msg, ns, out.eta_ref,
                   out.eta_dot_ref, WORLD_FRAME, 'reference')
            if recording:
                record(GUIDANCE_STATUS, ns, cv.status_to_msg, guidance_status(out.status))
            guidance.draw_next()        # as the node: the next solve's draw, between solves
            tau, vstatus = velocity.update(ns, eta, nu, out.v_cmd)
            record(WRENCH_CMD, ns, cv.wrench_to_msg, ns, tau)
            if recording:
                record(VELOCITY_STATUS, ns, cv.status_to_msg, velocity_status(vstatus))
            result = allocator.allocate(tau)
            thrust = result.thrust if armed else np.zeros(5)
            record(SETPOINT, ns, cv.thrust_to_msg, ns, thrust)
            if recording:
                record(THRUSTER_STATUS, ns, cv.status_to_msg,
                       thruster_status(ns, thrust, result))
            if n == steps:       # the graph answers the last state too; the plant stops
                break
            try:
                state = plant.step(thruster_model.apply(thrust)[1], sample.current_ned,
                                   sample.wrench)
            except (PitchLimitExceeded, FloatingPointError) as exc:
                lost = f'simulation lost: {exc}'       # as the plant node ends its run
                break
            if progress is not None and n % 100 == 0:
                progress(n / steps)
    finally:
        if writer is not None:
            writer.close()
    if progress is not None:
        progress(1.0)
    return InProcessRun(None if bag is None else pathlib.Path(bag), steps,
                        time.perf_counter() - wall0, np.array(t_log), np.array(eta_log),
                        np.array(nu_log), lost,
                        None if memory is None else memory.contents())
