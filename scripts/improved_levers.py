#!/usr/bin/env python3
"""Measure the levers of the improved combination (docs/DESIGN.md, issue 14).

Usage: python scripts/improved_levers.py [--scenario case2_none ...] [--seed 0] [--jobs 2]
       [--only NAME ...]

The envelope levers (heading barrier, pitch relief) were measured on the robustness
scenarios: ``--scenario robust_current_head robust_current_varying robust_far_reversed
robust_far_diagonal --only`` with the variants whose names start with ``envelope:``; the
water-current levers (current observer, pitch box, barrier lead) with those whose names
start with ``current:``, on the robustness and the paper scenarios, seeds 0-2.

Each variant is ``mpc_apso_ntsmc_improved`` (or the exact-QP combination) of
config/controllers.yaml with some guidance settings replaced: node parameters (``Ts``,
``gamma_x``, ``pitch_max``, ``feedforward``, the velocity loop's ``prefilter_tf``) go
through the controller entry, MpcConfig fields without a node parameter (``dv_max``) are put
into the guidance settings of the in-process run. One in-process run per variant (no bag);
prints the MAE over t >= 20 s (against the reference trajectory, angles wrapped) and the
largest |theta| of the run.
"""

import argparse
import dataclasses
import json
from multiprocessing import Pool
import time

import numpy as np

PAPER = {'Ts': 1.0, 'gamma_x': [0.05] * 5, 'pitch_max': 0.0, 'munk_max': 0.0}
FINAL = {}                                  # the combination as configured
DV2 = (0.3, 0.2, 0.2, 0.1, 0.1)             # twice the paper's increment bound
NO_LEAD = {'pitch_lead': 0.0}               # the envelope before session 10
NO_OBSERVER = {'current_observer': 0.0, 'limits': 'default'}   # its velocity loop
#: name -> (controller, guidance-node overrides, MpcConfig overrides, velocity overrides)
VARIANTS = {
    'improved at Ts 1 s (before issue 14)': ('mpc_apso_ntsmc_improved', PAPER, {}, {}),
    'Ts 1 s, dv_max x2': ('mpc_apso_ntsmc_improved', PAPER, {'dv_max': DV2}, {}),
    'Ts 1 s, no prefilter': ('mpc_apso_ntsmc_improved', PAPER, {}, {'prefilter_tf': 0.0}),
    'Ts 0.5 s': ('mpc_apso_ntsmc_improved', {**PAPER, 'Ts': 0.5}, {}, {}),
    'Ts 0.5 s, dv_max x2': ('mpc_apso_ntsmc_improved', {**PAPER, 'Ts': 0.5}, {'dv_max': DV2},
                            {}),
    'Ts 0.5 s, no prefilter': ('mpc_apso_ntsmc_improved', {**PAPER, 'Ts': 0.5}, {},
                               {'prefilter_tf': 0.0}),
    'Ts 0.25 s': ('mpc_apso_ntsmc_improved', {**PAPER, 'Ts': 0.25}, {}, {}),
    'exact QP, Ts 0.5 s': ('mpc_qp_ntsmc', {'Ts': 0.5}, {}, {}),
    'exact QP, Ts 0.5 s, gamma_x 0.5': ('mpc_qp_ntsmc', {'Ts': 0.5, 'gamma_x': [0.5] * 5}, {},
                                        {}),
    'exact QP, Ts 1 s, gamma_x 0.5': ('mpc_qp_ntsmc', {'gamma_x': [0.5] * 5}, {}, {}),
    'Ts 1 s, gamma_x 0.2, envelope': ('mpc_apso_ntsmc_improved', {'Ts': 1.0}, {}, {}),
    'Ts 0.5 s, gamma_x 0.2, no envelope': ('mpc_apso_ntsmc_improved',
                                           {'pitch_max': 0.0, 'munk_max': 0.0}, {}, {}),
    'final + feed-forward': ('mpc_apso_ntsmc_improved', {'feedforward': True}, {}, {}),
    'final (config/controllers.yaml)': ('mpc_apso_ntsmc_improved', FINAL, {}, {}),
    'envelope: no heading barrier, no relief': ('mpc_apso_ntsmc_improved',
                                                {'heading_max': 0.0, 'munk_relief': 0.0}, {},
                                                {}),
    'envelope: heading barrier 45 deg only': ('mpc_apso_ntsmc_improved', {'munk_relief': 0.0},
                                              {}, {}),
    'envelope: relief 0.25 only': ('mpc_apso_ntsmc_improved', {'heading_max': 0.0}, {}, {}),
    'envelope: relief 0.5': ('mpc_apso_ntsmc_improved', {'munk_relief': 0.5}, {}, {}),
    'envelope: relief 0.1': ('mpc_apso_ntsmc_improved', {'munk_relief': 0.1}, {}, {}),
    'envelope: heading barrier 30 deg': ('mpc_apso_ntsmc_improved', {'heading_max': 0.5236},
                                         {}, {}),
    'envelope: heading barrier 60 deg': ('mpc_apso_ntsmc_improved', {'heading_max': 1.0472},
                                         {}, {}),
    'envelope: final': ('mpc_apso_ntsmc_improved', FINAL, {}, {}),
    # issue 14, session 10: the water current (robustness scenarios, seeds 0-2)
    'current: before (no observer, box 100 N m, no lead)': (
        'mpc_apso_ntsmc_improved', NO_LEAD, {}, NO_OBSERVER),
    'current: pitch box 180 N m only': (
        'mpc_apso_ntsmc_improved', NO_LEAD, {}, {**NO_OBSERVER, 'limits': 'wide_pitch'}),
    'current: observer 3 s only': (
        'mpc_apso_ntsmc_improved', NO_LEAD, {}, {'limits': 'default'}),
    'current: observer 3 s + box 180 N m': ('mpc_apso_ntsmc_improved', NO_LEAD, {}, {}),
    'current: observer 1 s + box + lead': (
        'mpc_apso_ntsmc_improved', FINAL, {}, {'current_observer': 1.0}),
    'current: observer 5 s + box + lead': (
        'mpc_apso_ntsmc_improved', FINAL, {}, {'current_observer': 5.0}),
    'current: observer + box + lead 0.3 s': (
        'mpc_apso_ntsmc_improved', {'pitch_lead': 0.3}, {}, {}),
    'current: final (observer 3 s + box 180 N m + lead 0.6 s)': (
        'mpc_apso_ntsmc_improved', FINAL, {}, {}),
    'current: final + pitch weight 1': (
        'mpc_apso_ntsmc_improved', {'gamma_x': [0.2, 0.2, 0.2, 1.0, 0.2]}, {}, {}),
}


def run_variant(job):
    name, scenario_name, seed = job
    import auv_bringup.inprocess as ip
    from auv_bringup.scenario import Controller, load_controller, load_scenario, node_parameters
    from auv_guidance_mpc.trajectories import make_trajectory

    ctrl_name, g_over, mpc_over, v_over = VARIANTS[name]
    scenario = dataclasses.replace(load_scenario(scenario_name), seed=seed)
    base = load_controller(ctrl_name)
    ctrl = Controller(base.name, {**base.guidance, **g_over}, {**base.velocity, **v_over})
    params = node_parameters(scenario, ctrl)
    if mpc_over:
        original = ip.guidance_settings

        def patched(cfg):
            st = original(cfg)
            return dataclasses.replace(st, overrides={**dict(st.overrides), **mpc_over})
        ip.guidance_settings = patched
    wall0 = time.monotonic()
    run = ip.run_inprocess(params, None)
    ref = np.asarray(make_trajectory(dict(scenario.trajectory)).eta(run.t), dtype=float)
    err = run.eta - ref
    err[:, 3:] = (err[:, 3:] + np.pi) % (2.0 * np.pi) - np.pi
    window = run.t >= 20.0 - 1e-9
    mae = np.mean(np.abs(err[window]), axis=0) if np.any(window) else np.full(5, np.nan)
    return {'variant': name, 'scenario': scenario_name, 'seed': seed,
            'mae': [round(float(v), 4) for v in mae],
            'max_abs_theta': round(float(np.max(np.abs(run.eta[:, 3]))), 3),
            'lost': run.lost, 'wall_s': round(time.monotonic() - wall0, 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', nargs='+', default=['case2_none'])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--only', nargs='*', default=None, choices=list(VARIANTS))
    args = parser.parse_args()
    names = args.only or list(VARIANTS)
    with Pool(args.jobs, maxtasksperchild=1) as pool:     # fresh process: no patch leaks
        jobs = [(n, sc, args.seed) for sc in args.scenario for n in names]
        for res in pool.imap(run_variant, jobs):
            print(json.dumps(res), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
