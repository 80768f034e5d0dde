"""The README's commands, run exactly as written (read from README.md, so they cannot drift).

"Starting nodes by hand": each ``ros2 run <pkg> <exe> ARGS`` line of the block is started as
``install/<pkg>/lib/<pkg>/<exe> ARGS`` (what ``ros2 run`` starts; there is no ``ros2`` here)
from the workspace root; the test sees thruster setpoints reach the plant and the plant's
time advance. "Other tools": the example block runs as a bash script after ``source
env.sh``, in a scratch directory.
"""

import os
import pathlib
import re
import shlex
import subprocess

from graph_util import ros_context, ros_env, spin_until, stop
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
STEP_NS = 10_000_000           # the plant's sample time, 10 ms
SPAN_NS = 200 * STEP_NS         # plant time the observer must see pass: 2 s


def bash_block(after: str) -> list[str]:
    """Lines of the first ```bash block after the README text ``after``."""
    text = (ROOT / 'README.md').read_text()
    start = text.find(after)
    assert start >= 0, f'README.md: {after!r} not found'
    match = re.search(r'```bash\n(.*?)```', text[start:], re.S)
    assert match, f'README.md: no bash block after {after!r}'
    return [line for line in match.group(1).splitlines() if line.strip()]


def by_hand_lines() -> list[str]:
    text = (ROOT / 'README.md').read_text()
    section = text[text.index('## Starting nodes by hand'):]
    section = section[:section.index('\n## ', 3)]
    for block in re.findall(r'```bash\n(.*?)```', section, re.S):
        lines = [line for line in block.splitlines() if line.strip()]
        if lines and all(line.startswith('ros2 run ') for line in lines):
            return lines
    raise AssertionError('README.md: no block of `ros2 run` lines under "Starting nodes by hand"')


def installed_command(line: str) -> list[str]:
    """``ros2 run <pkg> <exe> ARGS`` -> ``install/<pkg>/lib/<pkg>/<exe> ARGS``."""
    words = shlex.split(line, comments=True)
    assert words[:2] == ['ros2', 'run'] and len(words) >= 4, line
    package, exe = words[2], words[3]
    path = ROOT / 'install' / package / 'lib' / package / exe
    assert path.exists(), f'{line}: {path} missing (run `make setup`)'
    return [str(path), *words[4:]]


def test_the_by_hand_block_starts_the_five_nodes():
    names = [shlex.split(line)[3] for line in by_hand_lines()]
    assert sorted(names) == ['allocator', 'disturbance', 'guidance', 'plant',
                             'velocity_controller']


def test_the_by_hand_commands_run_a_graph(tmp_path):
    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    procs = []
    setpoints, stamps = [], []
    try:
        with ros_context() as ctx:
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.node import Node

            # the observer subscribes before the nodes start, but the plant starts stepping at
            # its first odometry subscriber, and that may be a node matched before the
            # observer (on a loaded CI machine the observer's first sample was t = 2.95 s):
            # so the test counts plant time from the first sample the observer sees
            node = Node('readme_observer', context=ctx)
            node.create_subscription(cv.JointState, '/auv/thrusters/setpoint',
                                     lambda m: setpoints.append(cv.thrust_from_msg(m)[0]),
                                     qos_for('/auv/thrusters/setpoint'))
            node.create_subscription(cv.Odometry, '/auv/odometry',
                                     lambda m: stamps.append(cv.odometry_from_msg(m)[0]),
                                     qos_for('/auv/odometry'))
            for k, line in enumerate(by_hand_lines()):
                cmd = f'source "{ROOT}/env.sh" && exec {shlex.join(installed_command(line))}'
                log = open(tmp_path / f'node{k}.log', 'w')  # noqa: SIM115 (closed at exit)
                procs.append(subprocess.Popen(['bash', '-c', cmd], cwd=ROOT, env=ros_env(),
                                              stdout=log, stderr=subprocess.STDOUT,
                                              start_new_session=True))
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            ok = spin_until(node, ex, lambda: stamps and max(stamps) - min(stamps) >= SPAN_NS
                            and setpoints, timeout=180.0)
            ex.shutdown()
            node.destroy_node()
        crashed = [line for line, p in zip(by_hand_lines(), procs, strict=True)
                   if p.poll() is not None]
    finally:
        for p in reversed(procs):
            stop(p)
    logs = '\n'.join(f.read_text()[-800:] for f in sorted(tmp_path.glob('node*.log')))
    first, last = (min(stamps), max(stamps)) if stamps else (0, 0)
    assert ok, f'the graph did not advance by 2 s (odometry seen from {first * 1e-9:.2f} s ' \
               f'to {last * 1e-9:.2f} s, {len(setpoints)} setpoints):\n{logs}'
    assert not crashed, crashed
    # every setpoint answers an odometry sample (lockstep: the plant steps on them), and the
    # plant has stepped through every 10 ms sample of those 2 s (reliable QoS, depth 1000:
    # once matched, the observer misses none)
    seen = set(stamps)
    assert {s for s in setpoints if s >= first} <= seen
    missing = set(range(first, last + 1, STEP_NS)) - seen
    assert not missing, f'{len(missing)} samples missing, first: {sorted(missing)[:5]}'


def test_the_other_tools_run_as_written(tmp_path):
    lines = bash_block('**Other tools**')
    assert lines[0] == 'source env.sh', lines
    assert [shlex.split(line)[0] for line in lines[1:]] == ['launch_graph', 'analyze',
                                                            'replay']
    (tmp_path / 'env.sh').symlink_to(ROOT / 'env.sh')     # `source env.sh` from a checkout
    env = {k: v for k, v in ros_env().items() if k != 'VIRTUAL_ENV'}
    env['PATH'] = os.defpath                                # nothing of ours on PATH before
    proc = subprocess.run(['bash', '-c', 'set -e\n' + '\n'.join(lines)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f'{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}'
    bag = tmp_path / 'bags' / 'example' / 'bag'
    assert (bag / 'metadata.yaml').exists()
    assert list((tmp_path / 'bags' / 'example' / 'analysis').glob('*/metrics.json'))


@pytest.mark.parametrize('line', ['ros2 run auv_dynamics plant --ros-args -p dt:=0.01',
                                  'ros2 run auv_bringup recorder  # a comment'])
def test_installed_command_mapping(line):
    cmd = installed_command(line)
    assert pathlib.Path(cmd[0]).relative_to(ROOT / 'install').parts[1:3] == (
        'lib', shlex.split(line)[2])
    assert '#' not in ' '.join(cmd)
