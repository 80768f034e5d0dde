"""One run of a sweep, on whichever process runs it: :func:`run_point` -> one table row.

Each point goes through :func:`auv_bringup.run.run_one` in ``inprocess`` mode, the code path
of ``make run MODE=inprocess``, into a scratch folder: without ``bags`` the run's topics are
analysed from memory (``run_one(bag=False)``: :class:`auv_bringup.run_trace.RunTrace`, the
numbers the bag would hold, so the same metrics at about a third of the time); with a
``bags_dir`` the bag is written and analysed as by ``make run``, and kept under
``<bags_dir>/<key>/``.
Nothing escapes: an exception becomes a row with ``status = 'error'`` and the message, a
lost simulation a row with ``status = 'lost_control'`` and the metrics up to that point.

Rows are flat (``mae.x``, ``thrust.effort_integral``, ``guidance.solve_time_s.p99``, ...)
with JSON-native values (None for a missing metric). The wall-clock columns
(:data:`TIMING_COLUMNS`) are the only ones that differ between repeated runs.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import tempfile
import time
import traceback
from typing import Any

from auv_bringup.sweep_spec import resolve_point, RunPoint

__all__ = ['run_point', 'flatten_metrics', 'TIMING_COLUMNS', 'is_timing', 'input_columns']

#: Columns measured on the wall clock or naming the process (not reproducible); a name
#: ending in '.' is a prefix.
TIMING_COLUMNS = ('wall_s', 'worker', 'guidance.solve_time_s.')
#: Sections of metrics.json that are text, paths or provenance, not metrics.
_SKIP = {'bag', 'label', 'scenario', 'controller', 'notes', 'manifest', 'coverage', 'window',
         'source', 'note', 'solved_source', 'saturation_source', 'effort_integral_note'}


def is_timing(column: str) -> bool:
    """Whether ``column`` is measured on the wall clock."""
    return any(column.startswith(t) if t.endswith('.') else column == t
               for t in TIMING_COLUMNS)


def flatten_metrics(metrics: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """``{'mae': {'x': 1.0}}`` -> ``{'mae.x': 1.0}``; numbers, booleans and None only."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if key in _SKIP:
            continue
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten_metrics(value, name + '.'))
        elif value is None or isinstance(value, (bool, int, float)):
            out[name] = value
    return out


def input_columns(point: RunPoint) -> dict[str, Any]:
    """The inputs of a point as row columns (``settings`` under their own keys)."""
    row = {'run_key': point.key, 'index': point.index, 'scenario': point.scenario,
           'controller': point.controller, 'seed': point.seed, 'mae_from': point.mae_from}
    row.update({k: v for k, v in point.settings})
    return row


def run_point(point: RunPoint, bags_dir: str | None = None) -> dict[str, Any]:
    """Run one point; never raises (an error is recorded in the row).

    Parameters
    ----------
    point : RunPoint
    bags_dir : str, optional
        Keep the bag as ``<bags_dir>/<key>/`` (default: delete it after the analysis).

    Returns
    -------
    dict
        :func:`input_columns` plus ``status`` (``ok`` | ``lost_control`` | ``error``),
        ``error``, ``lost_control``, ``git_commit``, ``duration_s``, ``wall_s``, ``worker``
        and the flattened metrics.
    """
    from auv_bringup.run import git_commit, run_one

    row = input_columns(point)
    row.update(status='error', error=None, lost_control=None, worker=f'pid {os.getpid()}')
    t0 = time.monotonic()
    scratch = pathlib.Path(tempfile.mkdtemp(prefix=f'sweep-{point.key}-'))
    try:
        scenario, controller, overrides = resolve_point(point.scenario, point.controller,
                                                        point.seed, dict(point.settings))
        row['duration_s'] = scenario.duration
        record = run_one(scenario, controller, 'inprocess', scratch / 'run', figures=False,
                         progress=False, overrides=overrides, mae_from=point.mae_from,
                         bag=bags_dir is not None)
        row['git_commit'] = record['git_commit']
        row.update(flatten_metrics(record['metrics']))
        row['lost_control'] = record.get('lost_control')
        row['status'] = 'lost_control' if row['lost_control'] else 'ok'
        if bags_dir is not None:
            dest = pathlib.Path(bags_dir) / point.key
            if dest.exists():
                shutil.rmtree(dest)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(scratch / 'run'), str(dest))
            row['bag'] = str(dest / 'bag')
    except Exception as exc:  # noqa: BLE001 (a failed run is a result, not a crash)
        last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
        where = f' ({last[0].filename.rsplit("/", 1)[-1]}:{last[0].lineno})' if last else ''
        row['error'] = f'{type(exc).__name__}: {exc}{where}'
        row.setdefault('git_commit', git_commit())
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    row['wall_s'] = time.monotonic() - t0
    return row
