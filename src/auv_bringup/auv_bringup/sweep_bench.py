"""Sweep-engine benchmark (the ``sweep`` section of ``make bench``).

``python -m auv_bringup.sweep_bench [--runs N] [--duration S]``

The same N sweep points (case1_wave / mpc_apso_ntsmc, seeds 0..N-1, S simulated seconds)
are run on a Dask LocalCluster of 1 and of 2 worker processes and on a plain
``multiprocessing`` pool of 2 processes. Each engine first runs one short warm-up point per
process (imports, first allocation), then the N points are timed from submission to the
last result. Reported (``bench.json['sweep']``):

* ``runs_per_min_1w``, ``runs_per_min_2w`` and ``speedup_2w`` (target >= 1.8 on 2 cores:
  the runs are independent, so it is bounded by the cores that are really free);
* ``pool_runs_per_min_2w`` and ``dask_overhead_s_per_run`` = (Dask wall - pool wall) / N
  with 2 processes each (negative: within the noise);
* ``cluster_start_s``: starting the LocalCluster of 2, not in the walls above.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time
from typing import Any

from auv_bringup.bench_report import SPEEDUP_TARGET
from auv_bringup.sweep_run import run_point
from auv_bringup.sweep_spec import point_key, resolve_point, RunPoint

__all__ = ['bench_sweep', 'bench_points', 'SPEEDUP_TARGET']

SCENARIO, CONTROLLER = 'case1_wave', 'mpc_apso_ntsmc'


def bench_points(n: int, duration: float, first_seed: int = 0) -> list[RunPoint]:
    """``n`` points of the benchmark (seeds ``first_seed`` ...), as a sweep would make them."""
    points: list[RunPoint] = []
    cache: dict = {}
    for seed in range(first_seed, first_seed + n):
        settings = {'duration': float(duration)}
        sc, co, ov = resolve_point(SCENARIO, CONTROLLER, seed, settings, 'bench', cache)
        points.append(RunPoint(len(points), point_key(sc, co, ov, 0.0), SCENARIO, CONTROLLER,
                               seed, tuple(settings.items()), 0.0))
    return points


def _check(rows: list[dict[str, Any]], label: str) -> None:
    bad = [r for r in rows if r['status'] != 'ok']
    if bad:
        raise RuntimeError(f'sweep bench ({label}): {len(bad)} run(s) failed: '
                           f'{bad[0].get("error") or bad[0].get("lost_control")}')


def _dask(workers: int, points: list[RunPoint], warm: list[RunPoint]) -> tuple[float, float]:
    """(cluster start [s], wall of the timed points [s]) on a LocalCluster."""
    from dask.distributed import Client, LocalCluster, wait

    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host='127.0.0.1', dashboard_address=None, silence_logs=40) as cluster, \
            Client(cluster) as client:
        start = time.perf_counter() - t0
        names = list(client.scheduler_info()['workers'])
        warmups = [client.submit(run_point, warm[i], key=f'bench-warm-{i}', pure=False,
                                 workers=[w]) for i, w in enumerate(names)]
        wait(warmups)
        _check([f.result() for f in warmups], f'dask {workers} warm-up')
        t1 = time.perf_counter()
        futures = [client.submit(run_point, p, key=f'bench-{workers}-{p.key}', pure=False)
                   for p in points]
        rows = client.gather(futures)
        wall = time.perf_counter() - t1
    _check(rows, f'dask {workers}')
    return start, wall


def _pool(processes: int, points: list[RunPoint], warm: list[RunPoint]) -> float:
    """Wall of the timed points on a multiprocessing pool (spawned, like Dask's workers)."""
    ctx = multiprocessing.get_context('spawn')
    with ctx.Pool(processes) as pool:
        _check(pool.map(run_point, warm[:processes], chunksize=1), 'pool warm-up')
        t1 = time.perf_counter()
        rows = list(pool.imap_unordered(run_point, points, chunksize=1))
        wall = time.perf_counter() - t1
    _check(rows, 'pool')
    return wall


def bench_sweep(n_runs: int = 8, duration: float = 20.0) -> dict[str, Any]:
    """Throughput with 1 and 2 Dask workers and the overhead against a plain pool."""
    for var in ('OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'OPENBLAS_NUM_THREADS'):
        os.environ.setdefault(var, '1')          # the pool's processes, as Dask's nanny does
    points = bench_points(n_runs, duration)
    warm = bench_points(2, 1.0, first_seed=1000)
    _, wall1 = _dask(1, points, warm)
    start2, wall2 = _dask(2, points, warm)
    pool2 = _pool(2, points, warm)
    rpm = {k: 60.0 * n_runs / w for k, w in (('1', wall1), ('2', wall2), ('pool', pool2))}
    return {'scenario': SCENARIO, 'controller': CONTROLLER, 'n_runs': n_runs,
            'duration_s': duration, 'wall_s_1w': wall1, 'wall_s_2w': wall2,
            'pool_wall_s_2w': pool2, 'runs_per_min_1w': rpm['1'], 'runs_per_min_2w': rpm['2'],
            'pool_runs_per_min_2w': rpm['pool'], 'speedup_2w': wall1 / wall2,
            'speedup_target': SPEEDUP_TARGET, 'speedup_met': wall1 / wall2 >= SPEEDUP_TARGET,
            'dask_overhead_s_per_run': (wall2 - pool2) / n_runs, 'cluster_start_s': start2,
            'load_average': list(os.getloadavg())}


def format_sweep(s: dict[str, Any]) -> str:
    """The sweep section of the bench table (a few lines)."""
    return '\n'.join([
        f"sweep engine ({s['n_runs']} runs of {s['duration_s']:g} s, {s['scenario']} / "
        f"{s['controller']}):",
        f"  Dask 1 worker {s['runs_per_min_1w']:.1f} runs/min, 2 workers "
        f"{s['runs_per_min_2w']:.1f} runs/min: speedup {s['speedup_2w']:.2f}x (target >= "
        f"{s['speedup_target']}: {'met' if s['speedup_met'] else 'not met'})",
        f"  multiprocessing pool of 2: {s['pool_runs_per_min_2w']:.1f} runs/min; Dask overhead "
        f"{1e3 * s['dask_overhead_s_per_run']:+.0f} ms per run; LocalCluster start "
        f"{s['cluster_start_s']:.1f} s; load average {s['load_average'][0]:.2f}"])


def main(argv: list[str] | None = None) -> int:
    """Run only the sweep section."""
    parser = argparse.ArgumentParser(prog='sweep_bench', description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=8)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--out', default=None, help='write the figures as JSON here')
    args = parser.parse_args(argv)
    result = bench_sweep(args.runs, args.duration)
    print(format_sweep(result))
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
