"""``cascade.launch.py`` wires what ``launch_graph`` wires (structural comparison).

``launch_ros`` is not installable here, so the launch file is imported with stub ``launch``
and ``launch_ros`` modules that record the actions it builds; its ``OpaqueFunction`` runs
with the arguments resolved. On the other side ``launch_graph`` runs with ``Popen`` replaced
by a recorder of command lines (no process starts). Per node: package and executable, name,
namespace, remappings, environment, the parameter values, and which node ends the run.
"""

import importlib.util
import pathlib
import sys
import types

import pytest
import yaml

from auv_bringup import launcher
from auv_bringup.scenario import load_controller, load_scenario, node_parameters

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / 'src' / 'auv_bringup' / 'launch' / 'cascade.launch.py'


class _Recorded:
    """A launch action stub: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


def _stub_modules() -> dict[str, types.ModuleType]:
    mods = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.substitutions', 'launch_ros', 'launch_ros.actions')}
    mods['launch'].LaunchDescription = type('LaunchDescription', (_Recorded,), {})
    for name in ('DeclareLaunchArgument', 'OpaqueFunction', 'Shutdown'):
        setattr(mods['launch.actions'], name, type(name, (_Recorded,), {}))
    mods['launch.substitutions'].LaunchConfiguration = _LaunchConfiguration
    mods['launch_ros.actions'].Node = type('Node', (_Recorded,), {})
    return mods


@pytest.fixture
def launch_file(monkeypatch):
    for name, module in _stub_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('cascade_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launch_nodes(launch_file, **arguments):
    """The ``Node`` actions of ``ros2 launch auv_bringup cascade.launch.py <arguments>``."""
    description = launch_file.generate_launch_description()
    actions = description.args[0]
    declared = {a.args[0]: a.kwargs['default_value'] for a in actions
                if type(a).__name__ == 'DeclareLaunchArgument'}
    assert set(arguments) <= set(declared), set(arguments) - set(declared)
    opaque = [a for a in actions if type(a).__name__ == 'OpaqueFunction']
    assert len(opaque) == 1
    return opaque[0].kwargs['function']({**declared, **arguments})


def launcher_commands(monkeypatch, tmp_path, params, **kwargs):
    """``(argv, env)`` of every process ``launch_graph`` starts, in order (none starts)."""
    started = []

    class FakeProcess:
        def __init__(self, cmd, env=None, **_):
            started.append((cmd, env))
            self.returncode = 0

        def poll(self):
            return 0

        def wait(self, timeout=None):
            return 0

        def send_signal(self, sig):
            pass

    monkeypatch.setattr(launcher.subprocess, 'Popen', FakeProcess)
    monkeypatch.setattr(launcher.time, 'sleep', lambda s: None)
    monkeypatch.setattr(launcher, '_bring_up',
                        lambda name, proc, env: started.append((['bring-up', name], env)) or '')
    result = launcher.launch_graph(params, tmp_path, **kwargs)
    assert result.ok, result.message
    return started


def _ros_args(cmd):
    """Parameter file, namespace and remappings of a launcher command line."""
    args = cmd[cmd.index('--ros-args') + 1:]
    out = {'params_file': None, 'namespace': None, 'remappings': []}
    for flag, value in zip(args[::2], args[1::2], strict=True):
        if flag == '--params-file':
            out['params_file'] = value
        elif flag == '-r' and value.startswith('__ns:='):
            out['namespace'] = value.split(':=', 1)[1]
        elif flag == '-r':
            out['remappings'].append(tuple(value.split(':=', 1)))
        else:
            raise AssertionError(f'unexpected argument {flag} {value}')
    return out


CASES = [
    dict(scenario='case1_wave', controller='mpc_apso_ntsmc', mode='sim', namespace='/auv',
         clock_topic='/clock', bag='BAG'),
    dict(scenario='case2_random', controller='pd_pd', mode='realtime', namespace='/auv2',
         clock_topic='/clock', bag=''),
    dict(scenario='case1_none', controller='mpc_qp_ntsmc', mode='sim', namespace='/fleet/auv3',
         clock_topic='/fleet/auv3/clock', bag='BAG'),
]


@pytest.mark.parametrize('case', CASES, ids=lambda c: f"{c['mode']}-{c['namespace']}")
def test_launch_file_wires_what_launch_graph_wires(launch_file, monkeypatch, tmp_path, case):
    case = dict(case)
    bag = str(tmp_path / 'bag') if case['bag'] else ''
    case['bag'] = bag
    nodes = launch_nodes(launch_file, **case)

    mode = 'realtime' if case['mode'] == 'realtime' else 'lockstep'
    params = node_parameters(load_scenario(case['scenario']),
                             load_controller(case['controller']), mode)
    started = launcher_commands(monkeypatch, tmp_path / 'run', params, bag=bag or None,
                                mode=mode, namespace=case['namespace'],
                                clock_topic=case['clock_topic'])
    # managed nodes: brought up by name, after their own start, in both
    bring_ups = [n.kwargs['arguments'] for n in nodes if n.kwargs['executable'] == 'lifecycle']
    launched_bring_ups = [cmd[1] for cmd, _ in started if cmd[0] == 'bring-up']
    ns = case['namespace'].rstrip('/')
    assert bring_ups == [[f'{ns}/{n}', 'configure', 'activate'] for n in launcher.MANAGED_NODES]
    assert launched_bring_ups == [f'{ns}/{n}' for n in launcher.MANAGED_NODES]
    nodes = [n for n in nodes if n.kwargs['executable'] != 'lifecycle']
    started = [(cmd, env) for cmd, env in started if cmd[0] != 'bring-up']
    assert len(nodes) == len(started) == 5 + bool(bag)
    base_env = launcher._env(None)
    for node, (cmd, env) in zip(nodes, started, strict=True):
        kw = node.kwargs
        name = kw['name']
        assert pathlib.Path(cmd[0]) == launcher.executable_path(kw['package'], kw['executable'])
        ros = _ros_args(cmd)
        assert ros['namespace'] == kw['namespace'] == case['namespace'], name
        assert ros['remappings'] == kw['remappings'], name
        expected_remap = [] if case['clock_topic'] == '/clock' else [
            ('/clock', case['clock_topic'])]
        assert kw['remappings'] == expected_remap
        assert {k: v for k, v in env.items() if base_env.get(k) != v} == kw['additional_env']
        # the parameters: the launcher's file for the run == the launch file's values (on top
        # of the node's installed defaults file)
        config, values = kw['parameters']
        assert pathlib.Path(config) == (ROOT / 'install' / kw['package'] / 'share' /
                                        kw['package'] / 'config' / f'{name}.yaml')
        assert pathlib.Path(config).exists()
        written = yaml.safe_load(pathlib.Path(ros['params_file']).read_text())
        assert written == {f'/**/{name}': {'ros__parameters': values}}, name
        assert ('on_exit' in kw) == (name == 'plant')
    by_name = {n.kwargs['name']: n.kwargs['parameters'][1] for n in nodes}
    sim = mode == 'lockstep'
    assert all(by_name[n]['autostart'] is False for n in launcher.MANAGED_NODES)
    assert all(by_name[n]['use_sim_time'] is sim
               for n in ('disturbance', 'allocator', 'velocity_controller', 'guidance'))
    assert by_name['plant']['mode'] == mode
    assert by_name['plant']['lockstep.wait_for_recorder'] is bool(bag)
    assert by_name['plant']['lockstep.wait_subscribers'] == 2 + bool(bag)
    if bag:
        assert by_name['recorder']['output'] == bag
    if mode == 'realtime':
        assert by_name['allocator']['wrench_timeout'] == launcher.REALTIME_TIMEOUT
        assert 'AUV_REALTIME_PRIORITY' in next(n.kwargs['additional_env'] for n in nodes
                                               if n.kwargs['name'] == 'allocator')


def test_launch_file_refuses_a_bad_namespace_and_mode(launch_file):
    with pytest.raises(ValueError, match='namespace'):
        launch_nodes(launch_file, namespace='auv2')
    with pytest.raises(ValueError, match='mode'):
        launch_nodes(launch_file, mode='fast')


def test_launch_file_is_installed():
    installed = ROOT / 'install' / 'auv_bringup' / 'share' / 'auv_bringup' / 'launch'
    assert (installed / 'cascade.launch.py').read_text() == LAUNCH_FILE.read_text()



@pytest.mark.parametrize('controller', ['mpc_apso_ntsmc', 'mpc_qp_ntsmc', 'pd_pd',
                                        'mpc_apso_ntsmc_improved'])
def test_lockstep_holds_the_command_exactly_where_the_guidance_holds_it(controller):
    """The launcher gives the velocity controller ``command_hold = Ts`` in lockstep when, and
    only when, the guidance loop's command between two solves is the solve's, bit for bit
    (oracle: the GuidanceLoop run over 2 s of samples); never in real time."""
    import numpy as np

    from auv_bringup.inprocess import with_defaults
    from auv_guidance_mpc.loop import GuidanceLoop
    from auv_guidance_mpc.node_config import PARAMS, settings_from_params

    scenario = load_scenario('case1_wave')
    lock = launcher.graph_parameters(node_parameters(scenario, load_controller(controller),
                                                     'lockstep'), None, None, 'lockstep')
    real = launcher.graph_parameters(node_parameters(scenario, load_controller(controller),
                                                     'realtime'), None, None, 'realtime')
    assert 'command_hold' not in real['velocity_controller']
    guidance = {k: v for k, v in lock['guidance'].items() if k in {p.name for p in PARAMS}}
    loop = GuidanceLoop(settings_from_params(with_defaults(PARAMS, guidance)))
    rng = np.random.default_rng(0)
    outputs = []
    for k in range(200):                              # 2 s of 10 ms samples
        # pitched near the envelope's 30 deg, where its barrier acts on every sample
        eta = np.array([0.0, 10.0, 0.25 * 0.01 * k, 0.45, 0.0]) + rng.normal(0, 0.01, 5)
        out = loop.update(k * 10_000_000, eta, rng.normal(0, 0.05, 5))
        outputs.append((out.status['solved'], out.v_cmd))
    solves = [k for k, (solved, _) in enumerate(outputs) if solved == 1.0]
    between = [k for k in range(200) if k not in solves]        # none for the PD loop
    held = bool(between) and all(
        np.array_equal(outputs[k][1], outputs[max(s for s in solves if s <= k)][1])
        for k in between)
    if held:
        assert lock['velocity_controller']['command_hold'] == pytest.approx(
            loop.period_ns * 1e-9) == 1.0
        assert solves == [0, 100]
    else:
        assert 'command_hold' not in lock['velocity_controller']
