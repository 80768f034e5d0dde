"""Scenario and controller files: the shipped ones load, bad ones are refused by name."""

import json
import subprocess
import sys

from graph_util import ROOT
import pytest

from auv_bringup.scenario import (
    list_controllers,
    list_scenarios,
    load_controller,
    load_scenario,
    node_parameters,
    PAPER_CONTROLLERS,
    PAPER_SCENARIOS,
)
from auv_msgs_py.config_io import ConfigError


def test_paper_scenarios_ship_with_the_paper_initial_state():
    assert set(PAPER_SCENARIOS) <= set(list_scenarios())
    for name in PAPER_SCENARIOS:
        s = load_scenario(name)
        assert s.eta0 == (0.0, 10.0, 0.0, 0.0, 0.0) and s.duration == 100.0
        assert s.trajectory['kind'] == name.split('_')[0]
    assert load_scenario('case1_random').disturbance == {'kind': 'random', 'amplitude': 0.1,
                                                         'period': 0.1}


def test_controllers_include_paper_and_added_ones():
    assert set(PAPER_CONTROLLERS) | {'mpc_qp_ntsmc', 'mpc_apso_ntsmc_improved'} <= set(
        list_controllers())
    for name in list_controllers():
        params = node_parameters(load_scenario('case1_none'), load_controller(name))
        assert set(params) == {'plant', 'disturbance', 'guidance', 'velocity_controller',
                               'allocator'}


def test_velocity_loops_of_the_combinations():
    """The paper's NTSMC combinations run the spec design (pure power law, rho-s RBF law,
    Gamma 5) although the node's defaults are the improved loop, which the improved
    combination and a bare node get."""
    from auv_velocity_ntsmc.node_config import PARAMS, settings_from_params
    from auv_velocity_ntsmc.ntsmc import NtsmcConfig
    from auv_velocity_ntsmc.rbf import RbfConfig

    defaults = {p.name: p.default for p in PARAMS}
    vehicle = str(ROOT / 'config' / 'vehicle.yaml')
    bare = settings_from_params(defaults, vehicle)
    assert (bare.ntsmc.linear_zone, bare.rbf.signal, bare.rbf.gamma_w) == (0.5, 'error',
                                                                          (20.0,) * 5)
    for name, lz, signal, gamma in [('mpc_apso_ntsmc', 0.0, 'rho_s', 5.0),
                                    ('mpc_qp_ntsmc', 0.0, 'rho_s', 5.0),
                                    ('mpc_apso_ntsmc_paper_literal', 0.0, 'rho_s', 5.0),
                                    ('mpc_apso_ntsmc_improved', 0.5, 'error', 20.0)]:
        v = node_parameters(load_scenario('case1_none'), load_controller(name))[
            'velocity_controller']
        s = settings_from_params({**defaults, **v}, vehicle)
        assert (s.ntsmc.linear_zone, s.rbf.signal, s.rbf.gamma_w) == (lz, signal,
                                                                      (gamma,) * 5), name
    spec = (NtsmcConfig().linear_zone, RbfConfig().signal, RbfConfig().gamma_w)
    assert spec == (0.0, 'rho_s', (5.0,) * 5)                     # library = spec 7.4


@pytest.mark.parametrize('text, pattern', [
    ('name: x\ntrajectory: {kind: case1}\ndisturbance: {kind: none}\nspeed: 3\n',
     r"unknown key\(s\) \['speed'\]"),
    ('name: x\ntrajectory: {kind: case1}\ndisturbance: {kind: none}\nduration: -1\n',
     r'duration: expected a number in'),
    ('name: x\ntrajectory: {kind: case1}\ndisturbance: {kind: tornado}\n',
     r"disturbance: unknown disturbance kind 'tornado'"),
    ('name: x\ntrajectory: {kind: spiral}\ndisturbance: {kind: none}\n', r'trajectory: '),
    ('name: x\ntrajectory: {kind: case1}\ndisturbance: {kind: none}\n'
     'initial_state: {eta: [0, 1]}\n', r'initial_state.eta: expected a list of 5 numbers'),
    ('name: x\ntrajectory: {kind: case1}\ndisturbance: {kind: none}\nseed: -3\n',
     r'seed: expected an integer >= 0'),
    ('name: [unclosed\n', r'malformed YAML at line'),
    ('- just\n- a list\n', r'expected a mapping at the top level'),
])
def test_bad_scenarios_are_refused_with_the_key_named(tmp_path, text, pattern):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=pattern):
        load_scenario(str(path))


def test_unknown_names():
    with pytest.raises(ConfigError, match="unknown scenario 'case9'.*shipped: case1_none"):
        load_scenario('case9')
    with pytest.raises(ConfigError, match="unknown controller 'lqr'"):
        load_controller('lqr')


def test_run_cli_reports_config_errors_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'auv_bringup.run', '--scenario', 'case9',
                           '--out', str(tmp_path / 'o')], capture_output=True, text=True,
                          cwd=ROOT, env={'PYTHONPATH': ':'.join(
                              str(p) for p in (ROOT / 'src').iterdir())})
    assert proc.returncode == 2
    assert proc.stderr.startswith('error: unknown scenario') and 'Traceback' not in proc.stderr


def test_paper_quick(tmp_path):
    """`make paper` machinery on two short scenarios x two controllers (in process)."""
    proc = subprocess.run(
        [sys.executable, '-m', 'auv_bringup.paper', '--out', str(tmp_path), '--duration',
         '21', '--scenarios', 'case1_none', 'case2_random', '--controllers', 'pd_pd',
         'mpc_qp_ntsmc'], capture_output=True, text=True, cwd=ROOT, timeout=600,
        env={'PYTHONPATH': ':'.join(str(p) for p in (ROOT / 'src').iterdir()),
             'PATH': '/usr/bin:/bin'})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert len(summary['runs']) == 4 and not summary['failed']
    for run in summary['runs']:
        assert set(run['mae_after_20s']) == {'x', 'y', 'z', 'theta', 'psi'}
    tables = (tmp_path / 'tables.md').read_text()
    assert '| pd_pd | ours |' in tables and 'Table 3' in tables
    assert (tmp_path / 'case1_none' / 'overlay_path3d.png').stat().st_size > 1000


def test_paper_literal_moment_bounds_need_the_vehicle_without_munk_moments(tmp_path):
    """Spec 2.9: +-20 N m with the full C_A loses pitch; with C_A = 0 it tracks."""
    import dataclasses

    from auv_bringup.run import run_one

    controller = load_controller('mpc_apso_ntsmc_paper_literal')
    full = run_one(load_scenario('case1_none'), controller, 'inprocess', tmp_path / 'full',
                   figures=False, progress=False)
    assert full['lost_control'] and 'theta' in full['lost_control']
    literal = dataclasses.replace(load_scenario('case1_none_paper_literal'), duration=40.0)
    assert literal.vehicle.endswith('vehicle_paper_literal.yaml')
    ok = run_one(literal, controller, 'inprocess', tmp_path / 'literal', figures=False,
                 progress=False)
    assert ok['lost_control'] is None
    assert ok['mae_after_20s']['theta'] < 0.2 and ok['mae_after_20s']['z'] < 0.5
