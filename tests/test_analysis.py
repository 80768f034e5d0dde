"""Tests of the offline analysis: metrics against oracles, figures, paper tables and the CLI.

Oracles are independent numpy expressions of the known synthetic error (or closed forms),
never the analysis code itself.
"""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_bringup.analysis import compute_metrics, ssa
from auv_bringup.analysis_cli import main
from auv_bringup.figures import write_overlay_figures, write_run_figures
from auv_bringup.run_alignment import RunData
from auv_bringup.tables import PAPER_MAE, paper_tables

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / 'fixtures'))
import make_fixture_bag as fx  # noqa: E402

DOF = ('x', 'y', 'z', 'theta', 'psi')
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def make_run(t, eta, eta_ref, **arrays):
    """RunData in memory; every array not given is NaN (as for an absent topic)."""
    n = t.size
    nan = np.full((n, 5), np.nan)
    fields = dict(path='memory', stamps_ns=np.round(t * 1e9).astype(np.int64), t=t, eta=eta,
                  nu=np.zeros((n, 5)), eta_ref=eta_ref, eta_ref_dot=nan, v_cmd=nan,
                  tau_cmd=nan, thrust=nan, thrust_saturated=nan, current=np.full((n, 3), np.nan),
                  wrench_dist=nan, disturbance_estimate=nan)
    fields.update(arrays)
    return RunData(**fields)


def helix_run(t, error, **arrays):
    ref, _ = fx.helix(t)
    return make_run(t, ref + error, ref, **arrays)


T100 = np.round(np.arange(10001) * 0.01, 2)  # 0 .. 100 s at h = 0.01 s


# --- tracking metrics ---------------------------------------------------------------------

def test_mae_rmse_max_match_the_known_error_through_a_bag(tmp_path):
    t = np.round(np.arange(0, 40.01, 0.05), 2)
    ref, rate = fx.helix(t)
    err = np.column_stack([np.full_like(t, 0.1), 0.2 * np.sin(0.5 * t),
                           -0.05 + 0.02 * np.cos(t), np.full_like(t, -0.001),
                           0.01 * np.sin(0.3 * t)])
    fx.write_run_bag(tmp_path / 'b', t, ref + err, rate, eta_ref=ref)
    m = compute_metrics(RunData.from_bag(tmp_path / 'b'), mae_from=20.0)
    w = t >= 20.0
    for j, d in enumerate(DOF):
        e = err[w, j]
        assert m['mae'][d] == pytest.approx(np.mean(np.abs(e)), abs=1e-9), d
        assert m['rmse'][d] == pytest.approx(np.sqrt(np.mean(e ** 2)), abs=1e-9), d
        assert m['max_abs'][d] == pytest.approx(np.max(np.abs(e)), abs=1e-9), d
    assert m['n_window'] == w.sum() == 401
    # closed forms as a sanity check of the oracle: constant errors are exact
    assert m['mae']['x'] == pytest.approx(0.1, abs=1e-12)
    assert m['rmse']['theta'] == pytest.approx(0.001, abs=1e-12)


def test_mae_of_a_sine_error_approaches_its_closed_form():
    """|A sin| averages to 2A/pi over whole periods: 0.2 sin(0.5 t) over 20 .. 20 + 8 pi s."""
    t = np.round(np.arange(0, 20 + 8 * np.pi, 0.001), 3)
    err = np.zeros((t.size, 5))
    err[:, 1] = 0.2 * np.sin(0.5 * (t - 20.0))
    m = compute_metrics(helix_run(t, err))
    assert m['mae']['y'] == pytest.approx(0.4 / np.pi, rel=1e-3)
    assert m['rmse']['y'] == pytest.approx(0.2 / np.sqrt(2), rel=1e-3)


def test_mae_window_starts_inclusively_at_mae_from():
    t = np.round(np.arange(0, 30.01, 0.5), 1)
    err = np.zeros((t.size, 5))
    err[t < 20.0, 0] = 100.0  # the transient is excluded ...
    err[t == 20.0, 0] = 2.1  # ... the sample at exactly 20 s is included
    m = compute_metrics(helix_run(t, err), mae_from=20.0)
    n_window = np.count_nonzero(t >= 20.0)
    assert m['n_window'] == n_window == 21
    assert m['mae']['x'] == pytest.approx(2.1 / n_window, abs=1e-12)
    assert m['max_abs']['x'] == pytest.approx(2.1)
    assert compute_metrics(helix_run(t, err), mae_from=0.0)['max_abs']['x'] == 100.0


def test_yaw_error_across_the_wrap_is_the_offset_not_pi():
    """Reference psi = 0.1 t unwrapped (to 10 rad), measurement wrapped with a 0.01 offset."""
    t = T100
    ref, _ = fx.helix(t)
    eta = ref.copy()
    eta[:, 4] = np.angle(np.exp(1j * (0.1 * t + 0.01)))  # wrapped to (-pi, pi]
    assert np.ptp(eta[:, 4]) > 6.0  # it does cross the wrap
    m = compute_metrics(make_run(t, eta, ref))
    assert m['mae']['psi'] == pytest.approx(0.01, abs=1e-9)
    assert m['max_abs']['psi'] == pytest.approx(0.01, abs=1e-9)
    assert m['rmse']['psi'] == pytest.approx(0.01, abs=1e-9)


def test_yaw_error_across_the_wrap_through_quaternions_in_a_bag(tmp_path):
    t = np.round(np.arange(0, 60.01, 0.1), 1)  # psi_d = 0.1 t crosses pi at 31.4 s
    ref, rate = fx.helix(t)
    eta = ref.copy()
    eta[:, 4] -= 0.01
    fx.write_run_bag(tmp_path / 'wrap', t, eta, rate, eta_ref=ref)
    run = RunData.from_bag(tmp_path / 'wrap')
    assert np.abs(run.eta_ref[:, 4]).max() <= np.pi  # both come back wrapped
    m = compute_metrics(run)
    assert m['mae']['psi'] == pytest.approx(0.01, abs=1e-9)
    assert m['max_abs']['psi'] == pytest.approx(0.01, abs=1e-9)


def test_ssa_maps_into_minus_pi_pi():
    assert_allclose(ssa([0.0, 2 * np.pi + 0.1, -2 * np.pi - 0.1, 3 * np.pi]),
                    [0.0, 0.1, -0.1, -np.pi], atol=1e-12)


# --- velocity, thrust, chattering, RBF, guidance -------------------------------------------

def test_velocity_tracking_mae_is_the_known_offset():
    t = np.round(np.arange(0, 30.01, 0.1), 1)
    nu = np.tile([1.0, 0.1, 0.25, 0.002, 0.1], (t.size, 1))
    offset = np.array([0.01, -0.02, 0.03, 0.001, -0.002])
    m = compute_metrics(helix_run(t, 0.0, nu=nu, v_cmd=nu - offset))
    expected = dict(zip('uvwqr', np.abs(offset), strict=True))
    assert m['velocity']['mae'] == pytest.approx(expected, abs=1e-12)


def test_thrust_effort_and_saturation():
    t = np.round(np.arange(0, 10.01, 0.01), 2)
    thrust = np.tile([10.0, -20.0, 30.0, 135.0, -90.0], (t.size, 1))
    flags = np.zeros((t.size, 5))
    flags[: t.size // 4, 3] = 1.0
    m = compute_metrics(helix_run(t, 0.0, thrust=thrust, thrust_saturated=flags))
    th = m['thrust']
    assert th['mean_abs'] == pytest.approx(
        {'surge': 10, 'sway_fwd': 20, 'sway_aft': 30, 'heave_fwd': 135, 'heave_aft': 90})
    assert th['effort_integral'] == pytest.approx(285.0 * 10.0)  # sum |T| x duration [N s]
    assert th['saturated_fraction']['heave_fwd'] == pytest.approx((t.size // 4) / t.size)
    assert th['saturated_fraction']['surge'] == 0.0
    # without recorded flags, samples at a limit count as saturated
    m = compute_metrics(helix_run(t, 0.0, thrust=thrust))
    assert m['thrust']['saturated_fraction'] == pytest.approx(
        {'surge': 0, 'sway_fwd': 0, 'sway_aft': 0, 'heave_fwd': 1, 'heave_aft': 1})
    assert 'within' in m['thrust']['saturation_source']


def test_chattering_is_total_variation_per_second():
    """tau_X alternating +-a every step of h: |delta| = 2a per h, i.e. 2a/h per second."""
    h, a = 0.01, 3.0
    t = np.round(np.arange(0, 30.0 + h / 2, h), 2)
    tau = np.zeros((t.size, 5))
    tau[:, 0] = a * (-1.0) ** np.arange(t.size)
    tau[:, 2] = 50.0
    tau[:, 4] = 0.5 * t  # a ramp: variation = slope
    m = compute_metrics(helix_run(t, 0.0, tau_cmd=tau))
    tv = m['chattering']['total_variation_per_s']
    assert tv['X'] == pytest.approx(2 * a / h, rel=1e-9)
    assert tv['Z'] == 0.0
    assert tv['N'] == pytest.approx(0.5, rel=1e-9)


def test_rbf_estimate_error_only_when_a_wrench_was_injected():
    t = np.round(np.arange(0, 30.01, 0.1), 1)
    injected = np.column_stack([np.sin(t), np.cos(t), np.zeros_like(t), 0.1 * t, -t])
    run = helix_run(t, 0.0, wrench_dist=injected, disturbance_estimate=injected + 0.5)
    run.present = frozenset({'/auv/disturbance/wrench'})
    rbf = compute_metrics(run)['rbf_estimate']
    assert rbf['injected'] is True
    assert rbf['rms_error'] == pytest.approx(dict.fromkeys('XYZMN', 0.5), abs=1e-12)
    quiet = helix_run(t, 0.0, disturbance_estimate=injected)
    rbf = compute_metrics(quiet)['rbf_estimate']
    assert rbf['injected'] is False and rbf['rms_error'] is None
    assert 'not meaningful' in rbf['note']


def test_guidance_solve_time_stats_use_only_the_solved_samples():
    t = np.round(np.arange(0, 10.01, 0.1), 1)
    solved = (np.arange(t.size) % 10 == 0).astype(float)
    solve_time = np.where(solved == 1.0, 0.01 + 0.001 * np.arange(t.size), 99.0)
    gap = np.where(solved == 1.0, 1e-3, 5.0)
    run = helix_run(t, 0.0, guidance={'t': t, 'solve_time_s': solve_time, 'solved': solved,
                                      'gap': gap, 'success': np.ones(t.size)})
    g = compute_metrics(run)['guidance']
    picked = solve_time[solved == 1.0]
    assert g['n_solved'] == 11
    assert g['solve_time_s']['max'] == pytest.approx(picked.max())
    assert g['solve_time_s']['median'] == pytest.approx(0.01 + 0.001 * 50)
    assert picked.max() >= g['solve_time_s']['p99'] >= np.sort(picked)[-2]
    assert g['gap']['max'] == pytest.approx(1e-3)


def test_metrics_are_json_without_nan_even_with_missing_topics(tmp_path):
    t = np.round(np.arange(0, 5.01, 0.1), 1)
    ref, rate = fx.helix(t)
    fx.write_run_bag(tmp_path / 'b', t, ref, rate)  # no reference topic at all
    m = compute_metrics(RunData.from_bag(tmp_path / 'b'))
    text = json.dumps(m, allow_nan=False)
    assert json.loads(text)['mae'] == dict.fromkeys(DOF)
    assert m['velocity'] is None and m['thrust'] is None and m['guidance'] is None
    assert any('eta_ref is NaN' in n for n in m['notes'])
    mae = compute_metrics(helix_run(t, 0.1), mae_from=0.0)['mae']
    assert all(type(v) is float for v in mae.values())


# --- the shipped fixture bag --------------------------------------------------------------

@pytest.fixture(scope='module')
def fixture_bag():
    """The shipped bag (never regenerated here: a missing fixture is a failure, not a pass)."""
    assert (fx.FIXTURE_DIR / 'metadata.yaml').exists(), (
        f'{fx.FIXTURE_DIR} missing: regenerate it with tests/fixtures/make_fixture_bag.py')
    return fx.FIXTURE_DIR


def test_fixture_bag_matches_its_known_error(fixture_bag):
    size = sum(f.stat().st_size for f in fixture_bag.iterdir())
    assert size < 200_000
    m = compute_metrics(RunData.from_bag(fixture_bag))
    t = fx.fixture_arrays()['t']
    err = fx.fixture_error(t)[t >= 20.0]
    expected = dict(zip(DOF, np.abs(err).mean(axis=0), strict=True))
    assert m['mae'] == pytest.approx(expected, abs=1e-9)
    assert m['scenario'] == 'case1_none' and m['controller'] == 'mpc_apso_ntsmc'
    assert m['guidance']['n_solved'] == 21


def test_fixture_bag_matches_script(fixture_bag, tmp_path):
    ours = compute_metrics(RunData.from_bag(fx.make_fixture(tmp_path / 'bag_small')))
    shipped = compute_metrics(RunData.from_bag(fixture_bag))
    for key in ('bag',):
        ours.pop(key), shipped.pop(key)
    assert ours == shipped


# --- figures ------------------------------------------------------------------------------

def test_figures_are_written_as_png(fixture_bag, tmp_path):
    run = RunData.from_bag(fixture_bag)
    paths = write_run_figures(run, tmp_path / 'fig')
    assert sorted(p.name for p in paths) == ['disturbance.png', 'path3d.png', 'thrust.png',
                                             'tracking.png', 'velocity.png']
    t = np.round(np.arange(0, 30.01, 0.5), 1)
    other = helix_run(t, 0.3)
    paths += write_overlay_figures({'fixture': run, 'offset': other}, tmp_path / 'fig')
    assert [p.name for p in write_run_figures(other, tmp_path / 'bare')] == ['path3d.png',
                                                                             'tracking.png']
    for p in paths:
        assert p.stat().st_size > 1000 and p.read_bytes()[:8] == PNG_MAGIC, p


# --- paper tables -------------------------------------------------------------------------

def _run(scenario, controller, values):
    return {'scenario': scenario, 'controller': controller,
            'mae_after_20s': dict(zip(DOF, values, strict=True))}


def test_paper_tables_layout_and_computed_ranking_note():
    paper = PAPER_MAE['case1_none']
    same = [_run('case1_random', c, np.array(v) / 10) for c, v in
            PAPER_MAE['case1_random'].items()]
    # ours: pd_pd best in x (paper: worst); otherwise the paper's order
    ours = [_run('case1_none', 'pd_pd', [0.01, *paper['pd_pd'][1:]]),
            _run('case1_none', 'mpc_pso_smc', paper['mpc_pso_smc']),
            _run('case1_none', 'mpc_apso_ntsmc', paper['mpc_apso_ntsmc'])]
    md = paper_tables(ours + same + [_run('case9_custom', 'pd_pd', [1, 2, 3, 4, 5])])
    for number in range(3, 9):
        assert f'### Table {number}:' in md
    assert '| pd_pd | paper | 0.2897 | 0.2445 |' in md
    assert '| pd_pd | ours | **0.0100** |' in md
    block = md.split('### Table 3')[1].split('### Table 4')[0]
    assert ('**differs** in x (paper: mpc_apso_ntsmc < mpc_pso_smc < pd_pd; '
            'ours: pd_pd < mpc_apso_ntsmc < mpc_pso_smc)') in block
    assert 'Same order in y, z, theta, psi.' in block
    block = md.split('### Table 4')[1].split('### Table 5')[0]
    assert 'same order in every column' in block
    assert md.split('### Table 6')[1].count('No runs of ours for this scenario.') == 3
    assert '`case9_custom` (not in the paper)' in md


def test_paper_tables_average_repeats_and_reject_incomplete_runs():
    runs = [_run('case2_wave', 'pd_pd', [0.1] * 5), _run('case2_wave', 'pd_pd', [0.3] * 5)]
    md = paper_tables(runs)
    assert '| pd_pd | ours (2 seeds) | 0.2000 ± 0.1414 |' in md  # one row: nothing bold
    assert 'not comparable' in md.split('### Table 8')[1]
    with pytest.raises(ValueError, match=r"run 0 has no 'mae_after_20s'"):
        paper_tables([{'scenario': 'case1_none', 'controller': 'pd_pd'}])


# --- command line -------------------------------------------------------------------------

def test_cli_bad_path_exits_2_with_a_message_and_no_traceback(tmp_path, capsys):
    assert main(['analyze', str(tmp_path / 'nope'), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'error: {tmp_path / "nope"}: no such bag')
    assert 'Traceback' not in err


def test_cli_as_a_process_exits_2_on_a_directory_without_metadata(tmp_path, repo_root):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), MPLBACKEND='Agg')
    proc = subprocess.run([sys.executable, '-m', 'auv_bringup.analysis_cli', 'analyze',
                           str(tmp_path)], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.startswith('error: ') and 'no metadata.yaml' in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_cli_writes_metrics_figures_tables(fixture_bag, tmp_path, capsys):
    t = np.round(np.arange(0, 30.01, 0.5), 1)
    ref, rate = fx.helix(t)
    cut = fx.write_run_bag(tmp_path / 'cut', t, ref + 0.2, rate, eta_ref=ref)
    data = (cut / 'cut.mcap').read_bytes()
    (cut / 'cut.mcap').write_bytes(data[:int(0.6 * len(data))])
    out = tmp_path / 'out'
    assert main(['analyze', str(fixture_bag), str(cut), '--out', str(out)]) == 0
    captured = capsys.readouterr()
    assert '| case1_none/mpc_apso_ntsmc | 0.1000 |' in captured.out
    assert 'warning: ' in captured.err and 'readable prefix' in captured.err
    metrics = json.loads((out / 'bag_small' / 'metrics.json').read_text())
    assert metrics['mae']['x'] == pytest.approx(0.1)
    assert json.loads((out / 'cut' / 'metrics.json').read_text())['truncated'] is True
    assert (out / 'bag_small' / 'tracking.png').read_bytes()[:8] == PNG_MAGIC
    assert (out / 'overlay_errors.png').exists()
    assert 'Table 3' in (out / 'tables.md').read_text()
