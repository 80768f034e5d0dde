"""``make sweep``: Monte Carlo sweeps of scenarios x controllers x seeds x axes on Dask.

``sweep SPEC [--workers N] [--scheduler tcp://host:8786] [--out DIR] [--resume] [--bags]``

SPEC is a name in ``config/sweeps/`` or a path (format: :mod:`auv_bringup.sweep_spec`).
Each point is an in-process run (:func:`auv_bringup.sweep_run.run_point`); its row is
written to ``OUT/runs/<key>.json`` the moment it completes, so an interrupted sweep loses at
most the runs in flight, and ``--resume`` skips the points whose row exists (a row with
``status = 'error'`` is run again). At the end OUT gets:

* ``results.parquet`` and ``results.csv``: one row per run, inputs and metrics;
* ``summary.csv``, ``summary.md``: per controller and condition, mean / std / median / p95
  of the MAE per DOF and the share of lost-control runs;
* ``comparison.md``: paired Wilcoxon signed-rank tests between controllers;
* ``tables.md``: MAE as mean +- std per scenario and controller (beside the paper's);
* ``figures/``: MAE box plots per DOF and controller, MAE against each varied axis;
* ``sweep.json``: the spec, the engine, counts and times.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import pathlib
import shutil
import sys
import time
from typing import Any

from auv_bringup.sweep_engine import Engine, Progress
from auv_bringup.sweep_run import run_point
from auv_bringup.sweep_spec import load_sweep, RunPoint, SweepSpec
from auv_msgs_py.config_io import ConfigError
from auv_msgs_py.install_paths import repo_root

__all__ = ['main', 'run_sweep', 'load_rows', 'write_row']


def write_row(runs_dir: pathlib.Path, row: dict[str, Any]) -> pathlib.Path:
    """Store one row atomically (temporary file, then rename) as ``<run_key>.json``."""
    path = runs_dir / f'{row["run_key"]}.json'
    tmp = path.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(row, indent=1, sort_keys=True, allow_nan=False))
    os.replace(tmp, path)
    return path


def _read_row(path: pathlib.Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def load_rows(spec: SweepSpec, out: pathlib.Path) -> list[dict[str, Any]]:
    """The stored rows of ``spec``'s points, in the spec's order (missing ones left out)."""
    rows = []
    for point in spec.points:
        row = _read_row(out / 'runs' / f'{point.key}.json')
        if row is not None:
            row['index'] = point.index
            rows.append(row)
    return rows


def _failure_row(point: RunPoint, exc: BaseException) -> dict[str, Any]:
    from auv_bringup.run import git_commit
    from auv_bringup.sweep_run import input_columns

    row = input_columns(point)
    row.update(status='error', error=f'{type(exc).__name__}: {exc} (the task did not '
               'return: worker lost?)', lost_control=None, git_commit=git_commit(),
               wall_s=None, worker=None)
    return row


def run_sweep(spec: SweepSpec, out: pathlib.Path, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, bags: bool = False,
              progress: bool = True, report: bool = True) -> dict[str, Any]:
    """Run (the missing points of) ``spec`` into ``out``; returns the ``sweep.json`` dict.

    Raises
    ------
    ConfigError
        ``out`` holds rows of an earlier sweep and ``resume`` is False.
    """
    runs_dir = out / 'runs'
    existing = {p.stem for p in runs_dir.glob('*.json')} if runs_dir.exists() else set()
    if existing and not resume:
        raise ConfigError(f'{out}: holds {len(existing)} run result(s) already; pass --resume '
                          'to continue that sweep, or choose another OUT')
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo = []
    for point in spec.points:
        row = _read_row(runs_dir / f'{point.key}.json') if point.key in existing else None
        if row is None or row.get('status') == 'error':
            todo.append(point)
    skipped = len(spec.points) - len(todo)
    bags_dir = str(out / 'bags') if bags else None
    t0 = time.monotonic()
    interrupted = False
    with Engine(workers, scheduler) as engine:
        if progress:
            print(f'sweep {spec.name}: {len(spec.points)} runs, {skipped} done before, '
                  f'{len(todo)} to run on {engine.label}', file=sys.stderr, flush=True)
        bar = Progress(len(todo), f'sweep {spec.name}') if progress else None
        keys = [f'sweep-run-{p.key}' for p in todo]
        try:
            for point, result, ok in engine.run_unordered(run_point, todo, keys, bags_dir):
                row = result if ok else _failure_row(point, result)
                write_row(runs_dir, row)
                if bar is not None:
                    bar.update(row['status'] != 'ok')
        except KeyboardInterrupt:
            interrupted = True
    rows = load_rows(spec, out)
    meta = {'sweep': spec.name, 'source': spec.source, 'description': spec.description,
            'n_points': len(spec.points), 'n_rows': len(rows), 'ran': len(todo),
            'skipped': skipped, 'interrupted': interrupted,
            'engine': {'workers': workers, 'scheduler': scheduler},
            'status_counts': _counts(rows), 'wall_s': time.monotonic() - t0,
            'finished_utc': dt.datetime.now(dt.UTC).isoformat(timespec='seconds'),
            'spec': spec.raw}
    (out / 'sweep.json').write_text(json.dumps(meta, indent=2, default=str))
    if interrupted:
        raise KeyboardInterrupt(f'sweep interrupted: {len(rows)} of {len(spec.points)} rows '
                                f'stored in {runs_dir}; rerun with --resume')
    if report and rows:
        from auv_bringup.sweep_report import write_report

        meta['outputs'] = write_report(spec, rows, out)
        (out / 'sweep.json').write_text(json.dumps(meta, indent=2, default=str))
    return meta


def _counts(rows: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for row in rows:
        out[row.get('status', '?')] = out.get(row.get('status', '?'), 0) + 1
    return out


def _default_out(name: str) -> pathlib.Path:
    root = repo_root() or pathlib.Path.cwd()
    return root / 'bags' / f'sweep_{name}_{dt.datetime.now().strftime("%Y%m%d-%H%M%S")}'


def main(argv: list[str] | None = None) -> int:
    """Command line of ``make sweep``."""
    parser = argparse.ArgumentParser(prog='sweep', description=__doc__.splitlines()[0])
    parser.add_argument('spec', help='sweep name (config/sweeps/<name>.yaml) or path')
    parser.add_argument('--workers', type=int, default=None,
                        help='0: serial; N: LocalCluster of N processes (default: one per '
                             'core)')
    parser.add_argument('--scheduler', default=None,
                        help='address of an existing Dask scheduler (tcp://host:8786)')
    parser.add_argument('--out', default=None, help='output folder (default: new in bags/)')
    parser.add_argument('--resume', action='store_true',
                        help='continue the sweep in OUT: skip runs whose result exists')
    parser.add_argument('--bags', action='store_true', help="keep every run's bag")
    parser.add_argument('--dry-run', action='store_true',
                        help='check the file and list the runs, run nothing')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        spec = load_sweep(args.spec)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.dry_run:
        for p in spec.points:
            print(p.index, p.key, p.scenario, p.controller, p.seed, dict(p.settings))
        print(f'{len(spec.points)} runs', file=sys.stderr)
        return 0
    out = pathlib.Path(args.out) if args.out else _default_out(spec.name)
    try:
        meta = run_sweep(spec, out, args.workers, args.scheduler, args.resume, args.bags)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f'\n{exc}', file=sys.stderr)
        return 130
    shutil.copyfile(spec.source, out / 'spec.yaml')
    print(f"{meta['n_rows']} rows ({meta['status_counts']}) in {meta['wall_s']:.0f} s")
    for name, path in (meta.get('outputs') or {}).items():
        print(f'{name + ":":12s} {path}')
    return 0 if meta['status_counts'].get('error', 0) == 0 else 1


if __name__ == '__main__':
    raise SystemExit(main())
