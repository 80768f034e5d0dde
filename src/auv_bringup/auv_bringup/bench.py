"""``make bench``: what each part of the cascade costs, each figure beside a baseline measured
in the same run, so that numbers from a noisy or another machine compare as ratios.

``python -m auv_bringup.bench [--out DIR] [--quick] [--domain-id N]``

Measured (keys of ``OUT/bench.json``; times are wall clock, ``time.perf_counter``):

* ``guidance_step_ms.{apso,pso,qp}``: ``MpcGuidance.step`` (problem build included) on states
  along the case-1 helix with random errors, the three solvers interleaved on the same
  instances; baseline the exact QP (``apso_ratio_to_qp``). ``apso_gap``, ``pso_gap``: relative
  optimality gap against DAQP on the same instances (a second pass with ``compute_gap``).
  ``improved_gap``: the ``improved`` profile on the same instances, each from a reset (so its
  warm start is off: the velocity clamp alone); ``improved_gap_sequence``: the same profile
  over consecutive samples ``Ts`` apart along the helix (a slowly varying error), warm-started
  from its previous solution as in a run. ``improved_gap_ladder``: that gap against the swarm
  budget, one rung per factor ``k`` of ``bench_micro.ITER_FACTORS`` (the profile with ``k``
  times its ``n_iter``, over the first 60 samples of that sequence at most): ``iter_factor``,
  ``n_iter``, ``n_particles``, the gap's ``median``, ``max`` and ``n``, and ``step_ms``, the
  median step (the gap's QP inside); ``improved_solve_share``: ``dt / Ts``, the share of the
  navigation samples a solve of that profile is on. The target's limit weighs the first rung
  that meets it against the real-time latency bound of a sample with a solve.
* ``velocity_step_us``: ``VelocityLoop.update`` with NTSMC + RBF; baseline the velocity PD.
* ``plant_step_us``: ``Plant.step`` (RK4); baseline one model derivative evaluation.
* ``inprocess_realtime_factor``: case1_wave / mpc_apso_ntsmc in process, no bag (``_recording``);
  ``inprocess_wall_s_per_100s`` (and ``_recording``): its wall time per 100 s of scenario.
  The bag is written as the runner writes it, by a ``BagWriter`` in a child process
  (``auv_bringup.bag_process``); baselines in the same run, per 100 s:
  ``inprocess_recording_inline_wall_s_per_100s`` (the ``BagWriter`` in the run's process) and
  ``inprocess_recording_discard_wall_s_per_100s`` (a writer that discards: the runner's own
  share of the recording); ``recording_process_ratio_to_inline``.
* ``swarm_draw_ms``: drawing one solve's uniforms (``(2 N_max + 2) D N`` numpy doubles);
  the swarm draws them between solves (``ParticleSwarm`` ``draw_ahead``), so a timed swarm
  step starts with them drawn, as in the guidance node; ``apso_ratio_to_draw``.
  ``swarm_loop_ms``, ``swarm_fitness_ms``: the compiled swarm loop of one solve and its
  fitness products alone. ``qp_daqp_ms``: the DAQP call alone; ``qp_build_ms``: the QP step
  minus it, of which ``qp_preview_ms``, ``qp_cost_ms`` and ``qp_rows_ms`` timed alone.
* ``graph_realtime_factor``: the same through the lockstep node graph with the recorder (as
  ``make run``), timed from the plant's ``lockstep started`` log line to ``run finished``;
  ``graph_to_inprocess_ratio`` = graph wall / wall of the in-process run with its bag.
  ``graph_cpu_ms_per_step``: CPU time (user + system, from ``/proc``) of each node process
  per step over the same span; ``graph_cpu_floor_ms``: their sum over the cores, the step
  time the callbacks alone would need with both cores busy.
* ``hop_ms``: one bare rclpy hop (half the round trip of an ``Odometry`` between a ping and
  an echo node, two child processes spinning the graph's executor, the odometry's QoS);
  ``graph_step_ms`` = graph wall / steps, ``graph_hops_per_step`` = the sequential hops of a
  step (4: odometry -> guidance -> velocity controller -> allocator -> plant; 3 on the steps
  between MPC solves when the command is held there, ``bench_runs.lockstep_hops``),
  ``graph_floor_ms`` = hops per step x the median hop, ``graph_floor_ratio`` = step / floor
  (target <= 1.3). ``hop_cpu_ms``: the ping's CPU per round trip; ``hop_single_ms`` and
  ``hop_cpu_single_ms``: the same with both ends on the ``SingleThreadedExecutor``.
* ``graph_messages_step_ms``: the lockstep graph's messages with no work, one process per
  node sending per step what its node sends, built once, and waiting for what it waits for,
  the recorder taking every topic raw (``bench_runs.bench_lockstep_messages``; also its
  ``_p50_ms``, ``_realtime_factor``, ``_cpu_ms`` and ``_cpu_floor_ms``): where it is over a
  graph target already, the target's floor. Baseline the graph's step and its bare hops.
* ``allocator_latency_ms``: real-time graph (nodes of the control path at ``SCHED_FIFO``, as the
  launcher runs them), odometry stamp -> the allocator's publication of the setpoints that
  answer it, as the allocator measures it (``latency`` of ``/auv/thrusters/status``);
  ``latency_ms``: the same setpoints' arrival at a subscriber in this process; baseline the
  odometry's own arrival (one hop, ``odometry_latency_ms``). ``latency_busy2``: all of it
  again with two processes spinning ``while True: pass``. ``realtime_priority_granted``:
  every control-path node logged its ``SCHED_FIFO`` scheduling.
* ``chain_ms``: the real-time chain's transport floor, its ``REALTIME_HOPS`` hops with no
  computation (a source stamping an ``Odometry`` every navigation period, relay processes, a
  sink; each woken from idle once a period, at the control path's ``SCHED_FIFO``:
  ``bench_runs.bench_chain``); ``latency_busy2.chain_ms`` the same beside the busy processes.
  Baseline the bare hop back to back (``hop_ms``).
* ``path_ms``: the control path's messages with no work: one process per node publishing per
  sample what its node publishes, built once (``bench_runs.bench_path``), the latency at the
  allocator's setpoints; ``latency_busy2.path_ms`` beside the busy processes. Baseline the
  bare chain (``chain_ms``).
* ``path_work_ms``: the control path's own work on a sample without its messages (each
  node's conversions, loop update and law between its input and its answer, in this
  process, no rclpy: ``bench_micro.bench_path_work``), woken once a navigation period
  (``cold``) and back to back (``hot``, the baseline); the latency targets' floor is the
  messages alone (``path_ms``) plus the least of the cold work.
* ``realtime_cpu_ms_per_sample``: each control-path node's CPU per navigation period in the
  idle latency run; baseline a periodic rclpy node alone at that period, with nothing to do
  (``periodic_tick_cpu_ms``) and publishing one ``Odometry`` a tick
  (``periodic_publish_cpu_ms``): ``bench_runs.bench_periodic``.
* ``recorder_msgs_per_s``: highest rate at which the recorder node wrote all N setpoints sent
  from this process (its bag's ``metadata.yaml``); baseline the in-process ``BagWriter``.

* ``sweep``: sweep throughput with 1 and 2 Dask workers, the engine's overhead against a
  ``multiprocessing`` pool and its cluster settings against Dask's own
  (:mod:`auv_bringup.sweep_bench`; not in ``--quick``).

Benchmarks are not tests: a slow number fails nothing; issue 7's targets read 'met' / 'not met'.

The benchmarks are in :mod:`auv_bringup.bench_micro` (libraries) and
:mod:`auv_bringup.bench_runs` (whole runs), the targets and the table in
:mod:`auv_bringup.bench_report`; this module runs them in turn and writes ``bench.json``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import datetime as dt
import json
import os
import pathlib
import platform
import re
import sys
import time
from typing import Any

import numpy as np

from auv_bringup.bench_micro import bench_guidance, bench_inner, bench_path_work, BenchConfig
from auv_bringup.bench_report import BUSY, BUSY_KEY, evaluate_targets, format_table
from auv_bringup.bench_runs import (
    bench_chain,
    bench_graph,
    bench_hop,
    bench_inprocess,
    bench_latency,
    bench_lockstep_messages,
    bench_path,
    bench_periodic,
    bench_recorder,
    BenchNode,
    graph_floor,
)
from auv_bringup.run import git_commit
from auv_msgs_py.install_paths import repo_root

__all__ = ['run_benchmarks', 'machine_info', 'main']


def machine_info() -> dict[str, Any]:
    """Cores, CPU model (``/proc/cpuinfo``), Python and numpy versions, load average."""
    info = pathlib.Path('/proc/cpuinfo')
    hit = re.search(r'^model name\s*:\s*(.+)$', info.read_text() if info.exists() else '', re.M)
    model = hit.group(1).strip() if hit else (platform.processor() or 'unknown')
    usable = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else None
    return {'cores': os.cpu_count(), 'usable_cores': usable, 'cpu_model': model,
            'python': platform.python_version(), 'numpy': np.__version__,
            'load_average_start': list(os.getloadavg())}


def run_benchmarks(cfg: BenchConfig, out: pathlib.Path, domain_id: int,
                   log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every benchmark in turn; returns the results (the content of ``bench.json``)."""
    now = dt.datetime.now(dt.UTC).isoformat(timespec='seconds')
    results: dict[str, Any] = {'quick': cfg.quick, 'machine': machine_info(), 'created_utc': now,
                               'git_commit': git_commit(), 'domain_id': domain_id}
    t0 = time.monotonic()
    for label, fun in (('guidance solvers', lambda: bench_guidance(cfg)),
                       ('velocity controller and plant', lambda: bench_inner(cfg)),
                       ("the control path's work without its messages",
                        lambda: bench_path_work(cfg)),
                       ('in-process runner', lambda: bench_inprocess(cfg, out)),
                       ('lockstep graph', lambda: bench_graph(
                           cfg, out, domain_id, results['inprocess_recording_wall_s']))):
        log(f'[bench] {label} ...')
        results.update(fun())
    bench = BenchNode(domain_id)
    try:
        log('[bench] transport floor (one bare rclpy hop) ...')
        results.update(bench_hop(cfg, domain_id))
        results.update(graph_floor(results, cfg))
        log("[bench] the lockstep graph's messages without its work ...")
        results.update(bench_lockstep_messages(cfg, domain_id))
        log('[bench] real-time latency ...')
        results.update(bench_latency(cfg, out, bench, domain_id))
        log('[bench] transport floor of the real-time chain (bare hops, woken each period) ...')
        results.update(bench_chain(cfg, domain_id))
        results.update(bench_path(cfg, domain_id))
        results.update(bench_periodic(cfg, domain_id))
        log(f'[bench] real-time latency, {BUSY} busy processes ...')
        results[BUSY_KEY] = bench_latency(cfg, out, bench, domain_id, busy=BUSY)
        results[BUSY_KEY].update(bench_chain(cfg, domain_id, busy=BUSY))
        results[BUSY_KEY].update(bench_path(cfg, domain_id, busy=BUSY))
        log('[bench] recorder throughput ...')
        results.update(bench_recorder(cfg, out, bench, domain_id))
    finally:
        bench.close()
    if not cfg.quick:   # minutes of runs; tests/test_sweep_bench.py runs it small
        from auv_bringup.sweep_bench import bench_sweep

        log('[bench] sweep engine (Dask 1 and 2 workers, multiprocessing pool) ...')
        results['sweep'] = bench_sweep()
    results['machine']['load_average_end'] = list(os.getloadavg())
    results['bench_wall_s'] = time.monotonic() - t0
    results['targets'] = evaluate_targets(results)
    return results


def _default_out() -> pathlib.Path:
    root = repo_root() or pathlib.Path.cwd()
    return root / 'bags' / f'bench_{dt.datetime.now().strftime("%Y%m%d-%H%M%S")}'


def main(argv: list[str] | None = None) -> int:
    """Command line of ``make bench``."""
    parser = argparse.ArgumentParser(prog='bench', description=__doc__.splitlines()[0])
    parser.add_argument('--out', default=None, help='output folder (default: bags/bench_*)')
    parser.add_argument('--quick', action='store_true',
                        help='tiny version of everything (seconds; for the tests)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the graphs (default: $ROS_DOMAIN_ID, else '
                             'one derived from the pid)')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain_id = args.domain_id
    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', 30 + os.getpid() % 60))
    out = pathlib.Path(args.out) if args.out else _default_out()
    out.mkdir(parents=True, exist_ok=True)
    if (out / 'bench.json').exists():
        print(f'error: {out} holds a benchmark already (bench.json); choose another --out',
              file=sys.stderr)
        return 2
    cfg = BenchConfig.quick_run() if args.quick else BenchConfig.full()
    try:
        results = run_benchmarks(cfg, out, domain_id)
    except RuntimeError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    (out / 'bench.json').write_text(json.dumps(results, indent=2))
    print()
    print(format_table(results))
    print(f'\nbench.json: {out / "bench.json"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
