"""Whole-run benchmarks for ``make bench`` (:mod:`auv_bringup.bench`).

The in-process runner without and with its bag, the lockstep node graph with the recorder
(timed from the plant's log), the transport floors (a bare hop back to back; the real-time
chain's hops with no computation, woken once a period), the real-time graph's
odometry-to-setpoint latency seen from a node of this process (:class:`BenchNode`), and the
recorder node's zero-loss rate against the in-process ``BagWriter``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import yaml

from auv_bringup.bench_micro import BenchConfig, CONTROLLER, SCENARIO, stats
from auv_bringup.scenario import load_controller, load_scenario, node_parameters
from auv_msgs_py.contract import TOPICS

__all__ = ['scenario_params', 'bench_inprocess', 'lockstep_span', 'bench_graph', 'BenchNode',
           'bench_chain', 'bench_path', 'bench_hop', 'bench_periodic', 'graph_floor',
           'lockstep_hops', 'LOCKSTEP_HOPS', 'bench_latency', 'bench_recorder', 'ChildCpu',
           'bench_lockstep_messages']

#: Sequential hops of a lockstep step that waits for the guidance: odometry -> guidance ->
#: velocity controller -> allocator -> plant (the disturbance answers beside the guidance,
#: off the critical path).
LOCKSTEP_HOPS = 4

# Topic names from the contract table (a rename there fails here, at import).
SETPOINT, ODOMETRY, RECORDER_READY, THRUSTER_STATUS, GUIDANCE_STATUS = (
    TOPICS[n].name for n in ('/auv/thrusters/setpoint', '/auv/odometry', '/auv/recorder/ready',
                             '/auv/thrusters/status', '/auv/guidance/status'))


def scenario_params(cfg: BenchConfig, duration: float, mode: str) -> dict[str, dict]:
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration=duration)
    return node_parameters(scenario, load_controller(CONTROLLER), mode)


class _Discard:
    """A bag writer that keeps nothing: what the runner's recording costs without a writer
    (the messages' numbers and their CDR)."""

    def __init__(self, path: pathlib.Path) -> None:
        pass

    def add_topic(self, *args: Any) -> None:
        pass

    def write_message(self, *args: Any) -> None:
        pass

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass


def bench_inprocess(cfg: BenchConfig, out: pathlib.Path) -> dict[str, Any]:
    """In-process runner without and with the bag (the runner times its own loop).

    The bag as the runner writes it (``BagWriterProcess``: the writer in a child process);
    baselines in the same run: the ``BagWriter`` in the runner's process
    (``inprocess_recording_inline_wall_s_per_100s``) and a writer that discards the bytes
    (``inprocess_recording_discard_wall_s_per_100s``: the runner's own share of the
    recording). The four runs alternate for two rounds (one with ``--quick``) and each figure
    is the fastest of its rounds: the machine's speed drifts within a minute, and the fastest
    run is the one least slowed by what else ran on its cores.
    """
    from auv_bringup.bag_process import BagWriterProcess
    from auv_bringup.bag_writer import BagWriter
    from auv_bringup.inprocess import run_inprocess

    params = scenario_params(cfg, cfg.scenario_s, 'lockstep')
    writers = {'plain': None, 'recorded': BagWriterProcess, 'inline': BagWriter,
               'discard': _Discard}
    wall: dict[str, float] = {}
    for k in range(1 if cfg.quick else 2):
        for name, writer in writers.items():
            bag = None if writer is None else out / f'inprocess_{name}_{k}'
            run = run_inprocess(params, bag, **({} if writer is None else
                                                {'bag_writer': writer}))
            wall[name] = min(wall.get(name, math.inf), run.wall_s)
    plain, recorded = wall['plain'], wall['recorded']
    per_100s = 100.0 / cfg.scenario_s
    return {'scenario': f'{SCENARIO} / {CONTROLLER}', 'scenario_s': cfg.scenario_s,
            'inprocess_wall_s': plain,
            'inprocess_realtime_factor': cfg.scenario_s / plain,
            'inprocess_recording_wall_s': recorded,
            'inprocess_realtime_factor_recording': cfg.scenario_s / recorded,
            'inprocess_wall_s_per_100s': plain * per_100s,
            'inprocess_recording_wall_s_per_100s': recorded * per_100s,
            'recording_cost_ratio': recorded / plain,
            'inprocess_recording_inline_wall_s_per_100s': wall['inline'] * per_100s,
            'inprocess_recording_discard_wall_s_per_100s': wall['discard'] * per_100s,
            'recording_process_ratio_to_inline': recorded / wall['inline']}


# the plant's logger is named after its namespace: [auv.plant] in the graph, [plant] bare
_MARK = re.compile(r'^\[\w+\] \[(\d+\.\d+)\] \[(?:[\w.]+\.)?plant\]: '
                   r'(lockstep started|run finished)', re.M)


def lockstep_marks(log: pathlib.Path) -> dict[str, float]:
    """Log times [s, epoch] of the plant's 'lockstep started' and 'run finished' lines."""
    return {m.group(2): float(m.group(1))
            for m in _MARK.finditer(log.read_text(errors='replace'))}


def lockstep_span(log: pathlib.Path) -> float | None:
    """Wall seconds between the plant's 'lockstep started' and 'run finished' log lines."""
    marks = lockstep_marks(log)
    start, end = marks.get('lockstep started'), marks.get('run finished')
    return end - start if start is not None and end is not None and end > start else None


def lockstep_hops(params: dict[str, dict], dt: float) -> float:
    """Sequential hops per lockstep step, on average: :data:`LOCKSTEP_HOPS`, or, with the
    command held between MPC solves (``command_hold`` set by the launcher), one less on every
    step but the solves' (``LOCKSTEP_HOPS - 1 + dt / command_hold``)."""
    from auv_bringup.launcher import graph_parameters

    hold = graph_parameters(params, None, None, 'lockstep')['velocity_controller'].get(
        'command_hold', 0.0)
    return LOCKSTEP_HOPS - 1 + dt / hold if hold > 0.0 else float(LOCKSTEP_HOPS)


class ChildCpu:
    """CPU time (user + system) of this process's children, sampled from ``/proc`` on a
    thread every ``period`` seconds while a graph runs: which node spends what."""

    def __init__(self, period: float = 0.2) -> None:
        self.period, self.samples = period, []   # (wall [s, epoch], {pid: (name, cpu [s])})
        self._tick = os.sysconf('SC_CLK_TCK')
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> ChildCpu:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)

    def _children(self) -> dict[int, tuple[str, float]]:
        me, out = os.getpid(), {}
        for entry in os.listdir('/proc'):
            if not entry.isdigit():
                continue
            try:
                stat = pathlib.Path(f'/proc/{entry}/stat').read_text()
                argv = pathlib.Path(f'/proc/{entry}/cmdline').read_bytes().split(b'\0')
            except OSError:                          # gone meanwhile
                continue
            fields = stat[stat.rindex(')') + 2:].split()
            if int(fields[1]) != me:
                continue
            name = (argv[1] if len(argv) > 1 and argv[1] else argv[0]).decode(errors='replace')
            out[int(entry)] = (name.rsplit('/', 1)[-1],
                               (int(fields[11]) + int(fields[12])) / self._tick)
        return out

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.time(), self._children()))
            self._stop.wait(self.period)

    def between(self, start: float, end: float) -> tuple[float, dict[str, float]]:
        """(wall seconds, CPU seconds by process name) from the first sample at or after
        ``start`` to the last at or before ``end`` (epoch seconds); each process from its
        first to its last sample in that window (one born or ended inside it is counted
        while it was seen)."""
        inside = [s for s in self.samples if start <= s[0] <= end]
        if len(inside) < 2:
            return 0.0, {}
        first: dict[int, float] = {}
        last: dict[int, tuple[str, float]] = {}
        for _, seen in inside:
            for pid, (name, cpu) in seen.items():
                first.setdefault(pid, cpu)
                last[pid] = (name, cpu)
        used: dict[str, float] = {}
        for pid, (name, cpu) in last.items():
            used[name] = used.get(name, 0.0) + cpu - first[pid]
        return inside[-1][0] - inside[0][0], used


def bench_graph(cfg: BenchConfig, out: pathlib.Path, domain_id: int,
                inprocess_wall: float) -> dict[str, Any]:
    """The same scenario through the lockstep graph, recorded as ``make run`` does.

    Without the recorder's readiness gate the plant starts on its odometry subscribers alone
    and a first answer lost to discovery stalls the lockstep at t = 0 (seen under load), so
    the graph records and the baseline is the in-process run with its bag.
    """
    from auv_bringup.launcher import launch_graph

    params = scenario_params(cfg, cfg.scenario_s, 'lockstep')
    with ChildCpu() as cpu:
        res = launch_graph(params, out / 'graph', bag=out / 'graph' / 'bag', mode='lockstep',
                           domain_id=domain_id, timeout=60.0 + 5.0 * cfg.scenario_s)
    if not res.ok:
        raise RuntimeError(f'lockstep graph failed: {res.message}; logs in {out / "graph"}')
    span = lockstep_span(pathlib.Path(res.logs['plant']))
    wall, source = (span, 'plant log: lockstep started -> run finished') if span else (
        res.wall_s, 'total wall of launch_graph (start-up included)')
    dt = load_scenario(SCENARIO).dt
    result = {'graph_wall_s': wall, 'graph_total_wall_s': res.wall_s, 'graph_timing': source,
              'graph_realtime_factor': cfg.scenario_s / wall,
              'graph_to_inprocess_ratio': wall / inprocess_wall,
              'graph_hops_per_step': lockstep_hops(params, dt)}
    marks = lockstep_marks(pathlib.Path(res.logs['plant']))
    if 'lockstep started' in marks and 'run finished' in marks:
        sampled, used = cpu.between(marks['lockstep started'], marks['run finished'])
        if sampled > 0.0 and used:
            steps = sampled / wall * cfg.scenario_s / dt     # steps inside the sampled window
            result['graph_cpu_ms_per_step'] = {name: 1e3 * t / steps for name, t in
                                               sorted(used.items())}
            result['graph_cpu_floor_ms'] = (1e3 * sum(used.values()) / steps
                                            / (os.cpu_count() or 1))
    return result


class BenchNode:
    """An rclpy context + node of this process on the benchmark's domain, spun in a thread."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy, self.context = rclpy, rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('bench', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


# The two ends of the transport floor, each a process spinning the executor every node of
# the graph spins (auv_msgs_py.node_main.make_executor), with the odometry's message and QoS.
_ECHO = """
import sys
import rclpy
from nav_msgs.msg import Odometry
from auv_msgs_py.node_main import make_executor
from auv_msgs_py.qos import qos_for
rclpy.init()
node = rclpy.create_node('bench_echo')
qos = qos_for('/auv/odometry')
pong = node.create_publisher(Odometry, '/bench/pong', qos)
node.create_subscription(Odometry, '/bench/ping', pong.publish, qos)
executor, _ = make_executor(sys.argv[1])
executor.add_node(node)
try:
    while True:
        executor.spin_once(timeout_sec=0.05)
except KeyboardInterrupt:
    pass
"""

_PING = """
import json, sys, time
import rclpy
from nav_msgs.msg import Odometry
from auv_msgs_py.node_main import make_executor
from auv_msgs_py.qos import qos_for
choice, n_warm, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rclpy.init()
node = rclpy.create_node('bench_ping')
qos = qos_for('/auv/odometry')
got = []
pub = node.create_publisher(Odometry, '/bench/ping', qos)
node.create_subscription(Odometry, '/bench/pong', lambda m: got.append(time.perf_counter()),
                         qos)
executor, _ = make_executor(choice)
executor.add_node(node)
end = time.monotonic() + 30.0
while not (pub.get_subscription_count() and node.count_publishers('/bench/pong')):
    if time.monotonic() > end:
        sys.exit('bench ping: the echo node did not connect within 30 s')
    executor.spin_once(timeout_sec=0.05)
msg, rtt, cpu = Odometry(), [], 0.0
for k in range(n_warm + n):
    if k == n_warm:
        cpu = time.process_time()
    got.clear()
    t0 = time.perf_counter()
    pub.publish(msg)
    deadline = t0 + 2.0
    while not got and time.perf_counter() < deadline:
        executor.spin_once(timeout_sec=0.01)
    if got and k >= n_warm:                # a lost sample (best effort) is not one
        rtt.append(got[0] - t0)
print(json.dumps({'rtt': rtt, 'cpu_s': time.process_time() - cpu}))
"""


#: The start of every chain process (:func:`_run_chain`): ``role k period n`` from its
#: arguments, the scheduling the launcher gives the control path (``SCHED_FIFO`` at
#: ``AUV_REALTIME_PRIORITY``; ``granted`` says whether it was given), rclpy.
_CHAIN_START = """
import json, os, sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from auv_msgs_py.node_main import make_executor
from auv_msgs_py.qos import qos_for
role, k, period, n = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
granted = True
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(os.environ['PRIORITY'])))
except (KeyError, ValueError, OSError) as exc:
    granted = False
    print(f'SCHED_FIFO not granted: {exc}', file=sys.stderr, flush=True)
rclpy.init()
"""

#: One process of the bare real-time chain (:func:`bench_chain`): ``source`` publishes an
#: ``Odometry`` stamped with the system clock every ``period`` s (a timer, as the real-time
#: plant), ``relay`` republishes what it gets on the next topic (as a node of the chain
#: answers its input), ``sink`` records ``now - stamp`` of each arrival and prints them once
#: ``n`` have come. All spin the graph's executor with the odometry's QoS, at the scheduling
#: the launcher gives the control path (``AUV_REALTIME_PRIORITY``).
_CHAIN = _CHAIN_START + """
from nav_msgs.msg import Odometry
node = rclpy.create_node(f'bench_chain_{role}_{k}')
qos = qos_for('/auv/odometry')
got = []
if role == 'source':
    pub, msg = node.create_publisher(Odometry, f'/bench/chain{k + 1}', qos), Odometry()
    def tick():
        ns = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        pub.publish(msg)
    node.create_timer(period, tick)
elif role == 'relay':
    pub = node.create_publisher(Odometry, f'/bench/chain{k + 1}', qos)
    node.create_subscription(Odometry, f'/bench/chain{k}', pub.publish, qos)
else:
    def arrive(m):
        got.append(time.time_ns() - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
    node.create_subscription(Odometry, f'/bench/chain{k}', arrive, qos)
executor, _ = make_executor('events')
executor.add_node(node)
try:
    while role != 'sink' or len(got) < n:
        executor.spin_once(timeout_sec=0.05)
except (KeyboardInterrupt, ExternalShutdownException):     # SIGINT: the relays, the source
    pass
if role == 'sink':
    print(json.dumps({'latency_ns': got, 'granted': granted}))
"""


def _wait_then_stop(last: subprocess.Popen, others: list[subprocess.Popen],
                    timeout: float) -> tuple[str, str, list[str]]:
    """Wait up to ``timeout`` s for ``last`` to end (kill it past that), then SIGINT
    ``others`` and collect what they printed to stderr, killing one not ended 10 s later.

    Returns ``last``'s stdout and stderr and the others' stderr, in their order; the others
    are stopped however the wait ends.
    """
    try:
        try:
            out, err = last.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            last.kill()
            out, err = last.communicate()
    finally:
        for proc in others:
            proc.send_signal(signal.SIGINT)
        errors = []
        for proc in others:
            try:
                errors.append(proc.communicate(timeout=10.0)[1])
            except subprocess.TimeoutExpired:
                proc.kill()
                errors.append(proc.communicate()[1])
    return out, err, errors


def _run_chain(script: str, sink: tuple[str, int], others: list[tuple[str, int]],
               cfg: BenchConfig, domain_id: int, busy: int) -> tuple[NDArray[np.float64], bool]:
    """Start the processes of a chain ``script`` (``role k period n`` each; the source last,
    so that the rest have subscribed), wait for the sink's JSON line, SIGINT the rest.

    Returns the sink's latencies [ms] after the 50 samples of warm-up, and whether every
    process got ``SCHED_FIFO``.
    """
    from auv_bringup.launcher import REALTIME_PRIORITY

    n_warm, n = 50, (200 if cfg.quick else 1000)
    period = load_scenario(SCENARIO).dt
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id), 'PRIORITY': str(REALTIME_PRIORITY)}

    def start(role: str, k: int) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, '-c', script, role, str(k), str(period),
                                 str(n_warm + n)], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
    load = _busy_processes(busy)
    try:
        last = start(*sink)
        out, err, errors = _wait_then_stop(last, [start(role, k) for role, k in others],
                                           60.0 + (n_warm + n) * period)
    finally:
        for proc in load:
            proc.kill()
            proc.wait()
    if last.returncode != 0 or not out.strip():
        raise RuntimeError(f'bench chain: the {sink[0]} failed ({last.returncode}): '
                           f'{err[-500:]}')
    res = json.loads(out.strip().splitlines()[-1])
    granted = res['granted'] and not any('SCHED_FIFO not granted' in e for e in errors)
    return np.asarray(res['latency_ns'][n_warm:], dtype=float) * 1e-6, bool(granted)


def bench_chain(cfg: BenchConfig, domain_id: int, busy: int = 0) -> dict[str, Any]:
    """The transport floor of the real-time chain: its hops with no computation.

    A source publishes an ``Odometry`` stamped with the system clock every navigation period
    (``dt`` of the scenario, as the real-time plant), ``REALTIME_HOPS - 1`` relay processes
    pass it on and a sink takes it (:data:`_CHAIN`): the same number of hops as odometry ->
    guidance -> velocity controller -> allocator, each a process woken from idle once a
    period, at the control path's ``SCHED_FIFO`` priority. ``chain_ms`` = sink arrival -
    stamp (p50 / p99 / max; the first 50 samples are the warm-up). ``chain_priority_granted``:
    every process got ``SCHED_FIFO``. With ``busy`` > 0 that many processes spin meanwhile.
    """
    from auv_bringup.bench_report import REALTIME_HOPS

    lat, granted = _run_chain(_CHAIN, ('sink', REALTIME_HOPS),
                              [('relay', k) for k in range(1, REALTIME_HOPS)] + [('source', 0)],
                              cfg, domain_id, busy)
    return {'chain_ms': _percentiles(lat), 'chain_hops': REALTIME_HOPS,
            'chain_period_s': load_scenario(SCENARIO).dt, 'chain_priority_granted': granted}


#: What the processes of :data:`_PATH` and :data:`_LOCKSTEP` share, after each defines
#: ``node``, ``pub(kind, topic)`` and ``sub(kind, topic, callback)`` under its own namespace:
#: status arrays of the nodes' sizes, a header's stamp [ns], and the roles that answer alike
#: in both: ``start_guidance`` (on odometry: command, then reference and status),
#: ``start_velocity(hold, dt_ns)`` (on odometry and command of the same stamp: wrench, then
#: status; with ``hold`` > 1 it waits for the command only every ``hold``-th step of
#: ``dt_ns``, the held command between MPC solves) and ``start_allocator(after)`` (on wrench:
#: setpoints, ``after(wrench)``, then status).
_ROLES = """
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import THRUSTER_NAMES
def status(scalars, vectors):
    return cv.status_to_msg({**{f's{i}': 0.0 for i in range(scalars)},
                             **{f'v{i}': [0.0] * 5 for i in range(vectors)}})
def stamp_ns(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
def start_guidance():
    cmd, ref = pub(TwistStamped, 'cmd_vel'), pub(Odometry, 'guidance/reference')
    state, out, ref_msg, st = pub(Float64MultiArray, 'guidance/status'), TwistStamped(), \\
        Odometry(), status(14, 0)
    def on_odometry(m):
        out.header.stamp = ref_msg.header.stamp = m.header.stamp
        cmd.publish(out)
        ref.publish(ref_msg)
        state.publish(st)
    sub(Odometry, 'odometry', on_odometry)
def start_velocity(hold, dt_ns):
    wrench, state = pub(WrenchStamped, 'wrench_cmd'), pub(Float64MultiArray,
                                                          'velocity_controller/status')
    out, st, seen = WrenchStamped(), status(5, 7), {'odometry': None, 'command': None}
    def answer(kind, m):
        seen[kind] = stamp_ns(m)
        ns = seen['odometry']
        if ns is not None and (ns // dt_ns % hold or seen['command'] == ns):
            out.header.stamp = m.header.stamp
            wrench.publish(out)
            state.publish(st)
            seen['odometry'] = None
    sub(Odometry, 'odometry', lambda m: answer('odometry', m))
    sub(TwistStamped, 'cmd_vel', lambda m: answer('command', m))
def start_allocator(after):
    setpoint, state = pub(JointState, 'thrusters/setpoint'), pub(Float64MultiArray,
                                                                 'thrusters/status')
    out = JointState(name=list(THRUSTER_NAMES), effort=[0.0] * len(THRUSTER_NAMES))
    st = status(6, 5)
    def on_wrench(m):
        out.header.stamp = m.header.stamp
        setpoint.publish(out)
        after(m)
        state.publish(st)
    sub(WrenchStamped, 'wrench_cmd', on_wrench)
"""


#: The processes of the control path's messages (:func:`bench_path`), one per node, each
#: sending per sample what its node sends, in its order, built once (status arrays of the
#: nodes' sizes), and doing nothing else: ``plant`` (a timer: odometry stamped with the
#: system clock, then its status), ``guidance`` (on odometry: command, then reference and
#: status), ``velocity`` (on odometry and command of the same stamp: wrench, then status),
#: ``allocator`` (on wrench: setpoints, then status; records ``now - stamp`` at the
#: setpoints' publish, where the bench's allocator latency is taken). Topics, types and QoS
#: are the contract's, under ``/bench_path``.
_PATH = _CHAIN_START + _ROLES + """
node = rclpy.create_node(f'bench_path_{role}')
def pub(kind, topic):
    return node.create_publisher(kind, '/bench_path/' + topic, qos_for('/auv/' + topic))
def sub(kind, topic, callback):
    node.create_subscription(kind, '/bench_path/' + topic, callback, qos_for('/auv/' + topic))
got = []
if role == 'plant':
    odom, state = pub(Odometry, 'odometry'), pub(Float64MultiArray, 'plant/status')
    msg, st = Odometry(), status(8, 2)
    def tick():
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        odom.publish(msg)
        state.publish(st)
    node.create_timer(period, tick)
elif role == 'guidance':
    start_guidance()
elif role == 'velocity':
    start_velocity(1, 1)
else:
    start_allocator(lambda m: got.append(time.time_ns() - stamp_ns(m)))
executor, _ = make_executor('events')
executor.add_node(node)
try:
    while role != 'allocator' or len(got) < n:
        executor.spin_once(timeout_sec=0.05)
except (KeyboardInterrupt, ExternalShutdownException):     # SIGINT: all but the allocator
    pass
if role == 'allocator':
    print(json.dumps({'latency_ns': got, 'granted': granted}))
"""


def bench_path(cfg: BenchConfig, domain_id: int, busy: int = 0) -> dict[str, Any]:
    """The control path's messages with no work: what the real-time latency cannot go below
    while the nodes send what they send.

    One process per node of the path (:data:`_PATH`), each publishing per sample the
    messages its node publishes (plant: odometry and status; guidance: command, reference,
    status; velocity controller: wrench, status; allocator: setpoints, status), built once,
    the velocity controller pairing odometry and command by stamp as in real time. No
    conversion, check or law runs, and the disturbance, the recorder and the diagnostics are
    left out, so the graph can only be slower. ``path_ms``: ``now - stamp`` at the
    allocator's setpoints publish (p50 / p99 / max, after 50 samples of warm-up);
    ``path_priority_granted`` as for :func:`bench_chain`.
    """
    lat, granted = _run_chain(_PATH, ('allocator', 0),
                              [('velocity', 0), ('guidance', 0), ('plant', 0)], cfg,
                              domain_id, busy)
    return {'path_ms': _percentiles(lat), 'path_priority_granted': granted}


#: One process of the lockstep graph's messages with no work (:func:`bench_lockstep_messages`),
#: ``role hold n`` from its arguments: each role sends per step what its node sends in lockstep,
#: in its order, built once, and waits for what its node waits for. ``plant`` publishes
#: ``/clock`` and the odometry at ``t_n`` and steps to ``t_n+1`` once the setpoints, the
#: current and the disturbance wrench stamped ``t_n`` are in (re-sending after 0.5 s without
#: them, as the plant does); ``disturbance`` answers each tick with the current and the wrench;
#: ``guidance`` each odometry sample with the command, the reference and its status;
#: ``velocity`` the sample with the wrench and its status, waiting for the command of the same
#: stamp only every ``hold``-th step (the held command between MPC solves); ``allocator`` the
#: wrench with the setpoints and its status; ``recorder`` takes raw, as the recorder
#: subscribes, every topic of ``RECORDED_TOPICS`` that the others send each step, and drops
#: it. All but the plant run on ``/clock`` time (``use_sim_time``, as the launcher starts
#: them), on the graph's executor, with the contract's QoS. The plant prints the wall time
#: [s, ``time.time``] of every step.
_LOCKSTEP = """
import json, sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from auv_msgs_py.contract import RECORDED_TOPICS, TOPICS, message_class
from auv_msgs_py.node_main import make_executor
from auv_msgs_py.qos import qos_for, RECORDER_QOS
""" + _ROLES + """
role, hold, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
DT_NS = int(sys.argv[4])
rclpy.init()
node = rclpy.create_node(f'bench_lockstep_{role}', parameter_overrides=(
    [] if role == 'plant' else [Parameter('use_sim_time', value=True)]))
def name(topic):
    return topic if topic.startswith('/') else '/bench_lockstep/' + topic
def pub(kind, topic):
    return node.create_publisher(kind, name(topic), qos_for(topic))
def sub(kind, topic, callback):
    node.create_subscription(kind, name(topic), callback, qos_for(topic))
steps = []
if role == 'plant':
    clock, odom, tick, msg = pub(Clock, '/clock'), pub(Odometry, 'odometry'), Clock(), Odometry()
    got, last = {'setpoint': -1, 'current': -1, 'wrench': -1}, [0.0]
    def send():
        ns = len(steps) * DT_NS
        tick.clock.sec, tick.clock.nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec = \\
            divmod(ns, 1_000_000_000)
        clock.publish(tick)
        odom.publish(msg)
        last[0] = time.monotonic()
    def arrived(kind, m):
        got[kind] = stamp_ns(m)
        if all(v == len(steps) * DT_NS for v in got.values()):
            steps.append(time.time())
            if len(steps) <= n:
                send()
    sub(JointState, 'thrusters/setpoint', lambda m: arrived('setpoint', m))
    sub(TwistStamped, 'disturbance/current', lambda m: arrived('current', m))
    sub(WrenchStamped, 'disturbance/wrench', lambda m: arrived('wrench', m))
    def resend():          # the first send once every node subscribes, then re-sends
        if not steps and (odom.get_subscription_count() < 3
                          or clock.get_subscription_count() < 5):
            return
        if time.monotonic() - last[0] > 0.5 and len(steps) <= n:
            send()
    node.create_timer(0.1, resend)
elif role == 'disturbance':
    current, wrench = pub(TwistStamped, 'disturbance/current'), pub(WrenchStamped,
                                                                    'disturbance/wrench')
    c, w = TwistStamped(), WrenchStamped()
    def on_clock(m):
        c.header.stamp = w.header.stamp = m.clock
        current.publish(c)
        wrench.publish(w)
    sub(Clock, '/clock', on_clock)
elif role == 'guidance':
    start_guidance()
elif role == 'velocity':
    start_velocity(hold, DT_NS)
elif role == 'allocator':
    start_allocator(lambda m: None)
else:
    taken = [0]
    for t in (TOPICS[name] for name in RECORDED_TOPICS):   # the recorder's, sent each step
        if t.publisher in ('plant', 'disturbance', 'guidance', 'velocity_controller',
                           'allocator') and t.qos != 'latched' and t.relative != 'plant/status':
            node.create_subscription(message_class(t.type), name(t.relative),
                                     lambda b: taken.__setitem__(0, taken[0] + 1),
                                     RECORDER_QOS, raw=True)
executor, _ = make_executor('events')
executor.add_node(node)
try:
    while role != 'plant' or len(steps) <= n:
        executor.spin_once(timeout_sec=0.05)
except (KeyboardInterrupt, ExternalShutdownException):     # SIGINT: all but the plant
    pass
if role == 'plant':
    print(json.dumps({'steps': steps}))
"""

#: The roles of :data:`_LOCKSTEP`, the plant last (it starts the steps).
_LOCKSTEP_ROLES = ('recorder', 'disturbance', 'guidance', 'velocity', 'allocator', 'plant')


def bench_lockstep_messages(cfg: BenchConfig, domain_id: int) -> dict[str, Any]:
    """The lockstep graph's messages with no work: what its step cannot go below while the
    nodes send what they send (the floor of the graph's targets where the transport of the
    bare hops is not).

    One process per node of the graph (:data:`_LOCKSTEP`): each sends per step the messages
    its node sends in lockstep, built once, and waits for what its node waits for (the plant
    for the setpoints and the disturbance of the step, the velocity controller for the
    command on the MPC's solve steps only, as with the held command); the recorder takes
    every topic raw. No conversion, check, law or bag write runs, and the diagnostics and the
    recorder's readiness are left out, so the graph can only be slower. After 100 steps of
    warm-up: ``graph_messages_step_ms`` (wall per step, as ``graph_step_ms``: mean over the
    timed steps), ``graph_messages_step_p50_ms`` (median step), its real-time factor
    ``graph_messages_realtime_factor`` (``dt`` / mean step), ``graph_messages_cpu_ms``
    (CPU of the six processes a step, from ``/proc``; over the cores
    ``graph_messages_cpu_floor_ms``), ``graph_messages_hops_per_step`` (as
    :func:`lockstep_hops`), ``graph_messages_steps`` (the timed steps).
    """
    params = scenario_params(cfg, cfg.scenario_s, 'lockstep')
    dt = load_scenario(SCENARIO).dt
    hops = lockstep_hops(params, dt)
    hold = max(1, round(1.0 / (hops - LOCKSTEP_HOPS + 1))) if hops < LOCKSTEP_HOPS else 1
    n_warm, n = 100, (200 if cfg.quick else 2000)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
    args = [str(hold), str(n_warm + n), str(round(dt * 1e9))]
    with ChildCpu(period=0.1) as cpu:
        procs = [subprocess.Popen([sys.executable, '-c', _LOCKSTEP, role, *args], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  start_new_session=True) for role in _LOCKSTEP_ROLES]
        plant = procs[-1]
        out, err, errors = _wait_then_stop(plant, procs[:-1], 60.0 + 0.05 * (n_warm + n))
    if plant.returncode != 0 or not out.strip():
        said = '; '.join(f'{role}: {text[-300:]}'
                         for role, text in zip(_LOCKSTEP_ROLES[:-1], errors, strict=True)
                         if text.strip())
        raise RuntimeError(f'bench lockstep messages: the plant failed ({plant.returncode}): '
                           f"{err[-500:]}{'; ' + said if said else ''}")
    steps = np.asarray(json.loads(out.strip().splitlines()[-1])['steps'][n_warm:])
    step_s = (steps[-1] - steps[0]) / (len(steps) - 1)
    wall, used = cpu.between(float(steps[0]), float(steps[-1]))
    result = {'graph_messages_step_ms': 1e3 * step_s,
              'graph_messages_step_p50_ms': 1e3 * float(np.median(np.diff(steps))),
              'graph_messages_realtime_factor': dt / step_s,
              'graph_messages_steps': len(steps) - 1,
              'graph_messages_hops_per_step': hops}
    if wall > 0.0 and used:
        per_step = 1e3 * sum(used.values()) / (wall / step_s)
        result['graph_messages_cpu_ms'] = per_step
        result['graph_messages_cpu_floor_ms'] = per_step / (os.cpu_count() or 1)
    return result


#: A periodic rclpy node alone (:func:`bench_periodic`): a timer every ``period`` s on the
#: graph's executor that publishes ``n`` ``Odometry`` messages built once (nobody
#: subscribes); prints the process's CPU seconds per tick over ``seconds`` after 2 s of
#: warm-up.
_PERIODIC = """
import sys, time
import rclpy
from nav_msgs.msg import Odometry
from auv_msgs_py.node_main import make_executor
period, n, seconds = float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = rclpy.create_node('bench_periodic')
pub, msg = node.create_publisher(Odometry, '/bench/periodic', 10), Odometry()
def tick():
    for _ in range(n):
        pub.publish(msg)
node.create_timer(period, tick)
executor, _ = make_executor('events')
executor.add_node(node)
start = time.monotonic()
while time.monotonic() < start + 2.0:
    executor.spin_once(timeout_sec=0.05)
cpu, wall = time.process_time(), time.monotonic()
while time.monotonic() < wall + seconds:
    executor.spin_once(timeout_sec=0.05)
print((time.process_time() - cpu) / (time.monotonic() - wall) * period)
"""


def bench_periodic(cfg: BenchConfig, domain_id: int) -> dict[str, Any]:
    """What a periodic rclpy node costs before any work of its own, at the graph's period.

    A node alone whose timer ticks every navigation period (the real-time plant's) on the
    graph's executor: ``periodic_tick_cpu_ms`` its CPU per tick (executor, timer, DDS
    threads) with nothing to do, ``periodic_publish_cpu_ms`` the same node publishing one
    ``Odometry`` a tick (built once, no subscriber): the baseline of
    ``realtime_cpu_ms_per_sample``.
    """
    period, seconds = load_scenario(SCENARIO).dt, (2.0 if cfg.quick else 4.0)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
    cpu = {}
    for n in (0, 1):
        done = subprocess.run([sys.executable, '-c', _PERIODIC, str(period), str(n),
                               str(seconds)], env=env, capture_output=True, text=True,
                              timeout=60.0 + seconds)
        if done.returncode != 0:
            raise RuntimeError(f'bench periodic node ({n} publish): failed '
                               f'({done.returncode}): {done.stderr[-500:]}')
        cpu[n] = 1e3 * float(done.stdout.strip().splitlines()[-1])
    return {'periodic_tick_cpu_ms': cpu[0], 'periodic_publish_cpu_ms': cpu[1]}


def _round_trips(choice: str, n_warm: int, n: int, domain_id: int) -> dict[str, Any]:
    """Round trips [s] of ``n`` Odometry messages between a ping and an echo process that
    spin the executor ``choice``, and the ping's CPU seconds over them."""
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
    echo = subprocess.Popen([sys.executable, '-c', _ECHO, choice], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        ping = subprocess.run([sys.executable, '-c', _PING, choice, str(n_warm), str(n)],
                              env=env, capture_output=True, text=True, timeout=120.0)
    finally:
        echo.send_signal(signal.SIGINT)
        try:
            echo.wait(10.0)
        except subprocess.TimeoutExpired:
            echo.kill()
            echo.wait()
    if ping.returncode != 0:
        raise RuntimeError(f'bench hop ({choice}): the ping node failed ({ping.returncode}): '
                           f'{ping.stderr[-500:]}')
    out = json.loads(ping.stdout.strip().splitlines()[-1])
    if len(out['rtt']) < n // 2:
        raise RuntimeError(f"bench hop ({choice}): only {len(out['rtt'])} of {n} round trips "
                           'came back')
    return out


def bench_hop(cfg: BenchConfig, domain_id: int) -> dict[str, Any]:
    """The transport floor: one bare rclpy hop between two processes, as the graph's.

    An echo node in a child process returns every ``nav_msgs/Odometry`` it gets; a ping
    node in another sends one at a time and waits for it. Both spin the graph's executor
    (:func:`auv_msgs_py.node_main.make_executor`, the ``EventsExecutor``) with the
    odometry's QoS, so ``hop_ms`` = half the round trip is a hop of the lockstep graph
    without any computation; ``hop_cpu_ms`` is the ping's CPU per round trip (one publish,
    one message taken). The same with both ends on the ``SingleThreadedExecutor``
    (``AUV_EXECUTOR=single``) gives ``hop_single_ms`` and ``hop_cpu_single_ms``, the
    baseline of the executor choice.
    """
    n_warm, n = (5, 50) if cfg.quick else (50, 1000)
    result: dict[str, Any] = {}
    for choice, suffix in (('events', ''), ('single', '_single')):
        out = _round_trips(choice, n_warm, n, domain_id)
        result[f'hop{suffix}_ms'] = stats(np.asarray(out['rtt']) * 0.5, 1e3)
        result[f'hop_cpu{suffix}_ms'] = 1e3 * out['cpu_s'] / len(out['rtt'])
    return result


def graph_floor(results: dict[str, Any], cfg: BenchConfig) -> dict[str, Any]:
    """The lockstep graph's step time against its transport floor, its sequential hops per
    step (:func:`lockstep_hops`) of a bare hop each: ``graph_floor_ratio`` = (graph wall /
    steps) / (hops per step x median hop)."""
    steps = cfg.scenario_s / load_scenario(SCENARIO).dt
    step_ms = results['graph_wall_s'] / steps * 1e3
    floor_ms = results['graph_hops_per_step'] * results['hop_ms']['median']
    return {'graph_step_ms': step_ms, 'graph_floor_ms': floor_ms,
            'graph_floor_ratio': step_ms / floor_ms}


def _busy_processes(n: int) -> list[subprocess.Popen]:
    """``n`` processes spinning ``while True: pass`` (the load of issue 15 / 16)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                             start_new_session=True) for _ in range(n)]


def _percentiles(values_ms: np.ndarray) -> dict[str, float]:
    return {'p50': float(np.percentile(values_ms, 50)),
            'p99': float(np.percentile(values_ms, 99)), 'max': float(values_ms.max()),
            'n': int(values_ms.size)}


def bench_latency(cfg: BenchConfig, out: pathlib.Path, bench: BenchNode,
                  domain_id: int, busy: int = 0) -> dict[str, Any]:
    """Real-time graph: odometry stamp -> setpoints published by the allocator.

    ``allocator_latency_ms`` is the allocator's own figure (the ``latency`` field of
    ``/auv/thrusters/status``: ROS time at its publication of the setpoints minus their
    stamp), so this process's subscriber is out of it; ``latency_ms`` is the arrival of the
    setpoints here and ``odometry_latency_ms`` that of the odometry (one hop, the baseline).
    The allocator's figure is also split by the guidance's ``solved`` flag of the same stamp
    (``/auv/guidance/status``): ``allocator_latency_solve_ms`` for the samples the MPC solved
    on (its solve is on their path), ``allocator_latency_held_ms`` for those it answered with
    the held command, and ``solve_share`` the fraction of the former.
    ``realtime_cpu_ms_per_sample``: CPU time (``/proc``) of each control-path node per
    navigation period over the same window. With ``busy`` > 0 that many processes spin on
    the CPU meanwhile (stopped by PID after).
    """
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from auv_bringup.launcher import launch_graph, REALTIME_NODES
    from auv_msgs_py.conversions import status_from_msg
    from auv_msgs_py.qos import qos_for

    arrivals: dict[str, list[tuple[int, int]]] = {SETPOINT: [], ODOMETRY: []}
    at_allocator: list[tuple[int, float]] = []          # (stamp [ns], latency [s])
    solved: set[int] = set()                            # stamps the guidance solved on

    def recorder(name: str):
        def on_message(msg) -> None:
            now = time.time_ns()        # ROS time of the real-time graph = system clock
            arrivals[name].append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                                   now))
        return on_message

    def on_status(msg) -> None:
        fields = status_from_msg(msg)
        if 'latency' in fields and math.isfinite(fields['latency'][0]):
            at_allocator.append((int(round(fields['stamp'][0] * 1e9)),
                                 float(fields['latency'][0])))

    def on_guidance(msg) -> None:
        fields = status_from_msg(msg)
        if fields.get('solved', [0.0])[0] == 1.0:
            solved.add(int(round(fields['stamp'][0] * 1e9)))    # as the allocator's stamp
    subs = [bench.node.create_subscription(JointState, SETPOINT, recorder(SETPOINT),
                                           qos_for(SETPOINT)),
            bench.node.create_subscription(Odometry, ODOMETRY, recorder(ODOMETRY),
                                           qos_for(ODOMETRY)),
            bench.node.create_subscription(Float64MultiArray, THRUSTER_STATUS, on_status,
                                           qos_for(THRUSTER_STATUS)),
            bench.node.create_subscription(Float64MultiArray, GUIDANCE_STATUS, on_guidance,
                                           qos_for(GUIDANCE_STATUS))]
    startup = 3.0 if cfg.quick else 5.0     # the plant runs from its start, the chain later
    load = _busy_processes(busy)
    run_dir = out / ('realtime' if busy == 0 else f'realtime_busy{busy}')
    try:
        with ChildCpu() as cpu:
            res = launch_graph(scenario_params(cfg, cfg.latency_s + startup, 'realtime'),
                               run_dir, mode='realtime', domain_id=domain_id,
                               timeout=60.0 + cfg.latency_s)
    finally:
        for proc in load:
            proc.kill()
            proc.wait()
        time.sleep(0.2)
        for sub in subs:
            bench.node.destroy_subscription(sub)
    plant_log = pathlib.Path(res.logs['plant']).read_text(errors='replace')
    fatal = [ln for ln in plant_log.splitlines() if '[FATAL]' in ln]
    note = 'ok' if res.ok else f'{res.message}; ' + (fatal[0] if fatal else 'see the logs')
    odom = np.array(arrivals[ODOMETRY], dtype=np.int64).reshape(-1, 2)
    setp = np.array(arrivals[SETPOINT], dtype=np.int64).reshape(-1, 2)
    # only setpoints answering an odometry (safe outputs carry the time they were sent)
    setp = setp[np.isin(setp[:, 0], odom[:, 0])]
    if setp.shape[0] < 10:
        raise RuntimeError(f'{SETPOINT}: only {setp.shape[0]} answers to odometry arrived '
                           f'(real-time graph: {note}); logs in {run_dir}')
    first = setp[0, 0] + 500_000_000          # skip the first 0.5 s of the chain
    # a run that ends early (e.g. the plant stops on its pitch guard) still measured latency
    result: dict[str, Any] = {'latency_window_s': (odom[-1, 0] - first) * 1e-9,
                              'realtime_graph_ok': res.ok, 'realtime_graph_note': note,
                              'realtime_priority_granted': all(
                                  'scheduling: SCHED_FIFO priority' in pathlib.Path(
                                      res.logs[name]).read_text(errors='replace')
                                  for name in REALTIME_NODES if name in res.logs)}
    for key, pairs in (('latency_ms', setp), ('odometry_latency_ms', odom)):
        result[key] = _percentiles(np.diff(pairs[pairs[:, 0] >= first], axis=1)[:, 0] * 1e-6)
    kept = [(stamp, lat) for stamp, lat in at_allocator if stamp >= first]
    own = np.array([lat for _, lat in kept]) * 1e3
    if own.size < 10:
        raise RuntimeError(f'{THRUSTER_STATUS}: only {own.size} latency figures of the '
                           f'allocator arrived (real-time graph: {note}); logs in {run_dir}')
    result['allocator_latency_ms'] = _percentiles(own)
    with_solve = np.array([stamp in solved for stamp, _ in kept])
    result['solve_share'] = float(with_solve.mean())
    for key, part in (('allocator_latency_solve_ms', own[with_solve]),
                      ('allocator_latency_held_ms', own[~with_solve])):
        if part.size:
            result[key] = _percentiles(part)
    # the control path's CPU per sample over the same window (ROS time = the system clock)
    sampled, used = cpu.between(first * 1e-9, odom[-1, 0] * 1e-9)
    period = load_scenario(SCENARIO).dt
    if sampled > 0.0 and all(name in used for name in REALTIME_NODES):
        result['realtime_cpu_ms_per_sample'] = {name: 1e3 * used[name] * period / sampled
                                                for name in REALTIME_NODES}
    if busy:
        result['busy_processes'] = busy
    result['latency_ratio_to_odometry'] = (result['latency_ms']['p50']
                                           / result['odometry_latency_ms']['p50'])
    return result


def _recorder_process(bag: pathlib.Path, run_dir: pathlib.Path, domain_id: int):
    from auv_bringup.launcher import executable_path, NodeProcess, write_param_files

    files = write_param_files({'recorder': {
        'output': str(bag), 'topics': [SETPOINT], 'wait_for': [SETPOINT], 'settle_time': 0.3,
        'chunk_size': 65536}}, run_dir)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    log = run_dir / f'{bag.name}.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([str(executable_path('auv_bringup', 'recorder')), '--ros-args',
                                 '--params-file', str(files['recorder'])], env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    return NodeProcess('recorder', proc, log)


def bench_recorder(cfg: BenchConfig, out: pathlib.Path, bench: BenchNode,
                   domain_id: int) -> dict[str, Any]:
    """Zero-loss rate of the recorder node; baseline the in-process BagWriter."""
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from auv_bringup.bag_writer import BagWriter
    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    msg = cv.thrust_to_msg(123_456_789, [10.0, -5.0, 2.5, 0.0, 7.5])
    data = serialize_message(msg)
    n_base = 20000 if not cfg.quick else 2000
    with BagWriter(out / 'recorder' / 'writer_baseline') as writer:
        writer.add_topic(SETPOINT, 'sensor_msgs/msg/JointState')
        t0 = time.perf_counter()
        for i in range(n_base):
            writer.write(SETPOINT, i, data)
        wall = time.perf_counter() - t0
    result: dict[str, Any] = {'bag_writer_msgs_per_s': n_base / wall, 'recorder_ladder': []}
    pub = bench.node.create_publisher(JointState, SETPOINT, qos_for(SETPOINT))
    ready = threading.Event()
    sub = bench.node.create_subscription(Bool, RECORDER_READY,
                                         lambda m: m.data and ready.set(),
                                         qos_for(RECORDER_READY))
    best = 0.0
    try:
        for rate in cfg.recorder_rates:
            n = max(200, int(min(rate, 20000.0) * cfg.recorder_s))
            bag = out / 'recorder' / f'rate_{"max" if math.isinf(rate) else int(rate)}'
            ready.clear()
            node = _recorder_process(bag, out / 'recorder', domain_id)
            try:
                deadline = time.monotonic() + 30.0
                while not (ready.is_set() and pub.get_subscription_count() > 0):
                    if time.monotonic() > deadline or node.proc.poll() is not None:
                        raise RuntimeError(f'recorder for {bag.name} did not get ready; '
                                           f'log {node.log}')
                    time.sleep(0.02)
                period = 0.0 if math.isinf(rate) else 1.0 / rate
                t0 = time.perf_counter()
                for i in range(n):
                    due = t0 + i * period
                    while time.perf_counter() < due:
                        pass
                    pub.publish(msg)
                sent_s = time.perf_counter() - t0
                pub.wait_for_all_acked(Duration(seconds=5.0))
                time.sleep(0.3)
            finally:
                node.stop(timeout=15.0)         # SIGINT: the recorder closes its bag
            meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
            written = int(meta['rosbag2_bagfile_information']['message_count'])
            achieved = n / sent_s
            result['recorder_ladder'].append({'target_msgs_per_s': None if math.isinf(rate)
                                              else rate, 'achieved_msgs_per_s': achieved,
                                              'sent': n, 'written': written})
            if written != n:
                break
            best = max(best, achieved)
    finally:
        bench.node.destroy_subscription(sub)
        bench.node.destroy_publisher(pub)
    result['recorder_msgs_per_s'] = best
    result['recorder_ratio_to_bag_writer'] = best / result['bag_writer_msgs_per_s']
    return result
