"""The velocity loop's water-current observer (issue 14) against the plant's own current.

Oracle: the simulated plant integrates the water-relative dynamics with a current it is
given (``Plant.step(tau, current_ned)``); the observer sees only what a controller sees (the
ground velocity of the odometry and the force it commanded) and must recover that current.
The law's use of the estimate is checked against the model terms it must shift, and the
envelope's barrier lead against its formula.
"""

import math

import numpy as np
import pytest

from auv_dynamics.model import VehicleModel
from auv_dynamics.params import load_vehicle_file
from auv_dynamics.plant import Plant
from auv_msgs_py.install_paths import default_config_path
from auv_velocity_ntsmc.current_observer import CurrentObserver, CurrentObserverConfig
from auv_velocity_ntsmc.loop import VelocityLoop, VelocitySettings
from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController

TRUTH, _ = load_vehicle_file(default_config_path('auv_dynamics', 'vehicle.yaml'))
DT = 0.01


def forces(t, state):
    """Forces that keep the vehicle moving and turning (about 0.5-1 m/s), with a pitch PD
    against the Munk moment (open loop the vehicle pitches over)."""
    theta, q = float(state.eta[3]), float(state.nu[3])
    return np.array([60.0 + 30.0 * math.sin(0.2 * t), 40.0 * math.sin(0.13 * t),
                     30.0 * math.cos(0.17 * t), -300.0 * theta - 150.0 * q,
                     6.0 * math.sin(0.05 * t)])


DEFAULT = CurrentObserverConfig()


def observe(current_of_t, seconds, config=DEFAULT, params=TRUTH):
    """Run the plant under ``forces`` and the observer beside it (nominal model ``params``);
    returns the times, the estimates (N, 3) and the true currents (N, 3)."""
    plant = Plant(TRUTH, dt=DT, current0=current_of_t(0.0))
    obs = CurrentObserver(VehicleModel(params), config)
    state = plant.state
    times, est, true = [], [], []
    for n in range(int(round(seconds / DT))):
        t = n * DT
        obs.update(DT, np.asarray(state.eta), np.asarray(state.nu))
        tau = forces(t, state)
        obs.applied(tau)
        times.append(t)
        est.append(obs.current_ned.copy())
        true.append(np.asarray(current_of_t(t), dtype=float))
        state = plant.step(tau, current_of_t(t))
    return np.array(times), np.array(est), np.array(true)


def test_a_constant_current_is_recovered():
    current = np.array([-0.35, 0.25, 0.05])
    t, est, _ = observe(lambda _t: current, 60.0)
    late = t >= 30.0
    assert np.max(np.abs(est[late] - current)) < 0.01
    early_error = np.linalg.norm(est[t < 1.0] - current, axis=1).max()
    assert early_error > 0.3                     # it had something to learn


def test_still_water_stays_still():
    t, est, _ = observe(lambda _t: np.zeros(3), 60.0)
    assert np.max(np.abs(est)) < 1e-4      # the one-step model's second-order residual


def test_the_estimate_follows_a_step_of_the_current():
    """A step moves the ground velocity at once (an acceleration spike of kinematics, which
    the residual clip keeps from being read through the damping); the estimate then settles
    on the new current."""
    def current(t):
        return np.array([0.2, 0.0, 0.0]) if t < 30.0 else np.array([-0.3, 0.2, 0.0])
    t, est, true = observe(current, 90.0)
    before, after = (t > 20.0) & (t < 30.0), t >= 70.0
    assert np.max(np.abs(est[before] - true[before])) < 0.02
    assert np.max(np.abs(est[after] - true[after])) < 0.02
    assert np.max(np.linalg.norm(est, axis=1)) < 0.6       # no overshoot beyond the step


def test_a_wrong_nominal_model_biases_but_bounds_the_estimate():
    current = np.array([0.3, -0.2, 0.0])
    wrong = TRUTH.with_model_error(1.2, 0.8)
    cfg = CurrentObserverConfig(max_speed=1.0)
    t, est, _ = observe(lambda _t: current, 60.0, cfg, params=wrong)
    late = t >= 30.0
    assert np.all(np.linalg.norm(est, axis=1) <= 1.0 + 1e-12)
    assert np.max(np.abs(est[late] - current)) < 0.25       # biased, not lost


def test_restart_keeps_the_estimate_and_reset_forgets_it():
    current = np.array([0.3, 0.0, 0.0])
    plant = Plant(TRUTH, dt=DT, current0=current)
    obs = CurrentObserver(VehicleModel(TRUTH), CurrentObserverConfig())
    state = plant.state
    for n in range(2000):
        obs.update(DT, np.asarray(state.eta), np.asarray(state.nu))
        tau = forces(n * DT, state)
        obs.applied(tau)
        state = plant.step(tau, current)
    learned = obs.current_ned.copy()
    assert learned[0] > 0.2
    obs.restart()
    nu_c = obs.update(DT, np.asarray(state.eta), np.asarray(state.nu))   # no previous sample
    assert np.array_equal(obs.current_ned, learned)
    rot = VehicleModel.current_body(np.asarray(state.eta), learned)
    np.testing.assert_allclose(nu_c, rot, atol=1e-15)
    obs.reset()
    assert np.array_equal(obs.current_ned, np.zeros(3))


@pytest.mark.parametrize('field', ['time_constant', 'max_speed', 'min_speed', 'max_residual'])
@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan'), float('inf')])
def test_bad_settings_are_refused_by_name(field, bad):
    with pytest.raises(ValueError, match=field):
        CurrentObserverConfig(**{field: bad})


def test_only_the_ntsmc_law_takes_the_observer():
    with pytest.raises(ValueError, match='current_observer'):
        VelocitySettings(law='smc', nominal=TRUTH, current_observer=CurrentObserverConfig())
    with_obs = VelocityLoop(VelocitySettings(nominal=TRUTH,
                                             current_observer=CurrentObserverConfig()))
    without = VelocityLoop(VelocitySettings(nominal=TRUTH))
    eta, nu, cmd = np.zeros(5), np.array([0.5, 0.0, 0.0, 0.0, 0.0]), np.full(5, 0.1)
    _, status = with_obs.update(0, eta, nu, cmd)
    assert np.array_equal(status['current_estimate'], np.zeros(3))
    _, status = without.update(0, eta, nu, cmd)
    assert np.all(np.isnan(status['current_estimate']))


def test_the_law_evaluates_its_model_terms_at_the_relative_velocity():
    """``tau_c`` is linear in the model terms: shifting them to ``nu - nu_c`` changes
    ``tau_c`` by exactly ``n(eta, nu - nu_c) - n(eta, nu)``; a zero current changes nothing."""
    model = VehicleModel(TRUTH)
    rng = np.random.default_rng(5)
    for _ in range(20):
        eta = rng.normal(size=5) * [5, 5, 5, 0.3, 2]
        nu = rng.normal(size=5) * [0.8, 0.4, 0.4, 0.1, 0.1]
        v_d, v_d_dot = nu + rng.normal(size=5) * 0.05, rng.normal(size=5) * 0.1
        nu_c = np.zeros(5)
        nu_c[:3] = rng.normal(size=3) * 0.4
        results = []
        for cur in (None, np.zeros(5), nu_c):
            law = NtsmcController(NtsmcConfig(linear_zone=0.5), model)
            results.append(law.step(DT, eta, nu, v_d, v_d_dot, current_body=cur))
        plain, zero, shifted = results
        assert np.array_equal(plain.tau_unsaturated, zero.tau_unsaturated)
        np.testing.assert_allclose(shifted.tau_unsaturated - plain.tau_unsaturated,
                                   model.n(eta, nu - nu_c) - model.n(eta, nu),
                                   rtol=1e-12, atol=1e-9)


def test_the_pitch_barrier_leads_by_the_pitch_rate():
    from auv_guidance_mpc.envelope import PitchEnvelope

    env = PitchEnvelope(0.5, 1.0, pitch_lead=0.6)
    for theta, q in ((0.2, 0.3), (-0.4, -0.2), (0.1, -0.5)):
        up = env.apply([0.0, 0.0, 0.0, 0.45, 0.0], theta, q=q)[3]
        down = env.apply([0.0, 0.0, 0.0, -0.45, 0.0], theta, q=q)[3]
        lead = theta + 0.6 * q
        assert up == pytest.approx(min(0.45, 1.0 * (0.5 - lead)))
        assert down == pytest.approx(max(-0.45, -1.0 * (0.5 + lead)))
    plain = PitchEnvelope(0.5, 1.0)
    assert plain.apply([0.0, 0.0, 0.0, 0.45, 0.0], 0.2, q=0.3)[3] == pytest.approx(0.3)
    with pytest.raises(ValueError, match='pitch_lead'):
        PitchEnvelope(0.5, 1.0, pitch_lead=-0.1)
    with pytest.raises(ValueError, match='theta, q'):
        env.apply(np.zeros(5), 0.1, q=float('nan'))
