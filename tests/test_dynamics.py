"""Oracles for the 5-DOF plant library (MODEL_SPEC sections 1-3)."""

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from auv_dynamics.kinematics import jacobian, jacobian_inverse, rotation, ssa
from auv_dynamics.model import VehicleModel
from auv_dynamics.params import ConfigError, load_vehicle_file, VehicleParams
from auv_dynamics.plant import PitchLimitExceeded, Plant
from auv_msgs_py.config_io import load_yaml

RNG = np.random.default_rng(20221202)


def random_nu(n, scale=(1.5, 1.0, 1.0, 0.5, 0.5)):
    return RNG.uniform(-1.0, 1.0, (n, 5)) * np.asarray(scale)


# -- kinematics -----------------------------------------------------------------------------
def test_jacobian_inverse_and_determinant():
    for _ in range(100):
        eta = np.r_[RNG.normal(size=3), RNG.uniform(-1.3, 1.3), RNG.uniform(-7, 7)]
        j = jacobian(eta)
        assert_allclose(jacobian_inverse(eta) @ j, np.eye(5), atol=1e-12)
        assert_allclose(np.linalg.det(j), 1.0 / np.cos(eta[3]), rtol=1e-12)
        r = rotation(eta[3], eta[4])
        assert_allclose(r.T @ r, np.eye(3), atol=1e-12)


def test_ssa_range():
    a = np.linspace(-20, 20, 1001)
    w = ssa(a)
    assert np.all((w >= -np.pi) & (w < np.pi))
    assert_allclose(np.cos(w), np.cos(a), atol=1e-12)


# -- model identities -----------------------------------------------------------------------
@pytest.mark.parametrize('coriolis', ['full', 'no_munk', 'rigid_only'])
def test_mass_matrix_spd(coriolis):
    m = VehicleModel(VehicleParams(coriolis=coriolis)).M
    assert_allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    assert_allclose(np.diag(m), [218.78, 342.26, 334.31, 95.39, 96.21])


@pytest.mark.parametrize('coriolis', ['full', 'rigid_only'])
def test_coriolis_skew_and_workless(coriolis):
    model = VehicleModel(VehicleParams(coriolis=coriolis))
    for nu in random_nu(500):
        c = model.C(nu)
        assert_allclose(c, -c.T, atol=1e-12)
        assert abs(nu @ c @ nu) < 1e-10
        assert_allclose(model.coriolis_force(nu), c @ nu, atol=1e-10)


def test_munk_moments_match_spec():
    model = VehicleModel(VehicleParams())
    u, v, w = 1.0, 0.3, 0.4
    cn = model.coriolis_force([u, v, w, 0.0, 0.0])
    assert_allclose(cn[3], -115.53 * u * w, rtol=1e-12)   # (A_u - A_w) u w
    assert_allclose(cn[4], 123.48 * u * v, rtol=1e-12)    # (A_v - A_u) u v
    no_munk = VehicleModel(VehicleParams(coriolis='no_munk')).coriolis_force([u, v, w, 0, 0])
    assert no_munk[3] == 0.0 and no_munk[4] == 0.0


def test_damping_dissipative():
    model = VehicleModel(VehicleParams())
    for nu in random_nu(200):
        assert nu @ model.D(nu) @ nu > 0.0


def test_restoring_is_gradient_of_potential():
    model = VehicleModel(VehicleParams(r_b=(0.01, 0.0, -0.03)))
    for theta in np.linspace(-1.2, 1.2, 25):
        h = 1e-6
        e = lambda th: model.energy([0, 0, 0, th, 0], np.zeros(5))  # noqa: E731
        assert_allclose(model.g([0, 0, 0, theta, 0])[3], (e(theta + h) - e(theta - h)) / (2 * h),
                        rtol=1e-6, atol=1e-8)


# -- simulation oracles ---------------------------------------------------------------------
@pytest.mark.parametrize('coriolis', ['full', 'rigid_only'])
def test_energy_never_increases_without_input(coriolis):
    plant = Plant(VehicleParams(coriolis=coriolis), dt=0.01,
                  eta0=[0, 0, 0, 0.3, 0.5], nu0=[1.2, -0.4, 0.3, 0.2, -0.3])
    model = plant.model
    energy = [model.energy(plant.state.eta, plant.state.nu_r)]
    for _ in range(2000):
        s = plant.step(np.zeros(5))
        energy.append(model.energy(s.eta, s.nu_r))
    energy = np.array(energy)
    assert np.all(np.diff(energy) <= 1e-9 * energy[0]), np.diff(energy).max()
    assert energy[-1] < 0.5 * energy[0] + 0.5 * model.energy(np.zeros(5), np.zeros(5))


@pytest.mark.parametrize('thrust', [20.0, 60.0, 135.0, -90.0])
def test_steady_surge_speed_is_root_of_damping_equation(thrust):
    p = VehicleParams()
    d_lin, d_quad = p.linear_damping[0], p.quadratic_damping[0]
    root = brentq(lambda u: d_lin * u + d_quad * abs(u) * u - thrust, -5.0, 5.0, xtol=1e-14)
    plant = Plant(p, dt=0.05)
    for _ in range(4000):                                   # 200 s >> 10 time constants
        s = plant.step([thrust, 0, 0, 0, 0])
    assert abs(s.nu[0] - root) < 1e-6
    assert_allclose(s.nu[1:], 0.0, atol=1e-12)


def _thrust_schedule(t, positive=False):
    """Piecewise-constant wrench changing every 0.1 s (held like a ZOH command).

    ``positive`` keeps every velocity away from zero, where the |nu| of the quadratic
    damping has a kink that lowers the local order of any integrator.
    """
    k = np.floor(t / 0.1 + 1e-9)
    wave = np.array([np.sin(0.7 * k), np.sin(0.3 * k), np.cos(0.2 * k),
                     np.sin(0.5 * k), np.cos(0.4 * k)])
    if positive:
        return np.array([60.0, 40.0, 40.0, 8.0, -6.0]) * (1.0 + 0.3 * wave)
    return np.array([60.0, 0.0, 0.0, 0.0, 0.0]) + np.array([40, 30, 40, 8, 6]) * wave


def _reference_solution(params, x0, t_end, current, positive=False):
    model = VehicleModel(params)
    x = np.asarray(x0, dtype=float)
    out = [x]
    for k in range(int(round(t_end / 0.1))):
        tau = _thrust_schedule(k * 0.1, positive)
        sol = solve_ivp(lambda _t, s, tau=tau: model.state_derivative(s, tau, current),
                        (0.0, 0.1), x, method='DOP853', rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def _rk4_solution(params, dt, substeps, t_end, current, nu_r0, positive=False):
    eta0 = [1, 2, 3, 0.1, 0.2]
    plant = Plant(params, dt=dt, substeps=substeps, eta0=eta0,
                  nu0=np.asarray(nu_r0) + VehicleModel.current_body(eta0, current),
                  current0=current)
    per = int(round(0.1 / dt))
    out = [np.r_[plant.state.eta, plant.state.nu_r]]
    for k in range(int(round(t_end / 0.1))):
        for _ in range(per):
            plant.step(_thrust_schedule(k * 0.1, positive), current)
        out.append(np.r_[plant.state.eta, plant.state.nu_r])
    return np.array(out)


def test_rk4_matches_solve_ivp_over_10_s():
    params = VehicleParams()
    current = np.array([0.1, -0.05, 0.02])
    x0 = np.r_[[1, 2, 3, 0.1, 0.2], [0.5, 0.1, -0.1, 0.02, 0.05]]
    ref = _reference_solution(params, x0, 10.0, current)
    rk4 = _rk4_solution(params, 0.01, 1, 10.0, current, x0[5:])
    assert np.abs(rk4 - ref).max() < 1e-6


def test_rk4_fourth_order_convergence():
    # |nu| in the quadratic damping has a kink at zero velocity that lowers the local order of
    # any one-step method; the order of the integrator itself is measured on the smooth model.
    params = VehicleParams(quadratic_damping=(0.0,) * 5)
    current = np.zeros(3)
    x0 = np.r_[[1, 2, 3, 0.1, 0.2], [0.8, 0.3, 0.3, 0.1, -0.2]]
    ref = _reference_solution(params, x0, 2.0, current, positive=True)[-1]
    errors = [np.abs(_rk4_solution(params, 0.1, n, 2.0, current, x0[5:], True)[-1] - ref).max()
              for n in (1, 2, 4)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)


def test_constant_current_carries_the_vehicle():
    current = np.array([0.2, -0.1, 0.05])
    plant = Plant(VehicleParams(), dt=0.1, eta0=[0, 0, 0, 0, 0.7], current0=current)
    assert_allclose(plant.state.nu, 0.0, atol=1e-15)      # starts at rest over ground
    for _ in range(6000):                                 # 600 s, 16 surge time constants
        s = plant.step(np.zeros(5), current)
    assert_allclose(s.nu_r, 0.0, atol=1e-6)               # drifting with the water
    ground_ned = rotation(s.eta[3], s.eta[4]) @ s.nu[:3]
    assert_allclose(ground_ned, current, atol=1e-6)


# -- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, pattern', [
    ({'mass': -1.0}, r'mass: expected a finite number > 0, got -1.0'),
    ({'mass': float('nan')}, r'mass: expected a finite number > 0, got NaN'),
    ({'added_mass': (1.0, 2.0)}, r'added_mass: expected shape \(5,\)'),
    ({'linear_damping': (-1.0, 0, 0, 0, 0)}, r'linear_damping: magnitudes must be >= 0'),
    ({'r_b': (0.0, 0.1, -0.02)}, r'r_b: y_B must be 0'),
    ({'coriolis': 'nope'}, r'coriolis: expected one of'),
])
def test_vehicle_params_errors(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        VehicleParams(**kwargs)


def test_vehicle_file_errors(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('vehicle:\n  mass: [1, 2\n')
    with pytest.raises(ConfigError, match=r'bad.yaml: malformed YAML at line \d+'):
        load_yaml(bad)
    neg = tmp_path / 'neg.yaml'
    neg.write_text('vehicle:\n  mass: -5\nthrusters: {}\n')
    with pytest.raises(ConfigError, match=r'neg.yaml: mass: expected a finite number > 0, '
                                          r'got -5.0'):
        load_vehicle_file(neg)
    typo = tmp_path / 'typo.yaml'
    typo.write_text('vehicle:\n  mas: 5\nthrusters: {}\n')
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['mas'\]"):
        load_vehicle_file(typo)
    with pytest.raises(ConfigError, match='cannot read'):
        load_yaml(tmp_path / 'missing.yaml')


def test_shipped_vehicle_file_is_table_1(repo_root):
    params, thrusters = load_vehicle_file(repo_root / 'config' / 'vehicle.yaml')
    assert params == VehicleParams(weight=1795.23, buoyancy=1795.23)
    assert thrusters['l_y'] == 0.8 and thrusters['t_max'] == [135.0] * 5


def test_plant_rejects_bad_input_and_keeps_state():
    plant = Plant(VehicleParams())
    plant.step([10, 0, 0, 0, 0])
    before = plant.state
    for bad in ([np.nan, 0, 0, 0, 0], [1, 2, 3]):
        with pytest.raises(ValueError, match='tau'):
            plant.step(bad)
    assert plant.state.t == before.t
    assert_allclose(plant.state.eta, before.eta)


def test_pitch_guard():
    plant = Plant(VehicleParams(), dt=0.01, eta0=[0, 0, 0, 1.45, 0], nu0=[0, 0, 0, 0.5, 0])
    with pytest.raises(PitchLimitExceeded, match='theta'):
        for _ in range(100):
            plant.step([0, 0, 0, 100, 0])
