"""``make tune``: gain tuning with Optuna (TPE), trials evaluated on the sweep's Dask engine.

``tune SPEC [--workers N] [--scheduler tcp://host:8786] [--out DIR] [--trials N]``

SPEC is a sweep file (:mod:`auv_bringup.sweep_spec`) with one controller and a ``tune``
section::

    tune:
      trials: 30                     # trials in the study (a rerun adds the missing ones)
      batch: 2                       # trials evaluated at once (default: the workers)
      sampler_seed: 0                # TPE seed
      weights: {x: 1, y: 1, z: 1, theta: 1, psi: 1}    # objective weights per DOF
      lost_penalty: 100.0            # a run that loses control scores this
      held_out_seeds: [100, 101]     # seeds never seen by the study: defaults vs tuned
      gains:                         # declared velocity-controller / guidance parameters
        velocity_controller.ntsmc.k.surge: {low: 0.2, high: 5.0, log: true}

The objective of a trial is the mean over the spec's scenarios x seeds (with its ``fixed``
settings) of ``sum_d w_d MAE_d`` (t >= ``mae_from``); trial 0 is the controller's own gains.
Every run is a sweep point (same code path, same per-run files ``OUT/runs/<key>.json``);
the study is an Optuna journal file (``OUT/study.journal``) so that a rerun of the same
command resumes it (a trial left running by an interruption is marked failed). Output:

* ``best_<node>.yaml``: the best gains as a ROS parameter file (``<node>:
  ros__parameters:``), loadable with ``--params-file`` like ``config/<node>.yaml``;
* ``history.png``: objective per trial and best so far; ``trials.csv``;
* ``held_out.md``: defaults vs tuned gains on the held-out seeds (per-DOF MAE, objective,
  paired Wilcoxon test).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Mapping
import datetime as dt
import json
import math
import os
import pathlib
import sys
from typing import Any, cast, TYPE_CHECKING

import numpy as np

from auv_bringup.sweep import write_row
from auv_bringup.sweep_engine import Engine, Progress
from auv_bringup.sweep_run import run_point
from auv_bringup.sweep_spec import (
    check_setting,
    gain_specs,
    load_sweep,
    point_key,
    resolve_point,
    RunPoint,
    SweepSpec,
)
from auv_msgs_py.config_io import ConfigError
from auv_msgs_py.install_paths import repo_root

if TYPE_CHECKING:
    import optuna

__all__ = ['TuneSpec', 'load_tune', 'run_study', 'objective', 'main']

DOF = ('x', 'y', 'z', 'theta', 'psi')
_KEYS = {'trials', 'batch', 'sampler_seed', 'weights', 'lost_penalty', 'held_out_seeds',
         'gains'}


class TuneSpec:
    """A sweep file's ``tune`` section, checked."""

    def __init__(self, sweep: SweepSpec) -> None:
        src = sweep.source
        raw = sweep.raw.get('tune')
        if not isinstance(raw, Mapping):
            raise ConfigError(f'{src}: tune: missing section (a mapping)')
        bad = sorted(set(raw) - _KEYS)
        if bad:
            raise ConfigError(f'{src}: tune: unknown key(s) {bad}; allowed: {sorted(_KEYS)}')
        if len(sweep.controllers) != 1:
            raise ConfigError(f'{src}: controllers: tuning needs exactly one, got '
                              f'{list(sweep.controllers)}')
        if sweep.axes:
            raise ConfigError(f'{src}: axes: not used by tuning (use fixed, and tune.gains)')
        self.sweep = sweep
        self.trials = _int(src, 'tune.trials', raw.get('trials', 20), 1)
        self.batch = None if raw.get('batch') is None else _int(src, 'tune.batch',
                                                                raw['batch'], 1)
        self.sampler_seed = _int(src, 'tune.sampler_seed', raw.get('sampler_seed', 0), 0)
        weights = raw.get('weights', {d: 1.0 for d in DOF})
        if not isinstance(weights, Mapping) or set(weights) - set(DOF) or not weights:
            raise ConfigError(f'{src}: tune.weights: expected a mapping of {DOF} to weights, '
                              f'got {weights!r}')
        self.weights = {d: _num(src, f'tune.weights.{d}', weights.get(d, 0.0), 0.0, 1e6)
                        for d in DOF}
        self.lost_penalty = _num(src, 'tune.lost_penalty', raw.get('lost_penalty', 100.0),
                                 0.0, 1e12)
        held = raw.get('held_out_seeds', [])
        if not isinstance(held, list) or not all(isinstance(s, int) and s >= 0 for s in held):
            raise ConfigError(f'{src}: tune.held_out_seeds: expected integers >= 0, got '
                              f'{held!r}')
        if set(held) & set(sweep.seeds):
            raise ConfigError(f'{src}: tune.held_out_seeds: {sorted(set(held) & set(sweep.seeds))}'
                              ' are also training seeds')
        self.held_out = tuple(held)
        gains = raw.get('gains')
        if not isinstance(gains, Mapping) or not gains:
            raise ConfigError(f'{src}: tune.gains: expected a mapping of parameters to '
                              '{low, high[, log]}')
        self.gains: dict[str, dict[str, Any]] = {}
        declared = gain_specs()
        for key, body in gains.items():
            where = f'{src}: tune.gains.{key}'
            if key not in declared:
                check_setting(f'{src}: tune.gains', key, 0.0)     # raises, naming the key
                raise ConfigError(f'{where}: not a controller gain')
            if not isinstance(body, Mapping) or set(body) - {'low', 'high', 'log'} \
                    or not {'low', 'high'} <= set(body):
                raise ConfigError(f'{where}: expected {{low, high[, log]}}, got {body!r}')
            lo, hi = declared[key]
            low = _num(where, 'low', body['low'], lo, hi)
            high = _num(where, 'high', body['high'], lo, hi)
            log = bool(body.get('log', False))
            if not low < high or (log and low <= 0.0):
                raise ConfigError(f'{where}: need low < high (and low > 0 with log), got '
                                  f'{low}, {high}')
            self.gains[key] = {'low': low, 'high': high, 'log': log}
        for key, value in self.defaults().items():   # trial 0 must be inside the space
            g = self.gains[key]
            if not g['low'] <= value <= g['high']:
                raise ConfigError(f"{src}: tune.gains.{key}: the controller's own value "
                                  f'{value:g} is outside [{g["low"]:g}, {g["high"]:g}]')

    def points(self, gains: Mapping[str, float], seeds: Iterable[int]) -> list[RunPoint]:
        """The runs of one gain set: scenarios x seeds, with the fixed settings."""
        sw = self.sweep
        cache: dict = {}
        out: list[RunPoint] = []
        for scenario in sw.scenarios:
            for seed in seeds:
                settings = {**sw.fixed, **gains}
                sc, co, ov = resolve_point(scenario, sw.controllers[0], seed, settings,
                                           sw.source, cache)
                out.append(RunPoint(len(out), point_key(sc, co, ov, sw.mae_from), scenario,
                                    sw.controllers[0], seed, tuple(sorted(settings.items())),
                                    sw.mae_from))
        return out

    def defaults(self) -> dict[str, float]:
        """The controller's own value of every tuned gain."""
        from auv_bringup.inprocess import with_defaults
        from auv_bringup.scenario import load_controller, load_scenario, node_parameters
        from auv_bringup.sweep_spec import NODE_PARAMS

        params = node_parameters(load_scenario(self.sweep.scenarios[0]),
                                 load_controller(self.sweep.controllers[0]))
        out = {}
        for key in self.gains:
            node, _, name = key.partition('.')
            out[key] = float(with_defaults(NODE_PARAMS[node], params[node])[name])
        return out


def _int(src: str, key: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f'{src}: {key}: expected an integer >= {low}, got {value!r}')
    return value


def _num(src: str, key: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise ConfigError(f'{src}: {key}: expected a number in [{low:g}, {high:g}], got '
                          f'{value!r}')
    return float(value)


def load_tune(name_or_path: str) -> TuneSpec:
    """Load a tuning spec (a sweep file with a ``tune`` section)."""
    return TuneSpec(load_sweep(name_or_path))


def objective(rows: list[dict[str, Any]], spec: TuneSpec) -> float:
    """Mean over the runs of ``sum_d w_d MAE_d``; a lost run scores ``lost_penalty``.

    Raises
    ------
    RuntimeError
        A run raised, or has no MAE (the trial fails rather than score a guess).
    """
    scores = []
    for row in rows:
        if row['status'] == 'error':
            raise RuntimeError(f"run {row['run_key']} failed: {row['error']}")
        if row['status'] == 'lost_control':
            scores.append(spec.lost_penalty)
            continue
        maes = [row.get(f'mae.{d}') for d, w in spec.weights.items() if w > 0]
        if any(m is None or not math.isfinite(m) for m in maes):
            raise RuntimeError(f"run {row['run_key']} has no MAE for t >= "
                               f"{spec.sweep.mae_from} s (is the duration too short?)")
        scores.append(sum(spec.weights[d] * row[f'mae.{d}'] for d in DOF
                          if spec.weights[d] > 0))
    return float(np.mean(scores))


def _evaluate(engine: Engine, points: list[RunPoint], out: pathlib.Path,
              bar: Progress | None) -> dict[str, dict[str, Any]]:
    """Rows of ``points`` by key: stored ones reused, the others run on the engine."""
    runs = out / 'runs'
    runs.mkdir(parents=True, exist_ok=True)
    rows, todo = {}, []
    for p in {p.key: p for p in points}.values():
        path = runs / f'{p.key}.json'
        row = json.loads(path.read_text()) if path.exists() else None
        if row is not None and row['status'] != 'error':
            rows[p.key] = row
        else:
            todo.append(p)
    for point, row, ok in engine.run_unordered(run_point, todo,
                                               [f'tune-run-{p.key}' for p in todo]):
        if not ok:
            row = {'run_key': point.key, 'status': 'error', 'error': repr(row)}
        else:
            write_row(runs, row)
        rows[point.key] = row
        if bar is not None:
            bar.update(row['status'] != 'ok')
    return rows


def _storage(out: pathlib.Path) -> optuna.storages.JournalStorage:
    import optuna.storages.journal

    backend = optuna.storages.journal.JournalFileBackend(str(out / 'study.journal'))
    return optuna.storages.JournalStorage(backend)


def run_study(spec: TuneSpec, out: pathlib.Path, workers: int | None = None,
              scheduler: str | None = None, trials: int | None = None,
              progress: bool = True) -> dict[str, Any]:
    """Run (or resume) the study in ``out``; write the outputs; return a summary dict."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    n_trials = trials or spec.trials
    study = optuna.create_study(study_name=spec.sweep.name, storage=_storage(out),
                                direction='minimize', load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=spec.sampler_seed))
    states = optuna.trial.TrialState
    for t in study.get_trials(deepcopy=False, states=(states.RUNNING, states.WAITING)):
        if t.state == states.RUNNING:     # left by an interrupted run of this command
            study.tell(t.number, state=states.FAIL)
    if not study.trials:
        study.enqueue_trial(spec.defaults())          # trial 0: the controller as it is
    finished = lambda: sum(t.state.is_finished() for t in study.trials)  # noqa: E731
    seeds = spec.sweep.seeds
    with Engine(workers, scheduler) as engine:
        batch = spec.batch or engine.n_workers
        remaining = max(0, n_trials - finished())
        if progress:
            print(f'tune {spec.sweep.name}: {finished()} trial(s) done, {remaining} to run, '
                  f'{batch} at a time, on {engine.label}', file=sys.stderr, flush=True)
        bar = Progress(remaining * len(spec.points(spec.defaults(), seeds)),
                       f'tune {spec.sweep.name}') if progress and remaining else None
        while finished() < n_trials:
            asked: list[tuple[optuna.trial.Trial, dict[str, float], list[RunPoint]]] = []
            for _ in range(min(batch, n_trials - finished() - len(asked))):
                trial = study.ask()
                gains: dict[str, float] = {}
                for key, g in spec.gains.items():
                    gains[key] = trial.suggest_float(key, g['low'], g['high'], log=g['log'])
                asked.append((trial, gains, spec.points(gains, seeds)))
            rows = _evaluate(engine, [p for _, _, ps in asked for p in ps], out, bar)
            for trial, _, points in asked:
                try:
                    study.tell(trial, objective([rows[p.key] for p in points], spec))
                except RuntimeError as exc:
                    trial.set_user_attr('error', str(exc))
                    study.tell(trial, state=states.FAIL)
        result = _report(spec, study, out, engine)
    return result


def _params_files(spec: TuneSpec, best: Mapping[str, float], out: pathlib.Path,
                  value: float) -> list[pathlib.Path]:
    import yaml

    by_node: dict[str, dict[str, float]] = {}
    for key, v in best.items():
        node, _, name = key.partition('.')
        by_node.setdefault(node, {})[name] = float(v)
    paths = []
    for node, values in by_node.items():
        path = out / f'best_{node}.yaml'
        head = (f'# Tuned by `make tune SPEC={spec.sweep.name}` '
                f'({dt.datetime.now(dt.UTC).isoformat(timespec="seconds")}): objective '
                f'{value:.6g} (mean weighted MAE over {", ".join(spec.sweep.scenarios)} x seeds '
                f'{list(spec.sweep.seeds)}) for controller {spec.sweep.controllers[0]}.\n'
                f'# Load with --params-file, beside config/{node}.yaml.\n')
        body = yaml.safe_dump({node: {'ros__parameters': dict(sorted(values.items()))}},
                              sort_keys=False)
        path.write_text(head + body)
        paths.append(path)
    return paths


def _history(study: optuna.study.Study, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    done = [t for t in study.trials if t.value is not None]
    fig, ax = plt.subplots(figsize=(7, 4))
    x = [t.number for t in done]
    y: list[Any] = [t.value for t in done]            # floats: done has values only
    ax.plot(x, y, 'o', ms=4, label='trial')
    ax.plot(x, np.minimum.accumulate(y), '-', label='best so far')
    ax.set_xlabel('trial')
    ax.set_ylabel('objective (weighted MAE)')
    ax.set_yscale('log')
    ax.legend()
    ax.set_title(f'study {study.study_name}')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _report(spec: TuneSpec, study: optuna.study.Study, out: pathlib.Path,
            engine: Engine) -> dict[str, Any]:
    from scipy.stats import wilcoxon

    study.trials_dataframe().to_csv(out / 'trials.csv', index=False)
    _history(study, out / 'history.png')
    best = study.best_trial
    files = _params_files(spec, best.params, out, cast(float, best.value))  # a complete trial
    result: dict[str, Any] = {'best_value': best.value, 'best_trial': best.number,
                              'best_gains': best.params, 'defaults': spec.defaults(),
                              'n_trials': len(study.trials), 'files': [str(f) for f in files]}
    lines = [f'## Tuning `{spec.sweep.name}`: defaults vs tuned gains', '',
             f'Controller {spec.sweep.controllers[0]}; best trial {best.number} of '
             f'{len(study.trials)} (objective {best.value:.5g} on the training seeds '
             f'{list(spec.sweep.seeds)}).', '',
             '| gain | default | tuned |', '|---|---|---|']
    lines += [f'| {k} | {result["defaults"][k]:.5g} | {v:.5g} |' for k, v in best.params.items()]
    if spec.held_out:
        rows = {}
        for label, gains in (('default', spec.defaults()), ('tuned', best.params)):
            points = spec.points(gains, spec.held_out)
            got = _evaluate(engine, points, out, None)
            rows[label] = [got[p.key] for p in points]
        scores = {k: [objective([r], spec) if r['status'] != 'error' else math.nan
                      for r in v] for k, v in rows.items()}
        diff = np.subtract(scores['tuned'], scores['default'])
        p = (float(wilcoxon(diff).pvalue) if np.count_nonzero(np.nan_to_num(diff)) >= 2
             else None)
        lines += ['', f'Held-out seeds {list(spec.held_out)} x scenarios '
                  f'{list(spec.sweep.scenarios)} ({len(diff)} paired runs), MAE for t >= '
                  f'{spec.sweep.mae_from:g} s, mean over the runs:', '',
                  '| gains | objective | ' + ' | '.join(DOF) + ' |',
                  '|---|---|' + '---|' * len(DOF)]
        for label, rs in rows.items():
            maes = [np.nanmean([r.get(f'mae.{d}') or math.nan for r in rs]) for d in DOF]
            lines.append(f'| {label} | {np.nanmean(scores[label]):.5g} | '
                         + ' | '.join(f'{m:.4f}' for m in maes) + ' |')
        better = int((diff < 0).sum())
        verdict = ('too few non-zero differences for a test' if p is None else
                   f'Wilcoxon signed-rank p = {p:.3g}: '
                   + ('significant at the 5 % level' if p < 0.05 else
                      'not significant at the 5 % level'))
        lines += ['', f'The tuned gains score lower on {better} of {len(diff)} held-out runs '
                  f'(median change {np.nanmedian(diff):+.4g}); {verdict}.']
        result['held_out'] = {'default': float(np.nanmean(scores['default'])),
                              'tuned': float(np.nanmean(scores['tuned'])), 'p': p,
                              'tuned_better': better, 'n': int(len(diff))}
    (out / 'held_out.md').write_text('\n'.join(lines) + '\n')
    (out / 'tune.json').write_text(json.dumps(result, indent=2, default=str))
    return result


def main(argv: list[str] | None = None) -> int:
    """Command line of ``make tune``."""
    parser = argparse.ArgumentParser(prog='tune', description=__doc__.splitlines()[0])
    parser.add_argument('spec', help='tuning spec: name in config/sweeps/ or path')
    parser.add_argument('--workers', type=int, default=None)
    parser.add_argument('--scheduler', default=None)
    parser.add_argument('--out', default=None, help='study folder (rerun to resume)')
    parser.add_argument('--trials', type=int, default=None, help='override tune.trials')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        spec = load_tune(args.spec)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    root = repo_root() or pathlib.Path.cwd()
    out = pathlib.Path(args.out) if args.out else root / 'bags' / f'tune_{spec.sweep.name}'
    result = run_study(spec, out, args.workers, args.scheduler, args.trials)
    print((out / 'held_out.md').read_text())
    for f in result['files']:
        print(f'parameters: {f}')
    print(f'history:    {out / "history.png"}')
    print(f'study:      {out / "study.journal"} (rerun the same command to resume)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
