"""Exact QP (DAQP), APSO / standard PSO and the MPC step (MODEL_SPEC 5.4-5.9, 6, 12.4)."""

import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.linalg import cholesky, solve_triangular
from scipy.optimize import Bounds, LinearConstraint, lsq_linear, minimize

from auv_dynamics.kinematics import jacobian, jacobian_inverse, ssa
from auv_guidance_mpc.mpc import MpcConfig, MpcGuidance, profile_config
from auv_guidance_mpc.prediction import IncrementalModel
from auv_guidance_mpc.pso import ParticleSwarm, PsoConfig
from auv_guidance_mpc.qp import solve_qp, solve_stacked
from auv_guidance_mpc.trajectories import Case1Helix, Case2Curve

DV_MAX = np.array([0.15, 0.1, 0.1, 0.05, 0.05])
V_MAX = np.array([2.0, 2.0, 2.0, 0.5, 0.5])
GX, GDV = np.full(5, 0.05), np.ones(5)


def _mpc_instance(rng, kind):
    """Random frozen-J MPC QP whose active set is provoked by ``kind``."""
    model = IncrementalModel(1.0, 10, 4)
    eta = np.concatenate([rng.normal(0, 3, 3), [rng.uniform(-0.2, 0.2)],
                          [rng.uniform(-3, 3)]])
    v_prev = rng.uniform(-0.5, 0.5, 5) * V_MAX * [1, 1, 1, 0.1, 0.1]
    offset = rng.normal(0, 0.5, (10, 5)) * [1, 1, 1, 0.05, 0.05]
    if kind == 'box':  # far reference: the dv box binds
        offset += rng.normal(0, 8, 5) * [1, 1, 1, 0.05, 0.05]
    elif kind == 'velocity':  # fast anchor pushed further: velocity rows bind
        v_prev[:3] = 1.9 * np.sign(rng.normal(size=3))
        offset[:, :3] += 30 * np.sign(v_prev[:3]) * np.arange(1, 11)[:, None] / 10
    elif kind == 'theta':  # near the pitch guard with a nose-up reference
        eta[3], v_prev[3] = 1.3, 0.04
        offset[:, 3] += 0.5
    J = jacobian(eta)
    free = model.predict(J, eta, v_prev, np.zeros(20))
    quad = model.quadratic_cost(J, eta, v_prev, free + offset, GX, GDV)
    cons = model.constraints(eta, v_prev, DV_MAX, V_MAX, 1.396)
    return quad, cons


KINDS = ['free', 'box', 'velocity', 'theta']


@pytest.mark.parametrize('kind', KINDS)
def test_daqp_solution_satisfies_kkt(kind):
    rng = np.random.default_rng(100 + KINDS.index(kind))
    n_active = 0
    for _ in range(25):
        quad, cons = _mpc_instance(rng, kind)
        res = solve_qp(quad.Hq, quad.f, cons.A, cons.lower, cons.upper, cons.lb, cons.ub,
                       const=quad.const)
        assert res.success and res.exitflag == 1, res.status
        x, lam = res.x, res.multipliers
        a_full = np.vstack([np.eye(20), cons.A])
        lo = np.concatenate([cons.lb, cons.lower])
        hi = np.concatenate([cons.ub, cons.upper])
        s = a_full @ x
        scale = 1.0 + np.max(np.abs(quad.f))
        # stationarity, primal feasibility, dual feasibility (sign), complementarity
        assert np.max(np.abs(quad.Hq @ x + quad.f + a_full.T @ lam)) <= 1e-9 * scale
        assert np.all(s >= lo - 1e-6) and np.all(s <= hi + 1e-6)
        up, down = lam > 1e-10, lam < -1e-10
        assert_allclose(s[up], hi[up], atol=1e-6)
        assert_allclose(s[down], lo[down], atol=1e-6)
        assert np.max(np.abs(lam) * np.minimum(np.abs(hi - s), np.abs(s - lo))) <= 1e-6
        assert res.cost == pytest.approx(float(quad(x)), rel=1e-12)
        if cons.violation(np.zeros(20)) == 0.0:
            assert res.cost <= quad.const + 1e-12  # never worse than doing nothing
        n_active += int(np.count_nonzero(up | down))
        if kind == 'theta':
            assert np.any((up | down)[40:]), 'a theta row should bind in this instance'
        if kind == 'velocity':
            assert np.any((up | down)[20:40]), 'a velocity row should bind in this instance'
    if kind != 'free':
        assert n_active > 0


def _scipy_qp(quad, cons):
    """Independent solution: SLSQP on the scaled cost, trust-constr if SLSQP stalls."""
    scale = quad.Hq.shape[0] / np.trace(quad.Hq)
    common = {'bounds': Bounds(cons.lb, cons.ub),
              'constraints': [LinearConstraint(cons.A, cons.lower, cons.upper)]}
    ref = minimize(lambda x: scale * (0.5 * x @ quad.Hq @ x + quad.f @ x), np.zeros(20),
                   jac=lambda x: scale * (quad.Hq @ x + quad.f), method='SLSQP',
                   options={'ftol': 1e-15, 'maxiter': 1000}, **common)
    if ref.status != 0:
        ref = minimize(lambda x: 0.5 * x @ quad.Hq @ x + quad.f @ x, np.zeros(20),
                       jac=lambda x: quad.Hq @ x + quad.f, hess=lambda x: quad.Hq,
                       method='trust-constr', options={'gtol': 1e-10, 'xtol': 1e-12,
                                                       'maxiter': 1000}, **common)
    return ref


@pytest.mark.filterwarnings('ignore::UserWarning')
@pytest.mark.parametrize('kind', KINDS)
def test_daqp_matches_scipy(kind):
    rng = np.random.default_rng(200 + KINDS.index(kind))
    for _ in range(4):
        quad, cons = _mpc_instance(rng, kind)
        res = solve_qp(quad.Hq, quad.f, cons.A, cons.lower, cons.upper, cons.lb, cons.ub,
                       const=quad.const)
        ref = _scipy_qp(quad, cons)
        assert cons.violation(ref.x) <= 1e-8
        # stated tolerance: 1e-5 on the increments [m/s, rad/s], 1e-8 relative on the cost
        assert_allclose(res.x, ref.x, atol=1e-5)
        assert res.cost == pytest.approx(float(quad(ref.x)), rel=1e-8, abs=1e-10)


def test_daqp_box_only_matches_lsq_linear():
    rng = np.random.default_rng(7)
    for _ in range(20):
        quad, cons = _mpc_instance(rng, 'box')
        res = solve_qp(quad.Hq, quad.f, lb=cons.lb, ub=cons.ub)
        # 1/2 x'Hx + f'x = 1/2 || L^T x + L^-1 f ||^2 + const with H = L L^T
        low = cholesky(quad.Hq, lower=True)
        ref = lsq_linear(low.T, -solve_triangular(low, quad.f, lower=True),
                         bounds=(cons.lb, cons.ub), method='bvls', tol=1e-14)
        assert_allclose(res.x, ref.x, atol=1e-8)


def test_soft_rows_make_an_infeasible_problem_solvable():
    H, f = np.eye(2), np.zeros(2)
    A = np.array([[1.0, 0.0]])
    hard = solve_qp(H, f, A, [2.0], [3.0], lb=[-1.0, -1.0], ub=[1.0, 1.0])
    assert not hard.success and hard.status == 'infeasible'
    soft = solve_qp(H, f, A, [2.0], [3.0], lb=[-1.0, -1.0], ub=[1.0, 1.0], soft_rows=[True])
    assert soft.success and soft.exitflag == 2
    assert_allclose(soft.x, [1.0, 0.0], atol=1e-6)


@pytest.mark.parametrize('kwargs, match', [
    ({'H': np.ones((2, 3)), 'f': np.zeros(2)}, r'H: expected a square matrix'),
    ({'H': np.eye(2), 'f': np.zeros(3)}, r'f: expected shape \(2,\)'),
    ({'H': np.eye(2), 'f': np.zeros(2), 'A': np.ones((1, 3))}, r'A: expected shape \(m, 2\)'),
    ({'H': np.eye(2), 'f': np.zeros(2), 'lb': [1.0, 0.0], 'ub': [0.0, 1.0]},
     r'every lower bound must be <= its upper bound'),
    ({'H': np.eye(2), 'f': np.zeros(2), 'lb': [np.nan, 0.0]}, r'lb: expected shape \(2,\)'),
    ({'H': np.eye(2), 'f': np.zeros(2), 'A': np.ones((1, 2)), 'upper': [1.0],
      'soft_rows': [True, False]}, r'soft_rows: expected shape \(1,\)'),
])
def test_solve_qp_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve_qp(**kwargs)


# --- swarm ------------------------------------------------------------------------------
def _sphere(centre):
    return lambda X: np.sum((X - centre) ** 2, axis=1)


@pytest.mark.parametrize('variant', ['apso', 'constriction', 'constant'])
@pytest.mark.parametrize('clamp', [None, 0.5])
def test_swarm_finds_box_constrained_minimum(variant, clamp):
    centre = np.array([0.3, -0.2, 0.05, 2.0, -3.0, 0.0])  # last three partly outside
    lb, ub = -np.ones(6), np.ones(6)
    swarm = ParticleSwarm(PsoConfig(variant=variant, v_clamp_frac=clamp, n_iter=100),
                          np.random.default_rng(0))
    res = swarm.minimize(_sphere(centre), lb, ub)
    assert_allclose(res.x, np.clip(centre, lb, ub), atol=2e-3)
    assert np.all(res.x >= lb) and np.all(res.x <= ub)
    assert res.success and res.iterations == 100 and res.n_evaluations == 100 * 101
    assert res.cost == pytest.approx(float(_sphere(centre)(res.x[None])[0]))


@pytest.mark.parametrize('variant', ['apso', 'constriction', 'constant'])
@pytest.mark.parametrize('clamp', [None, 0.3])
def test_swarm_update_is_eq_29_to_31(variant, clamp):
    """One iteration replayed by hand from the same draws (eq. 29-31 corrected, spec 6.2-6.4)."""
    n, dim = 6, 3
    lb, ub = np.array([-1.0, -0.5, 0.0]), np.array([1.0, 0.5, 2.0])
    centre = np.array([0.9, -0.45, 0.1])
    calls = []

    def fitness(X):
        calls.append(np.array(X))
        return np.sum((X - centre) ** 2, axis=1)
    cfg = PsoConfig(variant=variant, n_particles=n, n_iter=1, v_clamp_frac=clamp)
    ParticleSwarm(cfg, np.random.default_rng(9)).minimize(fitness, lb, ub)
    draws = np.random.default_rng(9).random((4, dim, n))  # one draw: x0, V0, r1, r2
    span = ub - lb
    x0 = (lb[:, None] + span[:, None] * draws[0]).T
    v0 = ((draws[1] - 0.5) * 2 * cfg.v_init_frac * span[:, None]).T
    r1, r2 = draws[2].T, draws[3].T
    e0 = np.sum((x0 - centre) ** 2, axis=1)
    g = x0[np.argmin(e0)]
    if variant == 'apso':  # eq. 29 with E_avg (the paper's E_min condition corrected)
        w = cfg.w_min + (cfg.w_max - cfg.w_min) * (e0 - e0.min()) / (e0.mean() - e0.min())
        w = np.where(e0 <= e0.mean(), w, cfg.w_max)[:, None]
        v1 = w * v0 + cfg.c1 * r1 * (x0 - x0) + cfg.c2 * r2 * (g - x0)  # p_i = x_i at k = 0
    elif variant == 'constant':
        v1 = cfg.w * v0 + cfg.c1 * r1 * (x0 - x0) + cfg.c2 * r2 * (g - x0)
    else:
        v1 = cfg.chi * (v0 + cfg.c1 * r1 * (x0 - x0) + cfg.c2 * r2 * (g - x0))
    if clamp is not None:
        v1 = np.clip(v1, -clamp * span, clamp * span)
    x1 = np.clip(x0 + v1, lb, ub)  # eq. 31 and the absorbing walls
    assert_allclose(calls[0], x0, atol=1e-15)
    assert_allclose(calls[1], x1, atol=1e-14)


def test_swarm_is_reproducible_and_uses_only_the_injected_generator():
    fit = _sphere(np.full(4, 0.1))
    a = ParticleSwarm(PsoConfig(), np.random.default_rng(5)).minimize(fit, -np.ones(4),
                                                                      np.ones(4))
    np.random.seed(123)  # the global state must not matter
    b = ParticleSwarm(PsoConfig(), np.random.default_rng(5)).minimize(fit, -np.ones(4),
                                                                      np.ones(4))
    assert_allclose(a.x, b.x, atol=0.0)


def test_warm_start_and_early_stop():
    centre = np.array([0.123, -0.456, 0.789])
    fit = _sphere(centre)
    cfg = PsoConfig(n_particles=10, n_iter=40, early_stop=True, early_stop_window=5)
    res = ParticleSwarm(cfg, np.random.default_rng(1)).minimize(fit, -np.ones(3),
                                                                np.ones(3), x0=centre)
    assert res.cost == 0.0 and res.iterations < 40 and 'early stop' in res.message
    assert res.n_evaluations == 10 * (res.iterations + 1)
    clipped = ParticleSwarm(cfg, np.random.default_rng(1)).minimize(
        fit, -np.ones(3), np.ones(3), x0=[5.0, 5.0, 5.0])
    assert np.all(clipped.x <= 1.0)


def test_fitness_contract_is_enforced():
    swarm = ParticleSwarm(PsoConfig(n_particles=4, n_iter=2), np.random.default_rng(0))
    with pytest.raises(ValueError, match=r'fitness: expected an array of shape \(4,\)'):
        swarm.minimize(lambda X: np.sum(X), -np.ones(2), np.ones(2))

    def mutating(X):
        X[0, 0] = 3.0
        return np.zeros(len(X))
    with pytest.raises(ValueError, match='read-only'):
        swarm.minimize(mutating, -np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match=r'lb, ub: expected finite bounds with lb <= ub'):
        swarm.minimize(_sphere(0.0), np.ones(2), -np.ones(2))
    with pytest.raises(ValueError, match=r'x0: expected a finite array of shape \(2,\)'):
        swarm.minimize(_sphere(0.0), -np.ones(2), np.ones(2), x0=np.zeros(3))


def _gap_instances(n, seed=0):
    """MPC states near the paper's references (position error ~1 m, angles ~0.1 rad)."""
    rng, out = np.random.default_rng(seed), []
    for i in range(n):
        ref = Case1Helix() if i % 2 == 0 else Case2Curve()
        t = rng.uniform(0.0, 100.0)
        eta = ref.eta(t) + np.concatenate([rng.normal(0, 1.0, 3), rng.normal(0, 0.1, 2)])
        eta[4] = ssa(eta[4])
        nu = jacobian_inverse(eta) @ ref.eta_dot(t) + rng.normal(0, 0.1, 5) * [1, 1, 1, .3, .3]
        out.append((t, eta, nu, ref))
    return out


@pytest.mark.parametrize('label, profile, overrides', [
    ('APSO (paper, no clamp)', 'paper', {}),
    ('APSO (clamp 0.5)', 'improved', {'warm_start': False}),
    ('PSO (constant w)', 'pso', {}),
    ('PSO (constriction)', 'pso', {'variant': 'constriction'}),
])
def test_swarm_gap_to_exact_qp_on_random_mpc_instances(label, profile, overrides):
    mpc_cfg, pso_cfg = profile_config(profile, compute_gap=True, **overrides)
    guidance = MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(1))
    gaps = []
    for t, eta, nu, ref in _gap_instances(200):
        guidance.reset()
        res = guidance.step(t, eta, nu, ref)
        assert res.constraint_violation <= 1e-6
        gaps.append(res.gap)
    gaps = np.array(gaps)
    print(f'\n{label}: relative gap median {np.median(gaps):.2e}, max {gaps.max():.2e}')
    assert np.all(gaps >= -1e-6)  # nobody beats the exact optimum of a convex QP
    assert np.median(gaps) < 1e-2
    assert gaps.max() < 0.2


# --- MPC step ---------------------------------------------------------------------------
SOLVER_SETUPS = [('paper', {}), ('improved', {}), ('pso', {}), ('qp', {}),
                 ('improved', {'prediction': 'rollout'}), ('qp', {'prediction': 'rollout'}),
                 ('improved', {'anchor': 'command'}), ('qp', {'anchor': 'command'})]


@pytest.mark.parametrize('profile, overrides', SOLVER_SETUPS)
def test_commands_never_leave_the_dv_and_velocity_boxes(profile, overrides):
    rng = np.random.default_rng(42)
    mpc_cfg, pso_cfg = profile_config(profile, n_particles=30, n_iter=15, **overrides)
    guidance = MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(0))
    ref, previous = Case2Curve(), None
    for k in range(40):
        eta = np.concatenate([rng.normal(0, 5, 3), [rng.uniform(-1.3, 1.3)],
                              [rng.uniform(-np.pi, np.pi)]])
        nu = rng.uniform(-1.6, 1.6, 5) * V_MAX  # sometimes outside the velocity box
        anchor = nu if mpc_cfg.anchor == 'measured' or k == 0 else previous
        res = guidance.step(float(k), eta, nu, ref)
        assert res.v_cmd.shape == (5,) and res.dv_sequence.shape == (4, 5)
        assert np.all(np.abs(res.v_cmd) <= V_MAX)
        assert np.all(np.abs(res.dv_sequence) <= DV_MAX)
        if np.all(np.abs(anchor) <= V_MAX):
            assert np.all(np.abs(res.v_cmd - anchor) <= DV_MAX + 1e-12)
        else:  # far outside: the command moves towards the box
            assert np.all(np.abs(res.v_cmd) <= np.maximum(np.abs(anchor), V_MAX))
        assert res.constraint_violation >= 0.0 and np.isfinite(res.cost)
        previous = res.v_cmd


def test_step_result_fields_and_gap_of_the_exact_solver():
    mpc_cfg, _ = profile_config('qp', compute_gap=True)
    guidance = MpcGuidance(mpc_cfg)
    ref = Case1Helix()
    res = guidance.step(5.0, ref.eta(5.0) + [0.5, -0.5, 0.2, 0.0, 0.1], np.zeros(5), ref)
    assert res.success and res.gap == 0.0 and res.qp_cost == pytest.approx(res.cost)
    assert res.n_evaluations == 0 and res.iterations >= 1 and res.solve_time_s > 0
    assert_allclose(res.eta_ref, ref.eta(5.0))
    assert_allclose(res.v_cmd, res.dv_sequence[0])  # anchor nu = 0
    assert res.eta_preview.shape == (10, 5) and res.eta_pred.shape == (10, 5)
    no_gap = MpcGuidance(MpcConfig(solver='qp')).step(5.0, ref.eta(5.0), np.zeros(5), ref)
    assert np.isnan(no_gap.gap) and np.isnan(no_gap.qp_cost)


def test_rollout_solvers_improve_on_the_frozen_solution():
    """Gauss-Newton SQP starts from the frozen-J QP and only accepts decreasing rollout cost."""
    ref = Case1Helix()
    frozen = MpcGuidance(MpcConfig(solver='qp'))
    rollout = MpcGuidance(MpcConfig(solver='qp', prediction='rollout'))
    mpc_cfg, pso_cfg = profile_config('improved', prediction='rollout', compute_gap=True)
    swarm = MpcGuidance(mpc_cfg, pso_cfg, np.random.default_rng(2))
    model = rollout.model
    for t in (3.0, 25.0, 60.0):
        eta = ref.eta(t) + [0.3, -0.2, 0.1, 0.02, 0.05]
        nu = jacobian_inverse(eta) @ ref.eta_dot(t)
        base = frozen.step(t, eta, nu, ref)
        gn = rollout.step(t, eta, nu, ref)
        start = model.rollout_cost(eta, nu, base.dv_sequence.ravel(), gn.eta_preview, GX,
                                   GDV)[0]
        assert gn.success and gn.cost <= start + 1e-12
        assert_allclose(gn.eta_pred, model.rollout(eta, nu, gn.dv_sequence.ravel())[0])
        res = swarm.step(t, eta, nu, ref)
        assert res.qp_cost == pytest.approx(gn.cost, rel=1e-9)  # gap reference = GN optimum
        assert np.isfinite(res.gap) and res.gap < 1.0  # better than dU = 0


def test_yaw_preview_is_anchored_at_the_wrapped_measurement():
    guidance = MpcGuidance(MpcConfig(solver='qp'))
    ref = Case1Helix()  # psi_d = 0.1 t = 3.2 rad at t = 32 s, past +pi
    eta = ref.eta(32.0)
    eta[4] = ssa(eta[4])  # measured -3.083 rad
    res = guidance.step(32.0, eta, jacobian_inverse(eta) @ ref.eta_dot(32.0), ref)
    assert_allclose(np.diff(res.eta_preview[:, 4]), 0.1, atol=1e-12)  # no 2 pi jump
    assert res.eta_preview[0, 4] == pytest.approx(eta[4] + 0.1)
    assert abs(res.v_cmd[4] - 0.1 * np.cos(eta[3])) < 0.01  # keeps turning the same way


def test_wrapped_reference_yaw_gives_the_preview_of_the_unwrapped_one():
    """A reference whose yaw is wrapped (a 2 pi jump inside the preview) is unwrapped before
    the re-anchoring: same preview and command as the continuous reference."""

    class WrappedHelix(Case1Helix):
        def _eta(self, t):
            out = super()._eta(t)
            out[:, 4] = ssa(out[:, 4])
            return out

    eta = Case1Helix().eta(28.0)                  # psi_d passes pi at t = 31.4 s
    nu = jacobian_inverse(eta) @ Case1Helix().eta_dot(28.0)
    eta[4] = ssa(eta[4])
    results = [MpcGuidance(MpcConfig(solver='qp')).step(28.0, eta, nu, ref)
               for ref in (Case1Helix(), WrappedHelix())]
    assert np.ptp(WrappedHelix().eta(28.0 + np.arange(1, 11))[:, 4]) > 6.0  # it does jump
    assert_allclose(results[1].eta_preview, results[0].eta_preview, atol=1e-12)
    assert_allclose(results[1].v_cmd, results[0].v_cmd, atol=1e-9)


def test_stacked_solve_equals_the_checked_one():
    """solve_stacked (the MPC's path, data not checked again) is solve_qp's DAQP call."""
    rng = np.random.default_rng(21)
    model = IncrementalModel(1.0, 10, 4)
    for _ in range(10):
        eta = np.concatenate([rng.normal(0, 5, 3), rng.uniform(-0.3, 0.3, 2)])
        v_prev = rng.uniform(-0.5, 0.5, 5)
        quad = model.quadratic_cost(jacobian(eta), eta, v_prev,
                                    eta + rng.normal(0, 2, (10, 5)), GX, GDV)
        cons = model.constraints(eta, v_prev, DV_MAX, V_MAX, 1.396)
        checked = solve_qp(quad.Hq, quad.f, cons.A, cons.lower, cons.upper, cons.lb, cons.ub,
                           const=quad.const)
        b_upper, b_lower = cons.stacked()
        fast = solve_stacked(quad.Hq, quad.f, cons.A, b_upper, b_lower,
                             np.zeros(b_upper.size, dtype=np.int32), quad.const)
        assert np.array_equal(fast.x, checked.x) and fast.cost == checked.cost
        assert fast.exitflag == checked.exitflag == 1


def test_measured_anchor_outside_the_box_is_relaxed():
    guidance = MpcGuidance(MpcConfig(solver='qp'))
    ref = Case1Helix()
    nu = np.array([3.0, 0.0, 0.0, 0.0, 0.0])  # 1 m/s above v_max in surge
    res = guidance.step(0.0, np.zeros(5), nu, ref)
    assert res.success, res.status
    assert res.dv_sequence[0, 0] == pytest.approx(-0.15)  # nearest dv bound
    assert res.v_cmd[0] == pytest.approx(2.0)  # then clipped into the velocity box


@pytest.mark.parametrize('kwargs, match', [
    ({'dv_max': (0.15, 0.0, 0.1, 0.05, 0.05)}, r'dv_max: bounds must be > 0'),
    ({'dv_max': (0.15, -0.1, 0.1, 0.05, 0.05)}, r'dv_max: bounds must be > 0'),
    ({'v_max': (2, 2, 0, 0.5, 0.5)}, r'v_max: bounds must be > 0'),
    ({'v_max': (2, 2, 2, 0.5)}, r'v_max: expected shape \(5,\)'),
    ({'theta_max': 1.5708}, r'theta_max: expected a pitch bound in \(0, pi/2\)'),
    ({'theta_max': 0.0}, r'theta_max: expected a pitch bound in \(0, pi/2\)'),
    ({'gamma_dv': (1, 1, 0, 1, 1)}, r'gamma_dv: weights must be > 0'),
    ({'gamma_x': (0.05, 0.05, -1, 0.05, 0.05)}, r'gamma_x: weights must be >= 0'),
    ({'gamma_x': (0.05, 0.05, np.nan, 0.05, 0.05)},
     r'gamma_x: expected .* finite numbers, got NaN at index 2'),
    ({'Ts': -1.0}, r'Ts: expected a finite sampling time > 0'),
    ({'Np': 3, 'Nc': 4}, r'Nc: expected Nc <= Np = 3'),
    ({'Nc': 0}, r'Nc: expected an integer >= 1'),
    ({'solver': 'lqr'}, r"solver: expected one of \('apso', 'pso', 'qp'\)"),
    ({'prediction': 'exact'}, r'prediction: expected one of'),
    ({'anchor': 'reference'}, r'anchor: expected one of'),
    ({'penalty': 0.0}, r'penalty: expected a finite number > 0'),
    ({'compute_gap': 1}, r'compute_gap: expected a bool'),
])
def test_mpc_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MpcConfig(**kwargs)


@pytest.mark.parametrize('kwargs, match', [
    ({'variant': 'ldiw'}, r'variant: expected one of'),
    ({'n_particles': 1}, r'n_particles: expected an integer >= 2'),
    ({'n_iter': 0}, r'n_iter: expected an integer >= 1'),
    ({'c1': -2.0}, r'c1: expected a finite number > 0'),
    ({'w_min': 0.95}, r'w_min, w_max: expected 0 <= w_min <= w_max'),
    ({'w': 1.2}, r'w: expected a constant inertia in \[0, 1\)'),
    ({'chi': 1.5}, r'chi: expected a constriction factor in \(0, 1\]'),
    ({'v_clamp_frac': 0.0}, r'v_clamp_frac: expected a finite number > 0'),
    ({'early_stop': 'yes'}, r'early_stop: expected a bool'),
])
def test_pso_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PsoConfig(**kwargs)


def test_pso_config_resolves_variant_defaults():
    assert (PsoConfig().c1, PsoConfig().c2) == (2.05, 2.05)
    const = PsoConfig(variant='constant')
    assert (const.c1, const.c2, const.w) == (1.49618, 1.49618, 0.7298)
    assert PsoConfig(variant='constriction', c1=1.9).c1 == 1.9


def test_profiles():
    paper_mpc, paper_pso = profile_config('paper')
    assert paper_mpc.solver == 'apso' and paper_mpc.prediction == 'frozen'
    assert not paper_mpc.warm_start and paper_pso.v_clamp_frac is None
    assert (paper_pso.n_particles, paper_pso.n_iter, paper_pso.c1) == (100, 50, 2.05)
    imp_mpc, imp_pso = profile_config('improved', prediction='rollout')
    assert imp_mpc.warm_start and imp_pso.v_clamp_frac == 0.5
    assert imp_mpc.prediction == 'rollout'
    assert profile_config('pso')[1].variant == 'constant'
    with pytest.raises(ValueError, match=r"name: expected one of \('paper', 'improved'"):
        profile_config('fast')
    with pytest.raises(ValueError, match=r'horizon: not a field of MpcConfig or PsoConfig'):
        profile_config('paper', horizon=3)


REF = Case1Helix()


@pytest.mark.parametrize('args, kwargs, match', [
    ((MpcConfig(),), {}, r'rng: a seeded numpy.random.Generator is required'),
    ((MpcConfig(), PsoConfig(variant='constant')), {'rng': np.random.default_rng(0)},
     r"variant 'constant' does not match solver 'apso'"),
    ((MpcConfig(solver='pso'), PsoConfig()), {'rng': np.random.default_rng(0)},
     r"variant 'apso' does not match solver 'pso'"),
    (('paper',), {}, r'config: expected an MpcConfig'),
])
def test_guidance_construction_errors(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        MpcGuidance(*args, **kwargs)


@pytest.mark.parametrize('step_args, match', [
    ((0.0, np.zeros(4), np.zeros(5), REF), r'eta: expected shape \(5,\)'),
    ((0.0, np.zeros(5), [0, 0, np.nan, 0, 0], REF),
     r'nu: expected .* finite numbers, got NaN at index 2'),
    ((0.0, [0, 0, 0, 1.6, 0], np.zeros(5), REF), r'eta: pitch must satisfy'),
    ((np.inf, np.zeros(5), np.zeros(5), REF), r't: expected a finite time'),
    ((0.0, np.zeros(5), np.zeros(5), 'helix'), r'reference: expected a Trajectory'),
])
def test_step_input_errors(step_args, match):
    with pytest.raises(ValueError, match=match):
        MpcGuidance(MpcConfig(solver='qp')).step(*step_args)


def test_libraries_do_not_import_ros():
    code = ('import sys\n'
            "sys.path[:0] = ['src/auv_guidance_mpc', 'src/auv_dynamics']\n"
            'import auv_guidance_mpc.mpc, auv_guidance_mpc.pd_outer\n'
            'import auv_guidance_mpc.trajectories, auv_guidance_mpc.qp\n'
            "assert 'rclpy' not in sys.modules, 'rclpy imported'\n"
            "assert not [m for m in sys.modules if m.endswith('_msgs')], 'messages imported'\n")
    root = __file__.rsplit('/tests/', 1)[0]
    done = subprocess.run([sys.executable, '-c', code], cwd=root, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def _numpy_preview(reference, t, psi, Ts, Np):
    """The preview as numpy computed it before the kernel (the oracle of its bits)."""
    ref = np.array(reference.eta(t + Ts * np.arange(1, Np + 1, dtype=float)), dtype=float)
    seq = ref[:, 4]
    if not np.all(np.abs(seq[1:] - seq[:-1]) < np.pi):
        seq = np.unwrap(seq)
    ref[:, 4] = psi + ssa(seq[0] - psi) + (seq - seq[0])
    return ref


def test_preview_and_reference_equal_the_numpy_formula_bit_for_bit():
    class WrappedCurve(Case2Curve):
        def _eta(self, t):
            out = super()._eta(t)
            out[:, 4] = ssa(50.0 * out[:, 4])        # jumps of 2 pi inside some previews
            return out

    rng = np.random.default_rng(5)
    guidance = MpcGuidance(MpcConfig(solver='qp'))
    cfg = guidance.config
    jumps = 0
    for ref in (Case1Helix(), Case2Curve(), WrappedCurve()):
        for _ in range(60):
            t, psi = float(rng.uniform(0, 200)), float(rng.uniform(-np.pi, np.pi))
            preview, at_t = guidance._preview(ref, t, psi)
            expected = _numpy_preview(ref, t, psi, cfg.Ts, cfg.Np)
            assert np.array_equal(preview, expected)
            assert np.array_equal(at_t, ref.eta(t))
            seq = ref.eta(t + cfg.Ts * np.arange(1, cfg.Np + 1))[:, 4]
            jumps += not np.all(np.abs(np.diff(seq)) < np.pi)
    assert jumps > 10                                   # the unwrap branch ran too

    class Broken(Case1Helix):
        def _eta(self, t):
            out = super()._eta(t)
            out[3, 0] = np.nan
            return out
    with pytest.raises(ValueError, match='finite'):
        guidance._preview(Broken(), 1.0, 0.0)


def test_violation_is_the_numpy_maximum_of_the_box_and_row_excesses():
    rng = np.random.default_rng(8)
    model = IncrementalModel(1.0, 10, 4)
    for k in range(200):
        eta, v_prev = rng.normal(0, 0.3, 5), rng.normal(0, 0.3, 5)
        cons = model.constraints(eta, v_prev, DV_MAX, V_MAX, 0.3)
        x = rng.normal(0, 0.2, cons.lb.shape)
        if k % 50 == 0:
            x[k % x.size] = np.nan
        s = cons.A @ x
        expected = float(np.max([np.max(cons.lb - x), np.max(x - cons.ub), 0.0,
                                 np.max(cons.lower - s), np.max(s - cons.upper)]))
        got = cons.violation(x)
        assert (np.isnan(got) and np.isnan(expected)) or got == expected
    with pytest.raises(ValueError, match='dU: expected shape'):
        cons.violation(np.zeros(3))


def test_drawing_ahead_replays_the_solves_of_drawing_at_each_solve():
    """draw_ahead changes when the uniforms are drawn, not which: the same seed gives the same
    solves, bit for bit, over a sequence of problems, whether the owner starts each next
    draw (``draw_next``, twice on some: the second is a no-op), lets the solve draw (no
    ``draw_next``) or mixes the two."""
    def fit(X):
        return np.sum((X - 0.3) ** 2, axis=1) + 0.1 * X[:, 0]

    cfg = PsoConfig(n_particles=20, n_iter=15)
    now = ParticleSwarm(cfg, np.random.default_rng(7))
    ahead = ParticleSwarm(cfg, np.random.default_rng(7), draw_ahead=4)
    idle = ParticleSwarm(cfg, np.random.default_rng(7), draw_ahead=4)   # never draw_next
    mixed = ParticleSwarm(cfg, np.random.default_rng(7), draw_ahead=4)
    lb, ub = -np.ones(4), np.ones(4)
    for k in range(6):
        a = now.minimize(fit, lb, ub, x0=np.full(4, 0.1 * k))
        for swarm in (ahead, idle, mixed):
            b = swarm.minimize(fit, lb, ub, x0=np.full(4, 0.1 * k))
            assert np.array_equal(a.x, b.x) and a.cost == b.cost
        ahead.draw_next()
        if k % 2:
            ahead.draw_next()
            mixed.draw_next()
        now.draw_next()                                 # no draw_ahead: a no-op
    assert idle._pending is None and ahead._pending is not None
    ahead.wait_for_draw()
    with pytest.raises(ValueError, match='draws ahead for 4-dimensional problems'):
        ahead.minimize(fit, -np.ones(3), np.ones(3))
    for bad in (0, -2, 2.5, True):
        with pytest.raises(ValueError, match='draw_ahead'):
            ParticleSwarm(cfg, np.random.default_rng(7), draw_ahead=bad)


def test_a_forked_child_refuses_a_swarm_drawn_ahead_in_its_parent():
    import os

    swarm = ParticleSwarm(PsoConfig(n_particles=4, n_iter=2), np.random.default_rng(0),
                          draw_ahead=2)
    swarm.wait_for_draw()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:                                        # the child: report and leave at once
        try:
            swarm.minimize(lambda X: np.sum(X * X, axis=1), -np.ones(2), np.ones(2))
            os.write(write, b'solved')
        except RuntimeError as exc:
            os.write(write, str(exc).encode()[:200])
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        said = pipe.read()
    os.waitpid(pid, 0)
    assert 'a forked child cannot use this swarm' in said
    # the parent's swarm still works
    assert swarm.minimize(lambda X: np.sum(X * X, axis=1), -np.ones(2), np.ones(2)).success
