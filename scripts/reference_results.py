#!/usr/bin/env python3
"""Reference results of the numerical laws, to prove that a speed-up changed no numbers.

:func:`compute` runs a fixed set of deterministic computations through the public library
API (the same calls the nodes and tests make):

* plant: RK4 trajectories of :class:`~auv_dynamics.plant.Plant` under a given thrust, with
  current and disturbance wrench, for ``substeps`` 1 and 2, and :meth:`Plant.advance`;
* velocity control: NTSMC + RBF (spec law; improved law with linear zone, error signal and
  projection), linear SMC and PD through :class:`~auv_velocity_ntsmc.loop.VelocityLoop`,
  on a fixed input sequence;
* allocation: the three saturation modes and a failed thruster on fixed wrenches;
* swarm: :class:`~auv_guidance_mpc.pso.ParticleSwarm` (each variant, a quadratic-penalty
  and a generic fitness) and :class:`~auv_guidance_mpc.mpc.MpcGuidance` (paper, improved,
  rollout, PSO, QP) on helix states, each with a fixed seed;
* whole runs: 10 s of case1_wave in process (no bag) for every controller of
  config/controllers.yaml.

``python scripts/reference_results.py`` writes them, with the commit they were made at, to
tests/data/reference_results.npz (:func:`auv_bringup.run.git_commit`: ``<sha>-dirty`` when
tracked files have uncommitted changes, which tests/test_reference_results.py refuses: commit
the code first); tests/test_reference_results.py recomputes them and requires equality to
round-off. Regenerate only for a change that is meant to change
numbers (and say so in the commit).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / 'tests' / 'data' / 'reference_results.npz'
RUN_SECONDS = 10.0


def _vehicle():
    from auv_dynamics.params import load_vehicle_file
    from auv_msgs_py.install_paths import default_config_path

    return load_vehicle_file(default_config_path('auv_dynamics', 'vehicle.yaml'))


def plant_results() -> dict[str, np.ndarray]:
    """RK4 trajectories under a fixed thrust sequence (current and wrench held per step)."""
    from auv_dynamics.plant import Plant
    from auv_dynamics.thrusters import allocation_matrix

    truth, _ = _vehicle()
    B = allocation_matrix(0.8, 0.8)
    k = np.arange(400)
    thrust = np.stack([60 * np.sin(0.013 * k), 30 * np.cos(0.021 * k), -20 * np.sin(0.017 * k),
                       40 * np.sin(0.009 * k + 1.0), 25 * np.cos(0.031 * k)], axis=1)
    current = np.stack([0.2 + 0.05 * np.sin(0.01 * k), 0.1 * np.cos(0.02 * k),
                        0.03 * np.sin(0.05 * k)], axis=1)
    wrench = np.stack([5 * np.sin(0.1 * k), 3 * np.cos(0.07 * k), 2 * np.sin(0.05 * k),
                       0.5 * np.cos(0.03 * k), 0.4 * np.sin(0.11 * k)], axis=1)
    out = {}
    for substeps in (1, 2):
        plant = Plant(truth, dt=0.01, substeps=substeps, eta0=(1.0, -2.0, 3.0, 0.05, 3.0),
                      nu0=(0.5, 0.1, -0.1, 0.02, 0.05), current0=current[0])
        rows = []
        for i in k:
            st = plant.step(B @ thrust[i], current[i], wrench[i])
            rows.append(np.concatenate([[st.t], st.eta, st.nu, st.nu_r]))
        out[f'plant/step_substeps{substeps}'] = np.array(rows)
    plant = Plant(truth, dt=0.01, eta0=(0.0, 0.0, 1.0, 0.0, -3.0))
    rows = []
    for i in range(100):
        st = plant.advance(0.0137 + 0.001 * (i % 7), B @ thrust[i], current[i], wrench[i])
        rows.append(np.concatenate([[st.t], st.eta, st.nu, st.nu_r]))
    out['plant/advance'] = np.array(rows)
    x = np.concatenate([[0.0, 0.0, 0.0, 0.1, 1.0], [0.4, -0.2, 0.1, 0.03, -0.05]])
    out['plant/derivative'] = plant.model.state_derivative(x, B @ thrust[5], current[5])
    return out


def _inputs(n: int) -> tuple[np.ndarray, ...]:
    k = 0.01 * np.arange(n)
    eta = np.stack([np.sin(0.3 * k), np.cos(0.2 * k), 0.5 * k, 0.1 * np.sin(k),
                    0.5 * k], axis=1)
    v_d = np.stack([1.0 + 0.2 * np.sin(0.5 * k), 0.1 * np.cos(0.4 * k), 0.1 * np.sin(0.3 * k),
                    0.02 * np.cos(0.7 * k), 0.05 * np.sin(0.2 * k)], axis=1)
    nu = v_d + np.stack([0.05 * np.sin(3.1 * k), 0.03 * np.cos(2.3 * k),
                         0.02 * np.sin(1.7 * k + 0.3), 0.01 * np.cos(4.1 * k),
                         0.01 * np.sin(2.9 * k)], axis=1)
    v_d_dot = np.gradient(v_d, 0.01, axis=0)
    return eta, nu, v_d, v_d_dot


def velocity_results() -> dict[str, np.ndarray]:
    """NTSMC + RBF (two laws), SMC and PD on a fixed input sequence."""
    from auv_dynamics.model import VehicleModel
    from auv_velocity_ntsmc.limits import TauLimits
    from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
    from auv_velocity_ntsmc.rbf import RbfConfig

    truth, _ = _vehicle()
    nominal = VehicleModel(truth)
    n = 600
    eta, nu, v_d, v_d_dot = _inputs(n)
    cases = {
        'spec': (NtsmcConfig(), RbfConfig()),
        'improved': (NtsmcConfig(linear_zone=0.5),
                     RbfConfig(signal='error', law='both', gamma_w=(50.0,) * 5)),
        'tight': (NtsmcConfig(limits=TauLimits.paper_literal()), RbfConfig(law='projection',
                                                                            w_max=0.05)),
        'no_rbf': (NtsmcConfig(), None),
    }
    out = {}
    for name, (cfg, rbf) in cases.items():
        ctl = NtsmcController(cfg, nominal, rbf)
        rows, applied = [], None
        for i in range(n):
            r = ctl.step(0.01, eta[i], nu[i], v_d[i], v_d_dot[i], tau_applied=applied)
            applied = np.clip(r.tau, -100.0, 100.0) if name == 'tight' else None
            rows.append(np.concatenate([r.tau, r.tau_unsaturated, r.e, r.s, r.eps,
                                        r.disturbance_estimate, [r.rbf_weight_norm],
                                        r.saturated]))
        out[f'velocity/ntsmc_{name}'] = np.array(rows)
        if ctl.rbf is not None:
            out[f'velocity/ntsmc_{name}_weights'] = ctl.rbf.weights
    out.update(_core_results(eta, nu, v_d))
    return out


def _core_results(eta, nu, v_d) -> dict[str, np.ndarray]:
    from auv_bringup.inprocess import with_defaults
    from auv_bringup.scenario import load_controller, load_scenario, node_parameters
    from auv_msgs_py.install_paths import default_config_path
    from auv_velocity_ntsmc.loop import VelocityLoop
    from auv_velocity_ntsmc.node_config import PARAMS, settings_from_params

    out = {}
    for controller in ('mpc_apso_ntsmc', 'mpc_pso_smc', 'pd_pd', 'mpc_apso_ntsmc_improved'):
        params = node_parameters(load_scenario('case1_wave'), load_controller(controller))
        loop = VelocityLoop(settings_from_params(
            with_defaults(PARAMS, params['velocity_controller']),
            default_config_path('auv_dynamics', 'vehicle.yaml')))
        rows = []
        for i in range(len(eta)):
            tau, _ = loop.update(i * 10_000_000, eta[i], nu[i], v_d[i])
            rows.append(np.asarray(tau, dtype=float))
        out[f'velocity/core_{controller}'] = np.array(rows)
    return out


def allocation_results() -> dict[str, np.ndarray]:
    """Every saturation mode, with and without a failed thruster, on fixed wrenches."""
    from auv_thrust_alloc.allocation import ThrustAllocator, ThrusterConfig

    rng = np.random.default_rng(7)
    wrenches = rng.normal(0.0, 1.0, (200, 5)) * [150, 150, 150, 60, 60]
    out = {}
    for mode in ('clip', 'scale', 'priority'):
        for failed in (False, True):
            enabled = (True, True, False, True, True) if failed else (True,) * 5
            alloc = ThrustAllocator(ThrusterConfig(mode=mode, enabled=enabled,
                                                   t_min=(-90, -80, -90, -70, -90)))
            rows = []
            for tau in wrenches:
                r = alloc.allocate(tau)
                rows.append(np.concatenate([r.thrust, r.tau_achieved, r.shortfall,
                                            r.saturated, [r.scale, r.degraded]]))
            out[f'allocation/{mode}{"_failed" if failed else ""}'] = np.array(rows)
    return out


def swarm_results() -> dict[str, np.ndarray]:
    """Seeded swarm solves: bare ParticleSwarm and every MPC profile."""
    from auv_bringup.bench_micro import helix_instances
    from auv_guidance_mpc.mpc import MpcGuidance, profile_config
    from auv_guidance_mpc.penalty_fitness import QuadraticPenaltyFitness
    from auv_guidance_mpc.pso import ParticleSwarm, PsoConfig
    from auv_guidance_mpc.trajectories import Case1Helix

    out = {}
    rng = np.random.default_rng(3)
    dim = 8
    a = rng.normal(size=(dim, dim))
    H = a @ a.T + dim * np.eye(dim)
    f = rng.normal(size=dim)
    A = rng.normal(size=(3, dim))
    quad = QuadraticPenaltyFitness(H, f, 1.5, A, -0.2 * np.ones(3), 0.3 * np.ones(3), 1e3)

    def rosen(X):
        return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1 - X[:, :-1]) ** 2, axis=1)

    lb, ub = -2.0 * np.ones(dim), 2.0 * np.ones(dim)
    configs = {
        'apso': PsoConfig(n_particles=40, n_iter=30),
        'apso_clamp': PsoConfig(n_particles=40, n_iter=30, v_clamp_frac=0.5),
        'constriction': PsoConfig(variant='constriction', n_particles=30, n_iter=40),
        'constant': PsoConfig(variant='constant', n_particles=30, n_iter=40, c1=1.2, c2=1.7),
        'early': PsoConfig(n_particles=20, n_iter=200, early_stop=True, early_stop_window=5,
                           early_stop_tol=1e-6),
    }
    for name, cfg in configs.items():
        for fname, fit in (('quad', quad), ('rosen', rosen)):
            swarm = ParticleSwarm(cfg, np.random.default_rng(11))
            rows = []
            for rep in range(3):
                x0 = None if rep == 0 else np.full(dim, 0.1 * rep)
                r = swarm.minimize(fit, lb, ub, x0=x0)
                rows.append(np.concatenate([r.x, [r.cost, r.iterations, r.n_evaluations]]))
            out[f'swarm/{name}_{fname}'] = np.array(rows)
    out['swarm/quad_values'] = quad(rng.uniform(-2, 2, (50, dim)))

    ref = Case1Helix()
    profiles = {'paper': {}, 'improved': {}, 'rollout': {'prediction': 'rollout'},
                'pso': {}, 'qp': {}, 'paper_gap': {'compute_gap': True}}
    states = helix_instances(12, seed=5)              # the bench's MPC states
    for name, extra in profiles.items():
        profile = 'paper' if name == 'paper_gap' else name
        profile = 'improved' if name == 'rollout' else profile
        mpc_cfg, pso_cfg = profile_config(profile, **extra)
        g = MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(1))
        rows = []
        for t, eta, nu in states:
            r = g.step(t, eta, nu, ref)
            rows.append(np.concatenate([r.v_cmd, r.dv_sequence.ravel(), r.eta_pred.ravel(),
                                        [r.cost, r.iterations, r.n_evaluations,
                                         r.constraint_violation, r.success, r.qp_cost,
                                         r.gap]]))
        out[f'swarm/mpc_{name}'] = np.array(rows)
    return out


def run_results() -> dict[str, np.ndarray]:
    """10 s of case1_wave in process for every controller (no bag)."""
    from auv_bringup.inprocess import run_inprocess
    from auv_bringup.scenario import (
        list_controllers,
        load_controller,
        load_scenario,
        node_parameters,
    )

    out = {}
    scenario = dataclasses.replace(load_scenario('case1_wave'), duration=RUN_SECONDS)
    for controller in list_controllers():
        params = node_parameters(scenario, load_controller(controller), 'lockstep')
        run = run_inprocess(params, None)
        out[f'run/{controller}'] = np.concatenate([run.t[:, None], run.eta, run.nu], axis=1)
    return out


def compute(groups: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """All reference results (or those of the named groups), as float arrays by name."""
    makers = {'plant': plant_results, 'velocity': velocity_results,
              'allocation': allocation_results, 'swarm': swarm_results, 'run': run_results}
    out: dict[str, np.ndarray] = {}
    for name, make in makers.items():
        if groups is None or name in groups:
            out.update({k: np.asarray(v, dtype=float) for k, v in make().items()})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    from auv_bringup.run import git_commit

    results = compute()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    commit = git_commit()       # before the file is written (it is tracked)
    np.savez_compressed(args.out, __commit__=np.array(commit), **results)
    print(f'{len(results)} arrays written to {args.out} (commit {commit[:10]})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
