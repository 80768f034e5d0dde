"""Start the whole cascade as separate node processes, run it, stop it cleanly.

Every node is started from the executable ``ros2 run`` would start
(``<prefix>/lib/<package>/<executable>``, found through the ament index) with a parameter
file written for the run. Order: recorder, disturbance, allocator, velocity controller,
guidance, then the plant, which in lockstep mode waits until the recorder is ready and the
two controllers subscribe before it publishes ``t = 0``. The allocator, a managed node
(:data:`MANAGED_NODES`), is configured and activated through its lifecycle services before
the next node starts. The run ends when the plant exits
(after ``duration``); the others then get SIGINT (the recorder last, so it closes the bag
with everything), a bounded wait, and SIGKILL only if they hang.

Ctrl-C (SIGINT, or SIGTERM) on the launcher stops the graph the same way: every node but
the recorder together (SIGINT), then the recorder; the result says
``interrupted`` and the bag holds the part that ran. A second Ctrl-C while stopping kills
what is left at once. Each node runs in its own session (a terminal's Ctrl-C reaches only the
launcher, which stops the nodes in order) and with ``AUV_PARENT_PID`` set to the launcher's
pid: it gets SIGTERM from the kernel when the launcher dies, even by SIGKILL
(:mod:`auv_msgs_py.node_main`), shuts down cleanly (the allocator publishing zero thrust)
and exits.

Every process runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the caller set
another value: DDS traffic stays on this machine.

Namespace: every node runs in ``namespace`` (``-r __ns:=<namespace>``, default ``/auv``: the
recorded names ``/auv/...``); its topics are relative, so a second vehicle under ``/auv2``
does not see the first. ``/clock`` is shared by a domain; a second lockstep vehicle in the
same domain runs on a clock of its own (``clock_topic``, e.g. ``/auv2/clock``: ``/clock`` is
remapped for every node of the vehicle, so its sim time is its own plant's).

:func:`graph_plan` is the one description of the graph (nodes, packages, executables,
parameters, namespace, remappings, scheduling): :func:`launch_graph` starts it as processes,
``launch/cascade.launch.py`` turns the same plan into ``launch_ros`` actions.

In real-time mode the nodes of the control path (:data:`REALTIME_NODES`) run at
``SCHED_FIFO`` priority where the system permits it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
import os
import pathlib
import re
import signal
import subprocess
import sys
import time
from typing import Any

import yaml

__all__ = ['NODES', 'NodeLaunch', 'NodeProcess', 'GraphResult', 'scheduling_env', 'graph_plan',
           'launch_graph', 'stop_nodes', 'INTERRUPTED_STATUS', 'main']

#: Exit status of ``launch_graph`` and ``make run`` stopped by Ctrl-C (128 + SIGINT).
INTERRUPTED_STATUS = 130

#: (node name, package, executable) in start order; the plant last.
NODES = (
    ('recorder', 'auv_bringup', 'recorder'),
    ('disturbance', 'auv_dynamics', 'disturbance'),
    ('allocator', 'auv_thrust_alloc', 'allocator'),
    ('velocity_controller', 'auv_velocity_ntsmc', 'velocity_controller'),
    ('guidance', 'auv_guidance_mpc', 'guidance'),
    ('plant', 'auv_dynamics', 'plant'),
)


#: Input timeout of the guidance, velocity controller and allocator in real-time mode [s].
#: Judged on the age of the data (now - odometry stamp) with an exact-deadline timer, so a
#: dead input gives zero thrust within the timeout + the allocator's wake-up (0.2-0.5 ms)
#: of the last sample's stamp: 17 ms keeps that under two periods of the 100 Hz loop
#: (20 ms), and leaves 7 ms beyond the 10 ms sample period for the latency from the plant
#: to the allocator (p99 2.5-3.7 ms measured with :data:`REALTIME_NODES` at real-time
#: priority, idle or under load). docs/DESIGN.md has the measured trade-off.
REALTIME_TIMEOUT = 0.017

#: Input timeout of the guidance and velocity controller in lockstep [s of /clock time].
LOCKSTEP_TIMEOUT = 0.5

#: Nodes on the control path, run at ``SCHED_FIFO`` :data:`REALTIME_PRIORITY` in real-time
#: mode (``AUV_REALTIME_PRIORITY``, see :mod:`auv_msgs_py.node_main`); the recorder and
#: the disturbance stay at normal priority. Without it the graph's own load (55-60 % of the
#: two cores here) put p99 8.3 ms, p99.9 17 ms of latency on the chain at the allocator.
REALTIME_NODES = ('plant', 'guidance', 'velocity_controller', 'allocator')
REALTIME_PRIORITY = 50

#: Managed (lifecycle) nodes: started with ``autostart: false``, then configured and
#: activated by the launcher through ``<node>/change_state`` before the next node starts.
MANAGED_NODES = ('allocator',)


def executable_path(package: str, executable: str) -> pathlib.Path:
    """``<prefix>/lib/<package>/<executable>``: the file ``ros2 run`` starts."""
    from ament_index_python.packages import get_package_prefix

    path = pathlib.Path(get_package_prefix(package)) / 'lib' / package / executable
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not an executable: run `make setup`')
    return path


@dataclass
class NodeProcess:
    """A started node."""

    name: str
    proc: subprocess.Popen
    log: pathlib.Path

    def stop(self, timeout: float, signalled: bool = False) -> int:
        """SIGINT (unless ``signalled`` already), bounded wait, SIGKILL; returns the exit
        code."""
        if self.proc.poll() is None:
            if not signalled:
                self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
        return self.proc.returncode


@dataclass
class GraphResult:
    """Exit codes and timing of a graph run."""

    ok: bool
    wall_s: float
    exit_codes: dict[str, int]
    logs: dict[str, str] = field(default_factory=dict)
    message: str = ''
    interrupted: bool = False


_PROGRESS = re.compile(rb'progress: t = ([0-9.]+) s of ([0-9.e+]+) s')


def _plant_progress(log: pathlib.Path) -> float | None:
    """Fraction of the run done, from the last progress line of the plant's log."""
    try:
        with open(log, 'rb') as f:
            f.seek(max(0, log.stat().st_size - 4096))
            hits = _PROGRESS.findall(f.read())
    except OSError:
        return None
    if not hits:
        return None
    t, total = map(float, hits[-1])
    return t / total if total > 0 else None


def _env(domain_id: int | None) -> dict[str, str]:
    from auv_msgs_py.node_main import PARENT_PID_ENV

    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    env[PARENT_PID_ENV] = str(os.getpid())      # the nodes end when the launcher dies
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


def scheduling_env(name: str, mode: str) -> dict[str, str]:
    """Environment that sets the scheduling of node ``name`` in ``mode`` (empty: normal)."""
    from auv_msgs_py.node_main import REALTIME_PRIORITY_ENV

    if mode == 'realtime' and name in REALTIME_NODES:
        return {REALTIME_PRIORITY_ENV: str(REALTIME_PRIORITY)}
    return {}


def _bring_up(name: str, proc: subprocess.Popen, env: dict[str, str]) -> str:
    """Configure and activate the managed node ``name`` (fully qualified, e.g.
    ``/auv/allocator``); '' or what went wrong."""
    from auv_thrust_alloc.lifecycle_client import change_states

    domain = env.get('ROS_DOMAIN_ID')
    error = change_states(name, ('configure', 'activate'),
                          None if domain in (None, '') else int(domain), timeout=120.0,
                          alive=lambda: proc.poll() is None)
    return f'lifecycle bring-up: {error}' if error else ''


@dataclass(frozen=True)
class NodeLaunch:
    """One node of the graph as the launcher and ``cascade.launch.py`` start it.

    Attributes
    ----------
    name, package, executable : str
        Node name and the executable ``ros2 run <package> <executable>`` starts.
    namespace : str
        Absolute namespace of the node (``-r __ns:=``).
    parameters : dict
        Its ROS parameters (scenario values and the launcher's wiring).
    remappings : tuple of (str, str)
        ``from -> to`` remapping rules (a per-vehicle clock).
    env : dict
        Environment added for the process (scheduling).
    ends_run : bool
        The run ends when this node exits (the plant, after ``duration``).
    managed : bool
        A lifecycle node started with ``autostart: false``: whoever starts it drives
        ``configure`` and ``activate`` (:data:`MANAGED_NODES`).
    """

    name: str
    package: str
    executable: str
    namespace: str
    parameters: dict[str, Any]
    remappings: tuple[tuple[str, str], ...] = ()
    env: dict[str, str] = field(default_factory=dict)
    ends_run: bool = False
    managed: bool = False

    @property
    def fully_qualified_name(self) -> str:
        """``<namespace>/<name>``, the prefix of the node's services."""
        return f"{self.namespace.rstrip('/')}/{self.name}"

    def ros_args(self, param_file: str | pathlib.Path) -> list[str]:
        """``--ros-args`` of the process: parameter file, namespace, remappings."""
        args = ['--ros-args', '--params-file', str(param_file), '-r', f'__ns:={self.namespace}']
        for old, new in self.remappings:
            args += ['-r', f'{old}:={new}']
        return args


def graph_plan(params: dict[str, dict[str, Any]], bag: str | pathlib.Path | None = None,
               manifest: str | pathlib.Path | None = None, mode: str = 'lockstep',
               namespace: str | None = None, clock_topic: str = '/clock') -> list[NodeLaunch]:
    """The nodes of a run, in start order (the plant last), fully wired.

    Parameters
    ----------
    params : dict
        Per-node parameter values (``scenario.node_parameters``; ``{}``: node defaults).
    bag, manifest : path, optional
        Recorder output and run manifest (no bag: no recorder).
    mode : str
        ``'lockstep'`` (``'sim'`` is the same) or ``'realtime'``.
    namespace : str, optional
        Namespace of every node (default :data:`auv_msgs_py.contract.DEFAULT_NAMESPACE`).
    clock_topic : str
        Topic of the vehicle's clock: ``/clock``, or one of its own (``/auv2/clock``) so that
        two lockstep vehicles can share a domain.
    """
    from auv_msgs_py.contract import check_namespace, DEFAULT_NAMESPACE

    mode = 'lockstep' if mode == 'sim' else mode
    if mode not in ('lockstep', 'realtime'):
        raise ValueError(f"mode: expected 'lockstep' (or 'sim') or 'realtime', got {mode!r}")
    namespace = check_namespace(DEFAULT_NAMESPACE if namespace is None else namespace)
    try:
        check_namespace(clock_topic)
    except ValueError:
        raise ValueError(f'clock_topic {clock_topic!r}: expected an absolute topic name such '
                         'as /clock or /auv2/clock') from None
    remap = () if clock_topic == '/clock' else (('/clock', clock_topic),)
    full = graph_parameters(params, None if bag is None else pathlib.Path(bag),
                            None if manifest is None else pathlib.Path(manifest), mode)
    for name in MANAGED_NODES:
        if name in full:
            full[name]['autostart'] = False     # the launcher drives their lifecycle
    return [NodeLaunch(name, package, exe, namespace, full[name], remap,
                       scheduling_env(name, mode), ends_run=name == 'plant',
                       managed=name in MANAGED_NODES)
            for name, package, exe in NODES if name in full]


def write_param_files(params: dict[str, dict[str, Any]], directory: pathlib.Path
                      ) -> dict[str, pathlib.Path]:
    """One ROS parameter file per node (``/**/<node>: ros__parameters: ...``: it applies to the
    node in any namespace)."""
    directory.mkdir(parents=True, exist_ok=True)
    out = {}
    for node, values in params.items():
        path = directory / f'{node}.yaml'
        path.write_text(yaml.safe_dump({f'/**/{node}': {'ros__parameters': values}},
                                       sort_keys=True))
        out[node] = path
    return out


def guidance_command_hold(values: dict[str, Any]) -> float:
    """The guidance's :meth:`~auv_guidance_mpc.loop.GuidanceSettings.command_hold` [s] for
    its node parameter values (the node's defaults under them; keys that are not guidance
    parameters, such as ``use_sim_time``, left out)."""
    from auv_guidance_mpc.node_config import PARAMS, settings_from_params

    names = {spec.name for spec in PARAMS}
    cfg = {**{spec.name: spec.default for spec in PARAMS},
           **{k: v for k, v in values.items() if k in names}}
    return settings_from_params(cfg).command_hold()


def graph_parameters(params: dict[str, dict[str, Any]], bag: pathlib.Path | None,
                     manifest: pathlib.Path | None, mode: str) -> dict[str, dict[str, Any]]:
    """Add what the launcher owns to the per-node parameters: sim time and lockstep wiring."""
    sim = mode == 'lockstep'
    out = {name: dict(values) for name, values in params.items()}
    for name in ('disturbance', 'allocator', 'velocity_controller', 'guidance'):
        out.setdefault(name, {})['use_sim_time'] = sim
    out['disturbance']['mode'] = 'lockstep' if sim else 'realtime'
    if sim:
        # Lockstep: pair by stamp, reliable odometry, the timeouts of the paper runs (on
        # /clock time), whatever the nodes' own defaults are.
        out['guidance'].setdefault('odom_timeout', LOCKSTEP_TIMEOUT)
        out['guidance'].setdefault('odom_qos', 'reliable')
        out['velocity_controller'].setdefault('input_timeout', LOCKSTEP_TIMEOUT)
        out['velocity_controller'].setdefault('odom_qos', 'reliable')
        out['velocity_controller'].setdefault('command_mode', 'stamp')
        # A command held between MPC solves serves those samples at once: one hop less on
        # the steps between solves, the same numbers (docs/DESIGN.md, lockstep).
        hold = guidance_command_hold(out['guidance'])
        if hold > 0.0:
            out['velocity_controller'].setdefault('command_hold', hold)
    else:
        # Real time: a dead input gives the safe output within two 10 ms control periods.
        # The graph's own guidance answers every odometry sample, so the velocity controller
        # pairs by stamp here too: in 'latest' mode it would use the answer to the previous
        # sample, one period old, which flaps against the 1.7-period timeout. 'latest' (the
        # node's default without sim time) is for other senders: teleop, planners.
        rate = 1.0 / float(out.get('plant', {}).get('dt', 0.01))
        timeout = REALTIME_TIMEOUT * 100.0 / rate       # 1.7 navigation periods
        for name in ('guidance', 'velocity_controller'):
            out[name].setdefault('navigation_rate', rate)
        out['guidance'].setdefault('odom_timeout', timeout)
        out['velocity_controller'].setdefault('input_timeout', timeout)
        out['velocity_controller'].setdefault('odom_timeout', timeout)
        out['velocity_controller'].setdefault('command_mode', 'stamp')
        out['allocator'].setdefault('wrench_timeout', timeout)
    plant = out.setdefault('plant', {})
    plant['mode'] = mode
    plant['lockstep.wait_subscribers'] = 2 + (bag is not None)
    plant['lockstep.wait_for_recorder'] = bag is not None
    plant['lockstep.expect_disturbance'] = True
    if bag is not None:
        out['recorder'] = {'output': str(bag), 'use_sim_time': sim,
                           'manifest_file': '' if manifest is None else str(manifest)}
    return out


def launch_graph(params: dict[str, dict[str, Any]], run_dir: str | pathlib.Path,
                 bag: str | pathlib.Path | None = None, manifest: str | pathlib.Path | None = None,
                 mode: str = 'lockstep', domain_id: int | None = None,
                 timeout: float = 3600.0,
                 progress: Callable[[float], object] | None = None, namespace: str | None = None,
                 clock_topic: str = '/clock') -> GraphResult:
    """Run the graph until the plant finishes.

    Parameters
    ----------
    params : dict
        Per-node parameter values (``scenario.node_parameters``).
    run_dir : path
        Where the parameter files and the node logs go.
    bag : path, optional
        Bag directory for the recorder (None: no recorder).
    mode : str
        ``'lockstep'`` (plant owns /clock, deterministic) or ``'realtime'`` (wall clock).
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` for every process (default: the caller's).
    timeout : float
        Wall-clock limit of the run [s]; the graph is stopped when it is exceeded.
    progress : callable, optional
        Called about every second with the fraction of simulated time done (0..1), read
        from the plant's progress log lines.
    namespace, clock_topic : str, optional
        Namespace of the vehicle's nodes (default ``/auv``) and its clock topic (see
        :func:`graph_plan`).
    """
    plan = graph_plan(params, bag, manifest, mode, namespace, clock_topic)
    run_dir = pathlib.Path(run_dir)
    files = write_param_files({n.name: n.parameters for n in plan}, run_dir / 'params')
    (run_dir / 'logs').mkdir(parents=True, exist_ok=True)
    env = _env(domain_id)
    started: list[NodeProcess] = []
    t0 = time.monotonic()
    message, interrupted = '', False
    previous_term = signal.signal(signal.SIGTERM, _interrupt)   # SIGTERM acts as Ctrl-C
    try:
        for node in plan:
            name = node.name
            log = run_dir / 'logs' / f'{name}.log'
            cmd = [str(executable_path(node.package, node.executable)),
                   *node.ros_args(files[name])]
            with open(log, 'w') as out:
                proc = subprocess.Popen(cmd, env={**env, **node.env},
                                        stdout=out, stderr=subprocess.STDOUT,
                                        start_new_session=True)
            started.append(NodeProcess(name, proc, log))
            if node.managed:
                message = _bring_up(node.fully_qualified_name, proc, env)
                if message:
                    break
        plant = next((n for n, spec in zip(started, plan, strict=False) if spec.ends_run),
                     started[-1])
        last_report = t0
        while not message and plant.proc.poll() is None:
            crashed = [n.name for n in started[:-1] if n.proc.poll() is not None]
            if crashed:
                message = f'node(s) {crashed} exited during the run'
                break
            if time.monotonic() - t0 > timeout:
                message = f'run exceeded the {timeout:.0f} s wall-clock limit'
                break
            if progress is not None and time.monotonic() - last_report > 1.0:
                fraction = _plant_progress(plant.log)
                if fraction is not None:
                    progress(fraction)
                last_report = time.monotonic()
            time.sleep(0.05)
        time.sleep(0.5)        # let the last messages reach the recorder
    except KeyboardInterrupt:
        message, interrupted = 'interrupted', True
    finally:
        codes, killed = stop_nodes(started, timeout=15.0)
        signal.signal(signal.SIGTERM, previous_term)
    interrupted = interrupted or killed
    wall = time.monotonic() - t0
    ok = not message and codes.get('plant') == 0 and all(
        c in (0, -signal.SIGINT, 130) for c in codes.values())
    if not message and not ok:
        message = f'exit codes {codes}'
    return GraphResult(ok, wall, codes, {n.name: str(n.log) for n in started}, message,
                       interrupted)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def stop_nodes(started: list[NodeProcess], timeout: float) -> tuple[dict[str, int], bool]:
    """Stop the nodes: all but the recorder together, then the recorder (started first).

    Returns the exit codes by node and whether a Ctrl-C while stopping cut the waits short
    (what was left then got SIGKILL).
    """
    ordered = list(reversed(started))       # plant, ..., recorder
    recorder = [n for n in ordered if n.name == 'recorder']
    waves = [[n for n in ordered if n.name != 'recorder'], recorder]
    try:
        for wave in waves:
            for node in wave:
                if node.proc.poll() is None:
                    node.proc.send_signal(signal.SIGINT)
            for node in wave:
                node.stop(timeout, signalled=True)
    except KeyboardInterrupt:
        for node in started:
            if node.proc.poll() is None:
                node.proc.kill()
        for node in started:
            node.proc.wait()
        return {n.name: n.proc.returncode for n in ordered}, True
    return {n.name: n.proc.returncode for n in ordered}, False


def main(argv: list[str] | None = None) -> int:
    """``launch_graph --scenario NAME [--controller NAME] [--mode lockstep|realtime]
    [--duration S] [--bag DIR] [--namespace NS] [--clock-topic TOPIC]``: start the graph for
    a scenario (no analysis; ``make run`` does the full job)."""
    import dataclasses

    from auv_bringup.scenario import load_controller, load_scenario, node_parameters
    from auv_msgs_py.config_io import ConfigError

    parser = argparse.ArgumentParser(prog='launch_graph', description=main.__doc__)
    parser.add_argument('--scenario', default='case1_wave')
    parser.add_argument('--controller', default='mpc_apso_ntsmc')
    parser.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    parser.add_argument('--run-dir', default=None)
    parser.add_argument('--bag', default=None, help='record the run into this bag directory')
    parser.add_argument('--duration', type=float, default=None,
                        help="override the scenario's duration [s]")
    parser.add_argument('--namespace', default=None,
                        help='namespace of the nodes (default /auv: topics /auv/...)')
    parser.add_argument('--clock-topic', default='/clock',
                        help='clock of this vehicle (/clock; e.g. /auv2/clock for a second '
                             'lockstep vehicle in the same domain)')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        scenario = load_scenario(args.scenario)
        if args.duration is not None:
            if not args.duration > 0.0:
                raise ConfigError(f'--duration: expected a time > 0 s, got {args.duration}')
            scenario = dataclasses.replace(scenario, duration=args.duration)
        params = node_parameters(scenario, load_controller(args.controller), args.mode)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    run_dir = pathlib.Path(args.run_dir or f'log/launch_{int(time.time())}')
    try:
        graph_plan(params, args.bag, None, args.mode, args.namespace, args.clock_topic)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    result = launch_graph(params, run_dir, args.bag, mode=args.mode,
                          progress=lambda f: print(f'  {100 * f:5.1f} %', flush=True),
                          namespace=args.namespace, clock_topic=args.clock_topic)
    if result.interrupted:
        bag = f'; partial bag in {args.bag}' if args.bag else ''
        print(f'interrupted after {result.wall_s:.1f} s: graph stopped{bag}; logs in '
              f'{run_dir / "logs"}', flush=True)
        return INTERRUPTED_STATUS
    print(('ok' if result.ok else f'failed: {result.message}') + f' in {result.wall_s:.1f} s; '
          f'logs in {run_dir / "logs"}')
    return 0 if result.ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
