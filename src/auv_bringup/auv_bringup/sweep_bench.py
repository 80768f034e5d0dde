"""Sweep-engine benchmark (the ``sweep`` section of ``make bench``).

``python -m auv_bringup.sweep_bench [--runs N] [--duration S] [--rounds R]``

The same N sweep points (case1_wave / mpc_apso_ntsmc, seeds 0..N-1, S simulated seconds)
are run on the sweep's engine (:class:`auv_bringup.sweep_engine.Engine`: an embedded Dask
LocalCluster) of 1 and of 2 worker processes, on the same engine of 2 with Dask's own
settings instead of :data:`~auv_bringup.sweep_engine.LOCAL_CLUSTER_CONFIG`, and on a plain
``multiprocessing`` pool of 2 processes. Each first runs one short warm-up point per process
(imports, first allocation), then the N points are timed from submission to the last
result. The four alternate for R rounds (default 2) and each wall is the fastest of its
rounds, as the machine's speed drifts over a minute. Reported (``bench.json['sweep']``):

* ``runs_per_min_1w``, ``runs_per_min_2w`` and ``speedup_2w`` (target >= 1.8 on 2 cores:
  the runs are independent, so it is bounded by the cores that are really free);
* ``pool_runs_per_min_2w`` and ``dask_overhead_s_per_run`` = (Dask wall - pool wall) / N
  with 2 processes each (negative: within the noise);
* ``dask_defaults_wall_s_2w`` and ``cluster_config_ratio`` = engine wall / that wall, with
  2 workers each (below 1: the engine's settings gain);
* ``side_cpu_ms_per_run``: per engine, the median over all rounds of the CPU that the
  process running a point spent meanwhile beyond the point's own thread (Dask: the
  worker's event loop, profiler and monitors; pool: its result thread): a figure of the
  engine's own work that the machine's drift moves less than the walls;
* ``walls_s``: every round's wall of each;
* ``cluster_start_s``: starting the LocalCluster of 2 (fastest round), not in the walls.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time
from typing import Any

import numpy as np

from auv_bringup.bench_report import SPEEDUP_TARGET
from auv_bringup.sweep_engine import Engine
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


def timed_point(point: RunPoint) -> tuple[dict[str, Any], float]:
    """:func:`run_point` and the CPU [s] its process spent meanwhile on other threads."""
    thread, process = time.thread_time(), time.process_time()
    row = run_point(point)
    return row, (time.process_time() - process) - (time.thread_time() - thread)


def _check(rows: list[dict[str, Any]], label: str) -> None:
    bad = [r for r in rows if r['status'] != 'ok']
    if bad:
        raise RuntimeError(f'sweep bench ({label}): {len(bad)} run(s) failed: '
                           f'{bad[0].get("error") or bad[0].get("lost_control")}')


Timed = tuple[float, float, list[float]]   # (start [s], wall [s], side CPU per point [s])


def _dask(workers: int, points: list[RunPoint], warm: list[RunPoint],
          cluster_config: dict[str, Any] | None = None) -> Timed:
    """Cluster start, wall of the timed points and their side CPU on the sweep's engine."""
    from dask.distributed import wait

    t0 = time.perf_counter()
    with Engine(workers, cluster_config=cluster_config) as engine:
        client = engine.client
        assert client is not None                       # workers > 0: a cluster
        start = time.perf_counter() - t0
        names = list(client.scheduler_info()['workers'])
        warmups = [client.submit(run_point, warm[i], key=f'bench-warm-{i}', pure=False,
                                 workers=[w]) for i, w in enumerate(names)]
        wait(warmups)
        _check([f.result() for f in warmups], f'dask {workers} warm-up')
        t1 = time.perf_counter()
        results = list(engine.run_unordered(timed_point, points,
                                            [f'bench-{workers}-{p.key}' for p in points]))
        wall = time.perf_counter() - t1
    failed = [r for _, r, ok in results if not ok]
    if failed:
        raise RuntimeError(f'sweep bench (dask {workers}): {len(failed)} run(s) raised: '
                           f'{failed[0]!r}')
    _check([r[0] for _, r, _ in results], f'dask {workers}')
    return start, wall, [r[1] for _, r, _ in results]


def _pool(processes: int, points: list[RunPoint], warm: list[RunPoint]) -> Timed:
    """The same on a multiprocessing pool (spawned, like Dask's workers; start not timed)."""
    ctx = multiprocessing.get_context('spawn')
    with ctx.Pool(processes) as pool:
        _check(pool.map(run_point, warm[:processes], chunksize=1), 'pool warm-up')
        t1 = time.perf_counter()
        results = list(pool.imap_unordered(timed_point, points, chunksize=1))
        wall = time.perf_counter() - t1
    _check([r[0] for r in results], 'pool')
    return 0.0, wall, [r[1] for r in results]


def bench_sweep(n_runs: int = 8, duration: float = 20.0, rounds: int = 2) -> dict[str, Any]:
    """Throughput with 1 and 2 Dask workers, the overhead against a plain pool and the gain
    of the engine's cluster settings, fastest of ``rounds`` alternated rounds."""
    if rounds < 1:
        raise ValueError(f'rounds: expected >= 1, got {rounds}')
    for var in ('OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'OPENBLAS_NUM_THREADS'):
        os.environ.setdefault(var, '1')          # the pool's processes, as Dask's nanny does
    points = bench_points(n_runs, duration)
    warm = bench_points(2, 1.0, first_seed=1000)
    runs = {'1w': lambda: _dask(1, points, warm), '2w': lambda: _dask(2, points, warm),
            'defaults_2w': lambda: _dask(2, points, warm, cluster_config={}),
            'pool_2w': lambda: _pool(2, points, warm)}
    timed: dict[str, list[Timed]] = {k: [] for k in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            timed[name].append(run())
    walls = {k: [t[1] for t in v] for k, v in timed.items()}
    side = {k: 1e3 * float(np.median([c for t in v for c in t[2]])) for k, v in timed.items()}
    wall1, wall2, default2, pool2 = (min(walls[k]) for k in runs)
    rpm = {k: 60.0 * n_runs / w for k, w in (('1', wall1), ('2', wall2), ('pool', pool2))}
    return {'scenario': SCENARIO, 'controller': CONTROLLER, 'n_runs': n_runs,
            'duration_s': duration, 'rounds': rounds, 'walls_s': walls,
            'wall_s_1w': wall1, 'wall_s_2w': wall2,
            'pool_wall_s_2w': pool2, 'runs_per_min_1w': rpm['1'], 'runs_per_min_2w': rpm['2'],
            'pool_runs_per_min_2w': rpm['pool'], 'speedup_2w': wall1 / wall2,
            'speedup_target': SPEEDUP_TARGET, 'speedup_met': wall1 / wall2 >= SPEEDUP_TARGET,
            'dask_overhead_s_per_run': (wall2 - pool2) / n_runs,
            'dask_defaults_wall_s_2w': default2, 'cluster_config_ratio': wall2 / default2,
            'side_cpu_ms_per_run': side,
            'cluster_start_s': min(t[0] for t in timed['2w']),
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
        f"{s['cluster_start_s']:.1f} s; load average {s['load_average'][0]:.2f}",
        f"  engine's cluster settings against Dask's own (2 workers): "
        f"{s['cluster_config_ratio']:.2f}x the wall; fastest of {s['rounds']} round(s)",
        '  CPU beside each run in its process: ' + ', '.join(
            f'{k} {v:.0f} ms' for k, v in s['side_cpu_ms_per_run'].items())])


def main(argv: list[str] | None = None) -> int:
    """Run only the sweep section."""
    parser = argparse.ArgumentParser(prog='sweep_bench', description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=8)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--rounds', type=int, default=2)
    parser.add_argument('--out', default=None, help='write the figures as JSON here')
    args = parser.parse_args(argv)
    result = bench_sweep(args.runs, args.duration, args.rounds)
    print(format_sweep(result))
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
