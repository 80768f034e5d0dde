"""The workspace is laid out so that `ros2 run <package> <executable>` finds everything."""

import ast
import configparser
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (ROOT / 'src').iterdir() if (p / 'package.xml').exists())
DESIGN_CARD = {'auv_dynamics', 'auv_guidance_mpc', 'auv_velocity_ntsmc', 'auv_thrust_alloc',
               'auv_msgs_py'}


def console_scripts(pkg):
    tree = ast.parse((ROOT / 'src' / pkg / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return [ast.literal_eval(e).split('=')[0].strip() for e in value.elts]
    return []


def test_design_card_packages_exist():
    assert DESIGN_CARD <= set(PACKAGES)


@pytest.mark.parametrize('pkg', PACKAGES)
def test_package_layout(pkg):
    d = ROOT / 'src' / pkg
    root = ET.parse(d / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == pkg
    assert root.find('export').findtext('build_type') == 'ament_python'
    assert (d / 'resource' / pkg).exists()
    cfg = configparser.ConfigParser()
    cfg.read(d / 'setup.cfg')
    assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'
    assert cfg['develop']['script_dir'] == f'$base/lib/{pkg}'


@pytest.mark.parametrize('pkg', PACKAGES)
def test_first_party_imports_are_declared_dependencies(pkg):
    """Every other package of the workspace a module imports is an exec_depend."""
    d = ROOT / 'src' / pkg
    deps = {e.text for e in ET.parse(d / 'package.xml').getroot().iter('exec_depend')}
    used = set()
    for path in (d / pkg).glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                used.add(node.module.split('.')[0])
            elif isinstance(node, ast.Import):
                used.update(a.name.split('.')[0] for a in node.names)
    missing = (used & set(PACKAGES)) - deps - {pkg}
    assert not missing, f'{pkg} imports {sorted(missing)} without <exec_depend>'


@pytest.mark.parametrize('pkg', PACKAGES)
def test_installed_executables_and_ament_index(pkg):
    """The lookup `ros2 run` does: ament index -> prefix -> lib/<pkg>/<exe>."""
    install = ROOT / 'install'
    if not install.exists():
        pytest.fail('install/ missing: run `make setup` first')
    code = (
        'import sys\n'
        'from ament_index_python.packages import get_package_prefix, '
        'get_package_share_directory\n'
        f'print(get_package_prefix({pkg!r}))\n'
        f'print(get_package_share_directory({pkg!r}))\n')
    out = subprocess.run(['bash', '-c', f'source "{ROOT}/env.sh" && python -c "$0"', code],
                         capture_output=True, text=True, check=True).stdout.split()
    prefix, share = map(pathlib.Path, out)
    assert prefix == install / pkg
    assert (share / 'package.xml').exists()
    for exe in console_scripts(pkg):
        path = prefix / 'lib' / pkg / exe
        assert path.exists() and path.stat().st_mode & 0o111, path


LIBRARY_MODULES = sorted(
    f'{p.parent.name}.{p.stem}' for pkg in PACKAGES if pkg != 'auv_msgs_py'
    for p in (ROOT / 'src' / pkg / pkg).glob('*.py')
    # ROS-side tools of auv_bringup (they start processes or serialize with rclpy; run_trace
    # is the in-process runner's in-memory bag and bag_encoders its CDR, both keyed by the
    # message builders they mirror):
    if not p.stem.endswith('_node') and p.stem not in ('__init__', 'launcher', 'inprocess',
                                                        'replay', 'run', 'paper', 'bench',
                                                        'run_trace', 'bag_encoders'))


@pytest.mark.parametrize('module', LIBRARY_MODULES)
def test_libraries_do_not_import_rclpy(module):
    paths = [str(ROOT / 'src' / pkg) for pkg in PACKAGES]
    code = (f'import sys; sys.path[:0] = {paths!r}; import {module}; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "nav_msgs", "geometry_msgs", "sensor_msgs", "std_msgs")]; '
            'print(bad); sys.exit(1 if bad else 0)')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_staleness_policy():
    from auv_msgs_py.input_guards import Freshness, Staleness

    w = Staleness(0.05)
    assert not w.check(10**9)                   # no input yet: nothing to time out
    assert w.fresh(0) is Freshness.FRESH        # no stamp: judged by arrival
    assert w.deadline_ns == 50_000_000
    assert not w.check(50_000_000)              # exactly the timeout: still fresh
    assert w.check(50_000_001) and w.stale      # just past it: stale, reported once
    assert not w.check(60_000_000)
    assert w.fresh(70_000_000) is Freshness.RESUMED and not w.stale   # the next input ends it
    with pytest.raises(ValueError, match='timeout'):
        w.set_timeout(0.0)


def test_staleness_judges_the_age_of_the_data():
    from auv_msgs_py.input_guards import Freshness, Staleness

    s = 1_700_000_000_000_000_000                # a ROS time [ns]
    w = Staleness(0.017)
    assert w.fresh(s + 4_000_000, s) is Freshness.FRESH   # processed 4 ms after its stamp
    assert w.last_ns == s and w.deadline_ns == s + 17_000_000   # stamp + timeout, not arrival
    assert not w.check(s + 17_000_000)
    assert w.check(s + 17_000_001) and w.stale
    # a queued sample (its producer died) processed 17.5 ms after its stamp: late, not fresh
    assert w.fresh(s + 27_500_000, s + 10_000_000) is Freshness.LATE
    assert w.stale and w.last_ns == s and not w.check(s + 27_500_000)
    # exactly the timeout old: counts (the boundary of check), and ends the stale period
    assert w.fresh(s + 37_000_000, s + 20_000_000) is Freshness.RESUMED
    assert not w.stale and w.deadline_ns == s + 37_000_000
    # a stamp from the future counts from its processing time: it cannot extend its life
    assert w.fresh(s + 40_000_000, s + 90_000_000) is Freshness.FRESH
    assert w.last_ns == s + 40_000_000 and w.deadline_ns == s + 57_000_000
    # an older (but not late) sample does not move the deadline back
    assert w.fresh(s + 41_000_000, s + 35_000_000) is Freshness.FRESH
    assert w.last_ns == s + 40_000_000
    w.set_timeout(0.005)                         # the deadline moves with the timeout
    assert w.deadline_ns == s + 45_000_000
    assert w.check(s + 45_000_001)


class _FakeTimer:
    def __init__(self, period_ns, callback):
        self.timer_period_ns, self.callback = period_ns, callback
        self.armed_at = None                     # clock time of the last reset; None: cancelled

    def reset(self):
        self.armed_at = self.clock.now().nanoseconds

    def cancel(self):
        self.armed_at = None

    @property
    def fires_at(self):
        return None if self.armed_at is None else self.armed_at + self.timer_period_ns


class _FakeNode:
    """What InputWatchdog uses of an rclpy node: a settable clock, a timer, a logger."""

    def __init__(self, now_ns):
        import types

        self.now = now_ns
        self.logs = []
        self.clock = types.SimpleNamespace(
            now=lambda: types.SimpleNamespace(nanoseconds=self.now))
        log = types.SimpleNamespace(
            info=lambda text, **kw: self.logs.append(('info', text)),
            warning=lambda text, **kw: self.logs.append(('warning', text)))
        self.get_logger = lambda: log
        self.get_clock = lambda: self.clock

    def create_timer(self, period_s, callback, clock=None, autostart=True):
        assert not autostart
        self.timer = _FakeTimer(int(period_s * 1e9), callback)
        self.timer.clock = clock
        return self.timer


def test_input_watchdog_fires_exactly_at_the_deadline():
    from auv_msgs_py.input_guards import InputWatchdog

    s = 1_700_000_000_000_000_000
    node = _FakeNode(s)
    went_stale = []
    w = InputWatchdog(node, 0.017, 'wrench', 'zero thrust', went_stale.append)
    t = node.timer
    assert t.fires_at is None and not w.live      # nothing to time out before the first input
    node.now = s + 4_000_000
    assert w.fresh(s)
    assert t.fires_at == s + 17_000_001           # 1 ns past stamp + timeout
    node.now = s + 13_000_000
    assert w.fresh(s + 10_000_000)                # each counted input moves the deadline
    assert t.fires_at == s + 27_000_001
    node.now = s + 27_000_000                     # an early wake: the deadline is not past
    t.callback()
    assert not went_stale and w.live and t.fires_at == s + 27_000_001
    node.now = s + 27_000_001
    t.callback()
    assert went_stale == [s + 27_000_001] and w.stale and t.fires_at is None
    assert ('warning', 'no fresh wrench for 0.017 s: zero thrust') in node.logs
    node.now = s + 40_000_000                     # a queued sample 20 ms old: not counted
    assert not w.fresh(s + 20_000_000)
    assert w.stale and w.late_count == 1 and t.fires_at is None
    assert any('20.0 ms old' in text and 'not counted as fresh' in text
               for level, text in node.logs if level == 'warning')
    assert w.fresh(s + 39_000_000)                # a fresh one ends the stale period
    assert not w.stale and t.fires_at == s + 56_000_001 and ('info', 'wrench resumed') in node.logs
    w.set_timeout(0.030)
    assert t.fires_at == s + 69_000_001
    node.now = s + 69_000_001                     # a node that ticks polls the same policy
    assert not w.poll() and went_stale[-1] == s + 69_000_001
    t.callback()                                  # a firing already queued changes nothing
    assert went_stale.count(s + 69_000_001) == 1 and t.fires_at is None


@pytest.mark.parametrize('sim_time', [False, True])
def test_input_watchdog_timer_on_ros_time(sim_time):
    """The rclpy timer behind InputWatchdog fires past the deadline on the node's ROS clock:
    the system clock, or /clock time with use_sim_time (set here as TimeSource does)."""
    import time

    from graph_util import ros_context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.time import Time

    from auv_msgs_py.input_guards import InputWatchdog

    with ros_context() as ctx:
        node = Node('watchdog_test', context=ctx)
        clock = node.get_clock()
        if sim_time:
            clock._set_ros_time_is_active(True)
            clock.set_ros_time_override(Time(nanoseconds=5_000_000_000))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        went_stale = []
        w = InputWatchdog(node, 0.05, 'odometry', 'zero', went_stale.append)
        stamp = clock.now().nanoseconds - 10_000_000
        assert w.fresh(stamp)
        end = time.monotonic() + 5.0
        sim_ns = clock.now().nanoseconds
        while not went_stale and time.monotonic() < end:
            if sim_time:                          # /clock advancing in 1 ms steps
                sim_ns += 1_000_000
                clock.set_ros_time_override(Time(nanoseconds=sim_ns))
            for _ in range(3):                    # whatever that step made ready runs now
                ex.spin_once(timeout_sec=0.005)
        ex.shutdown()
        node.destroy_node()
    assert went_stale and went_stale[0] > stamp + 50_000_000
    if sim_time:                                  # the first /clock step past the deadline
        assert went_stale[0] == stamp + 51_000_000


def test_stamped_answers_resend_reject_and_drop_late():
    """One answer per stamp: a repeated stamp gets the same messages again (lockstep
    re-send), an older stamp is rejected by name, a late sample is dropped as missing."""
    import types

    from auv_msgs_py.input_guards import RejectionLog, StampedAnswers

    errors, sent = [], []
    log = RejectionLog(types.SimpleNamespace(error=errors.append))
    pub = types.SimpleNamespace(publish=sent.append)
    fresh = {10: True, 20: True, 30: False}
    watch = types.SimpleNamespace(fresh=lambda ns: fresh[ns])
    answers = StampedAnswers(log, 'sample', watch)
    assert answers.admit(10)
    answers.send((pub, 'a10'), (pub, 'b10'))
    assert sent == ['a10', 'b10']
    assert not answers.admit(10) and sent == ['a10', 'b10', 'a10', 'b10']   # re-send
    assert answers.admit(20)
    answers.send((pub, 'a20'),)
    assert not answers.admit(15) and len(errors) == 1
    assert 'rejected sample: stamp went backwards (15 ns after 20 ns)' in errors[0]
    assert not answers.admit(30) and answers.last_ns == 30                  # late: missing
    assert not answers.admit(30) and sent[-1] == 'a20' and len(sent) == 5   # nothing re-sent
