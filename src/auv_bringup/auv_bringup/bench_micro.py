"""Micro-benchmarks of the libraries for ``make bench`` (:mod:`auv_bringup.bench`).

The guidance solvers (APSO / PSO / QP step times on the same helix instances, their
optimality gaps, the swarm's floors: random draw, fitness, loop), the velocity controller
(NTSMC + RBF against PD), the plant (RK4 step against one derivative) and the control path's
work on a sample without its messages (:func:`bench_path_work`). Also the sizes of a
benchmark run (:class:`BenchConfig`), the scenario every benchmark uses and the statistics
each figure is reported as (:func:`stats`), shared with :mod:`auv_bringup.bench_runs`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, TYPE_CHECKING

import numpy as np

from auv_bringup.scenario import load_controller, load_scenario, node_parameters

if TYPE_CHECKING:
    from auv_velocity_ntsmc.loop import VelocityLoop

__all__ = ['BenchConfig', 'SCENARIO', 'CONTROLLER', 'stats', 'ratio', 'helix_instances',
           'helix_sequence', 'bench_guidance', 'timed_steps', 'guidance_floors',
           'improved_gap_ladder', 'ITER_FACTORS', 'bench_inner', 'bench_path_work',
           'PATH_STAGES']

#: The stages of :func:`bench_path_work`: each node's work between taking its input on the
#: odometry -> setpoints path and publishing its answer on it.
PATH_STAGES = ('plant', 'guidance', 'velocity_controller', 'allocator')

SCENARIO, CONTROLLER = 'case1_wave', 'mpc_apso_ntsmc'

#: Multiples of the ``improved`` profile's swarm iterations in :func:`improved_gap_ladder`.
ITER_FACTORS = (1, 2, 4, 8, 16)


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


def ratio(data: dict[str, Any], key: str, base: str) -> float:
    return data[key]['median'] / data[base]['median']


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
    """Step times of APSO / PSO / QP interleaved on the same instances, then their gaps.

    The step times are taken in two passes, before and after the gaps, and each solver's
    figure is the pass with the lower median (``guidance_step_passes_ms``: both medians), as
    this VM's speed drifts over seconds; the ratios and floors use the figures kept.

    A swarm step is timed as the guidance node sees it: the solves are ``Ts`` apart and the
    swarm draws the next solve's uniforms in between (``ParticleSwarm`` ``draw_ahead``), so
    each timed step starts once the draws are done (:func:`timed_steps`: every solver's, as
    a node has one swarm); the draw itself is ``swarm_draw_ms``.
    Last, the ``improved`` profile's gap against its swarm budget
    (:func:`improved_gap_ladder`; its first rung measures the configured profile again, over
    the first ``min(guidance_instances, 60)`` samples of the sequence of
    ``improved_gap_sequence``), and ``improved_solve_share``, the fraction ``dt / Ts`` of the
    navigation samples (the scenario's plant step ``dt``) that carry a solve of that profile.
    """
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
    clock = time.perf_counter
    first = timed_steps(timed, instances, ref, clock)
    out: dict[str, Any] = {}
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
    out['improved_gap_ladder'] = improved_gap_ladder(cfg, ref)
    out['improved_solve_share'] = load_scenario(SCENARIO).dt / g.config.Ts
    # the step times again, after the gaps: each solver's figure is its faster pass (the
    # machine's speed drifts over seconds); the ratios and floors use the figures kept
    second = timed_steps(timed, instances, ref, clock)
    passes = [{n: stats(v, 1e3) for n, v in times.items()} for times in (first, second)]
    out['guidance_step_passes_ms'] = {n: [p[n]['median'] for p in passes] for n in solvers}
    out['guidance_step_ms'] = {n: min((p[n] for p in passes), key=lambda st: st['median'])
                               for n in solvers}
    out['apso_ratio_to_qp'] = ratio(out['guidance_step_ms'], 'apso', 'qp')
    out['pso_ratio_to_qp'] = ratio(out['guidance_step_ms'], 'pso', 'qp')
    pso_cfg = timed['apso'].pso_config
    assert pso_cfg is not None                          # a swarm profile has one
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
    return out


def timed_steps(solvers: dict[str, Any], instances: list, ref: Any,
                clock: Any = time.perf_counter) -> dict[str, list[float]]:
    """Wall time [s] of each solver's ``step`` on each instance, the solvers interleaved on
    the same instance (``solvers``: name -> :class:`~auv_guidance_mpc.mpc.MpcGuidance`).

    Each step starts from ``reset`` once the random draws of *every* solver are done: a
    guidance node has one swarm, whose draw for the next solve runs between its solves
    (``draw_next`` once the step's answer is out, as the node calls it), so no draw runs
    beside a solve there. Waiting only for the timed solver's own draw left the previous
    solver's draw (0.8 ms filling a 1.6 MB slab, on the other core) running beside the
    step, which no node does: ad hoc on a 2-core Intel Xeon VM (session 18, a test run
    beside), the PSO step took 1.40 ms that way and 0.76 ms with every draw awaited, the
    QP 0.93 and 0.29 ms, the APSO (timed first, after the QP's short step) 0.72 and 0.72.
    """
    times: dict[str, list[float]] = {name: [] for name in solvers}
    for t, eta, nu in instances:
        for name, g in solvers.items():
            g.reset()
            for other in solvers.values():  # no swarm's draw beside the timed step
                other.wait_for_draw()
            t0 = clock()
            g.step(t, eta, nu, ref)
            times[name].append(clock() - t0)
            g.draw_next()       # started once the step's answer is out, as the node does
    return times


def gap_stats(gaps: list[float]) -> dict[str, float]:
    """Median, max and count of the finite gaps (NaN only where DAQP failed; none seen)."""
    arr = np.asarray(gaps)[np.isfinite(gaps)]
    return {'median': float(np.median(arr)), 'max': float(arr.max()), 'n': int(arr.size)}


def improved_gap_ladder(cfg: BenchConfig, ref: Any) -> list[dict[str, Any]]:
    """The ``improved`` profile's gap to the exact QP against its swarm budget.

    For each ``k`` of :data:`ITER_FACTORS`, the profile (``compute_gap``, the seed of the
    other gap figures) with ``k`` times its swarm's ``n_iter`` (nothing else in the swarm
    depends on it: the APSO inertia adapts to the fitness values, not to the iteration, and
    the early stop is off), warm-started over the first ``min(guidance_instances, 60)``
    samples of :func:`helix_sequence` (60 keep the ladder's 31 x the configured budget
    within a few seconds). ``step_ms`` is the median wall time of a ``step`` once the
    uniforms drawn ahead are ready, as ``guidance_step_ms`` times it, but with the gap's
    exact QP solve inside (a solve of the profile run without ``compute_gap`` is shorter).

    Returns
    -------
    list of dict
        Per rung: ``iter_factor``, ``n_iter``, ``n_particles``, the gap's ``median``,
        ``max`` and ``n`` (finite gaps), ``step_ms``.
    """
    from auv_guidance_mpc.mpc import MpcGuidance, profile_config

    mpc_cfg, pso_cfg = profile_config('improved', compute_gap=True)
    samples = helix_sequence(min(cfg.guidance_instances, 60), mpc_cfg.Ts)
    clock, rungs = time.perf_counter, []
    for k in ITER_FACTORS:
        swarm = dataclasses.replace(pso_cfg, n_iter=k * pso_cfg.n_iter)
        g = MpcGuidance(mpc_cfg, swarm, np.random.default_rng(1))
        gaps, times = [], []
        for t, eta, nu in samples:
            g.wait_for_draw()       # drawn between solves, as in the timed loop
            t0 = clock()
            res = g.step(t, eta, nu, ref)
            times.append(clock() - t0)
            g.draw_next()
            gaps.append(res.gap)
        g.wait_for_draw()           # no rung's draw runs on into the next figure
        rungs.append({'iter_factor': k, 'n_iter': swarm.n_iter,
                      'n_particles': swarm.n_particles, **gap_stats(gaps),
                      'step_ms': 1e3 * float(np.median(times))})
    return rungs


def guidance_floors(apso: Any, qp_median: float, instances: list,
                    ref: Any) -> dict[str, Any]:
    """What the APSO and QP steps cannot go below with their numbers kept (same instances).

    ``swarm_fitness_ms``: the ``n_iter + 1`` swarm fitness evaluations of one paper solve
    (the BLAS product ``W [X; 1]``, relu, squares, sum: :func:`quadratic_cost_kernel`, the
    arithmetic the loop must do to give the same bits), called from Python;
    ``swarm_loop_ms``: the compiled loop of one solve (moves, fitness, bests; the draw not
    included). ``qp_daqp_ms``: the DAQP call alone on each instance's QP; ``qp_build_ms`` =
    the median QP step ``qp_median`` [ms] minus that call's median (reference preview,
    Jacobian, Hessian, rows, result), of which ``qp_preview_ms`` (the reference preview,
    one trajectory evaluation), ``qp_cost_ms`` (Jacobian, Hessian and gradient) and
    ``qp_rows_ms`` (the constraint rows and bounds), each timed alone on the same instances.
    """
    from auv_dynamics.kinematics import jacobian
    from auv_guidance_mpc.penalty_fitness import quadratic_cost_kernel, QuadraticPenaltyFitness
    from auv_guidance_mpc.pso import swarm_loop_kernel
    from auv_guidance_mpc.qp import solve_qp

    cfg, pso = apso.config, apso.pso_config
    clock, rng = time.perf_counter, np.random.default_rng(4)
    fit_t, loop_t, daqp_t, preview_t, cost_t, rows_t = [], [], [], [], [], []
    for t, eta, nu in instances:
        t0 = clock()
        preview = apso._preview(ref, float(t), float(eta[4]))[0]
        t1 = clock()
        quad = apso.model.quadratic_cost(jacobian(eta), eta, nu, preview, apso._gx, apso._gdv)
        t2 = clock()
        cons = apso.model.constraints(eta, nu, cfg.dv_max, cfg.v_max, cfg.theta_max)
        t3 = clock()
        preview_t.append(t1 - t0)
        cost_t.append(t2 - t1)
        rows_t.append(t3 - t2)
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
           'qp_daqp_ms': stats(daqp_t, 1e3), 'qp_preview_ms': stats(preview_t, 1e3),
           'qp_cost_ms': stats(cost_t, 1e3), 'qp_rows_ms': stats(rows_t, 1e3)}
    out['qp_build_ms'] = {'median': qp_median - out['qp_daqp_ms']['median']}
    return out


def _velocity_loop(controller: str) -> VelocityLoop:
    from auv_bringup.inprocess import with_defaults
    from auv_msgs_py.install_paths import default_config_path
    from auv_velocity_ntsmc.loop import VelocityLoop
    from auv_velocity_ntsmc.node_config import PARAMS, settings_from_params

    params = node_parameters(load_scenario(SCENARIO), load_controller(controller))
    return VelocityLoop(settings_from_params(with_defaults(PARAMS, params['velocity_controller']),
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
    ntsmc, pd = _velocity_loop(CONTROLLER), _velocity_loop('pd_pd')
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
    out: dict[str, Any] = {
        'velocity_step_us': stats(t_nt, 1e6), 'velocity_pd_step_us': stats(t_pd, 1e6),
        'plant_step_us': stats(t_step, 1e6), 'plant_derivative_us': stats(t_der, 1e6)}
    out['velocity_ratio_to_pd'] = ratio(out, 'velocity_step_us', 'velocity_pd_step_us')
    out['plant_ratio_to_derivative'] = ratio(out, 'plant_step_us', 'plant_derivative_us')
    return out


def bench_path_work(cfg: BenchConfig) -> dict[str, Any]:
    """The control path's own work on a sample, without its messages, in this process.

    What each node of the path does between taking its input and publishing its answer,
    as the real-time nodes do it (docs/DESIGN.md, Speed): the plant's step and its odometry
    message; the guidance's reading of that message (``navigation_from_msg``), its loop
    update and its command message; the velocity controller's reading of the command, its
    law, the body-frame rotation and its wrench message (its reading of the odometry is left
    out: it runs while the guidance works); the allocator's reading of the wrench, the
    allocation and its setpoints message. The four run in a closed loop (the plant driven by
    the allocation, no disturbance), back to back (``hot``) and then once a navigation
    period, sleeping ``dt`` between samples as the real-time nodes do (``cold``). Samples the
    MPC solves on are left out (their latency has its own figure). No rclpy call is made, so
    the messages' (de)serialization and transport, which ``path_ms`` measures, are not in it.

    Returns ``path_work_ms``: per mode the sum over the stages (``median``, ``p99``,
    ``min``) [ms] and each stage's median (``stages``), with ``samples`` and ``period_s``.
    """
    from auv_bringup.inprocess import with_defaults
    from auv_dynamics.params import load_vehicle_file
    from auv_dynamics.plant import Plant
    from auv_dynamics.plant_config import PARAMS as PLANT_PARAMS
    from auv_dynamics.thrusters import thruster_geometry, ThrusterModel
    from auv_guidance_mpc.loop import GuidanceLoop
    from auv_guidance_mpc.node_config import PARAMS as GUIDANCE_PARAMS
    from auv_guidance_mpc.node_config import settings_from_params as guidance_settings
    from auv_msgs_py import conversions as cv
    from auv_msgs_py.geometry import body_wrench
    from auv_msgs_py.install_paths import default_config_path
    from auv_thrust_alloc.node_config import allocator_from_params
    from auv_thrust_alloc.node_config import PARAMS as ALLOC_PARAMS

    scenario = load_scenario(SCENARIO)
    params = node_parameters(scenario, load_controller(CONTROLLER))
    plant_cfg = with_defaults(PLANT_PARAMS, params['plant'])
    truth, thrusters = load_vehicle_file(default_config_path('auv_dynamics', 'vehicle.yaml'))
    n = 100 if cfg.quick else 600
    clock, period = time.perf_counter, scenario.dt
    out: dict[str, Any] = {'samples': n, 'period_s': period}
    for mode in ('hot', 'cold'):
        plant = Plant(truth, dt=plant_cfg['dt'], substeps=plant_cfg['substeps'],
                      eta0=plant_cfg['initial_pose'], nu0=plant_cfg['initial_velocity'])
        model = ThrusterModel(thruster_geometry(thrusters))
        guidance = GuidanceLoop(guidance_settings(with_defaults(GUIDANCE_PARAMS,
                                                                params['guidance'])))
        velocity = _velocity_loop(CONTROLLER)
        allocator = allocator_from_params(with_defaults(ALLOC_PARAMS, params.get('allocator', {})),
                                          thrusters)
        still = np.zeros(3), np.zeros(5)
        thrust = np.zeros(5)
        times: dict[str, list[float]] = {stage: [] for stage in PATH_STAGES}
        for k in range(n + 20):                     # the first 20: warm-up
            if mode == 'cold':
                time.sleep(period)
            ns = k * int(round(period * 1e9))
            t0 = clock()
            state = plant.step(model.apply(thrust)[1], *still)
            odom = cv.odometry_to_msg(ns, state.eta, state.nu)
            t1 = clock()
            nav = cv.navigation_from_msg(odom)
            step = guidance.update(ns, nav.eta, nav.nu)
            cmd = cv.twist_to_msg(ns, step.v_cmd)
            t2 = clock()
            _, v_cmd = cv.twist_from_msg(cmd)
            tau, _ = velocity.update(ns, nav.eta, nav.nu, v_cmd)
            wrench = cv.wrench_to_msg(ns, body_wrench(nav.roll, tau))
            t3 = clock()
            _, tau_body = cv.wrench_from_msg(wrench)
            thrust = allocator.allocate(tau_body).thrust
            cv.thrust_to_msg(ns, thrust)
            t4 = clock()
            guidance.draw_next()                    # after its answer, as the node
            if k >= 20 and step.status['solved'] != 1.0:
                for stage, dt in zip(PATH_STAGES, (t1 - t0, t2 - t1, t3 - t2, t4 - t3),
                                     strict=True):
                    times[stage].append(dt)
        total = 1e3 * np.sum([times[stage] for stage in PATH_STAGES], axis=0)
        out[mode] = {'median': float(np.median(total)), 'p99': float(np.percentile(total, 99)),
                     'min': float(total.min()),
                     'stages': {stage: 1e3 * float(np.median(times[stage]))
                                for stage in PATH_STAGES}}
    return {'path_work_ms': out}
