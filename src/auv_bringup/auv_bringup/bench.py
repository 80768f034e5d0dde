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
  from its previous solution as in a run.
* ``velocity_step_us``: ``VelocityCore.update`` with NTSMC + RBF; baseline the velocity PD.
* ``plant_step_us``: ``Plant.step`` (RK4); baseline one model derivative evaluation.
* ``inprocess_realtime_factor``: case1_wave / mpc_apso_ntsmc in process, no bag (``_recording``);
  ``inprocess_wall_s_per_100s`` (and ``_recording``): its wall time per 100 s of scenario.
* ``swarm_draw_ms``: drawing one solve's uniforms (``(2 N_max + 2) D N`` numpy doubles), the
  floor of a swarm step that keeps the seeded sequence; ``apso_ratio_to_draw``.
* ``graph_realtime_factor``: the same through the lockstep node graph with the recorder (as
  ``make run``), timed from the plant's ``lockstep started`` log line to ``run finished``;
  ``graph_to_inprocess_ratio`` = graph wall / wall of the in-process run with its bag.
* ``latency_ms``: real-time graph, odometry stamp -> arrival of the setpoint with that stamp at
  a subscriber in this process; baseline the odometry's own arrival (one hop).
* ``recorder_msgs_per_s``: highest rate at which the recorder node wrote all N setpoints sent
  from this process (its bag's ``metadata.yaml``); baseline the in-process ``BagWriter``.

* ``sweep``: sweep throughput with 1 and 2 Dask workers and the engine's overhead against a
  ``multiprocessing`` pool (:mod:`auv_bringup.sweep_bench`; not in ``--quick``).

Benchmarks are not tests: a slow number fails nothing; issue 7's targets read 'met' / 'not met'.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import dataclasses
import datetime as dt
import json
import math
import os
import pathlib
import platform
import re
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np
import yaml

from auv_bringup.run import git_commit
from auv_bringup.scenario import load_controller, load_scenario, node_parameters
from auv_msgs_py.install_paths import repo_root

__all__ = ['BenchConfig', 'TARGETS', 'run_benchmarks', 'evaluate_targets', 'main']

#: Targets of issue 7: (name, JSON path, comparison, bound, unit).
TARGETS = (
    ('APSO 100 x 50 step, median', 'guidance_step_ms.apso.median', '<=', 1.0, 'ms'),
    ('exact QP step, median', 'guidance_step_ms.qp.median', '<=', 0.1, 'ms'),
    ('in-process real-time factor', 'inprocess_realtime_factor', '>=', 50.0, ''),
    ('lockstep graph real-time factor', 'graph_realtime_factor', '>=', 10.0, ''),
    ('odometry-to-setpoint latency p99', 'latency_ms.p99', '<=', 2.0, 'ms'),
    # issue 16: the in-process run where users wait, per 100 s of scenario
    ('in-process 100 s run, no bag', 'inprocess_wall_s_per_100s', '<=', 2.0, 's'),
    ('in-process 100 s run, with bag', 'inprocess_recording_wall_s_per_100s', '<=', 4.0, 's'),
    ('PSO 100 x 50 step, median', 'guidance_step_ms.pso.median', '<=', 1.0, 'ms'),
    ('improved profile gap to QP, median (warm-started sequence)',
     'improved_gap_sequence.median', '<=', 1e-4, ''),
)
SCENARIO, CONTROLLER = 'case1_wave', 'mpc_apso_ntsmc'
SETPOINT, ODOMETRY = '/auv/thrusters/setpoint', '/auv/odometry'


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    """Sizes of one benchmark run (:meth:`full` or :meth:`quick`)."""

    quick: bool
    guidance_instances: int
    inner_steps: int
    scenario_s: float
    latency_s: float
    recorder_rates: tuple[float, ...]   # [msg/s]; inf = as fast as the publisher goes
    recorder_s: float                   # publishing time per rate [s]

    @classmethod
    def full(cls) -> BenchConfig:
        return cls(False, 300, 3000, 100.0, 10.0,
                   (500.0, 1000.0, 2000.0, 3000.0, 4000.0, 5000.0, 7000.0, 10000.0, 20000.0,
                    math.inf), 2.0)

    @classmethod
    def quick_run(cls) -> BenchConfig:
        return cls(True, 8, 200, 2.5, 2.0, (500.0, 2000.0), 0.3)


def stats(samples: Any, scale: float = 1.0) -> dict[str, float]:
    """Median, p99, max and count of ``samples`` times ``scale``."""
    arr = np.asarray(samples, dtype=float) * scale
    return {'median': float(np.median(arr)), 'p99': float(np.percentile(arr, 99)),
            'max': float(arr.max()), 'n': int(arr.size)}


def _ratio(data: dict[str, Any], key: str, base: str) -> float:
    return data[key]['median'] / data[base]['median']


# --- machine ------------------------------------------------------------------------------
def machine_info() -> dict[str, Any]:
    """Cores, CPU model (``/proc/cpuinfo``), Python and numpy versions, load average."""
    info = pathlib.Path('/proc/cpuinfo')
    hit = re.search(r'^model name\s*:\s*(.+)$', info.read_text() if info.exists() else '', re.M)
    model = hit.group(1).strip() if hit else (platform.processor() or 'unknown')
    usable = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else None
    return {'cores': os.cpu_count(), 'usable_cores': usable, 'cpu_model': model,
            'python': platform.python_version(), 'numpy': np.__version__,
            'load_average_start': list(os.getloadavg())}


# --- libraries ----------------------------------------------------------------------------
def helix_instances(n: int, seed: int = 0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """MPC states on the case-1 helix: position error ~1 m, angles ~0.1 rad, wrapped yaw."""
    from auv_dynamics.kinematics import jacobian_inverse, ssa
    from auv_guidance_mpc.trajectories import Case1Helix

    ref, rng, out = Case1Helix(), np.random.default_rng(seed), []
    for _ in range(n):
        t = float(rng.uniform(0.0, 100.0))
        eta = ref.eta(t) + np.concatenate([rng.normal(0, 1.0, 3), rng.normal(0, 0.1, 2)])
        eta[4] = ssa(eta[4])
        nu = jacobian_inverse(eta) @ ref.eta_dot(t) + rng.normal(0, 0.1, 5) * [1, 1, 1, .3, .3]
        out.append((t, eta, nu))
    return out


def helix_sequence(n: int, Ts: float,
                   seed: int = 0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Consecutive MPC states ``Ts`` apart on the case-1 helix, the error an AR(1) sequence
    (factor 0.9; stationary spread about 0.7 m and 0.07 rad), wrapped yaw."""
    from auv_dynamics.kinematics import jacobian_inverse, ssa
    from auv_guidance_mpc.trajectories import Case1Helix

    ref, rng, out = Case1Helix(), np.random.default_rng(seed), []
    err = np.zeros(5)
    scale = np.array([0.3, 0.3, 0.3, 0.03, 0.03])
    for k in range(n):
        t = 10.0 + k * Ts
        err = 0.9 * err + rng.normal(0.0, 1.0, 5) * scale
        eta = ref.eta(t) + err
        eta[4] = ssa(eta[4])
        nu = jacobian_inverse(eta) @ ref.eta_dot(t) + rng.normal(0, 0.05, 5) * [1, 1, 1, .3, .3]
        out.append((t, eta, nu))
    return out


def bench_guidance(cfg: BenchConfig) -> dict[str, Any]:
    """Step times of APSO / PSO / QP interleaved on the same instances, then their gaps."""
    from auv_guidance_mpc.mpc import MpcGuidance, profile_config
    from auv_guidance_mpc.trajectories import Case1Helix

    ref = Case1Helix()
    solvers = {'apso': 'paper', 'pso': 'pso', 'qp': 'qp'}
    instances = helix_instances(cfg.guidance_instances)

    def make(profile: str, gap: bool) -> MpcGuidance:
        mpc_cfg, pso_cfg = profile_config(profile, compute_gap=gap)
        return MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(1))

    timed = {name: make(p, False) for name, p in solvers.items()}
    for t, eta, nu in helix_instances(5, seed=99):       # warm-up (caches, buffers)
        for g in timed.values():
            g.step(t, eta, nu, ref)
    times: dict[str, list[float]] = {name: [] for name in solvers}
    clock = time.perf_counter
    for t, eta, nu in instances:
        for name, g in timed.items():
            g.reset()
            t0 = clock()
            g.step(t, eta, nu, ref)
            times[name].append(clock() - t0)
    out: dict[str, Any] = {'guidance_step_ms': {n: stats(v, 1e3) for n, v in times.items()}}
    out['apso_ratio_to_qp'] = _ratio(out['guidance_step_ms'], 'apso', 'qp')
    out['pso_ratio_to_qp'] = _ratio(out['guidance_step_ms'], 'pso', 'qp')
    pso_cfg = timed['apso'].pso_config
    slab = np.empty((2 * pso_cfg.n_iter + 2, 5 * timed['apso'].config.Nc, pso_cfg.n_particles))
    draws, rng = [], np.random.default_rng(3)
    for _ in range(len(instances)):
        t0 = clock()
        rng.random(out=slab)
        draws.append(clock() - t0)
    out['swarm_draw_ms'] = stats(draws, 1e3)
    out['apso_ratio_to_draw'] = out['guidance_step_ms']['apso']['median'] / \
        out['swarm_draw_ms']['median']
    out.update(guidance_floors(timed['apso'], out['guidance_step_ms']['qp']['median'],
                               instances, ref))
    def gap_stats(gaps: list[float]) -> dict[str, float]:
        arr = np.asarray(gaps)[np.isfinite(gaps)]   # NaN only where DAQP failed (none seen)
        return {'median': float(np.median(arr)), 'max': float(arr.max()), 'n': int(arr.size)}

    for name, profile in (('apso', 'paper'), ('pso', 'pso'), ('improved', 'improved')):
        g = make(profile, True)
        gaps = []
        for t, eta, nu in instances:
            g.reset()
            gaps.append(g.step(t, eta, nu, ref).gap)
        out[f'{name}_gap'] = gap_stats(gaps)
    g = make('improved', True)
    out['improved_gap_sequence'] = gap_stats(
        [g.step(t, eta, nu, ref).gap
         for t, eta, nu in helix_sequence(cfg.guidance_instances, g.config.Ts)])
    return out


def guidance_floors(apso: Any, qp_median: float, instances: list,
                    ref: Any) -> dict[str, Any]:
    """What the APSO and QP steps cannot go below with their numbers kept (same instances).

    ``swarm_fitness_ms``: the ``n_iter + 1`` swarm fitness evaluations of one paper solve
    (the BLAS product ``W [X; 1]``, relu, squares, sum: :func:`quadratic_cost_kernel`, the
    arithmetic the loop must do to give the same bits), called from Python;
    ``swarm_loop_ms``: the compiled loop of one solve (moves, fitness, bests; the draw not
    included). ``qp_daqp_ms``: the DAQP call alone on each instance's QP; ``qp_build_ms`` =
    the median QP step ``qp_median`` [ms] minus that call's median (reference preview,
    Jacobian, Hessian, rows, result).
    """
    from auv_dynamics.kinematics import jacobian
    from auv_guidance_mpc.penalty_fitness import quadratic_cost_kernel, QuadraticPenaltyFitness
    from auv_guidance_mpc.pso import swarm_loop_kernel
    from auv_guidance_mpc.qp import solve_qp

    cfg, pso = apso.config, apso.pso_config
    clock, rng = time.perf_counter, np.random.default_rng(4)
    fit_t, loop_t, daqp_t = [], [], []
    for t, eta, nu in instances:
        preview = apso._preview(ref, float(t), float(eta[4]))
        quad = apso.model.quadratic_cost(jacobian(eta), eta, nu, preview, apso._gx, apso._gdv)
        cons = apso.model.constraints(eta, nu, cfg.dv_max, cfg.v_max, cfg.theta_max)
        rows = cons.without_redundant_rows()
        fit = QuadraticPenaltyFitness(quad.Hq, quad.f, quad.const, rows.A, rows.lower,
                                      rows.upper, cfg.penalty)
        dim, n = fit.dim, pso.n_particles
        x_aug = np.vstack([cons.lb[:, None] + rng.random((dim, n)) * (cons.ub - cons.lb)[:, None],
                           np.ones((1, n))])
        cost = np.empty(n)
        t0 = clock()
        for _ in range(pso.n_iter + 1):
            quadratic_cost_kernel(fit._W, fit._ones, dim, x_aug, cost)
        fit_t.append(clock() - t0)
        rand = rng.random((2 * pso.n_iter + 2, dim, n))
        vel = (rand[1] - 0.5) * (0.1 * (cons.ub - cons.lb))[:, None]
        t0 = clock()
        swarm_loop_kernel(fit._W, fit._ones, fit._shift, x_aug, vel, rand, pso.n_iter,
                          pso.c1, pso.c2, True, pso.w, pso.w_min, pso.w_max, False,
                          cons.ub - cons.lb, cons.lb, cons.ub, False, 1, 0.0)
        loop_t.append(clock() - t0)
        res = solve_qp(quad.Hq, quad.f, cons.A, cons.lower, cons.upper, cons.lb, cons.ub)
        daqp_t.append(res.solve_time_s)
    out = {'swarm_fitness_ms': stats(fit_t, 1e3), 'swarm_loop_ms': stats(loop_t, 1e3),
           'qp_daqp_ms': stats(daqp_t, 1e3)}
    out['qp_build_ms'] = {'median': qp_median - out['qp_daqp_ms']['median']}
    return out


def _velocity_core(controller: str):
    from auv_bringup.inprocess import with_defaults
    from auv_msgs_py.install_paths import default_config_path
    from auv_velocity_ntsmc.core import VelocityCore
    from auv_velocity_ntsmc.node_config import PARAMS, settings_from_params

    params = node_parameters(load_scenario(SCENARIO), load_controller(controller))
    return VelocityCore(settings_from_params(with_defaults(PARAMS, params['velocity_controller']),
                                             default_config_path('auv_dynamics', 'vehicle.yaml')))


def bench_inner(cfg: BenchConfig) -> dict[str, Any]:
    """Velocity controller (NTSMC + RBF vs PD) and plant (RK4 step vs one derivative)."""
    from auv_dynamics.kinematics import jacobian_inverse
    from auv_dynamics.params import load_vehicle_file
    from auv_dynamics.plant import Plant
    from auv_guidance_mpc.trajectories import Case1Helix
    from auv_msgs_py.install_paths import default_config_path

    n, rng, ref = cfg.inner_steps, np.random.default_rng(2), Case1Helix()
    times = 0.01 * np.arange(n)
    etas = ref.eta(times) + rng.normal(0, 0.2, (n, 5)) * [1, 1, 1, .1, .1]
    cmds = np.array([jacobian_inverse(e) @ d
                     for e, d in zip(etas, ref.eta_dot(times), strict=True)])
    nus = cmds + rng.normal(0, 0.05, (n, 5))
    ntsmc, pd = _velocity_core(CONTROLLER), _velocity_core('pd_pd')
    t_nt, t_pd, clock = [], [], time.perf_counter
    for k in range(n):
        ns = k * 10_000_000
        t0 = clock()
        ntsmc.update(ns, etas[k], nus[k], cmds[k])
        t1 = clock()
        pd.update(ns, etas[k], nus[k], cmds[k])
        t_nt.append(t1 - t0)
        t_pd.append(clock() - t1)
    truth, _ = load_vehicle_file(default_config_path('auv_dynamics', 'vehicle.yaml'))
    plant = Plant(truth, dt=0.01, eta0=(0.0, 10.0, 0.0, 0.0, 0.0))
    taus = rng.normal(0, 1, (n, 5)) * [20, 10, 10, 2, 2]
    current, wrench, state = np.array([0.1, 0.1, 0.1]), np.zeros(5), np.zeros(10)
    t_step, t_der = [], []
    for k in range(n):
        if k % 500 == 0:
            plant.reset()
        state[:5], state[5:] = plant.state.eta, plant.state.nu_r
        t0 = clock()
        plant.model.state_derivative(state, taus[k], current)
        t1 = clock()
        plant.step(taus[k], current, wrench)
        t_der.append(t1 - t0)
        t_step.append(clock() - t1)
    out = {'velocity_step_us': stats(t_nt, 1e6), 'velocity_pd_step_us': stats(t_pd, 1e6),
           'plant_step_us': stats(t_step, 1e6), 'plant_derivative_us': stats(t_der, 1e6)}
    out['velocity_ratio_to_pd'] = _ratio(out, 'velocity_step_us', 'velocity_pd_step_us')
    out['plant_ratio_to_derivative'] = _ratio(out, 'plant_step_us', 'plant_derivative_us')
    return out


# --- whole runs ---------------------------------------------------------------------------
def scenario_params(cfg: BenchConfig, duration: float, mode: str) -> dict[str, dict]:
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration=duration)
    return node_parameters(scenario, load_controller(CONTROLLER), mode)


def bench_inprocess(cfg: BenchConfig, out: pathlib.Path) -> dict[str, Any]:
    """In-process runner without and with the bag (the runner times its own loop)."""
    from auv_bringup.inprocess import run_inprocess

    params = scenario_params(cfg, cfg.scenario_s, 'lockstep')
    plain = run_inprocess(params, None)
    recorded = run_inprocess(params, out / 'inprocess_bag')
    return {'scenario': f'{SCENARIO} / {CONTROLLER}', 'scenario_s': cfg.scenario_s,
            'inprocess_wall_s': plain.wall_s,
            'inprocess_realtime_factor': cfg.scenario_s / plain.wall_s,
            'inprocess_recording_wall_s': recorded.wall_s,
            'inprocess_realtime_factor_recording': cfg.scenario_s / recorded.wall_s,
            'inprocess_wall_s_per_100s': plain.wall_s * 100.0 / cfg.scenario_s,
            'inprocess_recording_wall_s_per_100s': recorded.wall_s * 100.0 / cfg.scenario_s,
            'recording_cost_ratio': recorded.wall_s / plain.wall_s}


_MARK = re.compile(r'^\[\w+\] \[(\d+\.\d+)\] \[plant\]: (lockstep started|run finished)', re.M)


def lockstep_span(log: pathlib.Path) -> float | None:
    """Wall seconds between the plant's 'lockstep started' and 'run finished' log lines."""
    marks = {m.group(2): float(m.group(1))
             for m in _MARK.finditer(log.read_text(errors='replace'))}
    start, end = marks.get('lockstep started'), marks.get('run finished')
    return end - start if start is not None and end is not None and end > start else None


def bench_graph(cfg: BenchConfig, out: pathlib.Path, domain_id: int,
                inprocess_wall: float) -> dict[str, Any]:
    """The same scenario through the lockstep graph, recorded as ``make run`` does.

    Without the recorder's readiness gate the plant starts on its odometry subscribers alone
    and a first answer lost to discovery stalls the lockstep at t = 0 (seen under load), so
    the graph records and the baseline is the in-process run with its bag.
    """
    from auv_bringup.launcher import launch_graph

    params = scenario_params(cfg, cfg.scenario_s, 'lockstep')
    res = launch_graph(params, out / 'graph', bag=out / 'graph' / 'bag', mode='lockstep',
                       domain_id=domain_id, timeout=60.0 + 5.0 * cfg.scenario_s)
    if not res.ok:
        raise RuntimeError(f'lockstep graph failed: {res.message}; logs in {out / "graph"}')
    span = lockstep_span(pathlib.Path(res.logs['plant']))
    wall, source = (span, 'plant log: lockstep started -> run finished') if span else (
        res.wall_s, 'total wall of launch_graph (start-up included)')
    return {'graph_wall_s': wall, 'graph_total_wall_s': res.wall_s, 'graph_timing': source,
            'graph_realtime_factor': cfg.scenario_s / wall,
            'graph_to_inprocess_ratio': wall / inprocess_wall}


class _BenchNode:
    """An rclpy context + node of this process on the benchmark's domain, spun in a thread."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy, self.context = rclpy, rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('bench', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


def bench_latency(cfg: BenchConfig, out: pathlib.Path, bench: _BenchNode,
                  domain_id: int) -> dict[str, Any]:
    """Real-time graph: stamp -> arrival here of the setpoints (and of the odometry)."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from auv_bringup.launcher import launch_graph
    from auv_msgs_py.qos import qos_for

    arrivals: dict[str, list[tuple[int, int]]] = {SETPOINT: [], ODOMETRY: []}

    def recorder(name: str):
        def on_message(msg) -> None:
            now = time.time_ns()        # ROS time of the real-time graph = system clock
            arrivals[name].append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                                   now))
        return on_message
    subs = [bench.node.create_subscription(JointState, SETPOINT, recorder(SETPOINT),
                                           qos_for(SETPOINT)),
            bench.node.create_subscription(Odometry, ODOMETRY, recorder(ODOMETRY),
                                           qos_for(ODOMETRY))]
    startup = 3.0 if cfg.quick else 5.0     # the plant runs from its start, the chain later
    try:
        res = launch_graph(scenario_params(cfg, cfg.latency_s + startup, 'realtime'),
                           out / 'realtime', mode='realtime', domain_id=domain_id,
                           timeout=60.0 + cfg.latency_s)
    finally:
        time.sleep(0.2)
        for sub in subs:
            bench.node.destroy_subscription(sub)
    fatal = [ln for ln in pathlib.Path(res.logs['plant']).read_text(errors='replace')
             .splitlines() if '[FATAL]' in ln]
    note = 'ok' if res.ok else f'{res.message}; ' + (fatal[0] if fatal else 'see the logs')
    odom = np.array(arrivals[ODOMETRY], dtype=np.int64).reshape(-1, 2)
    setp = np.array(arrivals[SETPOINT], dtype=np.int64).reshape(-1, 2)
    # only setpoints answering an odometry (safe outputs carry the time they were sent)
    setp = setp[np.isin(setp[:, 0], odom[:, 0])]
    if setp.shape[0] < 10:
        raise RuntimeError(f'{SETPOINT}: only {setp.shape[0]} answers to odometry arrived '
                           f'(real-time graph: {note}); logs in {out / "realtime"}')
    first = setp[0, 0] + 500_000_000          # skip the first 0.5 s of the chain
    # a run that ends early (e.g. the plant stops on its pitch guard) still measured latency
    result: dict[str, Any] = {'latency_window_s': (odom[-1, 0] - first) * 1e-9,
                              'realtime_graph_ok': res.ok, 'realtime_graph_note': note}
    for key, pairs in (('latency_ms', setp), ('odometry_latency_ms', odom)):
        lat = np.diff(pairs[pairs[:, 0] >= first], axis=1)[:, 0] * 1e-6
        result[key] = {'p50': float(np.percentile(lat, 50)),
                       'p99': float(np.percentile(lat, 99)), 'max': float(lat.max()),
                       'n': int(lat.size)}
    result['latency_ratio_to_odometry'] = (result['latency_ms']['p50']
                                           / result['odometry_latency_ms']['p50'])
    return result


def _recorder_process(bag: pathlib.Path, run_dir: pathlib.Path, domain_id: int):
    from auv_bringup.launcher import executable_path, NodeProcess, write_param_files

    files = write_param_files({'recorder': {
        'output': str(bag), 'topics': [SETPOINT], 'wait_for': [SETPOINT], 'settle_time': 0.3,
        'chunk_size': 65536}}, run_dir)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    log = run_dir / f'{bag.name}.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([str(executable_path('auv_bringup', 'recorder')), '--ros-args',
                                 '--params-file', str(files['recorder'])], env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    return NodeProcess('recorder', proc, log)


def bench_recorder(cfg: BenchConfig, out: pathlib.Path, bench: _BenchNode,
                   domain_id: int) -> dict[str, Any]:
    """Zero-loss rate of the recorder node; baseline the in-process BagWriter."""
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from auv_bringup.bag_writer import BagWriter
    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    msg = cv.thrust_to_msg(123_456_789, [10.0, -5.0, 2.5, 0.0, 7.5])
    data = serialize_message(msg)
    n_base = 20000 if not cfg.quick else 2000
    with BagWriter(out / 'recorder' / 'writer_baseline') as writer:
        writer.add_topic(SETPOINT, 'sensor_msgs/msg/JointState')
        t0 = time.perf_counter()
        for i in range(n_base):
            writer.write(SETPOINT, i, data)
        wall = time.perf_counter() - t0
    result: dict[str, Any] = {'bag_writer_msgs_per_s': n_base / wall, 'recorder_ladder': []}
    pub = bench.node.create_publisher(JointState, SETPOINT, qos_for(SETPOINT))
    ready = threading.Event()
    sub = bench.node.create_subscription(Bool, '/auv/recorder/ready',
                                         lambda m: m.data and ready.set(),
                                         qos_for('/auv/recorder/ready'))
    best = 0.0
    try:
        for rate in cfg.recorder_rates:
            n = max(200, int(min(rate, 20000.0) * cfg.recorder_s))
            bag = out / 'recorder' / f'rate_{"max" if math.isinf(rate) else int(rate)}'
            ready.clear()
            node = _recorder_process(bag, out / 'recorder', domain_id)
            try:
                deadline = time.monotonic() + 30.0
                while not (ready.is_set() and pub.get_subscription_count() > 0):
                    if time.monotonic() > deadline or node.proc.poll() is not None:
                        raise RuntimeError(f'recorder for {bag.name} did not get ready; '
                                           f'log {node.log}')
                    time.sleep(0.02)
                period = 0.0 if math.isinf(rate) else 1.0 / rate
                t0 = time.perf_counter()
                for i in range(n):
                    due = t0 + i * period
                    while time.perf_counter() < due:
                        pass
                    pub.publish(msg)
                sent_s = time.perf_counter() - t0
                pub.wait_for_all_acked(Duration(seconds=5.0))
                time.sleep(0.3)
            finally:
                node.stop(timeout=15.0)         # SIGINT: the recorder closes its bag
            meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
            written = int(meta['rosbag2_bagfile_information']['message_count'])
            achieved = n / sent_s
            result['recorder_ladder'].append({'target_msgs_per_s': None if math.isinf(rate)
                                              else rate, 'achieved_msgs_per_s': achieved,
                                              'sent': n, 'written': written})
            if written != n:
                break
            best = max(best, achieved)
    finally:
        bench.node.destroy_subscription(sub)
        bench.node.destroy_publisher(pub)
    result['recorder_msgs_per_s'] = best
    result['recorder_ratio_to_bag_writer'] = best / result['bag_writer_msgs_per_s']
    return result


# --- report -------------------------------------------------------------------------------
def _lookup(results: dict[str, Any], path: str) -> float | None:
    value: Any = results
    for part in path.split('.'):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return float(value) if isinstance(value, (int, float)) else None


def evaluate_targets(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{name: {key, value, target, met, status}}`` for :data:`TARGETS`."""
    out = {}
    for name, path, op, bound, unit in TARGETS:
        value = _lookup(results, path)
        met = value is not None and (value <= bound if op == '<=' else value >= bound)
        out[name] = {'key': path, 'value': value, 'target': f'{op} {bound:g} {unit}'.strip(),
                     'met': met, 'status': 'met' if met else 'not met'}
    return out


def format_table(r: dict[str, Any]) -> str:
    """The human-readable summary: figure, same-run baseline, ratio, target status."""
    g = r['guidance_step_ms']
    status = {t['key']: f"{t['target']}: {t['status']}" for t in r['targets'].values()}

    def ms(d):
        return f"{d['median']:.3f} / {d['p99']:.3f} ms"

    def us(d):
        return f"{d['median']:.1f} / {d['p99']:.1f} us"
    lat, odo = r['latency_ms'], r['odometry_latency_ms']
    rows = [
        ('APSO step (median / p99)', ms(g['apso']), 'QP ' + ms(g['qp']),
         f"{r['apso_ratio_to_qp']:.1f}x", status['guidance_step_ms.apso.median']),
        ('PSO step (median / p99)', ms(g['pso']), 'QP', f"{r['pso_ratio_to_qp']:.1f}x",
         status['guidance_step_ms.pso.median']),
        ('APSO step vs its random draw', ms(g['apso']), 'draw ' + ms(r['swarm_draw_ms']),
         f"{r['apso_ratio_to_draw']:.1f}x", ''),
        ('APSO floor: draw + fitness + loop', ms(g['apso']),
         f"draw {r['swarm_draw_ms']['median']:.3f} + fitness "
         f"{r['swarm_fitness_ms']['median']:.3f} ms (loop {r['swarm_loop_ms']['median']:.3f})",
         f"{(r['swarm_draw_ms']['median'] + r['swarm_loop_ms']['median']):.3f} ms", ''),
        ('QP step (median / p99)', ms(g['qp']),
         f"DAQP {r['qp_daqp_ms']['median']:.3f} + build {r['qp_build_ms']['median']:.3f} ms",
         '', status['guidance_step_ms.qp.median']),
        ('APSO gap to QP (median / max)',
         f"{r['apso_gap']['median']:.2e} / {r['apso_gap']['max']:.2e}", '', '', ''),
        ('PSO gap to QP (median / max)',
         f"{r['pso_gap']['median']:.2e} / {r['pso_gap']['max']:.2e}", '', '', ''),
        ('improved gap, warm sequence (median / max)',
         f"{r['improved_gap_sequence']['median']:.2e} / "
         f"{r['improved_gap_sequence']['max']:.2e}",
         f"cold (from reset) {r['improved_gap']['median']:.2e}", '',
         status['improved_gap_sequence.median']),
        ('velocity NTSMC+RBF step', us(r['velocity_step_us']),
         'PD ' + us(r['velocity_pd_step_us']), f"{r['velocity_ratio_to_pd']:.1f}x", ''),
        ('plant RK4 step', us(r['plant_step_us']), 'f(x) ' + us(r['plant_derivative_us']),
         f"{r['plant_ratio_to_derivative']:.1f}x", ''),
        ('in-process RTF (no bag)', f"{r['inprocess_realtime_factor']:.1f}",
         f"with bag {r['inprocess_realtime_factor_recording']:.1f}",
         f"{r['recording_cost_ratio']:.2f}x wall", status['inprocess_realtime_factor']),
        ('in-process wall per 100 s (no bag)', f"{r['inprocess_wall_s_per_100s']:.2f} s",
         f"with bag {r['inprocess_recording_wall_s_per_100s']:.2f} s",
         f"{r['recording_cost_ratio']:.2f}x wall",
         status['inprocess_wall_s_per_100s'] + '; bag '
         + status['inprocess_recording_wall_s_per_100s']),
        ('lockstep graph RTF', f"{r['graph_realtime_factor']:.1f}",
         f"in-process with bag {r['inprocess_realtime_factor_recording']:.1f}",
         f"{r['graph_to_inprocess_ratio']:.1f}x wall", status['graph_realtime_factor']),
        ('odom->setpoint latency p50 / p99', f"{lat['p50']:.2f} / {lat['p99']:.2f} ms",
         f"odometry {odo['p50']:.2f} / {odo['p99']:.2f} ms",
         f"{r['latency_ratio_to_odometry']:.1f}x", status['latency_ms.p99']),
        ('recorder zero-loss rate', f"{r['recorder_msgs_per_s']:.0f} msg/s",
         f"BagWriter {r['bag_writer_msgs_per_s']:.0f} msg/s",
         f"{r['recorder_ratio_to_bag_writer']:.2f}x", ''),
    ]
    head = ('figure', 'value', 'baseline (same run)', 'ratio', 'target (issues 7, 16)')
    widths = [max(len(str(row[i])) for row in rows + [head]) for i in range(5)]
    lines = ['  '.join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [head, tuple('-' * w for w in widths)] + rows]
    if r.get('sweep'):
        from auv_bringup.sweep_bench import format_sweep

        lines.append(format_sweep(r['sweep']))
    m = r['machine']
    if not r.get('realtime_graph_ok', True):
        lines.append(f"note: the real-time graph ended early: {r['realtime_graph_note']}")
    lines.append(f"machine: {m['cores']} cores, {m['cpu_model']}, load average "
                 f"{m['load_average_start'][0]:.2f} -> {m['load_average_end'][0]:.2f}; "
                 f"commit {r['git_commit']}" + ('; QUICK run' if r['quick'] else ''))
    return '\n'.join(lines)


def run_benchmarks(cfg: BenchConfig, out: pathlib.Path, domain_id: int,
                   log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every benchmark in turn; returns the results (the content of ``bench.json``)."""
    now = dt.datetime.now(dt.UTC).isoformat(timespec='seconds')
    results: dict[str, Any] = {'quick': cfg.quick, 'machine': machine_info(), 'created_utc': now,
                               'git_commit': git_commit(), 'domain_id': domain_id}
    t0 = time.monotonic()
    for label, fun in (('guidance solvers', lambda: bench_guidance(cfg)),
                       ('velocity controller and plant', lambda: bench_inner(cfg)),
                       ('in-process runner', lambda: bench_inprocess(cfg, out)),
                       ('lockstep graph', lambda: bench_graph(
                           cfg, out, domain_id, results['inprocess_recording_wall_s']))):
        log(f'[bench] {label} ...')
        results.update(fun())
    bench = _BenchNode(domain_id)
    try:
        log('[bench] real-time latency ...')
        results.update(bench_latency(cfg, out, bench, domain_id))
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
