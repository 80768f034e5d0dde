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
    # ROS-side tools of auv_bringup (they start processes or serialize with rclpy):
    if not p.stem.endswith('_node') and p.stem not in ('__init__', 'launcher', 'inprocess',
                                                        'replay', 'run', 'paper', 'bench'))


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
    from auv_msgs_py.node_runtime import Staleness

    w = Staleness(0.05)
    assert not w.check(10**9)                   # no input yet: nothing to time out
    w.fresh(0)
    assert not w.check(50_000_000)              # exactly the timeout: still fresh
    assert w.check(50_000_001) and w.stale      # just past it: stale, reported once
    assert not w.check(60_000_000)
    assert w.fresh(70_000_000) and not w.stale  # the next valid input ends it
    with pytest.raises(ValueError, match='timeout'):
        w.set_timeout(0.0)
