"""``analyze BAG [BAG ...] [--out DIR] [--mae-from 20]``: offline analysis of recorded runs.

For every bag: ``DIR/<bag name>/metrics.json`` (:func:`auv_bringup.analysis.compute_metrics`)
and the figures of :func:`auv_bringup.figures.write_run_figures`. With several bags also the
overlay figures ``DIR/overlay_*.png``; when the runs' manifests name ``scenario`` and
``controller`` and the window starts at 20 s, ``DIR/tables.md`` with the paper's Tables 3-8
beside ours. The MAE table is printed to stdout.

A bag that cannot be read is reported as ``error: <message>`` on stderr (no traceback); the
other bags are still analysed and the exit code is 2. A damaged bag whose readable prefix was
recovered is analysed with a ``warning:`` line. Runs as ``ros2 run auv_bringup analyze BAG``
or ``python -m auv_bringup.analysis_cli analyze BAG`` (the leading ``analyze`` is optional).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
import pathlib
import sys
import warnings

from auv_bringup.analysis import compute_metrics
from auv_bringup.bag_io import BagError, TruncatedBagWarning
from auv_bringup.figures import write_overlay_figures, write_run_figures
from auv_bringup.run_alignment import RunData
from auv_bringup.tables import mae_table, paper_tables

__all__ = ['build_parser', 'main']


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``analyze``."""
    parser = argparse.ArgumentParser(
        prog='analyze', description='MAE, metrics.json and figures of recorded run bags.')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 directory (metadata.yaml + .mcap) or a bare .mcap file')
    parser.add_argument('--out', default='analysis', metavar='DIR',
                        help='output directory (default: ./analysis)')
    parser.add_argument('--mae-from', type=float, default=20.0, metavar='S',
                        help='start of the error window [s], inclusive (default: 20)')
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    return parser


def _unique(name: str, taken: set[str]) -> str:
    candidate, k = name, 2
    while candidate in taken:
        candidate, k = f'{name}_{k}', k + 1
    taken.add(candidate)
    return candidate


def main(argv: Sequence[str] | None = None) -> int:
    """Run the analysis; returns the exit code (0 ok, 2 when a bag could not be read)."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    if args_in and args_in[0] == 'analyze' and not pathlib.Path('analyze').exists():
        args_in = args_in[1:]
    try:
        args = build_parser().parse_args(args_in)
    except SystemExit as exc:  # argparse has printed the usage
        return int(exc.code or 0)
    out = pathlib.Path(args.out)
    status = 0
    runs: dict[str, RunData] = {}
    table_rows: list[tuple[str, dict]] = []
    paper_runs: list[dict] = []
    taken: set[str] = set()
    for bag in args.bags:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', TruncatedBagWarning)
                run = RunData.from_bag(bag)
        except BagError as exc:
            print(f'error: {exc}', file=sys.stderr)
            status = 2
            continue
        if run.truncated:
            print(f'warning: {bag}: damaged bag, analysed the readable prefix '
                  f'({"; ".join(run.notes)})', file=sys.stderr)
        metrics = compute_metrics(run, mae_from=args.mae_from)
        name = _unique(pathlib.Path(bag).name or 'bag', taken)
        run_dir = out / name
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / 'metrics.json').write_text(
                json.dumps(metrics, indent=2, allow_nan=False) + '\n')
            if not args.no_figures:
                write_run_figures(run, run_dir, mae_from=args.mae_from)
        except OSError as exc:
            print(f'error: cannot write results of {bag} to {run_dir}: {exc}', file=sys.stderr)
            return 1
        label = run.label if run.scenario and run.controller else name
        runs[_unique(label, set(runs))] = run
        table_rows.append((label, metrics['mae']))
        if run.scenario and run.controller:
            paper_runs.append({'scenario': run.scenario, 'controller': run.controller,
                               'mae_after_20s': metrics['mae']})
    if table_rows:
        print(mae_table(table_rows, mae_from=args.mae_from), end='')
    try:
        if len(runs) > 1 and not args.no_figures:
            write_overlay_figures(runs, out, mae_from=args.mae_from)
        if paper_runs and args.mae_from == 20.0:
            (out / 'tables.md').write_text(paper_tables(paper_runs))
            print(f'paper tables: {out / "tables.md"}')
    except OSError as exc:
        print(f'error: cannot write to {out}: {exc}', file=sys.stderr)
        return 1
    if runs:
        print(f'results in {out}/')
    return status


if __name__ == '__main__':
    sys.exit(main())
