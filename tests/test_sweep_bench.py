"""The sweep section of ``make bench`` runs and reports well-formed figures (no timing
assertions: a benchmark is not a test)."""

import math
import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = [str(p) for p in sorted((ROOT / 'src').iterdir()) if (p / 'package.xml').exists()]


def test_sweep_bench_small(monkeypatch):
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(SRC + [os.environ.get('PYTHONPATH', '')]))
    from auv_bringup.sweep_bench import bench_points, bench_sweep, format_sweep

    points = bench_points(2, 1.0)
    assert len({p.key for p in points}) == 2 and [p.seed for p in points] == [0, 1]
    s = bench_sweep(n_runs=2, duration=1.0, rounds=1)
    for key in ('runs_per_min_1w', 'runs_per_min_2w', 'pool_runs_per_min_2w', 'speedup_2w',
                'cluster_start_s', 'cluster_config_ratio'):
        assert math.isfinite(s[key]) and s[key] > 0, key
    walls = s['walls_s']
    assert sorted(walls) == ['1w', '2w', 'defaults_2w', 'pool_2w']
    assert all(len(v) == 1 for v in walls.values())        # every engine once a round
    assert (s['wall_s_1w'], s['wall_s_2w'], s['pool_wall_s_2w'],
            s['dask_defaults_wall_s_2w']) == tuple(min(walls[k]) for k in
                                                   ('1w', '2w', 'pool_2w', 'defaults_2w'))
    assert s['speedup_2w'] == s['wall_s_1w'] / s['wall_s_2w']
    assert s['speedup_met'] == (s['speedup_2w'] >= 1.8)
    assert s['dask_overhead_s_per_run'] == (s['wall_s_2w'] - s['pool_wall_s_2w']) / 2
    assert s['cluster_config_ratio'] == s['wall_s_2w'] / s['dask_defaults_wall_s_2w']
    # the CPU beside a run: the process's CPU beyond the run's thread, so near zero but
    # not below the clocks' resolution, and far under the run's own wall time
    for name, ms in s['side_cpu_ms_per_run'].items():
        assert -1.0 < ms < 1e3 * s['wall_s_1w'], name
    text = format_sweep(s)
    assert 'runs/min' in text and 'speedup' in text and 'overhead' in text
    assert 'fastest of 1 round(s)' in text


def test_sweep_bench_refuses_no_rounds():
    from auv_bringup.sweep_bench import bench_sweep

    with pytest.raises(ValueError, match='rounds'):
        bench_sweep(n_runs=2, duration=1.0, rounds=0)
