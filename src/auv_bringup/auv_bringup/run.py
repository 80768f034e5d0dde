"""``make run``: one scenario, one controller; bag, metrics.json, figures, MAE table.

``python -m auv_bringup.run --scenario case1_wave --controller mpc_apso_ntsmc
--mode graph|inprocess|realtime [--out DIR]``

* ``graph``: every node its own process over DDS in lockstep (deterministic);
* ``inprocess``: the same library objects wired in one process (same numbers, faster);
* ``realtime``: the graph on the wall clock, as with hardware in the loop.

OUT gets ``manifest.json`` (scenario, every node parameter, seed, git commit, package
versions), ``bag/`` (rosbag2 MCAP), ``metrics.json``, ``figures/*.png``, and for graph runs
``params/`` and ``logs/``.

Ctrl-C (SIGINT) stops the run (the graph within about 2 s, in order; the in-process loop at
once), closes the bag, writes ``metrics.json`` of the part that ran (``"interrupted": true``)
and ends with one line saying where the bag and the metrics are; exit status 130
(:data:`~auv_bringup.launcher.INTERRUPTED_STATUS`). A second Ctrl-C skips the analysis.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import importlib.metadata
import json
import os
import pathlib
import platform
import subprocess
import sys
import time
from typing import Any

from auv_bringup.launcher import INTERRUPTED_STATUS
from auv_bringup.scenario import (
    Controller,
    load_controller,
    load_scenario,
    node_parameters,
    Scenario,
)
from auv_msgs_py.config_io import ConfigError
from auv_msgs_py.install_paths import repo_root

__all__ = ['main', 'run_one', 'manifest', 'MODES', 'RunInterrupted']

MODES = ('graph', 'inprocess', 'realtime')
_VERSIONED = ('numpy', 'scipy', 'daqp', 'mcap', 'rosbags', 'ros-rclpy', 'matplotlib')


def git_commit() -> str:
    """``<sha>`` of the checkout, with ``-dirty`` when it has uncommitted changes to tracked
    files; read-only git calls (no index refresh, so parallel runs never take git's lock)."""
    root = repo_root()
    if root is None:
        return 'unknown'
    git = ['git', '--no-optional-locks', '-C', str(root)]
    try:
        sha = subprocess.run(git + ['rev-parse', 'HEAD'], check=True, capture_output=True,
                             text=True).stdout.strip()
        dirty = subprocess.run(git + ['status', '--porcelain', '-uno'], check=True,
                               capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return sha + ('-dirty' if dirty else '')


def manifest(scenario: Scenario, controller: Controller, mode: str,
             params: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Everything needed to reproduce a run."""
    versions: dict[str, str | None] = {}
    for name in _VERSIONED:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return {
        'scenario': scenario.name, 'controller': controller.name, 'mode': mode,
        'seed': scenario.seed, 'duration_s': scenario.duration, 'dt_s': scenario.dt,
        'scenario_spec': {k: v for k, v in dataclasses.asdict(scenario).items()},
        'controller_spec': dataclasses.asdict(controller),
        'node_parameters': params,
        'git_commit': git_commit(),
        'python': platform.python_version(), 'machine': platform.machine(),
        'versions': versions,
        'created_utc': dt.datetime.now(dt.UTC).isoformat(timespec='seconds'),
    }


def _default_out(scenario: str, controller: str) -> pathlib.Path:
    root = repo_root() or pathlib.Path.cwd()
    stamp = dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    return root / 'bags' / f'{stamp}_{scenario}_{controller}'


class _Progress:
    """Progress bar on stderr: redrawn in place on a terminal, a line per 10 % otherwise."""

    def __init__(self, label: str, enabled: bool = True) -> None:
        self.label = label
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.t0 = time.monotonic()
        self.shown = -1

    def __call__(self, fraction: float) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        decile = int(10 * fraction)
        if not self.enabled or (not self.tty and decile == self.shown):
            return
        self.shown = decile
        n = int(30 * fraction)
        line = (f'{self.label} [{"#" * n}{"." * (30 - n)}] {100 * fraction:5.1f} % '
                f'{time.monotonic() - self.t0:6.1f} s')
        if self.tty:
            print('\r' + line, end='\n' if fraction >= 1.0 else '', file=sys.stderr,
                  flush=True)
        else:
            print(line, file=sys.stderr, flush=True)


def run_one(scenario: Scenario, controller: Controller, mode: str, out: pathlib.Path,
            figures: bool = True, progress: bool = True, domain_id: int | None = None,
            overrides: dict[str, dict[str, Any]] | None = None, mae_from: float = 20.0,
            namespace: str | None = None, clock_topic: str = '/clock',
            bag: bool = True) -> dict[str, Any]:
    """Run, record, analyse; returns the metrics dict (also written to ``metrics.json``).

    ``overrides`` (``{node: {parameter: value}}``) is laid over the scenario's node
    parameters (sweeps and tuning vary gains this way); ``mae_from`` starts the error window
    [s] (``mae_after_20s`` holds the MAE of that window). ``namespace`` / ``clock_topic``:
    see :func:`auv_bringup.launcher.graph_plan` (graph modes). ``bag=False`` (in process
    only): no bag; the run's topics are analysed from memory
    (:class:`auv_bringup.run_trace.RunTrace`, the same numbers as the bag read back).
    """
    from auv_bringup.analysis import compute_metrics
    from auv_bringup.run_alignment import load_run, RunData

    if mode not in MODES:
        raise ConfigError(f'mode: expected one of {MODES}, got {mode!r}')
    if mode == 'inprocess' and (namespace not in (None, '/auv') or clock_topic != '/clock'):
        raise ConfigError('namespace / clock topic: only graph modes run in a namespace '
                          '(the in-process bag uses the default names /auv/...)')
    if not bag and mode != 'inprocess':
        raise ConfigError(f'bag=False: only the in-process mode runs without a bag, not {mode}')
    if namespace is not None:
        from auv_msgs_py.contract import check_namespace

        check_namespace(namespace)          # ValueError naming the problem, before any output
    out.mkdir(parents=True, exist_ok=True)
    if (out / 'bag').exists():
        raise ConfigError(f'{out}: holds a run already (bag/ exists); choose another OUT')
    params = node_parameters(scenario, controller,
                             'realtime' if mode == 'realtime' else 'lockstep')
    for node, values in (overrides or {}).items():
        params[node].update(values)
    man = manifest(scenario, controller, mode, params)
    (out / 'manifest.json').write_text(json.dumps(man, indent=2, default=str))
    bar = _Progress(f'{scenario.name} / {controller.name} ({mode})', progress)
    wall0 = time.monotonic()
    lost = ''
    interrupted = False
    trace = None
    if mode == 'inprocess':
        from auv_bringup.inprocess import run_inprocess

        try:
            done = run_inprocess(params, out / 'bag' if bag else None,
                                 json.dumps(man, default=str), progress=bar, trace=not bag)
            lost, trace = done.lost, done.trace
        except KeyboardInterrupt:                # the bag was closed by run_inprocess
            interrupted = True
    else:
        from auv_bringup.launcher import launch_graph

        result = launch_graph(params, out, out / 'bag', out / 'manifest.json',
                              mode='lockstep' if mode == 'graph' else 'realtime',
                              domain_id=domain_id, progress=bar, namespace=namespace,
                              clock_topic=clock_topic)
        interrupted = result.interrupted
        if not interrupted:
            bar(1.0)
        plant_log = pathlib.Path(result.logs.get('plant', out / 'logs' / 'plant.log'))
        lost_lines = [line for line in plant_log.read_text().splitlines()
                      if 'simulation lost' in line] if plant_log.exists() else []
        if lost_lines and result.exit_codes.get('plant') == 1:
            lost = lost_lines[-1].split('] ', 2)[-1]
        elif not result.ok and not interrupted:
            raise RuntimeError(f'graph run failed: {result.message}; logs in {out / "logs"}')
    wall = time.monotonic() - wall0
    if interrupted and bar.tty:
        print(file=sys.stderr)                   # end the progress line
    if not bag and trace is None:                # interrupted: nothing kept in memory
        raise RunInterrupted(out, None, 'nothing to analyse (no bag, run interrupted)')
    try:
        run = RunData.from_bag(trace) if trace is not None else load_run(out / 'bag')
    except Exception as exc:
        if not interrupted:
            raise
        raise RunInterrupted(out, None, f'nothing to analyse ({exc})') from None
    metrics = compute_metrics(run, mae_from=mae_from)
    record = {'scenario': scenario.name, 'controller': controller.name, 'mode': mode,
              'seed': scenario.seed, 'duration_s': scenario.duration, 'wall_s': wall,
              'bag': 'bag' if bag else None, 'mae_after_20s': metrics['mae'],
              'metrics': metrics,
              'lost_control': lost or None, 'git_commit': man['git_commit']}
    if interrupted:
        record['interrupted'] = True
    (out / 'metrics.json').write_text(json.dumps(record, indent=2))
    if interrupted:
        raise RunInterrupted(out, metrics.get('t_end'))
    if figures:
        from auv_bringup.figures import write_run_figures

        record['figures'] = [str(p.relative_to(out)) for p in
                             write_run_figures(run, out / 'figures')]
        (out / 'metrics.json').write_text(json.dumps(record, indent=2))
    return record


class RunInterrupted(Exception):  # noqa: N818 (reads as the event)
    """The run was stopped by Ctrl-C; ``metrics.json`` covers the part that ran."""

    def __init__(self, out: pathlib.Path, t_end: float | None, note: str = '') -> None:
        super().__init__(out, t_end, note)
        self.out, self.t_end, self.note = out, t_end, note

    def line(self, duration: float) -> str:
        """The one line for the operator."""
        if self.note:
            return f'interrupted: {self.note}; output in {self.out}'
        done = '' if self.t_end is None else f' at t = {self.t_end:.2f} s of {duration:g} s'
        return (f'interrupted{done}: partial bag {self.out / "bag"}, metrics of the part '
                f'that ran {self.out / "metrics.json"}')


def main(argv: list[str] | None = None) -> int:
    """Command line of ``make run``."""
    from auv_bringup.bag_io import BagError
    from auv_bringup.tables import mae_table

    parser = argparse.ArgumentParser(prog='run', description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='case1_wave', help='name or path')
    parser.add_argument('--controller', default='mpc_apso_ntsmc')
    parser.add_argument('--mode', default='graph', choices=MODES)
    parser.add_argument('--out', default=None, help='output folder (default: new in bags/)')
    parser.add_argument('--no-figures', action='store_true')
    parser.add_argument('--namespace', default=None,
                        help='namespace of the graph modes (default /auv)')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = None
    try:
        scenario = load_scenario(args.scenario)
        controller = load_controller(args.controller)
        out = pathlib.Path(args.out) if args.out else _default_out(scenario.name,
                                                                    controller.name)
        record = run_one(scenario, controller, args.mode, out, figures=not args.no_figures,
                         progress=True, namespace=args.namespace)
    except RunInterrupted as stop:
        print(stop.line(scenario.duration), file=sys.stderr, flush=True)
        return INTERRUPTED_STATUS
    except KeyboardInterrupt:                    # before the run, or a second Ctrl-C
        where = f'; output so far in {out}' if out is not None else ''
        print(f'\ninterrupted{where}', file=sys.stderr, flush=True)
        return INTERRUPTED_STATUS
    except (ConfigError, RuntimeError, ValueError, BagError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print()
    if record.get('lost_control'):
        print(f"warning: control was lost ({record['lost_control']}); the metrics cover the "
              'run up to that point', file=sys.stderr)
    print(mae_table([(f'{scenario.name} / {controller.name}', record['mae_after_20s'])]))
    if not record.get('lost_control'):
        print(f"wall time {record['wall_s']:.1f} s for {scenario.duration:g} s simulated "
              f"(real-time factor {scenario.duration / record['wall_s']:.1f})")
    print(f'bag:     {out / "bag"}')
    print(f'metrics: {out / "metrics.json"}')
    if record.get('figures'):
        print(f'figures: {out / "figures"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
