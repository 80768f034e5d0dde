"""Installed parameter files agree with the declared parameters (the launch file:
tests/test_launch_parity.py)."""

import pathlib

import pytest
import yaml

from auv_bringup.node_param_tables import NODE_TABLES

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('node', sorted(NODE_TABLES))
def test_config_keys_equal_declared_parameters(node):
    """The generate_parameter_library check: file keys == spec-table names."""
    package, specs = NODE_TABLES[node]
    for path in (ROOT / 'config' / f'{node}.yaml',
                 ROOT / 'install' / package / 'share' / package / 'config' / f'{node}.yaml'):
        assert path.exists(), f'{path} missing (run `make setup`)'
        data = yaml.safe_load(path.read_text())
        key = f'/**/{node}'                     # applies under any namespace
        assert set(data) == {key}
        assert set(data[key]['ros__parameters']) == {s.name for s in specs}
        for spec in specs:
            value = data[key]['ros__parameters'][spec.name]
            assert type(value) is type(spec.default) or (
                isinstance(value, list) and isinstance(spec.default, (list, tuple))), spec.name


def test_param_files_are_generated_from_the_tables():
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'gen_param_files.py'),
                           '--check'], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_spec_defaults_lie_in_their_ranges():
    for node, (_, specs) in NODE_TABLES.items():
        for s in specs:
            if s.range is not None:
                assert s.range[0] <= s.default <= s.range[1], (node, s.name)
            numeric = not isinstance(s.default, (str, bool)) and not (
                isinstance(s.default, (list, tuple)) and all(isinstance(v, (bool, str))
                                                            for v in s.default))
            if numeric:
                assert '[' in s.description, f'{node}.{s.name}: no unit in the description'
