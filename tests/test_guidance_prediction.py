"""Prediction model of the MPC (MODEL_SPEC 5.1-5.5, 5.7) against step-by-step oracles."""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_dynamics.kinematics import jacobian
from auv_guidance_mpc.penalty_fitness import QuadraticPenaltyFitness
from auv_guidance_mpc.prediction import (
    _pairwise_sum,
    gain_matrix,
    IncrementalModel,
    LinearConstraints,
    velocity_sequence_matrix,
)

DV_MAX = np.array([0.15, 0.1, 0.1, 0.05, 0.05])
V_MAX = np.array([2.0, 2.0, 2.0, 0.5, 0.5])
THETA_MAX = 1.396


def _random_state(rng, theta_span=0.3):
    eta = np.concatenate([rng.normal(0, 5, 3), [rng.uniform(-theta_span, theta_span)],
                          [rng.uniform(-4, 4)]])
    return eta, rng.uniform(-0.8, 0.8, 5) * V_MAX


def _simulate_incremental(eta, v_prev, dU, Ts, Np, Nc):
    """Spec 5.1 literally: X(k+1) = Gamma_A X(k) + Gamma_B dv(k), J frozen at eta(k)."""
    A = Ts * jacobian(eta)
    gamma_a = np.block([[np.eye(5), A], [np.zeros((5, 5)), np.eye(5)]])
    gamma_b = np.vstack([A, np.eye(5)])
    state = np.concatenate([eta, v_prev])
    out = []
    for i in range(Np):
        dv = dU[5 * i:5 * i + 5] if i < Nc else np.zeros(5)
        state = gamma_a @ state + gamma_b @ dv
        out.append(state[:5].copy())  # Y(k+i+1|k) = Lambda X
    return np.array(out)


def test_gain_matrix_is_the_printed_one():
    expected = np.array([[1, 0, 0, 0], [2, 1, 0, 0], [3, 2, 1, 0], [4, 3, 2, 1], [5, 4, 3, 2],
                         [6, 5, 4, 3], [7, 6, 5, 4], [8, 7, 6, 5], [9, 8, 7, 6],
                         [10, 9, 8, 7]], dtype=float)
    assert_allclose(gain_matrix(10, 4), expected)


@pytest.mark.parametrize('Ts, Np, Nc', [(1.0, 10, 4), (0.1, 10, 4), (0.5, 7, 7), (2.0, 5, 1)])
def test_condensed_prediction_equals_step_by_step_simulation(Ts, Np, Nc):
    rng = np.random.default_rng(11)
    model = IncrementalModel(Ts, Np, Nc)
    for _ in range(20):
        eta, v_prev = _random_state(rng)
        dU = rng.uniform(-1, 1, 5 * Nc) * np.tile(DV_MAX, Nc)
        expected = _simulate_incremental(eta, v_prev, dU, Ts, Np, Nc)
        J = jacobian(eta)
        phi, theta = model.matrices(J)
        assert phi.shape == (5 * Np, 10) and theta.shape == (5 * Np, 5 * Nc)
        stacked = phi @ np.concatenate([eta, v_prev]) + theta @ dU
        assert_allclose(stacked.reshape(Np, 5), expected, rtol=1e-12, atol=1e-12)
        assert_allclose(model.predict(J, eta, v_prev, dU), expected, rtol=1e-12, atol=1e-12)
    batch = rng.uniform(-0.1, 0.1, (6, 5 * Nc))
    one_by_one = [model.predict(J, eta, v_prev, x) for x in batch]
    assert_allclose(model.predict(J, eta, v_prev, batch), one_by_one, atol=1e-13)


def test_velocity_sequence_matrix_is_a_cumulative_sum():
    rng = np.random.default_rng(2)
    dU, v_prev = rng.normal(size=20), rng.normal(size=5)
    seq = np.tile(v_prev, 4) + velocity_sequence_matrix(4) @ dU
    assert_allclose(seq.reshape(4, 5), v_prev + np.cumsum(dU.reshape(4, 5), axis=0))
    held = np.tile(v_prev, 10) + velocity_sequence_matrix(4, 10) @ dU
    assert_allclose(held.reshape(10, 5)[4:], np.tile(seq[-5:], (6, 1)))
    model = IncrementalModel(1.0, 10, 4)
    assert_allclose(model.velocities(v_prev, dU)[0], held.reshape(10, 5))


def test_qp_data_equals_the_explicit_cost():
    rng = np.random.default_rng(5)
    model = IncrementalModel(1.0, 10, 4)
    for _ in range(20):
        eta, v_prev = _random_state(rng)
        eta_ref = eta + rng.normal(0, 2, (10, 5))
        gx, gdv = rng.uniform(0.01, 0.2, 5), rng.uniform(0.5, 2.0, 5)
        J = jacobian(eta)
        quad = model.quadratic_cost(J, eta, v_prev, eta_ref, gx, gdv)
        phi, theta = model.matrices(J)
        qbar, rbar = np.kron(np.eye(10), np.diag(gx)), np.kron(np.eye(4), np.diag(gdv))
        free = phi @ np.concatenate([eta, v_prev]) - eta_ref.ravel()
        assert_allclose(quad.Hq, 2 * (theta.T @ qbar @ theta + rbar), rtol=1e-12, atol=1e-12)
        assert_allclose(quad.f, 2 * theta.T @ qbar @ free, rtol=1e-12, atol=1e-12)
        assert quad.const == pytest.approx(free @ qbar @ free, rel=1e-12)
        assert np.all(np.linalg.eigvalsh(quad.Hq) > 0)
        dU = rng.uniform(-0.1, 0.1, 20)
        err = model.predict(J, eta, v_prev, dU) - eta_ref
        direct = np.sum(err ** 2 * gx) + np.sum(dU.reshape(4, 5) ** 2 * gdv)
        assert quad(dU) == pytest.approx(direct, rel=1e-12)
        assert_allclose(quad(np.vstack([dU, -dU])), [quad(dU), quad(-dU)], rtol=1e-13)


def test_pairwise_sum_has_the_bits_of_numpy_sum():
    """The compiled QP build sums the cost constant as np.sum does (issue 16: same numbers);
    every length through the three branches (< 8, <= 128, halves above)."""
    rng = np.random.default_rng(11)
    for n in [*range(1, 300), 511, 1000, 4097]:
        a = rng.normal(size=n) * 10.0 ** rng.integers(-4, 5, size=n)
        assert _pairwise_sum(a) == np.sum(a), n


@pytest.mark.parametrize('Ts, Np, Nc', [(1.0, 10, 4), (0.5, 20, 4), (0.3, 3, 1), (1.0, 30, 7)])
def test_qp_data_has_the_bits_of_the_numpy_formula(Ts, Np, Nc):
    """The compiled build (quadratic_cost, constraints) gives numpy's own numbers bit for bit:
    the oracle is the numpy formula it replaced, BLAS products included (issue 16: the same
    numbers as before the speed-up, so the swarm tests replay exactly)."""
    rng = np.random.default_rng(12)
    model = IncrementalModel(Ts, Np, Nc)
    G, steps = gain_matrix(Np, Nc), np.arange(1, Np + 1, dtype=float)
    reach_t = Ts * G.sum(axis=1)
    block = np.arange(1, Nc + 1, dtype=float)[:, None]
    for _ in range(50):
        eta, v_prev = _random_state(rng)
        eta_ref = eta + rng.normal(0, 3, (Np, 5))
        gx, gdv = rng.uniform(0.01, 1.0, 5), rng.uniform(0.1, 2.0, 5)
        J = jacobian(eta)
        quad = model.quadratic_cost(J, eta, v_prev, eta_ref, gx, gdv)
        A = Ts * J
        err = (eta - eta_ref) + steps[:, None] * np.matmul(A, v_prev)
        aga = A.T @ (gx[:, None] * A)
        hq = (G.T @ G)[:, None, :, None] * aga[None, :, None, :]
        hq = hq.reshape(5 * Nc, 5 * Nc) * 2.0
        hq.flat[::5 * Nc + 1] += 2.0 * np.tile(gdv, Nc)
        assert np.array_equal(quad.Hq, hq)
        assert np.array_equal(quad.f, 2.0 * (G.T @ (err * gx) @ A).ravel())
        assert quad.const == float(np.sum(err * err * gx))
        dv_max, v_max = rng.uniform(0.05, 0.3, 5), rng.uniform(0.3, 2.0, 5)
        cons = model.constraints(eta, v_prev, dv_max, v_max, 1.2)
        reach_v = (block * dv_max).ravel()
        base = eta[3] + Ts * steps * v_prev[3]
        lower = np.concatenate([
            np.clip(np.tile(-v_max - v_prev, Nc), -reach_v, reach_v),
            np.clip(-1.2 - base, -reach_t * dv_max[3], reach_t * dv_max[3])])
        upper = np.concatenate([
            np.clip(np.tile(v_max - v_prev, Nc), -reach_v, reach_v),
            np.clip(1.2 - base, -reach_t * dv_max[3], reach_t * dv_max[3])])
        assert np.array_equal(cons.ub, np.tile(dv_max, Nc))
        assert np.array_equal(cons.lb, -np.tile(dv_max, Nc))
        assert np.array_equal(cons.lower, lower) and np.array_equal(cons.upper, upper)
        b_upper, b_lower = cons.stacked()
        assert np.array_equal(b_upper, np.concatenate([cons.ub, cons.upper]))
        assert np.array_equal(b_lower, np.concatenate([cons.lb, cons.lower]))


def test_hessian_does_not_depend_on_yaw():
    model = IncrementalModel(1.0, 10, 4)
    eta = np.array([1.0, 2.0, 3.0, 0.15, 0.0])
    base = model.quadratic_cost(jacobian(eta), eta, np.zeros(5), np.zeros((10, 5)),
                                [0.05] * 5, [1.0] * 5).Hq
    for psi in (0.7, -2.5, 9.0):
        eta[4] = psi
        hq = model.quadratic_cost(jacobian(eta), eta, np.zeros(5), np.zeros((10, 5)),
                                  [0.05] * 5, [1.0] * 5).Hq
        assert_allclose(hq, base, atol=1e-13)


def test_constraint_rows_are_velocity_and_pitch_predictions():
    rng = np.random.default_rng(8)
    model = IncrementalModel(1.0, 10, 4)
    for _ in range(20):
        eta, v_prev = _random_state(rng)
        cons = model.constraints(eta, v_prev, DV_MAX, V_MAX, THETA_MAX)
        dU = rng.uniform(-1, 1, 20) * np.tile(DV_MAX, 4)
        rows = cons.A @ dU
        vel = v_prev + np.cumsum(dU.reshape(4, 5), axis=0)
        theta_pred = model.predict(jacobian(eta), eta, v_prev, dU)[:, 3]
        # rows are the predictions minus their free response
        assert_allclose(rows[:20] + np.tile(v_prev, 4), vel.ravel(), atol=1e-13)
        free_theta = eta[3] + model.steps * v_prev[3]
        assert_allclose(rows[20:] + free_theta, theta_pred, atol=1e-13)
        # anchor inside the box: the clipped bounds describe the unclipped set
        inside = np.all(np.abs(vel) <= V_MAX, axis=1).all() and np.all(
            np.abs(theta_pred) <= THETA_MAX)
        ok = np.all(rows >= cons.lower - 1e-12) and np.all(rows <= cons.upper + 1e-12)
        assert ok == inside
        assert_allclose(cons.ub, np.tile(DV_MAX, 4))
        assert_allclose(cons.lb, -np.tile(DV_MAX, 4))


def test_anchor_outside_the_box_is_relaxed_to_dv_feasibility():
    model = IncrementalModel(1.0, 10, 4)
    eta = np.zeros(5)
    v_prev = np.array([2.9, -2.05, 0.0, 0.6, 0.0])  # u far above, v just below, q above
    cons = model.constraints(eta, v_prev, DV_MAX, V_MAX, THETA_MAX)
    assert np.all(cons.lower <= cons.upper)
    # the "full brake" sequence is feasible: u, q decrease and v increases at the dv bound
    brake = np.tile(np.array([-0.15, 0.1, 0.0, -0.05, 0.0]), 4)
    assert cons.violation(brake) <= 1e-12
    # j = 0 row of u: the dv bound nearest to feasibility (dv = -dv_max)
    assert cons.lower[0] == pytest.approx(-0.15) and cons.upper[0] == pytest.approx(-0.15)
    # j = 0 row of v: intersected with the dv box, v + dv must reach >= -2 where possible
    assert cons.lower[1] == pytest.approx(0.05) and cons.upper[1] == pytest.approx(0.1)


def test_redundant_rows_do_not_change_the_penalty_on_the_box():
    rng = np.random.default_rng(3)
    model = IncrementalModel(1.0, 10, 4)
    eta = np.array([0.0, 0.0, 0.0, 1.2, 0.0])  # close to theta_max: late theta rows bind
    v_prev = np.array([1.8, 0.0, 0.0, 0.1, 0.0])  # close to v_max in surge
    cons = model.constraints(eta, v_prev, DV_MAX, V_MAX, THETA_MAX)
    reduced = cons.without_redundant_rows()
    assert 0 < reduced.A.shape[0] < cons.A.shape[0]
    X = rng.uniform(cons.lb, cons.ub, (500, 20))
    H, f = np.eye(20), np.zeros(20)
    full = QuadraticPenaltyFitness(H, f, 0.0, cons.A, cons.lower, cons.upper, 1e4)
    short = QuadraticPenaltyFitness(H, f, 0.0, reduced.A, reduced.lower, reduced.upper, 1e4)
    assert_allclose(short(X), full(X), rtol=1e-12)
    assert np.any(full(X) > 0.5 * np.sum(X * X, axis=1) + 1e-9)  # the penalty is active


def _rollout_loop(eta, v_prev, dU, Ts, Np, Nc):
    """Plain python loop of spec 5.7 with the library's J."""
    out, state, vel = [], np.array(eta, dtype=float), np.array(v_prev, dtype=float)
    for j in range(Np):
        if j < Nc:
            vel = vel + dU[5 * j:5 * j + 5]
        state = state + Ts * jacobian(state) @ vel
        out.append(state.copy())
    return np.array(out)


@pytest.mark.parametrize('Ts, Np, Nc', [(1.0, 10, 4), (0.1, 10, 4), (0.5, 6, 6)])
def test_vectorised_rollout_equals_python_loop(Ts, Np, Nc):
    rng = np.random.default_rng(21)
    model = IncrementalModel(Ts, Np, Nc)
    for _ in range(5):
        eta, v_prev = _random_state(rng)
        dU = rng.uniform(-1, 1, (30, 5 * Nc)) * np.tile(DV_MAX, Nc) * 3
        got = model.rollout(eta, v_prev, dU)
        assert got.shape == (30, Np, 5)
        expected = np.array([_rollout_loop(eta, v_prev, x, Ts, Np, Nc) for x in dU])
        assert_allclose(got, expected, rtol=1e-10, atol=1e-10)  # summation order only
        assert_allclose(model.rollout(eta, v_prev, dU[0])[0], expected[0], atol=1e-12)


def test_rollout_equals_frozen_prediction_when_the_attitude_is_constant():
    rng = np.random.default_rng(4)
    model = IncrementalModel(1.0, 10, 4)
    eta = np.array([1.0, -2.0, 3.0, 0.2, 2.0])
    v_prev = np.array([1.0, 0.2, -0.1, 0.0, 0.0])
    dU = rng.uniform(-0.1, 0.1, (10, 20))
    dU[:, 3::5] = 0.0
    dU[:, 4::5] = 0.0  # q = r = 0 all along: J stays J(eta(k))
    assert_allclose(model.rollout(eta, v_prev, dU),
                    model.predict(jacobian(eta), eta, v_prev, dU), atol=1e-12)


def test_rollout_cost_equals_explicit_sum():
    rng = np.random.default_rng(9)
    model = IncrementalModel(1.0, 10, 4)
    eta, v_prev = _random_state(rng)
    eta_ref = eta + rng.normal(0, 1, (10, 5))
    gx, gdv = rng.uniform(0.01, 0.1, 5), rng.uniform(0.5, 2, 5)
    dU = rng.uniform(-0.1, 0.1, (7, 20))
    expected = [np.sum((_rollout_loop(eta, v_prev, x, 1.0, 10, 4) - eta_ref) ** 2 * gx)
                + np.sum(x.reshape(4, 5) ** 2 * gdv) for x in dU]
    assert_allclose(model.rollout_cost(eta, v_prev, dU, eta_ref, gx, gdv), expected,
                    rtol=1e-12)


def test_quadratic_penalty_fitness_equals_direct_formula():
    rng = np.random.default_rng(6)
    B = rng.normal(size=(20, 20))
    H, f, c = B @ B.T + np.eye(20), rng.normal(size=20), 3.7
    A = rng.normal(size=(12, 20))
    lower, upper = -rng.uniform(0.1, 0.5, 12), rng.uniform(0.1, 0.5, 12)
    X = rng.uniform(-0.2, 0.2, (64, 20))
    fit = QuadraticPenaltyFitness(H, f, c, A, lower, upper, penalty=250.0)
    s = X @ A.T
    viol = np.maximum(s - upper, 0) + np.maximum(lower - s, 0)
    direct = 0.5 * np.sum((X @ H) * X, 1) + X @ f + c + 250.0 * np.sum(viol ** 2, 1)
    assert_allclose(fit(X), direct, rtol=1e-10, atol=1e-10)
    assert_allclose(fit(X[5]), direct[5:6], rtol=1e-10)
    assert_allclose(QuadraticPenaltyFitness(H, f, c)(X), direct - 250.0 * np.sum(viol ** 2, 1),
                    rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize('kwargs, match', [
    ({'Ts': 0.0, 'Np': 10, 'Nc': 4}, r'Ts: expected a finite sampling time > 0'),
    ({'Ts': float('nan'), 'Np': 10, 'Nc': 4}, r'Ts: expected a finite sampling time'),
    ({'Ts': 1.0, 'Np': 0, 'Nc': 1}, r'Np: expected an integer >= 1'),
    ({'Ts': 1.0, 'Np': 10, 'Nc': 11}, r'Nc: expected an integer in \[1, Np=10\]'),
    ({'Ts': 1.0, 'Np': 10, 'Nc': 2.0}, r'Nc: expected an integer'),
])
def test_incremental_model_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        IncrementalModel(**kwargs)


@pytest.mark.parametrize('kwargs, match', [
    ({'H': -np.eye(3), 'f': np.zeros(3)}, r'H: expected a symmetric positive definite'),
    ({'H': np.ones((2, 3)), 'f': np.zeros(3)}, r'H: expected a square matrix'),
    ({'H': np.eye(3), 'f': np.zeros(2)}, r'f: expected shape \(3,\)'),
    ({'H': np.eye(3), 'f': np.zeros(3), 'A': np.ones((2, 3)), 'lower': [0.0],
      'upper': [1.0, 1.0]}, r'lower, upper: expected shape \(2,\)'),
    ({'H': np.eye(3), 'f': np.zeros(3), 'A': np.ones((1, 3)), 'lower': [-np.inf],
      'upper': [1.0]}, r'lower, upper: expected finite bounds'),
    ({'H': np.eye(3), 'f': np.zeros(3), 'A': np.ones((1, 3)), 'lower': [0.0],
      'upper': [1.0], 'penalty': 0.0}, r'penalty: expected a finite number > 0'),
])
def test_quadratic_penalty_fitness_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QuadraticPenaltyFitness(**kwargs)


def test_linear_constraints_violation_is_nonnegative_and_exact():
    cons = LinearConstraints(lb=-np.ones(2), ub=np.ones(2), A=np.array([[1.0, 1.0]]),
                             lower=np.array([-0.5]), upper=np.array([0.5]))
    assert cons.violation([0.1, 0.1]) == 0.0
    assert cons.violation([1.0, 0.25]) == pytest.approx(0.75)
    assert cons.violation([1.5, -1.5]) == pytest.approx(0.5)
    assert np.isnan(cons.violation([np.nan, 0.0]))      # NaN is not hidden by the max
    assert cons.stacked()[0].tolist() == [1.0, 1.0, 0.5]
    assert cons.stacked()[1].tolist() == [-1.0, -1.0, -0.5]
    free = LinearConstraints(lb=-np.ones(2), ub=np.ones(2), A=np.zeros((0, 2)),
                             lower=np.zeros(0), upper=np.zeros(0))
    assert free.violation([2.0, 0.0]) == pytest.approx(1.0)   # no rows: the box alone
