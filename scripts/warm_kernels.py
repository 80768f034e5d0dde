#!/usr/bin/env python3
"""Compile the libraries' numba kernels into the cache (``NUMBA_CACHE_DIR``), once.

Called by scripts/setup.sh after each workspace build: every kernel is compiled for the
argument types the libraries pass it (float64 C-contiguous arrays, float, int, bool) by
calling the public API once, so that nodes, tests and Dask or multiprocessing workers load
machine code from the cache instead of compiling (a few seconds per process otherwise).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def warm() -> None:
    from auv_dynamics.kinematics import jacobian, rotation
    from auv_dynamics.params import VehicleParams
    from auv_dynamics.plant import Plant

    rotation(0.1, 0.2)
    jacobian(np.zeros(5))
    for coriolis in ('full', 'no_munk'):
        plant = Plant(VehicleParams(coriolis=coriolis), substeps=1)
        plant.step(np.ones(5), (0.1, 0.0, 0.0), np.zeros(5))
        plant.advance(0.015, np.ones(5))
        model = plant.model
        model.coriolis_force(np.ones(5))
        model.n(np.zeros(5), np.ones(5))
        model.g(np.zeros(5))
        model.state_derivative(np.zeros(10), np.ones(5), np.zeros(3))
    warm_velocity(VehicleParams())
    warm_allocation()
    warm_swarm()
    warm_guidance()


def warm_guidance() -> None:
    from auv_guidance_mpc.prediction import IncrementalModel

    model = IncrementalModel(1.0, 3, 2)
    model.quadratic_cost(np.eye(5), np.zeros(5), np.ones(5), np.zeros((3, 5)), np.ones(5),
                         np.ones(5))
    model.constraints(np.zeros(5), np.zeros(5), np.ones(5), np.ones(5), 1.0)
    # a whole exact step: the preview's yaw kernel and the violation kernel
    from auv_guidance_mpc.mpc import MpcGuidance, profile_config
    from auv_guidance_mpc.trajectories import Case1Helix

    MpcGuidance(profile_config('qp')[0]).step(0.0, np.zeros(5), np.zeros(5), Case1Helix())


def warm_swarm() -> None:
    from auv_guidance_mpc.penalty_fitness import QuadraticPenaltyFitness
    from auv_guidance_mpc.pso import ParticleSwarm, PsoConfig

    quad = QuadraticPenaltyFitness(np.eye(3), np.ones(3), 0.0, np.ones((1, 3)), [-1.0], [1.0])
    quad_free = QuadraticPenaltyFitness(np.eye(3), np.ones(3))
    for cfg in (PsoConfig(n_particles=4, n_iter=2),
                PsoConfig(n_particles=4, n_iter=12, v_clamp_frac=0.5, early_stop=True)):
        swarm = ParticleSwarm(cfg, np.random.default_rng(0))
        for fitness in (quad, quad_free, lambda X: np.sum(X * X, axis=1)):
            swarm.minimize(fitness, -np.ones(3), np.ones(3), x0=np.zeros(3))


def warm_allocation() -> None:
    from auv_thrust_alloc.allocation import MODES, ThrustAllocator, ThrusterConfig

    for mode in MODES:
        ThrustAllocator(ThrusterConfig(mode=mode)).allocate(np.full(5, 500.0))


def warm_velocity(params) -> None:
    from auv_dynamics.model import VehicleModel
    from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
    from auv_velocity_ntsmc.rbf import RbfConfig
    from auv_velocity_ntsmc.sig import sig
    from auv_velocity_ntsmc.windup import windup_freeze, windup_integral

    sig(np.ones(5), 0.5)
    windup_freeze(np.ones(5), -np.ones(5))
    for applied in (None, np.ones(5)):
        windup_integral(np.zeros(5), np.ones(5), 0.01, np.ones(5), np.ones(5), applied)
    nominal = VehicleModel(params)
    for cfg, rbf in ((NtsmcConfig(), RbfConfig()), (NtsmcConfig(), None),
                     (NtsmcConfig(linear_zone=0.5), RbfConfig(signal='error', law='both'))):
        ctl = NtsmcController(cfg, nominal, rbf)
        e = np.full(5, 0.01)
        ctl.sliding_variable(e, e)
        ctl.rho(e)
        ctl._terminal(e, ctl.zone_edge(0.01))
        for applied in (None, np.zeros(5), np.zeros(5)):
            ctl.step(0.01, np.zeros(5), e, np.zeros(5), np.zeros(5), applied)
        if ctl.rbf is not None:
            ctl.rbf.step(0.01, np.ones(rbf.n), np.ones(5), np.zeros(5, dtype=bool))


def main() -> int:
    t0 = time.perf_counter()
    warm()
    where = os.environ.get('NUMBA_CACHE_DIR', '(numba default)')
    print(f'[setup] numba kernels compiled into {where} in {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
