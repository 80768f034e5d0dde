"""Sweeps (``make sweep``): spec validation, expansion and keys, the smoke sweep on a Dask
LocalCluster, serial == parallel, resume after a kill, failure capture, the statistics."""

import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = [str(p) for p in sorted((ROOT / 'src').iterdir()) if (p / 'package.xml').exists()]

from auv_bringup.sweep import load_rows, main, run_sweep  # noqa: E402
from auv_bringup.sweep_report import paired_comparison, results_frame, summarize  # noqa: E402
from auv_bringup.sweep_run import is_timing  # noqa: E402
from auv_bringup.sweep_spec import load_sweep  # noqa: E402
from auv_msgs_py.config_io import ConfigError  # noqa: E402


@pytest.fixture(autouse=True)
def _worker_path(monkeypatch):
    """Dask worker processes import the packages from src/ too (they inherit the env)."""
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(SRC + [os.environ.get('PYTHONPATH', '')]))


@pytest.fixture(scope='module')
def cluster():
    """An 'existing' Dask cluster (2 worker processes on loopback), used by address."""
    from dask.distributed import LocalCluster

    old = os.environ.get('PYTHONPATH')
    os.environ['PYTHONPATH'] = os.pathsep.join(SRC + [old or ''])
    try:            # the workers are spawned now, with this environment
        c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                         dashboard_address=None, silence_logs=40)
    finally:
        if old is None:
            del os.environ['PYTHONPATH']
        else:
            os.environ['PYTHONPATH'] = old
    with c:
        yield c.scheduler_address


def _spec(tmp_path, text: str, name: str = 'spec.yaml') -> pathlib.Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _stable(row: dict) -> dict:
    """A row without its wall-clock columns."""
    return {k: v for k, v in row.items() if not is_timing(k)}


BASE = """
name: t
scenarios: [case1_none]
controllers: [pd_pd]
seeds: [0]
mae_from: 0.0
"""


@pytest.mark.parametrize('extra, key', [
    ('colour: red\n', 'colour'),
    ('axes: {model_error.added_mas_scale: {grid: [1.0]}}\n', 'model_error.added_mas_scale'),
    ('axes: {model_error.damping_scale: {grid: [0.7, 20.0]}}\n', 'model_error.damping_scale'),
    ('axes: {duration: {between: [1, 2]}}\n', 'duration'),
    ('fixed: {current.speed: 0.2}\n', 'current.speed'),
    ('fixed: {current.kind: wave, current.direction_deg: 90}\n', 'current.direction_deg'),
    ('fixed: {velocity_controller.law: 3}\n', 'velocity_controller.law'),
    ('fixed: {velocity_controller.pd.kp.pitch: 0.0}\n', 'velocity_controller.pd.kp.pitch'),
    ('axes: {current.speed: {uniform: [0, 0.3]}}\nfixed: {current.kind: constant}\n',
     'samples.count'),
    ('compare: {baseline: mpc_pso_smc}\n', 'compare.baseline'),
])
def test_bad_spec_is_refused_naming_the_key(tmp_path, capsys, extra, key):
    path = _spec(tmp_path, BASE + extra)
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        load_sweep(str(path))
    out = tmp_path / 'out'
    assert main([str(path), '--workers', '0', '--out', str(out)]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()                       # refused before anything ran


def test_unknown_controller_and_seed_errors(tmp_path):
    with pytest.raises(ConfigError, match='controllers: unknown controller'):
        load_sweep(str(_spec(tmp_path, BASE.replace('[pd_pd]', '[pd_pdd]'))))
    with pytest.raises(ConfigError, match='seeds'):
        load_sweep(str(_spec(tmp_path, BASE.replace('seeds: [0]', 'seeds: [0, 0]'))))


def test_expansion_counts_keys_and_draws(tmp_path):
    text = BASE.replace('[pd_pd]', '[pd_pd, mpc_pso_smc]').replace('[0]', '[0, 1, 2]') + """
fixed: {duration: 5.0, current.kind: constant}
axes:
  current.direction_deg: {grid: [0, 90, 180, 270]}
  current.speed: {grid: [0.0, 0.2]}
  model_error.added_mass_scale: {uniform: [0.7, 1.3]}
samples: {count: 3, seed: 7}
"""
    spec = load_sweep(str(_spec(tmp_path, text)))
    # 4 directions x 2 speeds x 3 draws x 3 seeds x 2 controllers, but a zero current
    # has the same inputs from every direction: 3 of the 4 directions at speed 0 collapse.
    assert len(spec.points) == (4 * 2 - 3) * 3 * 3 * 2
    assert len({p.key for p in spec.points}) == len(spec.points)
    draws = {dict(p.settings)['model_error.added_mass_scale'] for p in spec.points}
    rng = np.random.default_rng(7)
    assert draws == {float(rng.uniform(0.7, 1.3)) for _ in range(3)}
    # the key depends on the inputs, not on the file's layout or the point's position
    reordered = text.replace('  current.direction_deg: {grid: [0, 90, 180, 270]}\n', '') \
        .replace('axes:\n', 'axes:\n  current.direction_deg: {grid: [270, 180, 90, 0]}\n')
    again = load_sweep(str(_spec(tmp_path, reordered, 'b.yaml')))
    assert {p.key for p in again.points} == {p.key for p in spec.points}
    assert [p.key for p in again.points] != [p.key for p in spec.points]


def _worker_timers(dask_worker) -> dict:
    """The periodic callbacks of a Dask worker: name -> period [ms]."""
    return {name: pc.callback_time for name, pc in dask_worker.periodic_callbacks.items()}


def test_embedded_cluster_runs_without_the_dashboards_bookkeeping():
    """The engine's LocalCluster has no worker profiler and slower event-loop checks
    (``LOCAL_CLUSTER_CONFIG``); with Dask's own settings (``{}``) the profiler runs."""
    from auv_bringup.sweep_engine import Engine

    timers = {}
    for label, config in (('engine', None), ('dask', {})):
        with Engine(1, cluster_config=config) as engine:
            (timers[label],) = engine.client.run(_worker_timers).values()
    assert 'profile' not in timers['engine'] and timers['engine']['tick'] == 500
    assert timers['engine']['monitor'] == 2000
    assert 'profile' in timers['dask'] and timers['dask']['tick'] == 20


def test_smoke_sweep_on_a_localcluster_equals_serial(tmp_path, report):
    """The shipped 2 x 2 smoke sweep with 2 workers, then serially: identical rows."""
    spec = load_sweep('smoke')
    assert len(spec.points) == 4 and spec.fixed['duration'] == 10.0
    t0 = time.monotonic()
    meta = run_sweep(spec, tmp_path / 'par', workers=2, progress=False)
    t_par = time.monotonic() - t0
    assert meta['status_counts'] == {'ok': 4}
    for name in ('parquet', 'csv', 'summary', 'comparison', 'tables'):
        assert pathlib.Path(meta['outputs'][name]).stat().st_size > 100
    assert (tmp_path / 'par' / 'figures' / 'mae_box.png').stat().st_size > 1000
    t0 = time.monotonic()
    run_sweep(spec, tmp_path / 'ser', workers=0, progress=False)
    t_ser = time.monotonic() - t0
    par, ser = load_rows(spec, tmp_path / 'par'), load_rows(spec, tmp_path / 'ser')
    assert len({r['worker'] for r in par}) == 2        # both workers ran points
    assert [_stable(r) for r in par] == [_stable(r) for r in ser]
    for r in par:
        assert all(math.isfinite(r[f'mae.{d}']) for d in ('x', 'y', 'z', 'theta', 'psi'))
        assert r['controller'] in r['run_key'] or len(r['run_key']) == 16
    import pandas as pd

    table = pd.read_parquet(tmp_path / 'par' / 'results.parquet')
    assert list(table['scenario']) == [p.scenario for p in spec.points]
    assert table['git_commit'].notna().all() and (table['duration_s'] == 10.0).all()
    for col in ('mae.x', 'rmse.psi', 'max_abs.z', 'thrust.effort_integral',
                'thrust.saturated_fraction.surge', 'chattering.total_variation_per_s.N'):
        assert table[col].notna().all(), col
    tables = (tmp_path / 'par' / 'tables.md').read_text()
    assert 'Table 3' in tables and '| pd_pd | ours | 1 |' in tables
    report('smoke sweep (4 x 10 s runs)', {'localcluster_2w_s': t_par, 'serial_s': t_ser})


def _slow_spec(tmp_path) -> pathlib.Path:
    return _spec(tmp_path, BASE.replace('[0]', '{start: 0, count: 4}')
                 + 'fixed: {duration: 3.0}\n', 'resume.yaml')


def test_resume_after_a_kill_runs_only_the_missing_points(tmp_path, cluster):
    path = _slow_spec(tmp_path)
    out = tmp_path / 'out'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(SRC + [os.environ.get('PYTHONPATH',
                                                                              '')])}
    proc = subprocess.Popen([sys.executable, '-m', 'auv_bringup.sweep', str(path), '--workers',
                             '0', '--out', str(out)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not list((out / 'runs').glob('*.json')) and time.monotonic() < deadline:
            assert proc.poll() is None, 'the sweep ended before the kill'
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    before = {p.name: p.read_bytes() for p in (out / 'runs').glob('*.json')}
    assert 1 <= len(before) < 4
    spec = load_sweep(str(path))
    with pytest.raises(ConfigError, match='--resume'):
        run_sweep(spec, out, workers=0, progress=False)
    meta = run_sweep(spec, out, scheduler=cluster, resume=True, progress=False)
    assert meta['skipped'] == len(before) and meta['ran'] == 4 - len(before)
    assert meta['status_counts'] == {'ok': 4}
    for name, data in before.items():                   # kept, not re-run
        assert (out / 'runs' / name).read_bytes() == data
    assert not list((out / 'runs').glob('*.tmp'))
    # the resumed sweep on the cluster gives the rows a fresh serial sweep gives
    fresh = tmp_path / 'fresh'
    run_sweep(spec, fresh, workers=0, progress=False, report=False)
    assert [_stable(r) for r in load_rows(spec, out)] == \
        [_stable(r) for r in load_rows(spec, fresh)]


def test_failures_are_recorded_and_the_sweep_goes_on(tmp_path, cluster):
    """A run that raises on the worker (its scenario file vanished after the check) becomes
    an error row, a run that loses control (the paper's +-20 N m moment bounds with the
    full Munk moment lose pitch at t = 27.8 s, as test_scenarios shows) a lost_control row
    with its metrics; the other run completes."""
    scenario = tmp_path / 'gone.yaml'
    scenario.write_text((ROOT / 'config' / 'scenarios' / 'case1_none.yaml').read_text()
                        .replace('name: case1_none', 'name: gone'))
    path = _spec(tmp_path, BASE.replace('[case1_none]', f'[case1_none, {scenario}]')
                 + 'fixed: {duration: 2.0}\n')
    spec = load_sweep(str(path))
    scenario.unlink()
    meta = run_sweep(spec, tmp_path / 'out', scheduler=cluster, progress=False)
    assert meta['status_counts'] == {'ok': 1, 'error': 1}
    rows = {r['scenario']: r for r in load_rows(spec, tmp_path / 'out')}
    bad = rows[str(scenario)]
    assert bad['status'] == 'error' and 'unknown scenario' in bad['error']
    ok = rows['case1_none']
    assert ok['status'] == 'ok' and ok['error'] is None and ok['lost_control'] is None
    summary = (tmp_path / 'out' / 'summary.md').read_text()
    assert '| 1 | 1 | — |' in summary                  # n = 1, 1 error, no lost share

    path = _spec(tmp_path, BASE.replace('[pd_pd]', '[mpc_apso_ntsmc_paper_literal]')
                 + 'fixed: {duration: 28.0}\n', 'lost.yaml')
    spec = load_sweep(str(path))
    meta = run_sweep(spec, tmp_path / 'lost', scheduler=cluster, progress=False)
    assert meta['status_counts'] == {'lost_control': 1}
    lost, = load_rows(spec, tmp_path / 'lost')
    assert 'theta' in lost['lost_control'] and lost['error'] is None
    assert lost['t_end'] < 28.0 and math.isfinite(lost['mae.theta'])
    summary = (tmp_path / 'lost' / 'summary.md').read_text()
    assert '| 1 | 0 | 1.0000 |' in summary             # lost share 1 of 1


def _rows(values_a, values_b, lost_b=()):
    rows = []
    for i, (a, b) in enumerate(zip(values_a, values_b, strict=True)):
        for ctrl, v in (('A', a), ('B', b)):
            rows.append({'index': len(rows), 'run_key': f'{ctrl}{i}', 'scenario': 's',
                         'controller': ctrl, 'seed': i, 'status': 'lost_control'
                         if ctrl == 'B' and i in lost_b else 'ok',
                         **{f'mae.{d}': v for d in ('x', 'y', 'z', 'theta', 'psi')}})
    return rows


class _Spec:
    name, mae_from, scenarios, controllers, baseline = 't', 20.0, ('s',), ('A', 'B'), 'A'
    fixed, varied, axes = {}, (), ()


def test_summary_statistics_against_numpy():
    a = [0.5, 0.7, 0.6, 0.9, 0.8, 0.4]
    b = [0.3, 0.2, 0.5, 0.1, 0.6, 0.35]
    s = summarize(results_frame(_rows(a, b, lost_b=(1, 4))), _Spec)
    rb = s[s['controller'] == 'B'].iloc[0]
    assert rb['n'] == 6 and rb['lost_share'] == pytest.approx(2 / 6)
    assert rb['mae.x.mean'] == pytest.approx(np.mean(b))
    assert rb['mae.x.std'] == pytest.approx(np.std(b, ddof=1))
    assert rb['mae.x.median'] == pytest.approx(np.median(b))
    assert rb['mae.x.p95'] == pytest.approx(np.percentile(b, 95))


def test_paired_test_exact_wilcoxon_p():
    """B below A in all 6 pairs: the exact two-sided signed-rank p is 2 / 2^6."""
    a = [0.5, 0.7, 0.6, 0.9, 0.8, 0.4]
    b = [0.3, 0.2, 0.5, 0.1, 0.6, 0.35]
    res = paired_comparison(results_frame(_rows(a, b)), _Spec)
    x = next(r for r in res if r['dof'] == 'x')
    assert x['n'] == 6 and x['b_lower'] == 6
    assert x['p'] == pytest.approx(2 / 64)
    assert x['median_diff'] == pytest.approx(np.median(np.subtract(b, a)))
    from auv_bringup.sweep_report import _sentence

    assert 'significant, B is better' in _sentence(x)
    mixed = paired_comparison(results_frame(_rows(a, [0.6, 0.6, 0.7, 0.8, 0.9, 0.3])), _Spec)
    assert 'not significant' in _sentence(mixed[0])


def test_mean_std_tables_against_numpy():
    from auv_bringup.sweep_report import mean_std_tables

    a = [0.5, 0.7, 0.6]
    b = [0.3, 0.2, 0.5]
    rows = _rows(a, b)
    for r in rows:
        r['scenario'] = 'case1_none'
        r['controller'] = {'A': 'pd_pd', 'B': 'mpc_apso_ntsmc'}[r['controller']]

    class Spec(_Spec):
        scenarios, controllers = ('case1_none',), ('pd_pd', 'mpc_apso_ntsmc')

    text = mean_std_tables(results_frame(rows), Spec)
    assert 'Table 3' in text and '| pd_pd | paper | 1 | 0.2897 |' in text
    want = f'{np.mean(b):.4f} ± {np.std(b, ddof=1):.4f}'
    assert f'| mpc_apso_ntsmc | ours | 3 | **{want}** |' in text
    assert f'| pd_pd | ours | 3 | {np.mean(a):.4f} ± {np.std(a, ddof=1):.4f} |' in text
    assert 'Ranking of the means vs the paper: same order in every column.' in text
