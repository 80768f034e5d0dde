"""Namespaces: relative topic names, two complete vehicles in one ROS domain.

The contract's names are relative; nodes create their endpoints with them, so a namespace
moves every topic; ``/clock`` (and ``/diagnostics``) stay absolute. Two lockstep vehicles
share one domain under ``/auv1`` and ``/auv2``, each on a clock of its own (``/clock``
remapped to ``<ns>/clock`` for every node of the vehicle: a domain has one ``/clock``, and two
plants owning it would step each other's nodes). Each bag, message by message, and each MAE
equal those of the same run alone: no crosstalk.
"""

import ast
import math
import pathlib

from graph_util import DOMAIN_ID
import pytest

from auv_msgs_py.contract import (
    check_namespace,
    DEFAULT_NAMESPACE,
    full_name,
    RECORDED_TOPICS,
    relative_name,
    split_name,
    topic,
    TOPICS,
)

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Names as recorded before namespaces (bags, analysis and other code use them).
RECORDED_NAMES = {
    '/clock', '/auv/odometry', '/auv/disturbance/current', '/auv/disturbance/wrench',
    '/auv/guidance/reference', '/auv/cmd_vel', '/auv/guidance/status', '/auv/wrench_cmd',
    '/auv/velocity_controller/status', '/auv/thrusters/setpoint', '/auv/thrusters/status',
    '/auv/thrusters/applied', '/auv/armed', '/auv/recorder/ready', '/auv/run_manifest'}

#: Topics that stay outside a vehicle's namespace.
# /joy: the joystick driver's topic, an operator device in the root namespace (teleop)
ABSOLUTE = {'/clock', '/diagnostics', '/joy'}


def test_default_names_are_unchanged():
    assert DEFAULT_NAMESPACE == '/auv'
    assert RECORDED_NAMES <= set(TOPICS)
    for name in RECORDED_NAMES:
        assert TOPICS[name].name == name == topic(name).name
        assert topic(relative_name(name)) is TOPICS[name]


def test_names_in_a_namespace():
    assert relative_name('/auv/odometry') == 'odometry'
    assert relative_name('/auv/thrusters/setpoint') == 'thrusters/setpoint'
    assert relative_name('/clock') == '/clock'
    assert full_name('/auv/odometry', '/auv2') == '/auv2/odometry'
    assert full_name('thrusters/setpoint', '/fleet/auv7') == '/fleet/auv7/thrusters/setpoint'
    assert full_name('/auv/armed', '/') == '/armed'
    assert full_name('/clock', '/auv2') == '/clock'
    assert full_name('odometry') == '/auv/odometry'
    for name in TOPICS:
        ns, t = split_name(full_name(name, '/auv2'))
        assert t is TOPICS[name] and ns == (None if t.absolute else '/auv2')
    assert split_name('/auv2/clock')[0] == '/auv2'          # a per-vehicle clock
    assert split_name('/auv2/guidance/status')[1].relative == 'guidance/status'
    assert split_name('/auv2/unknown') is None
    with pytest.raises(KeyError, match='unknown topic'):
        full_name('/auv/odometri', '/auv2')
    for bad in ('auv2', '/auv2/', '/a//b', '/2auv', '/auv-2'):
        with pytest.raises(ValueError, match='namespace'):
            check_namespace(bad)


def _endpoint_names(path: pathlib.Path):
    """(line, name) of every constant topic name given to create_publisher/subscription or
    to the contract-table helpers ``publisher(node, name)`` / ``subscription(node, name, ...)``
    of auv_msgs_py.qos (the name is the second argument of all four)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        direct = (isinstance(func, ast.Attribute)
                  and func.attr in ('create_publisher', 'create_subscription'))
        helper = isinstance(func, ast.Name) and func.id in ('publisher', 'subscription')
        if (direct or helper) and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant):
            yield node.lineno, node.args[1].value


NODE_MODULES = sorted(p for p in (ROOT / 'src').glob('*/*/*_node.py')
                      if p.parent.name != 'auv_msgs_py')        # node helpers, not nodes


@pytest.mark.parametrize('path', NODE_MODULES, ids=lambda p: p.stem)
def test_nodes_use_relative_names(path):
    names = list(_endpoint_names(path))
    # the recorder's names are computed; managed_node is the lifecycle base class
    assert names or path.stem in ('recorder_node', 'managed_node')
    for line, name in names:
        assert not name.startswith('/') or name in ABSOLUTE, \
            f'{path.name}:{line}: absolute topic name {name!r}: use the relative name'
        if name not in ABSOLUTE:
            topic(name)                                # a contract name (KeyError if not)


def test_nodes_default_to_the_namespace():
    """``super().__init__(<name>, namespace=DEFAULT_NAMESPACE)`` in every node class (the
    lifecycle nodes through their base class, ``ManagedNode``)."""
    base = ROOT / 'src' / 'auv_thrust_alloc' / 'auv_thrust_alloc' / 'managed_node.py'
    assert 'namespace=DEFAULT_NAMESPACE' in base.read_text()
    for path in NODE_MODULES:
        text = path.read_text()
        assert 'namespace=DEFAULT_NAMESPACE' in text or '(ManagedNode)' in text, path.name


def _raw_topics(bag: pathlib.Path) -> dict[str, list[bytes]]:
    """Serialized messages per topic, in order, lockstep re-sends dropped: a re-send repeats
    the bytes of a message already sent (same stamp), and how many there are depends on the
    load, not on the run; every new step has a new stamp, so new bytes."""
    from rosbags.rosbag2 import Reader

    out: dict[str, dict[bytes, None]] = {}
    with Reader(bag) as reader:
        for connection, _, data in reader.messages():
            out.setdefault(connection.topic, {})[bytes(data)] = None
    return {name: list(messages) for name, messages in out.items()}


def _without_wall_clock(data: bytes) -> list:
    """A labelled status vector (Float64MultiArray) without its wall-clock fields (the
    guidance's ``solve_time_s`` is measured, so it differs from run to run); values as their
    exact repr (NaN equals NaN)."""
    from rosbags.typesys import get_typestore, Stores

    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(data, 'std_msgs/msg/Float64MultiArray')
    fields, start = [], msg.layout.data_offset
    for dim in msg.layout.dim:
        if 'time' not in dim.label:
            fields.append((dim.label, repr(msg.data[start:start + dim.size].tolist())))
        start += dim.size
    return fields


VEHICLES = (('/auv1', 'case1_none'), ('/auv2', 'case2_wave'))
DURATION = 3.0


@pytest.fixture(scope='module')
def vehicle_runs(tmp_path_factory):
    """Both vehicles side by side in one domain; each alone (same namespace and clock) in a
    domain of its own, the two alone runs at the same time (the test's domains D+1, D+2)."""
    import subprocess
    import sys

    def start(namespace, scenario, label, domain_id=DOMAIN_ID):
        """One vehicle's run (run_one) in a process of its own: the launcher handles signals,
        which only the main thread may."""
        out = tmp_path_factory.mktemp(f'{label}_{namespace.strip("/")}')
        code = ('import dataclasses, pathlib, sys\n'
                'from auv_bringup.run import run_one\n'
                'from auv_bringup.scenario import load_controller, load_scenario\n'
                f's = dataclasses.replace(load_scenario({scenario!r}), duration={DURATION})\n'
                f"run_one(s, load_controller('mpc_apso_ntsmc'), 'graph',"
                f' pathlib.Path({str(out)!r}), figures=False, progress=False,'
                f' domain_id={domain_id},'
                f" namespace={namespace!r}, clock_topic={namespace + '/clock'!r})\n")
        return out / 'bag', subprocess.Popen([sys.executable, '-c', code])

    def finish(runs):
        for bag, proc in runs.values():
            assert proc.wait(900) == 0, bag
        return {ns: bag for ns, (bag, _) in runs.items()}

    together = finish({ns: start(ns, sc, 'together') for ns, sc in VEHICLES})
    alone = finish({ns: start(ns, sc, 'alone', DOMAIN_ID + 1 + k)
                    for k, (ns, sc) in enumerate(VEHICLES)})
    return together, alone


@pytest.mark.graph
@pytest.mark.parametrize('namespace', [ns for ns, _ in VEHICLES])
def test_two_vehicles_in_one_domain_equal_each_alone(vehicle_runs, namespace):
    together, alone = vehicle_runs
    a, b = _raw_topics(together[namespace]), _raw_topics(alone[namespace])
    # every name of the vehicle is under its namespace (its clock included), none is the
    # other vehicle's; absolute topics other than the clock (/diagnostics) are shared by
    # design and not compared
    manifest = full_name('/auv/run_manifest', namespace)
    expected = {full_name(n, namespace) for n in RECORDED_TOPICS if not topic(n).absolute}
    expected.add(f'{namespace}/clock')
    other = next(ns for ns, _ in VEHICLES if ns != namespace)
    own = [{n for n in bag if n.startswith(namespace + '/')} for bag in (a, b)]
    assert own[0] == own[1] and own[0] <= expected      # (real-time-only topics are empty)
    assert {full_name(n, namespace) for n in ('/auv/odometry', '/auv/thrusters/setpoint',
                                              '/auv/cmd_vel', '/auv/wrench_cmd')} <= own[0]
    expected = own[0]
    for bag in (a, b):
        assert not [n for n in bag if n.startswith(other + '/') or n == '/clock']
    steps = int(round(DURATION / 0.01)) + 1
    assert len(a[full_name('/auv/odometry', namespace)]) == steps
    LATCHED = {full_name(n, namespace) for n in RECORDED_TOPICS if topic(n).qos == 'latched'}
    for name in sorted(expected - {manifest}):
        if name.endswith('/status'):
            assert len(a[name]) == len(b[name]) == steps, name
            assert list(map(_without_wall_clock, a[name])) == list(
                map(_without_wall_clock, b[name])), f'{namespace}: {name} differs'
        elif name in LATCHED:
            # depth-1 transient local: a late-matching recorder sees only the latest state
            # (the lifecycle allocator publishes 'disarmed' at configure, 'armed' at activate)
            assert a[name][-1] == b[name][-1], f'{namespace}: {name} differs from the run alone'
        else:
            assert a[name] == b[name], f'{namespace}: {name} differs from the run alone'


@pytest.mark.graph
@pytest.mark.parametrize('namespace', [ns for ns, _ in VEHICLES])
def test_two_vehicles_mae_equals_alone_and_differs_between_them(vehicle_runs, namespace):
    from auv_bringup.analysis import compute_metrics
    from auv_bringup.run_alignment import load_run

    together, alone = vehicle_runs
    mae = {k: compute_metrics(load_run(runs[namespace]), mae_from=0.0)['mae']
           for k, runs in (('together', together), ('alone', alone))}
    assert mae['together'] == mae['alone']
    assert all(math.isfinite(v) for v in mae['together'].values())
    other = next(ns for ns, _ in VEHICLES if ns != namespace)
    mae_other = compute_metrics(load_run(together[other]), mae_from=0.0)['mae']
    assert mae_other != mae['together']                 # different scenarios, different runs
