"""Bring-up and shutdown an operator can trust (issue 12).

* Ctrl-C (SIGINT) on ``make run`` in each mode: the run stops, one line says where the bag
  and the partial metrics are (no traceback), exit status 130, and ``metrics.json`` covers
  the part that ran.
* SIGKILL of the launcher of a real-time run: every node process it started exits (the
  kernel's parent-death signal), the allocator publishing a zero setpoint first.

The real executables run, on the test domain; the times are measured and reported, the
limits are generous (the machine is shared).
"""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

from graph_util import DOMAIN_ID, ROOT, ros_context, ros_env, spin_until
import numpy as np
import pytest


def _python(args, log: pathlib.Path) -> subprocess.Popen:
    """``python <args>`` in the workspace environment (env.sh), output to ``log``."""
    cmd = f'source "{ROOT}/env.sh" && exec "{sys.executable}" ' + ' '.join(args)
    out = open(log, 'w')  # noqa: SIM115 (closed when the process ends)
    return subprocess.Popen(['bash', '-c', cmd], env=ros_env(), stdout=out,
                            stderr=subprocess.STDOUT, start_new_session=True)


def _wait_for(predicate, timeout: float, step: float = 0.1) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


def _text(path: pathlib.Path) -> str:
    try:
        return path.read_text(errors='replace')
    except OSError:
        return ''


def _started(mode: str, out: pathlib.Path, log: pathlib.Path) -> bool:
    """The run is under way: simulated time has advanced past the start."""
    if mode == 'inprocess':                    # the progress bar's second line (>= 10 %)
        return _text(log).count('%') >= 2
    plant = _text(out / 'logs' / 'plant.log')
    if mode == 'graph':
        return 'progress: t = 5.00 s' in plant
    return 'plant ready' in plant and 'recording' in _text(out / 'logs' / 'recorder.log')


@pytest.mark.graph
@pytest.mark.parametrize('mode', ['inprocess', 'graph', 'realtime'])
def test_ctrl_c_on_run_gives_one_line_and_partial_metrics(mode, tmp_path, report):
    out, log = tmp_path / 'run', tmp_path / 'run.log'
    proc = _python(['-m', 'auv_bringup.run', '--scenario', 'case1_wave', '--controller',
                    'mpc_qp_ntsmc', '--mode', mode, '--out', str(out), '--no-figures'], log)
    try:
        assert _wait_for(lambda: _started(mode, out, log) or proc.poll() is not None, 300.0)
        assert proc.poll() is None, _text(log)
        if mode == 'realtime':
            time.sleep(5.0)                    # a few seconds of closed loop
        nodes = _children(proc.pid)           # the graph's node processes; in process the
        commands = [_command(p) for p in nodes]   # bag's writer (auv_bringup.bag_process)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        assert _wait_for(lambda: not any(_alive(p) for p in nodes), 30.0, step=0.02)
        graph_stop_s = time.monotonic() - t0
        status = proc.wait(120.0)
        stop_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = _text(log)
    report(f'Ctrl-C on make run ({mode})', {
        'nodes': len(nodes), 'graph_stopped_s': graph_stop_s, 'exit_after_sigint_s': stop_s,
        'status': status})
    if mode == 'inprocess':
        assert len(nodes) == 1 and 'auv_bringup.bag_process' in commands[0], commands
    else:
        assert len(nodes) == 6, commands
    assert status == 130, text
    assert 'Traceback' not in text, text
    last = [line for line in text.splitlines() if line.strip()][-1]
    assert last.startswith('interrupted at t = '), text
    assert str(out / 'bag') in last and str(out / 'metrics.json') in last
    record = json.loads((out / 'metrics.json').read_text())
    assert record['interrupted'] is True
    t_end = record['metrics']['t_end']
    assert 0.0 < t_end < 100.0
    if mode != 'realtime':
        assert t_end >= 5.0 - 1e-9            # the part that ran is in the bag
    if mode == 'graph':                        # every node stopped by the launcher, cleanly
        for name in ('plant', 'guidance', 'velocity_controller', 'allocator', 'recorder'):
            assert 'Traceback' not in _text(out / 'logs' / f'{name}.log'), name
        assert 'bag closed' in _text(out / 'logs' / 'recorder.log')


def _children(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc)."""
    kids = []
    for entry in pathlib.Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(')') + 2:].split()
        if int(fields[1]) == pid:
            kids.append(int(entry.name))
    return kids


def _command(pid: int) -> str:
    """The command line of ``pid`` ('' once it has gone)."""
    try:
        return (pathlib.Path('/proc') / str(pid) / 'cmdline').read_bytes().replace(
            b'\0', b' ').decode(errors='replace')
    except OSError:
        return ''


def _alive(pid: int) -> bool:
    """Running (a zombie has exited: it only waits to be reaped)."""
    try:
        stat = pathlib.Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat[stat.rindex(')') + 2] != 'Z'


@pytest.mark.graph
def test_sigkill_of_the_launcher_stops_every_node_with_zero_thrust(tmp_path, report):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from auv_msgs_py.qos import qos_for

    run_dir, log = tmp_path / 'launch', tmp_path / 'launch.log'
    received: list[tuple[float, np.ndarray]] = []
    with ros_context(DOMAIN_ID) as ctx:
        node = Node('setpoint_probe', context=ctx)
        node.create_subscription(
            JointState, '/auv/thrusters/setpoint',
            lambda m: received.append((time.monotonic(), np.asarray(m.effort, dtype=float))),
            qos_for('/auv/thrusters/setpoint'))
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        launcher = _python(['-m', 'auv_bringup.launcher', '--scenario', 'case1_wave',
                            '--controller', 'mpc_qp_ntsmc', '--mode', 'realtime',
                            '--run-dir', str(run_dir), '--bag', str(tmp_path / 'bag')], log)
        kids: list[int] = []
        try:
            # The loop is closed: non-zero setpoints arrive from the allocator.
            assert spin_until(node, executor, lambda: sum(
                np.any(e != 0.0) for _, e in received) > 50, 300.0), _text(log)
            kids = _children(launcher.pid)
            assert len(kids) == 6, kids       # recorder, disturbance, allocator, ... plant
            names = {pid: pathlib.Path(_text(pathlib.Path(f'/proc/{pid}/cmdline'))
                                       .split('\0')[1]).name for pid in kids}
            t_kill = time.monotonic()
            launcher.send_signal(signal.SIGKILL)
            launcher.wait(10.0)
            gone_at: dict[int, float] = {}

            def all_gone() -> bool:
                for pid in kids:
                    if pid not in gone_at and not _alive(pid):
                        gone_at[pid] = time.monotonic() - t_kill
                return len(gone_at) == len(kids)

            assert spin_until(node, executor, all_gone, 30.0), \
                f'still running: {[p for p in kids if p not in gone_at]}'
            spin_until(node, executor, lambda: False, 0.5)     # late deliveries
        finally:
            for pid in kids:                   # never leave a node behind, even on failure
                if _alive(pid):
                    os.kill(pid, signal.SIGKILL)
            if launcher.poll() is None:
                launcher.kill()
                launcher.wait()
        node.destroy_node()
    after = [e for t, e in received if t >= t_kill]
    report('SIGKILL of the launcher (real time)', {
        'nodes': len(kids), 'last_node_gone_s': max(gone_at.values()),
        'first_node_gone_s': min(gone_at.values()), 'setpoints_after_kill': len(after),
        **{f'{names[pid]}_gone_s': t for pid, t in gone_at.items()}})
    allocator_log = _text(run_dir / 'logs' / 'allocator.log')
    tail = '\n'.join(allocator_log.splitlines()[-8:])
    assert 'SIGTERM: shutting down' in allocator_log, tail
    assert 'shutdown: zero thrust published' in allocator_log, tail
    assert after, 'no setpoint after the kill'
    np.testing.assert_array_equal(after[-1], np.zeros(5), tail)   # the last word: zero thrust
    for name in ('plant', 'guidance', 'velocity_controller', 'allocator', 'disturbance',
                 'recorder'):
        assert 'Traceback' not in _text(run_dir / 'logs' / f'{name}.log'), name


_TEARDOWN = """
import sys, time
from auv_msgs_py.node_main import teardown
calls = []
class Part:
    def __init__(self, name, block):
        self.name, self.block = name, block
    def __call__(self):
        calls.append(self.name)
        if self.block:
            time.sleep(60.0)
executor, node = Part('executor', sys.argv[1] == 'executor'), Part('node', False)
executor.shutdown, node.destroy_node = executor, node
teardown(executor, node, Part('rclpy', False), status=3, limit=0.5)
print(' '.join(calls), flush=True)
time.sleep(1.0)                      # the watchdog was cancelled: nothing ends the process
print('returned', flush=True)
"""


@pytest.mark.parametrize('blocked', ['none', 'executor'])
def test_a_blocked_rclpy_teardown_exits_with_the_node_status(blocked):
    """node_main.teardown: executor shutdown, node destruction, rclpy shutdown in that order;
    when one of them blocks past the limit the process exits with the node's status and one
    line on stderr (the launcher would otherwise SIGKILL it, failing the run)."""
    env = ros_env()
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT / 'src' / 'auv_msgs_py'),
                                                      env.get('PYTHONPATH')]))
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, '-c', _TEARDOWN, blocked], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=30.0)
    elapsed = time.monotonic() - t0
    if blocked == 'none':
        assert done.returncode == 0, done.stderr
        assert done.stdout.split('\n')[:2] == ['executor node rclpy', 'returned']
    else:
        assert done.returncode == 3 and done.stdout == '', (done.returncode, done.stdout)
        assert '[shutdown] rclpy teardown blocked for 0.5 s: exiting with status 3' in done.stderr
        assert elapsed < 20.0                  # not the 60 s the executor would have blocked
