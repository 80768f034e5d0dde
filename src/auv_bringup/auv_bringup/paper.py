"""``make paper``: the paper's six scenarios x the controllers, tables and figures.

``python -m auv_bringup.paper [--mode inprocess|graph] [--out DIR] [--jobs N]
[--seeds N] [--robust] [--controllers ...] [--scenarios ...] [--duration S]``

Runs every (scenario, controller) pair with :func:`auv_bringup.run.run_one` (each into its
own folder ``OUT/<scenario>/<controller>/``; with ``--seeds N`` the swarm controllers run
seeds 0..N-1 of the guidance swarm, seed k > 0 into ``OUT/<scenario>/<controller>/seed<k>/``
with metrics only, its bag deleted after the analysis; the disturbance realisation stays the
scenario's own, so a deterministic controller gives one row), then writes ``OUT/summary.json``
(``{"runs": [<metrics>, ...]}``), ``OUT/tables.md`` (the layout of the paper's Tables 3-8
with the paper's values beside ours and a computed note where the ranking differs) and
overlay figures per scenario (``OUT/<scenario>/overlay_*.png``). In-process runs go
``--jobs`` at a time on worker processes (default: the number of cores). ``--robust`` runs
the robustness scenarios ``config/scenarios/robust_*.yaml`` with the paper-faithful and the
improved combination instead (one seed; tables of scenarios the paper does not have). Every
record carries ``max_abs_theta``, the largest measured ``|theta|`` of the run [rad].
"""

from __future__ import annotations

import argparse
from concurrent.futures import as_completed, ProcessPoolExecutor
import dataclasses
import datetime as dt
import json
import os
import pathlib
import shutil
import sys
import time

import numpy as np

from auv_bringup.scenario import (
    load_controller,
    load_scenario,
    PAPER_CONTROLLERS,
    PAPER_SCENARIOS,
    Scenario,
)
from auv_msgs_py.config_io import ConfigError
from auv_msgs_py.install_paths import repo_root

__all__ = ['main', 'EXTRA_CONTROLLERS']

#: Controllers run beside the paper's three (exact-QP guidance and the improved profile).
EXTRA_CONTROLLERS = ('mpc_qp_ntsmc', 'mpc_apso_ntsmc_improved')
#: Controllers of the robustness runs.
ROBUST_CONTROLLERS = ('mpc_apso_ntsmc', 'mpc_apso_ntsmc_improved')


def robust_scenarios() -> list[str]:
    """Names of the robustness scenarios (``config/scenarios/robust_*.yaml``)."""
    from auv_bringup.scenario import config_dir

    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('robust_*.yaml'))


def is_deterministic(controller_name: str) -> bool:
    """True for a combination without a swarm (PD outer loop or exact QP guidance)."""
    guid = load_controller(controller_name).guidance
    return guid.get('method', 'mpc') == 'pd' or guid.get('profile') == 'qp'


def seeded(scenario: Scenario, seed: int) -> Scenario:
    """``scenario`` with swarm seed ``seed``; a random current keeps the scenario's own seed."""
    dist = dict(scenario.disturbance)
    if dist.get('kind') in ('random', 'gauss_markov'):
        dist.setdefault('seed', scenario.seed)
    return dataclasses.replace(scenario, seed=int(seed), disturbance=dist)


def _one(scenario_name: str, controller_name: str, mode: str, out: str,
         duration: float | None, domain_id: int | None, seed: int = 0,
         metrics_only: bool = False) -> dict:
    from auv_bringup.run import run_one

    scenario = load_scenario(scenario_name)
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration)
    if seed:
        scenario = seeded(scenario, seed)
    if mode == 'inprocess' and (seed or metrics_only):
        return _metrics_only(scenario, controller_name)
    record = run_one(scenario, load_controller(controller_name), mode, pathlib.Path(out),
                     figures=not seed, progress=False, domain_id=domain_id)
    from auv_bringup.run_alignment import load_run

    theta = load_run(pathlib.Path(out) / 'bag').eta[:, 3]
    record['max_abs_theta'] = float(np.nanmax(np.abs(theta))) if theta.size else None
    if seed:
        shutil.rmtree(pathlib.Path(out) / 'bag', ignore_errors=True)
    return record


def _priority(job: tuple[str, str, int]) -> tuple:
    """Order of the runs, so that a run cut short has the sets that matter most: seed 0 of
    the improved combination in every scenario, the rows of Case 1 without disturbance with
    seeds 0-2 of its swarm rows (the freshness test), seed 0 of the rest, then the improved
    combination's further seeds, then the other seeds."""
    scenario, controller, seed = job
    improved = controller == 'mpc_apso_ntsmc_improved'
    if seed == 0 and improved:
        return (0, seed)
    if scenario == 'case1_none' and seed <= 2:
        return (1, seed)
    if seed == 0:
        return (2, seed)
    return (3 if improved else 4, seed)


def _metrics_only(scenario: Scenario, controller_name: str) -> dict:
    """In-process run without bag: the MAE record of :func:`run_one` for one more seed.

    The error is ``eta`` (through the odometry message, as recorded) minus the reference
    the guidance computes, angles wrapped with ``ssa``, over ``t >= 20 s`` on the integer
    stamps, as :func:`auv_bringup.analysis.compute_metrics` takes it from a bag (the bag
    path of seed 0 agrees with it to rounding; tests/test_results_fresh.py).
    """
    from auv_bringup.analysis import DOF, ssa
    from auv_bringup.inprocess import run_inprocess, with_defaults
    from auv_bringup.run import git_commit
    from auv_bringup.scenario import node_parameters
    from auv_guidance_mpc.loop import GuidanceLoop
    from auv_guidance_mpc.node_config import PARAMS as GUIDANCE_PARAMS
    from auv_guidance_mpc.node_config import settings_from_params

    params = node_parameters(scenario, load_controller(controller_name))
    wall0 = time.monotonic()
    res = run_inprocess(params, None)
    reference = GuidanceLoop(settings_from_params(
        with_defaults(GUIDANCE_PARAMS, params['guidance']))).reference
    err = res.eta - np.asarray(reference.eta(res.t), dtype=float)
    err[:, 3:] = ssa(err[:, 3:])
    stamps = np.round(res.t * 1e9).astype(np.int64)
    window = stamps >= int(round(20.0 * 1e9))
    mae = ({d: float(np.mean(np.abs(err[window, j]))) for j, d in enumerate(DOF)}
           if np.any(window) else dict.fromkeys(DOF))
    return {'scenario': scenario.name, 'controller': controller_name, 'mode': 'inprocess',
            'seed': scenario.seed, 'duration_s': scenario.duration,
            'wall_s': time.monotonic() - wall0, 'bag': None, 'mae_after_20s': mae,
            'lost_control': res.lost or None, 'git_commit': git_commit(),
            'max_abs_theta': float(np.max(np.abs(res.eta[:, 3]))) if res.t.size else None}


def main(argv: list[str] | None = None) -> int:
    """Command line of ``make paper``."""
    parser = argparse.ArgumentParser(prog='paper', description=__doc__.splitlines()[0])
    parser.add_argument('--mode', default='inprocess', choices=('inprocess', 'graph'))
    parser.add_argument('--out', default=None)
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--scenarios', nargs='*', default=None,
                        help='default: the paper six (with --robust: robust_*)')
    parser.add_argument('--controllers', nargs='*', default=None,
                        help='default: the paper three and the extras (with --robust: '
                             'mpc_apso_ntsmc and mpc_apso_ntsmc_improved)')
    parser.add_argument('--metrics-only', action='store_true',
                        help='in process: every run without bag and figures (MAE only)')
    parser.add_argument('--robust', action='store_true',
                        help='run the robustness scenarios instead of the paper six')
    parser.add_argument('--seeds', type=int, default=1,
                        help='swarm seeds 0..N-1 per swarm controller (default 1)')
    parser.add_argument('--duration', type=float, default=None,
                        help='override the scenario duration [s] (quick checks)')
    args = parser.parse_args(argv)
    if args.scenarios is None:
        args.scenarios = robust_scenarios() if args.robust else list(PAPER_SCENARIOS)
    if args.controllers is None:
        args.controllers = list(ROBUST_CONTROLLERS if args.robust
                                else PAPER_CONTROLLERS + EXTRA_CONTROLLERS)

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    root = repo_root() or pathlib.Path.cwd()
    out = pathlib.Path(args.out) if args.out else (
        root / 'bags' / f'paper_{dt.datetime.now().strftime("%Y%m%d-%H%M%S")}')
    try:
        for name in args.scenarios:
            load_scenario(name)
        for name in args.controllers:
            load_controller(name)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.seeds < 1:
        print(f'error: --seeds: expected an integer >= 1, got {args.seeds}', file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    det = {c: is_deterministic(c) for c in args.controllers}
    jobs_list = sorted(((s, c, k) for k in range(args.seeds) for s in args.scenarios
                        for c in args.controllers if k == 0 or not det[c]), key=_priority)
    # Graph runs share DDS: one at a time, each on its own domain id.
    jobs = 1 if args.mode == 'graph' else max(1, args.jobs)
    base_domain = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    runs, failed = [], []
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_one, s, c, args.mode,
                               str(out / s / c / (f'seed{k}' if k else '')), args.duration,
                               (base_domain + 1 + i) % 100 if args.mode == 'graph' else None,
                               k, args.metrics_only):
                   (s, c, k) for i, (s, c, k) in enumerate(jobs_list)}
        for n, future in enumerate(as_completed(futures), 1):
            s, c, seed = futures[future]
            try:
                record = future.result()
                record['seed_index'] = seed
                runs.append(record)
                mae = record['mae_after_20s']
                detail = ' '.join(f'{d}={mae[d]:.4f}' if mae.get(d) is not None else f'{d}=-'
                                  for d in ('x', 'y', 'z', 'theta', 'psi'))
            except Exception as exc:  # report and go on: one failed run must not lose the rest
                failed.append({'scenario': s, 'controller': c, 'seed': seed,
                               'error': str(exc)})
                detail = f'FAILED: {exc}'
            (out / 'summary.partial.json').write_text(json.dumps(
                {'mode': args.mode, 'seeds': args.seeds, 'jobs': jobs, 'runs': runs,
                 'failed': failed, 'wall_s': time.monotonic() - t0,
                 'metrics_only': args.metrics_only, 'planned': len(jobs_list)}))
            bar = '#' * int(30 * n / len(jobs_list))
            print(f'[{bar:<30}] {n:3d}/{len(jobs_list)} {time.monotonic() - t0:6.0f} s  '
                  f'{s} / {c} / seed {seed}: {detail}', flush=True)
    order = {key: i for i, key in enumerate(jobs_list)}
    runs.sort(key=lambda r: order[(r['scenario'], r['controller'], r['seed_index'])])
    summary = {'mode': args.mode, 'seeds': args.seeds, 'jobs': jobs, 'runs': runs,
               'failed': failed, 'wall_s': time.monotonic() - t0,
               'metrics_only': args.metrics_only}
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))

    from auv_bringup.figures import write_overlay_figures
    from auv_bringup.run_alignment import load_run
    from auv_bringup.tables import paper_tables

    tables = paper_tables(runs)
    (out / 'tables.md').write_text(tables)
    for s in args.scenarios:
        bags = {c: out / s / c / 'bag' for c in args.controllers
                if (out / s / c / 'bag').exists()}
        if len(bags) > 1:
            write_overlay_figures({c: load_run(b) for c, b in bags.items()}, out / s)
    print()
    print(tables)
    print(f'summary: {out / "summary.json"}')
    print(f'tables:  {out / "tables.md"}')
    if failed:
        print(f'{len(failed)} run(s) failed: see summary.json', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
