"""`rosdep install --from-paths src --ignore-src` can install what every package needs.

Two checks against the upstream rosdep database (``../shared/reference/rosdep/``, see its
README): every dependency a ``package.xml`` names is a workspace package, a package released
for Jazzy or a rosdep key with an ``ubuntu`` entry; and every third-party module a package's
code imports (scanned with ``ast``, per package: its Python package and its launch files) is
declared by a dependency that provides it, or is one of the few modules without any rosdep
key, which the README's rosdep install step installs (docs/DESIGN.md, rosdep).
"""

import ast
import functools
import os
import pathlib
import re
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
REFERENCE = pathlib.Path(os.environ.get('AUV_REFERENCE_DIR', ROOT.parent / 'shared' / 'reference'))
ROSDEP = REFERENCE / 'rosdep'
PACKAGES = sorted(p.name for p in (ROOT / 'src').iterdir() if (p / 'package.xml').exists())
DEPEND_TAGS = ('depend', 'build_depend', 'build_export_depend', 'buildtool_depend',
               'buildtool_export_depend', 'exec_depend', 'test_depend', 'doc_depend')

#: Third-party module -> the rosdep key that installs it (the key must be declared).
#: ``mcap`` has no key of its own: ``mcap-ros2-support`` (a pip key) requires mcap >= 1.6,
#: which requires ``zstandard`` and ``lz4``; the bags' zstd chunks need ``zstandard``.
MODULE_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'numba': 'python3-numba',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'mpl_toolkits': 'python3-matplotlib',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'mcap-ros2-support',
    'zstandard': 'mcap-ros2-support',
    'lz4': 'mcap-ros2-support',
    'pytest': 'python3-pytest',
    'pandas': 'python3-pandas',
    'psutil': 'python3-psutil',
}

#: Modules with no rosdep key at all (no system package, no pip key): the README's
#: rosdep block ("Starting nodes by hand") installs them with pip, at the version of requirements/.
README_INSTALLED = {'daqp': 'daqp', 'dask': 'dask', 'distributed': 'distributed',
                    'optuna': 'optuna', 'pyarrow': 'pyarrow'}

#: ROS packages whose Python module has another name (none so far).
ROS_MODULES: dict[str, str] = {}


def _reference():
    if not ROSDEP.is_dir():
        pytest.skip(f'rosdep reference files not found in {ROSDEP} (set AUV_REFERENCE_DIR)')


@functools.cache
def rosdep_keys() -> dict[str, dict]:
    """Every key of the rosdep database copies (python.yaml, base.yaml)."""
    _reference()
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    keys: dict[str, dict] = {}
    for name in ('python.yaml', 'base.yaml'):
        keys.update(yaml.load((ROSDEP / name).read_text(), Loader=loader))
    return keys


@functools.cache
def released() -> frozenset[str]:
    _reference()
    lines = (ROSDEP / 'jazzy_released_packages.txt').read_text().split()
    return frozenset(lines)


def declared(pkg: str) -> dict[str, set[str]]:
    """``{dependency: {tags}}`` of ``src/<pkg>/package.xml``."""
    root = ET.parse(ROOT / 'src' / pkg / 'package.xml').getroot()
    out: dict[str, set[str]] = {}
    for tag in DEPEND_TAGS:
        for element in root.iter(tag):
            out.setdefault(element.text.strip(), set()).add(tag)
    return out


def resolve_problem(dep: str) -> str | None:
    """Why rosdep cannot resolve ``dep`` on Ubuntu, or None when it can."""
    if dep in PACKAGES or dep in released():
        return None
    entry = rosdep_keys().get(dep)
    if entry is None:
        return 'neither a workspace package, a Jazzy package nor a rosdep key'
    if not isinstance(entry, dict) or entry.get('ubuntu') is None:
        return 'a rosdep key without an ubuntu entry'
    return None


def imported_modules(pkg: str) -> dict[str, list[str]]:
    """Top-level modules the package's code imports -> where (file:line)."""
    d = ROOT / 'src' / pkg
    files = sorted((d / pkg).rglob('*.py')) + sorted((d / 'launch').glob('*.py'))
    found: dict[str, list[str]] = {}
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split('.')[0], []).append(
                    f'{path.relative_to(ROOT)}:{node.lineno}')
    return found


def module_problems(pkg: str, deps: dict[str, set[str]]) -> list[str]:
    """Third-party imports of ``pkg`` that no declared dependency provides."""
    runtime = {d for d, tags in deps.items()
               if tags & {'depend', 'exec_depend', 'build_export_depend'}}
    problems = []
    for module, where in sorted(imported_modules(pkg).items()):
        if module in sys.stdlib_module_names or module == pkg:
            continue
        ros = ROS_MODULES.get(module, module)
        if module in PACKAGES or ros in released():
            if ros not in runtime:
                problems.append(f'{module} (imported at {where[0]}): add '
                                f'<exec_depend>{ros}</exec_depend>')
        elif module in MODULE_KEYS:
            if MODULE_KEYS[module] not in runtime:
                problems.append(f'{module} (imported at {where[0]}): add '
                                f'<exec_depend>{MODULE_KEYS[module]}</exec_depend>')
        elif module not in README_INSTALLED:
            problems.append(f'{module} (imported at {where[0]}): unknown third-party module; '
                            'map it to a rosdep key in MODULE_KEYS (a system key, an existing '
                            '-pip key) or, with no key at all, add it to the README install '
                            'step and README_INSTALLED')
    return problems


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_dependency_resolves(pkg):
    bad = {dep: why for dep in declared(pkg) if (why := resolve_problem(dep))}
    assert not bad, f'{pkg}/package.xml: rosdep cannot resolve {bad}'


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_imported_module_is_declared(pkg):
    problems = module_problems(pkg, declared(pkg))
    assert not problems, f'{pkg}: ' + '; '.join(problems)


def test_the_module_keys_exist():
    for module, key in MODULE_KEYS.items():
        assert resolve_problem(key) is None, (module, key)
    for module in README_INSTALLED:            # really without a key (else declare it)
        assert not {f'python3-{module}', f'python3-{module}-pip', module} & set(rosdep_keys())


def test_readme_installs_the_modules_without_a_key():
    """The README's rosdep block pip-installs each, at the pinned version."""
    readme = (ROOT / 'README.md').read_text()
    pins = dict(re.findall(r'^([A-Za-z0-9_.-]+)==(\S+)', (ROOT / 'requirements' / 'python.txt')
                           .read_text(), re.M))
    for dist in README_INSTALLED.values():
        assert re.search(rf'pip install [^\n]*\b{re.escape(dist)}=={re.escape(pins[dist])}',
                         readme), f'README: no `pip install {dist}=={pins[dist]}` step'


def test_the_checks_catch_what_issue_11_found(tmp_path):
    """The old python3-zstandard key and an undeclared import are refused."""
    assert resolve_problem('python3-zstandard')
    assert resolve_problem('python3-numpy') is None and resolve_problem('rclpy') is None
    assert resolve_problem('auv_msgs_py') is None
    problems = module_problems('auv_guidance_mpc', {'rclpy': {'exec_depend'}})
    assert any(p.startswith('numpy') for p in problems)
    assert any(p.startswith('nav_msgs') for p in problems)
