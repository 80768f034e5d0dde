"""Fault injection on the real-time graph (separate processes over DDS on loopback).

Faults: the guidance node killed and restarted mid-run, a 1 kHz flood of malformed wrenches,
odometry stopping (plant killed), a thruster stuck at zero, corrupt parameter files. The
graph keeps running where it should and the thrust reaches the safe output (zero) within two
control periods of the fault (issue 6); every number measured here is printed in the
summary line, with the stale periods the nodes reported while no fault was injected.

What a fault costs is judged on the times the allocator published its setpoints (their DDS
source timestamps), never on when this test's probe got round to them: the probe runs at
normal priority beside four ``SCHED_FIFO`` nodes on two cores and may receive in bursts
seconds late. Every wait is a predicate with a generous limit; the probe has "caught up" with
a time once it holds a ``/diagnostics`` report of the allocator published after it.
"""

import dataclasses
import signal
import time

from graph_util import ros_context, start_node, stop
import numpy as np
import pytest

from auv_bringup.bag_io import read_bag
from auv_bringup.launcher import graph_parameters, NODES, REALTIME_NODES, scheduling_env
from auv_bringup.scenario import load_controller, load_scenario, node_parameters

pytestmark = pytest.mark.graph

#: Issue 6: the safe output within this many control periods of a fault.
SAFE_WITHIN_PERIODS = 2
#: Malformed wrenches sent in the flood (at most one per millisecond).
FLOOD_MESSAGES = 1000
#: Running time without faults before the first one [s], over which stale periods are counted.
NORMAL_S = 5.0
STATUS = {'guidance': '/auv/guidance/status',
          'velocity_controller': '/auv/velocity_controller/status',
          'allocator': '/auv/thrusters/status'}


class Probe:
    """Test-side node: records setpoints and stale flags with their times.

    Times are system-clock ns: ``published`` when the allocator wrote the sample (its DDS
    source timestamp: when the graph's output took that value), ``received`` when it reached
    this process (DDS reception time, so it does not depend on when the test gets round to
    spinning; it includes the hop to this normal-priority process).
    """

    def __init__(self, ctx):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from auv_msgs_py import conversions as cv
        from auv_msgs_py.qos import qos_for

        self.cv = cv
        self.node = Node('fault_probe', context=ctx)
        self.setpoints = []                  # (received, published, thrust, stamp)
        self.stale = {name: [] for name in STATUS}   # (received, stale flag)
        self.reports = []                    # published times of the allocator's reports
        self.node.create_subscription(cv.JointState, '/auv/thrusters/setpoint',
                                      self._on_setpoint, qos_for('/auv/thrusters/setpoint'))
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m, info: self.reports.extend(
                info['source_timestamp'] for st in m.status if 'allocator' in st.name),
            qos_for('/diagnostics'))
        for name, topic in STATUS.items():
            self.node.create_subscription(
                cv.Float64MultiArray, topic,
                lambda m, info, name=name: self.stale[name].append(
                    (info['received_timestamp'], cv.status_from_msg(m)['stale'][0] == 1.0)),
                qos_for(topic))
        self.pub_wrench = self.node.create_publisher(cv.WrenchStamped, '/auv/wrench_cmd',
                                                     qos_for('/auv/wrench_cmd'))
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)

    def _on_setpoint(self, msg, info):
        stamp, thrust = self.cv.thrust_from_msg(msg)
        self.setpoints.append((info['received_timestamp'], info['source_timestamp'], thrust,
                               stamp))

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.002)

    def wait_for(self, predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.ex.spin_once(timeout_sec=0.01)
        return predicate()

    def thrusting_since(self, t0_ns):
        """A non-zero setpoint published after ``t0_ns`` has been received."""
        return any(t > t0_ns and np.any(np.abs(a) > 1e-9) for _, t, a, _ in self.setpoints)

    def caught_up(self, t_ns):
        """A ``/diagnostics`` report of the allocator published after ``t_ns`` has arrived."""
        return any(t > t_ns for t in self.reports)

    def settle(self, t_ns, quiet=0.5, timeout=60.0):
        """Wait until caught up with ``t_ns`` and no setpoint has arrived for ``quiet`` s.

        After a fault the allocator publishes its safe output once and then nothing, so the
        quiet spell means the probe has taken every setpoint it was sent (its backlog can be
        seconds long under load; the report alone only shows that the probe is spinning).
        """
        end = time.monotonic() + timeout
        assert self.wait_for(lambda: self.caught_up(t_ns), timeout), \
            f'the probe got no allocator report within {timeout} s'
        count, since = len(self.setpoints), time.monotonic()
        while time.monotonic() - since < quiet:
            assert time.monotonic() < end, f'setpoints kept arriving for {timeout} s'
            self.ex.spin_once(timeout_sec=0.01)
            if len(self.setpoints) != count:
                count, since = len(self.setpoints), time.monotonic()

    def zero_after(self, t0_ns, column=0):
        """Seconds from ``t0_ns`` to the onset of the all-zero setpoints that last to the end
        (0 if the output was zero already), by publication (column 1) or reception (0) time;
        None if thrust is still commanded at the end."""
        rows = sorted((s[column], not np.any(s[2])) for s in self.setpoints)
        if not rows or not rows[-1][1]:
            return None
        onset = len(rows)
        while onset > 0 and rows[onset - 1][1]:
            onset -= 1
        return max(0.0, (rows[onset][0] - t0_ns) * 1e-9)

    def stale_onsets(self, t0_ns, t1_ns):
        """Per node: how many times its status turned to stale between the two times."""
        out = {}
        for name, flags in self.stale.items():
            was = [f for t, f in flags if t < t0_ns][-1:] or [False]
            count, prev = 0, was[0]
            for t, f in flags:
                if t0_ns <= t < t1_ns:
                    count += f and not prev
                    prev = f
            out[name] = count
        return out

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def start_graph(tmp_path, params, mode):
    procs = {}
    for name, package, exe in NODES:
        if name in params:
            procs[name] = start_node(package, exe, name, params[name], tmp_path,
                                     env=scheduling_env(name, mode))
    return procs


def kill(proc):
    """SIGKILL; returns the system time [ns] just before it."""
    t = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    return t


def realtime_priority_missing(tmp_path, names):
    """The control-path nodes whose log does not show ``SCHED_FIFO`` granted."""
    return [n for n in names
            if 'scheduling: SCHED_FIFO' not in (tmp_path / f'{n}.log').read_text()]


def test_faults_on_the_realtime_graph(tmp_path, report):
    scenario = dataclasses.replace(load_scenario('case1_none'), duration=600.0)
    bag = tmp_path / 'bag'
    params = graph_parameters(node_parameters(scenario, load_controller('mpc_qp_ntsmc'),
                                              'realtime'), bag, None, 'realtime')
    params['recorder']['wait_for'] = ['/auv/odometry']
    period = params['plant']['dt']                  # the control period: one odometry sample
    safe_within = SAFE_WITHIN_PERIODS * period
    procs = start_graph(tmp_path, params, 'realtime')
    summary = {'safe_within_s': safe_within}
    try:
        with ros_context() as ctx:
            probe = Probe(ctx)
            assert probe.wait_for(lambda: probe.thrusting_since(0), 60.0), 'no thrust'
            no_fifo = realtime_priority_missing(tmp_path, REALTIME_NODES)
            t_running = time.time_ns()
            probe.spin(NORMAL_S)                        # no fault: stale periods are spurious
            # 1. guidance killed: zero thrust, then restart and resume
            t_kill = kill(procs['guidance'])
            probe.settle(t_kill + 1_000_000_000)
            spurious = probe.stale_onsets(t_running, t_kill)
            summary['guidance_killed_to_zero_s'] = probe.zero_after(t_kill, 1)
            summary['guidance_killed_to_zero_at_probe_s'] = probe.zero_after(t_kill)
            assert summary['guidance_killed_to_zero_s'] is not None, \
                'thrust still commanded 1 s after the guidance died'
            t_restart = time.time_ns()
            procs['guidance'] = start_node('auv_guidance_mpc', 'guidance', 'guidance',
                                           params['guidance'], tmp_path,
                                           log=tmp_path / 'guidance2.log',
                                           env=scheduling_env('guidance', 'realtime'))
            assert probe.wait_for(lambda: probe.thrusting_since(t_restart), 90.0), \
                'no thrust after the guidance restarted'
            summary['guidance_restart_to_thrust_s'] = (min(
                t for _, t, a, _ in probe.setpoints if t > t_restart and np.any(a))
                - t_restart) * 1e-9
            # 2. a flood of 1000 malformed wrenches at up to 1 kHz: rejected, the graph runs on
            bad = probe.cv.wrench_to_msg(0, np.zeros(5))
            bad.wrench.force.x = float('nan')
            t_flood = time.monotonic()
            t_flood_ns = time.time_ns()
            sent = 0
            while sent < FLOOD_MESSAGES:          # at most 1 kHz (slower when the probe is
                probe.pub_wrench.publish(bad)     # starved of CPU), without spinning
                sent += 1
                time.sleep(max(0.0, t_flood + sent * 1e-3 - time.monotonic()))
            t_flood_end_ns = time.time_ns()
            summary['flood_messages'] = sent
            summary['flood_s'] = time.monotonic() - t_flood
            assert probe.wait_for(lambda: probe.thrusting_since(t_flood_end_ns), 60.0), \
                'no thrust after the flood'
            assert all(p.poll() is None for p in procs.values()), 'a node died in the flood'
            # 3. odometry stops (plant killed): zero thrust
            t_stop = kill(procs['plant'])
            probe.settle(t_stop + 1_000_000_000)
            summary['odometry_lost_to_zero_s'] = probe.zero_after(t_stop, 1)
            summary['odometry_lost_to_zero_at_probe_s'] = probe.zero_after(t_stop)
            summary['odometry_lost_last_thrust_stamp_s'] = max(
                (stamp - t_stop) * 1e-9 for _, _, a, stamp in probe.setpoints if np.any(a))
            assert summary['odometry_lost_to_zero_s'] is not None, \
                'thrust still commanded 1 s after the odometry stopped'
            summary['normal_running_s'] = (t_kill - t_running) * 1e-9
            for name, count in spurious.items():
                summary[f'spurious_stale_{name}'] = count
            flood = probe.stale_onsets(t_flood_ns, t_stop)
            summary['stale_in_flood_window'] = sum(flood.values())
            setpoints = list(probe.setpoints)
            probe.close()
        alive = [n for n, p in procs.items() if n != 'plant' and p.poll() is not None]
        assert not alive, f'{alive} exited during the faults'
    finally:
        codes = {n: stop(p) for n, p in procs.items()}
    assert all(codes[n] in (0, -2) for n in codes if n != 'plant'), codes
    alloc_log = (tmp_path / 'allocator.log').read_text()
    flood_lines = alloc_log.count('rejected wrench: wrench: expected shape (6,) of finite numbers')
    summary['flood_log_lines'] = flood_lines
    # throttled to one line a second, not one line per message
    assert 1 <= flood_lines <= 2 + summary['flood_s'], summary
    contents = read_bag(bag)                          # the bag survived every fault
    assert not contents.truncated
    recorded = contents['/auv/thrusters/setpoint'].stamps
    received = [stamp for *_, stamp in setpoints if min(recorded) <= stamp <= max(recorded)]
    summary['recorded_setpoints'] = len(recorded)
    summary['received_setpoints'] = len(setpoints)
    # No hole in the bag: what the probe received between the bag's first and last setpoint
    # is in it (the recorder matches the allocator later than the probe, and stops first).
    assert len(set(received) & set(recorded)) >= 0.95 * len(set(received))
    report('faults on the real-time graph', summary)
    # The deadline of issue 6 holds only where the control path runs at real-time priority.
    if no_fifo:
        pytest.skip(f'SCHED_FIFO not granted to {no_fifo}: the {safe_within * 1e3:.0f} ms '
                    f'bound was not checked (measured: {summary})')
    assert summary['guidance_killed_to_zero_s'] <= safe_within, summary
    assert summary['odometry_lost_to_zero_s'] <= safe_within, summary


def test_thruster_stuck_at_zero_is_reported_with_the_allocators_latency(tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    proc = start_node('auv_thrust_alloc', 'allocator', 'allocator',
                      {'auto_arm': True, 'enabled': [True, True, False, True, True]}, tmp_path)
    got = []
    try:
        with ros_context() as ctx:
            node = Node('stuck_probe', context=ctx)
            pub = node.create_publisher(cv.WrenchStamped, '/auv/wrench_cmd',
                                        qos_for('/auv/wrench_cmd'))
            node.create_subscription(cv.Float64MultiArray, '/auv/thrusters/status',
                                     lambda m: got.append((time.time_ns(),
                                                           cv.status_from_msg(m))),
                                     qos_for('/auv/thrusters/status'))
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            end = time.monotonic() + 20
            while not got and time.monotonic() < end:               # stamped now (ROS time)
                pub.publish(cv.wrench_to_msg(node.get_clock().now().nanoseconds,
                                             [0.0, 40.0, 0.0, 0.0, 10.0]))
                ex.spin_once(timeout_sec=0.05)
            ex.shutdown()
            node.destroy_node()
    finally:
        stop(proc)
    received_ns, status = got[0]
    assert status['degraded'][0] == 1.0
    assert status['thrust'][2] == 0.0                        # the stuck one holds 0 N
    np.testing.assert_allclose(status['tau_achieved'][4], 10.0, atol=1e-9)  # yaw kept exact
    assert status['shortfall'][1] > 0.0                      # sway force sacrificed
    # the allocator's own latency figure (real time): the wrench was stamped when sent, so
    # its publication lies between that stamp and the status' arrival here
    sent_s = status['stamp'][0]
    assert 0.0 <= status['latency'][0] <= (received_ns * 1e-9 - sent_s) + 1e-6, status


@pytest.mark.parametrize('node, package, exe, params, text', [
    ('guidance', 'auv_guidance_mpc', 'guidance', {'method': 'lqr'}, "method: expected 'mpc'"),
    ('guidance', 'auv_guidance_mpc', 'guidance', {'trajectory.kind': 'spiral'}, 'spiral'),
    ('velocity_controller', 'auv_velocity_ntsmc', 'velocity_controller',
     {'ntsmc.alpha': 4}, 'alpha'),
    ('velocity_controller', 'auv_velocity_ntsmc', 'velocity_controller',
     {'ntsmc.k.surge': 0.0}, 'parameter ntsmc.k.surge = 0.0: outside'),  # K > 0
    ('velocity_controller', 'auv_velocity_ntsmc', 'velocity_controller', {'law': 'magic'},
     'law: expected one of'),
    ('allocator', 'auv_thrust_alloc', 'allocator', {'saturation': 'wild'}, 'mode'),
    ('disturbance', 'auv_dynamics', 'disturbance', {'kind': 'tornado'}, "'tornado'"),
])
def test_bad_parameters_stop_startup_with_a_named_message(tmp_path, node, package, exe,
                                                          params, text):
    proc = start_node(package, exe, node, params, tmp_path)
    assert proc.wait(30) == 2
    log = (tmp_path / f'{node}.log').read_text()
    assert '[startup error]' in log and text in log and 'Traceback' not in log


def test_corrupt_parameter_file_is_refused(tmp_path):
    import subprocess

    from graph_util import executable, ROOT, ros_env

    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant:\n  ros__parameters:\n    dt: [0.01\n')
    proc = subprocess.run(['bash', '-c', f'source "{ROOT}/env.sh" && exec '
                           f'"{executable("auv_dynamics", "plant")}" --ros-args '
                           f'--params-file {bad}'], env=ros_env(), capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    out = proc.stdout + proc.stderr
    assert '[startup error]' in out and 'Traceback' not in out


def test_truncated_bag_to_analysis_and_replay(tmp_path):
    """A bag cut off by a crash: analyze salvages what is left, replay refuses clearly."""
    import subprocess

    from graph_util import ROOT, ros_env

    from auv_bringup.run import run_one

    scenario = dataclasses.replace(load_scenario('case1_none'), duration=3.0)
    run_one(scenario, load_controller('pd_pd'), 'inprocess', tmp_path / 'run', figures=False,
            progress=False)
    (mcap_file,) = (tmp_path / 'run' / 'bag').glob('*.mcap')
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[: int(0.6 * len(data))])          # the crash

    def tool(cmd):
        return subprocess.run(['bash', '-c', f'source "{ROOT}/env.sh" && exec {cmd}'],
                              env=ros_env(), capture_output=True, text=True, timeout=120)

    analyze = tool(f'"{ROOT}/install/auv_bringup/lib/auv_bringup/analyze" '
                   f'{tmp_path / "run" / "bag"} --out {tmp_path / "an"} --no-figures --mae-from 0')
    assert analyze.returncode == 0, analyze.stdout + analyze.stderr
    assert 'warning' in analyze.stderr.lower() and 'Traceback' not in analyze.stderr
    replay = tool(f'"{ROOT}/install/auv_bringup/lib/auv_bringup/replay" '
                  f'{tmp_path / "run" / "bag"}')
    assert replay.returncode == 2
    assert replay.stderr.startswith('error:') and 'Traceback' not in replay.stderr
