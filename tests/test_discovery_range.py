"""Discovery range: nodes leave ROS_AUTOMATIC_DISCOVERY_RANGE alone, entry points set LOCALHOST.

A node a user starts must reach other hosts as ROS does by default (a topside station, a
Foxglove bridge); the project's own entry points keep DDS on this machine unless the user
chose a range. Static checks: the modules a node executable runs (its module and every
first-party module it imports, transitively) never write the variable; each entry point
sets it with a default only.
"""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
VAR = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PACKAGES = sorted(p.name for p in (ROOT / 'src').iterdir() if (p / 'package.xml').exists())


def _module_path(module: str) -> pathlib.Path | None:
    parts = module.split('.')
    if parts[0] not in PACKAGES:
        return None
    base = ROOT / 'src' / parts[0] / pathlib.Path(*parts)
    for path in (base.with_suffix('.py'), base / '__init__.py'):
        if path.exists():
            return path
    return None


def _imports(path: pathlib.Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f'{node.module}.{a.name}' for a in node.names)
    return out


def _closure(module: str) -> dict[str, pathlib.Path]:
    """The first-party modules ``module`` runs: itself and everything it imports."""
    seen: dict[str, pathlib.Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        path = _module_path(name)
        if path is None or name in seen:
            continue
        seen[name] = path
        todo.extend(_imports(path))
        package = name.rsplit('.', 1)[0]           # importing a.b.c runs a/__init__, a/b/...
        if package != name:
            todo.append(package)
    return seen


def _console_scripts(pkg: str) -> dict[str, str]:
    tree = ast.parse((ROOT / 'src' / pkg / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    pairs = (ast.literal_eval(e).split('=') for e in value.elts)
                    return {k.strip(): v.strip().split(':')[0] for k, v in pairs}
    return {}


ENTRIES = {exe: module for pkg in PACKAGES for exe, module in _console_scripts(pkg).items()}
NODE_EXECUTABLES = sorted(exe for exe, module in ENTRIES.items() if module.endswith('_node'))
TOOL_EXECUTABLES = sorted(set(ENTRIES) - set(NODE_EXECUTABLES))


def _writes_variable(path: pathlib.Path) -> list[str]:
    """Lines of ``path`` that write the variable (assignment, setdefault, putenv, update)."""
    hits = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and node.value == VAR:
            hits.append(f'{path.name}:{node.lineno}')
    return hits


def test_the_node_executables_are_found():
    assert {'plant', 'disturbance', 'guidance', 'velocity_controller', 'allocator',
            'mock_driver', 'recorder'} <= set(NODE_EXECUTABLES)


@pytest.mark.parametrize('exe', NODE_EXECUTABLES)
def test_nodes_leave_the_discovery_range_alone(exe):
    modules = _closure(ENTRIES[exe])
    assert 'auv_msgs_py.node_main' in modules          # the closure reaches run_node
    hits = [h for path in modules.values() for h in _writes_variable(path)]
    assert not hits, f'{exe}: node code names {VAR} (it must leave it to the user): {hits}'


def test_the_static_check_finds_a_write(tmp_path):
    """The check is not blind: the line the nodes used to have is found."""
    bad = tmp_path / 'bad.py'
    bad.write_text(f"import os\nos.environ.setdefault('{VAR}', 'LOCALHOST')\n")
    assert _writes_variable(bad) == ['bad.py:2']
    assert _sets_default(ast.parse(bad.read_text()))


def _sets_default(tree: ast.AST) -> bool:
    """``<env>.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')`` somewhere."""
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == 'setdefault' and len(node.args) == 2
                and all(isinstance(a, ast.Constant) for a in node.args)
                and [a.value for a in node.args] == [VAR, 'LOCALHOST']):
            return True
    return False


#: Tools that start no DDS participant (pure file work) need not set it.
NO_DDS_TOOLS = {'analyze'}


@pytest.mark.parametrize('exe', TOOL_EXECUTABLES)
def test_tool_entry_points_default_to_localhost(exe):
    if exe in NO_DDS_TOOLS:
        modules = _closure(ENTRIES[exe])
        assert not any('rclpy' in _imports(p) for p in modules.values()), \
            f'{exe} now uses rclpy: make it set {VAR}=LOCALHOST by default'
        return
    path = _module_path(ENTRIES[exe])
    mains = [n for n in ast.parse(path.read_text()).body
             if isinstance(n, ast.FunctionDef) and n.name == 'main']
    assert mains and _sets_default(mains[0]), \
        f'{exe} ({path.name}: main) must set {VAR}=LOCALHOST unless the user set it'


@pytest.mark.parametrize('module', ['auv_bringup.paper', 'auv_bringup.bench'])
def test_python_entry_points_default_to_localhost(module):
    path = _module_path(module)
    mains = [n for n in ast.parse(path.read_text()).body
             if isinstance(n, ast.FunctionDef) and n.name == 'main']
    assert mains and _sets_default(mains[0]), module


def test_launcher_processes_default_to_localhost():
    import os

    from auv_bringup.launcher import _env

    saved = os.environ.pop(VAR, None)
    try:
        assert _env(None)[VAR] == 'LOCALHOST'
        os.environ[VAR] = 'SUBNET'                       # the user's choice is kept
        assert _env(None)[VAR] == 'SUBNET'
    finally:
        os.environ.pop(VAR, None)
        if saved is not None:
            os.environ[VAR] = saved


SHELL_DEFAULT = (r'export ROS_AUTOMATIC_DISCOVERY_RANGE='
                 r'\$\{ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST\}')


@pytest.mark.parametrize('path, pattern', [
    ('env.sh', SHELL_DEFAULT),
    ('Makefile', r'export ROS_AUTOMATIC_DISCOVERY_RANGE \?= LOCALHOST'),
    ('.ci/run', SHELL_DEFAULT),
    ('tests/conftest.py',
     r"os\.environ\.setdefault\('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'\)"),
])
def test_shell_entry_points_default_to_localhost(path, pattern):
    assert re.search(pattern, (ROOT / path).read_text()), f'{path}: no default {VAR}=LOCALHOST'


def test_env_sh_keeps_the_users_choice():
    import os
    import subprocess

    def value(env):
        return subprocess.run(['bash', '-c', f'. "{ROOT}/env.sh" >/dev/null && echo ${VAR}'],
                              env=env, capture_output=True, text=True, check=True).stdout.strip()

    base = {k: v for k, v in os.environ.items() if k != VAR}
    assert value(base) == 'LOCALHOST'
    assert value({**base, VAR: 'SUBNET'}) == 'SUBNET'
