"""Tests of auv_dynamics.disturbance (MODEL_SPEC section 3)."""

import math
import os
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from auv_dynamics.disturbance import (
    CompositeDisturbance,
    ConstantCurrent,
    DisturbanceSample,
    GaussMarkovCurrent,
    hold_index,
    make_disturbance,
    NoDisturbance,
    RandomCurrent,
    WaveCurrent,
    WrenchPulses,
)

W1 = np.array([10.0, 0.0, -5.0, 1.0, 2.0])  # [N, N, N, N m, N m]
W2 = np.array([0.0, 3.0, 0.0, 0.0, -4.0])


def currents(model, times):
    return np.array([model.sample(t).current_ned for t in times])


# --- sample and time checks ------------------------------------------------------------

def test_sample_is_read_only_and_checked():
    s = DisturbanceSample([1.0, 2.0, 3.0], np.zeros(5))
    assert s.current_ned.shape == (3,) and s.wrench.shape == (5,)
    with pytest.raises(ValueError, match='read-only'):
        s.current_ned[0] = 0.0
    with pytest.raises(ValueError, match=r'wrench: expected shape \(5,\), got shape \(6,\)'):
        DisturbanceSample(np.zeros(3), np.zeros(6))


@pytest.mark.parametrize('t', [-0.1, math.nan, math.inf])
def test_bad_time_rejected(t):
    with pytest.raises(ValueError, match=r't: expected a finite number >= 0 \[s\], '
                                         r'got (-0.1|NaN|Inf)'):
        RandomCurrent().sample(t)


def test_no_disturbance_is_zero():
    s = NoDisturbance().sample(12.3)
    assert_array_equal(s.current_ned, 0.0)
    assert_array_equal(s.wrench, 0.0)


def test_hold_index_puts_multiples_of_the_period_in_their_interval():
    assert [hold_index(t, 0.1) for t in (0.0, 0.0999, 0.1, 0.3, 0.7, 3 * 0.1)] == \
        [0, 0, 1, 3, 7, 3]


# --- random current ------------------------------------------------------------------------

def test_random_current_is_a_pure_function_of_seed_and_index():
    model = RandomCurrent(amplitude=0.2, period=0.5, seed=7)
    for k in (0, 1, 123):
        expected = 0.2 * np.random.default_rng([7, k]).random(3)
        assert_array_equal(model.sample(0.5 * k + 0.25).current_ned, expected)
    assert_array_equal(model.sample(1.0).wrench, 0.0)


def test_random_current_range_hold_and_change():
    model = RandomCurrent(amplitude=0.1, period=0.1, seed=0)
    held = currents(model, np.arange(1000) * 0.1)
    assert np.all(held >= 0.0) and np.all(held <= 0.1)
    for frac in (0.25, 0.5, 0.999):  # constant over each hold period
        assert_array_equal(currents(model, (np.arange(1000) + frac) * 0.1), held)
    assert np.all(np.diff(held, axis=0) != 0.0)  # a new value on every axis each period


def test_random_current_reproducible_and_order_independent():
    times = np.random.default_rng(42).uniform(0.0, 100.0, size=200)
    forward = currents(RandomCurrent(seed=3), times)
    order = np.argsort(-times)
    backward = currents(RandomCurrent(seed=3), times[order])
    assert_array_equal(backward, forward[order])
    assert not np.allclose(currents(RandomCurrent(seed=4), times), forward)


def test_random_current_mean():
    # 1000 periods x 3 axes of U[0, A]: each axis mean has std A / sqrt(12 * 1000) = 0.0091 A.
    # A 4-sigma band (0.037 A) fails with probability ~6e-5 per axis for an arbitrary seed.
    amplitude, n = 0.1, 1000
    values = currents(RandomCurrent(amplitude=amplitude, seed=11), (np.arange(n) + 0.5) * 0.1)
    tol = 4.0 * amplitude / math.sqrt(12.0 * n)
    assert_allclose(values.mean(axis=0), amplitude / 2.0, atol=tol)


# --- wave and constant current -------------------------------------------------------------

def test_wave_current_formula_and_period():
    model = WaveCurrent()
    t = np.linspace(0.0, 64.0, 1001)
    expected = 0.1 * np.sin(np.pi / 8.0 * t) + 0.1
    assert_allclose(currents(model, t), np.repeat(expected[:, None], 3, axis=1), atol=1e-15)
    assert_allclose(currents(model, t + 16.0), currents(model, t), atol=1e-12)
    assert not np.allclose(currents(model, t + 8.0), currents(model, t))
    values = currents(model, t)
    assert values.min() >= 0.0 and values.max() <= 0.2 + 1e-15


def test_constant_current():
    s = ConstantCurrent(velocity=[0.2, -0.1, 0.05]).sample(3.0)
    assert_array_equal(s.current_ned, [0.2, -0.1, 0.05])
    assert_array_equal(s.wrench, 0.0)


# --- Gauss-Markov current ------------------------------------------------------------------

def test_gauss_markov_statistics():
    mean, sigma = np.array([0.1, -0.05, 0.0]), np.array([0.05, 0.1, 0.02])
    period, tau, n, burn = 0.1, 0.2, 100_000, 50
    model = GaussMarkovCurrent(mean=mean, sigma=sigma, tau=tau, period=period, seed=5)
    a = math.exp(-period / tau)  # 0.607
    assert model.a == pytest.approx(a)
    # x_0 = mean; after `burn` steps the variance sigma^2 (1 - a^(2 burn)) is stationary.
    x = currents(model, (np.arange(n + burn) + 0.5) * period)[burn:]
    # Standard errors of an AR(1) sample of size n (Bartlett's formulas):
    #   mean: sigma sqrt((1 + a) / ((1 - a) n))                           = 0.0064 sigma
    #   std (relative): sqrt((1 + a^2) / (2 (1 - a^2) n))                   = 0.0033
    #   lag-1 autocorrelation: sqrt((1 - a^2) / n)                          = 0.0025
    # Each check uses 4 standard errors.
    se_mean = sigma * math.sqrt((1 + a) / ((1 - a) * n))
    se_std = math.sqrt((1 + a ** 2) / (2 * (1 - a ** 2) * n))
    se_rho = math.sqrt((1 - a ** 2) / n)
    assert np.all(np.abs(x.mean(axis=0) - mean) <= 4 * se_mean)
    assert_allclose(x.std(axis=0), sigma, rtol=4 * se_std)
    dev = x - x.mean(axis=0)
    rho = (dev[1:] * dev[:-1]).sum(axis=0) / (dev * dev).sum(axis=0)
    assert_allclose(rho, a, atol=4 * se_rho)


def test_gauss_markov_start_hold_and_query_pattern():
    kwargs = {'mean': 0.1, 'sigma': 0.05, 'tau': 2.0, 'period': 0.1, 'seed': 9}
    model = GaussMarkovCurrent(**kwargs)
    assert_array_equal(model.sample(0.0).current_ned, 0.1)  # x_0 = mean
    assert_array_equal(model.sample(0.0999).current_ned, 0.1)
    step = currents(model, np.arange(1, 10_001) * 0.1)  # crosses a draw batch boundary
    assert_array_equal(model.sample(1000.05).current_ned, step[-1])  # held
    jump = GaussMarkovCurrent(**kwargs).sample(1000.0).current_ned
    assert_array_equal(jump, step[-1])  # same value whatever the earlier queries


def test_gauss_markov_monotone_queries_and_reset():
    model = GaussMarkovCurrent(seed=1)
    first = currents(model, [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match='t must be non-decreasing'):
        model.sample(0.9)
    model.reset()
    assert_array_equal(currents(model, [0.0, 0.5, 1.0]), first)


def test_gauss_markov_zero_sigma_stays_at_mean():
    model = GaussMarkovCurrent(mean=[0.1, 0.2, 0.3], sigma=0.0, seed=2)
    assert_array_equal(model.sample(50.0).current_ned, [0.1, 0.2, 0.3])


# --- pulses and composition ----------------------------------------------------------------

def test_pulses_on_off_and_overlap():
    model = WrenchPulses(((1.0, 2.0, W1), {'t_start': 2.5, 'duration': 1.0, 'wrench': W2}))
    expected = {0.0: 0, 0.999: 0, 1.0: W1, 2.4: W1, 2.5: W1 + W2, 2.999: W1 + W2,
                3.0: W2, 3.49: W2, 3.5: 0, 10.0: 0}
    for t, wrench in expected.items():
        s = model.sample(t)
        assert_array_equal(s.wrench, np.broadcast_to(wrench, (5,)), err_msg=f't = {t}')
        assert_array_equal(s.current_ned, 0.0)


def test_composite_adds_and_resets():
    parts = (RandomCurrent(seed=1), WaveCurrent(), WrenchPulses(((0.0, 1.0, W1),)),
             GaussMarkovCurrent(seed=3))
    model = CompositeDisturbance(parts)
    s = model.sample(0.5)
    fresh = (*parts[:3], GaussMarkovCurrent(seed=3))
    assert_allclose(s.current_ned, sum(p.sample(0.5).current_ned for p in fresh), atol=1e-15)
    assert_array_equal(s.wrench, W1)
    model.reset()  # the Gauss-Markov part restarts at its mean (0) and accepts t = 0 again
    assert_allclose(model.sample(0.0).current_ned,
                    parts[0].sample(0.0).current_ned + parts[1].sample(0.0).current_ned)
    with pytest.raises(TypeError, match=r'models\[0\] must be a DisturbanceModel'):
        CompositeDisturbance(('random',))


# --- factory -------------------------------------------------------------------------------

def test_make_disturbance_builds_models():
    assert make_disturbance({'kind': 'none'}) == NoDisturbance()
    assert make_disturbance({'kind': 'random', 'amplitude': 0.2, 'period': 0.5, 'seed': 3}) \
        == RandomCurrent(0.2, 0.5, 3)
    assert make_disturbance({'kind': 'wave_current'}) == WaveCurrent()
    assert make_disturbance({'kind': 'wave', 'offset': 0.0}) == WaveCurrent(offset=0.0)
    assert make_disturbance({'kind': 'constant', 'velocity': [0, 1, 0]}) \
        == ConstantCurrent((0.0, 1.0, 0.0))
    gm = make_disturbance({'kind': 'gauss_markov', 'mean': [0, 0, 0.1], 'tau': 5.0})
    assert isinstance(gm, GaussMarkovCurrent) and gm.tau == 5.0
    pulses = [[1.0, 2.0, W1.tolist()]]
    assert make_disturbance({'kind': 'pulses', 'pulses': pulses}) == WrenchPulses(pulses)
    assert make_disturbance({'kind': 'none', 'pulses': []}) == NoDisturbance()
    combined = make_disturbance({'kind': 'random', 'seed': 2, 'pulses': pulses})
    assert combined == CompositeDisturbance((RandomCurrent(seed=2), WrenchPulses(pulses)))
    assert_array_equal(combined.sample(1.5).wrench, W1)


NAN = float('nan')
W0 = [0.0] * 5


@pytest.mark.parametrize('spec, match', [
    ({'amplitude': 0.1}, r"spec needs the key 'kind' \(one of: none, random, wave"),
    ({'kind': 'storm'}, r"unknown disturbance kind 'storm'; allowed kinds: none, random, "
                        r'wave, wave_current, constant, gauss_markov, pulses'),
    ({'kind': None}, r'unknown disturbance kind None'),
    ({'kind': 'random', 'omega': 1.0}, r"unknown key\(s\) 'omega' for disturbance kind "
                                       r"'random'; allowed keys: kind, amplitude, period, "
                                       r'seed, pulses'),
    ({'kind': 'wave', 'frame': 'ned'}, r"unknown key\(s\) 'frame' .*allowed keys: kind, "
                                       r'amplitude, omega, offset, pulses'),
    ({'kind': 'random', 'amplitude': -0.1},
     r'amplitude: expected a finite number >= 0 \[m/s\], got -0.1'),
    ({'kind': 'random', 'amplitude': NAN},
     r'amplitude: expected a finite number >= 0 \[m/s\], got NaN'),
    ({'kind': 'random', 'amplitude': 'big'}, r"amplitude: expected a number \[m/s\], got 'big'"),
    ({'kind': 'random', 'period': 0.0}, r'period: expected a finite number > 0 \[s\], got 0.0'),
    ({'kind': 'random', 'seed': -1}, r'seed must be an integer >= 0'),
    ({'kind': 'random', 'seed': 1.5}, r'seed must be an integer >= 0'),
    ({'kind': 'wave', 'omega': 0.0}, r'omega: expected a finite number > 0 \[rad/s\], got 0.0'),
    ({'kind': 'wave', 'offset': math.inf}, r'offset: expected a finite number \[m/s\], got Inf'),
    ({'kind': 'constant'}, r"kind 'constant' needs the key 'velocity'"),
    ({'kind': 'constant', 'velocity': [1.0, 2.0]},
     r'velocity: expected shape \(3,\) \[m/s\], got shape \(2,\)'),
    ({'kind': 'constant', 'velocity': [0.0, NAN, 0.0]},
     r'velocity: expected .* finite numbers \[m/s\], got NaN at index 1'),
    ({'kind': 'gauss_markov', 'tau': 0.0}, r'tau: expected a finite number > 0 \[s\], got 0.0'),
    ({'kind': 'gauss_markov', 'sigma': [-0.1, 0.0, 0.0]},
     r'sigma: expected a scalar or shape \(3,\) with every entry >= 0 \[m/s\], '
     r'got -0.1 at index 0'),
    ({'kind': 'gauss_markov', 'mean': [0.0, 0.0]},
     r'mean: expected a scalar or shape \(3,\) \[m/s\], got shape \(2,\)'),
    ({'kind': 'gauss_markov', 'period': -1.0},
     r'period: expected a finite number > 0 \[s\], got -1.0'),
    ({'kind': 'pulses'}, r"kind 'pulses' needs the key 'pulses'"),
    ({'kind': 'pulses', 'pulses': 'abc'}, r'pulses must be a sequence'),
    ({'kind': 'pulses', 'pulses': [(0.0, 1.0)]}, r'pulses\[0\] must be \(t_start, duration'),
    ({'kind': 'none', 'pulses': [(0.0, 1.0, [1.0, 2.0])]},
     r'pulses\[0\]\.wrench: expected shape \(5,\) \[N, N, N, N m, N m\], got shape \(2,\)'),
    ({'kind': 'none', 'pulses': [(0.0, 0.0, W0)]}, r'pulses\[0\]\.duration: expected a finite '
                                                   r'number > 0 \[s\], got 0.0'),
    ({'kind': 'none', 'pulses': [(-1.0, 1.0, W0)]},
     r'pulses\[0\]\.t_start: expected a finite number >= 0'),
    ({'kind': 'none', 'pulses': [{'t_start': 0.0, 'wrench': W0}]},
     r'pulses\[0\] must have exactly the keys'),
])
def test_make_disturbance_errors(spec, match):
    with pytest.raises(ValueError, match=match):
        make_disturbance(spec)


def test_make_disturbance_needs_a_mapping():
    with pytest.raises(TypeError, match='spec must be a mapping'):
        make_disturbance([('kind', 'none')])


def test_library_does_not_import_ros():
    code = ('import sys; import auv_dynamics.disturbance; '
            'assert "rclpy" not in sys.modules')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, '-c', code], check=True, env=env)
