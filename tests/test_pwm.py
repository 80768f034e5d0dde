"""Thrust <-> PWM mapping (auv_dynamics.thrust_table, auv_thrust_alloc.pwm) against analytic
cases."""

from graph_util import ROOT
import numpy as np
import pytest

from auv_dynamics.thrust_table import load_table, table_from_mapping, through_table, ThrustTable
from auv_thrust_alloc.pwm import PwmMap, slew

T200 = ROOT / 'config' / 'thrusters_t200_16v.yaml'


def linear_table(interpolation='linear'):
    """Dead band 1475-1525 us; 0.2 N/us forward, 0.1 N/us reverse (asymmetric)."""
    pwm = [1100.0, 1300.0, 1475.0, 1500.0, 1525.0, 1700.0, 1900.0]
    thrust = [-37.5, -17.5, 0.0, 0.0, 0.0, 35.0, 75.0]
    return ThrustTable(pwm, thrust, 16.0, interpolation, 'linear test table')


def analytic_pwm(t):
    """The exact inverse of :func:`linear_table`."""
    if t > 0:
        return 1525.0 + t / 0.2
    if t < 0:
        return 1475.0 + t / 0.1
    return 1500.0


def test_linear_table_inverts_exactly():
    table = linear_table()
    for t in np.linspace(-37.5, 75.0, 301):
        assert table.pwm_for(t) == pytest.approx(analytic_pwm(t), abs=1e-7)
    np.testing.assert_allclose(table.thrust_at([1200.0, 1600.0, 1800.0]),
                               [-27.5, 15.0, 55.0], atol=1e-9)
    assert table.dead_band == (1475.0, 1525.0)
    assert table.limits == (-37.5, 75.0)


def test_dead_band_and_neutral():
    table = load_table(str(T200))
    lo, hi = table.dead_band
    assert lo < 1500.0 < hi
    np.testing.assert_array_equal(table.thrust_at(np.linspace(lo, hi, 41)), 0.0)
    assert table.pwm_for(0.0) == 1500.0
    # any thrust other than zero leaves the dead band on its own side
    assert table.pwm_for(1e-6) > hi and table.pwm_for(-1e-6) < lo


def test_t200_table_asymmetric_and_monotone():
    table = load_table(str(T200))
    assert table.voltage == 16.0
    lo, hi = table.limits
    assert hi > -lo > 0.0                     # weaker in reverse
    p = np.linspace(1050.0, 1950.0, 9001)
    t = table.thrust_at(p)
    assert np.all(np.diff(t) >= 0.0)          # monotone between the points
    assert t[0] == lo and t[-1] == hi         # beyond the table: saturated


def test_round_trip_outside_dead_band():
    table = load_table(str(T200))
    lo, hi = table.dead_band
    pulses = np.concatenate([np.linspace(1100.0, lo - 0.01, 200),
                             np.linspace(hi + 0.01, 1900.0, 200)])
    back = table.pwm_for(table.thrust_at(pulses))
    np.testing.assert_allclose(back, pulses, atol=1e-6)
    thrusts = np.linspace(*table.limits, 333)
    np.testing.assert_allclose(table.thrust_at(table.pwm_for(thrusts)), thrusts, atol=1e-9)


def test_saturation_to_the_table():
    table = linear_table()
    assert table.pwm_for(500.0) == 1900.0 and table.pwm_for(-500.0) == 1100.0
    np.testing.assert_array_equal(table.saturate([-100.0, 3.0, 100.0]), [-37.5, 3.0, 75.0])


@pytest.mark.parametrize('change, match', [
    (dict(pwm=[1100, 1500, 1400, 1900]), 'strictly increasing'),
    (dict(thrust=[-10, 0, -1, 10]), 'must not decrease'),
    (dict(thrust=[-10, 1, 2, 10]), 'neutral'),
    (dict(thrust=[0, 0, 5, 10]), 'reverse and forward'),
    (dict(thrust=[-10, 0, float('nan'), 10]), 'finite'),
    (dict(voltage=0.0), 'voltage'),
    (dict(interpolation='cubic'), 'interpolation'),
    (dict(pwm=[1100, 1500]), 'length'),
])
def test_bad_tables_are_refused_by_name(change, match):
    data = dict(pwm=[1100, 1500, 1600, 1900], thrust=[-10, 0, 5, 10], voltage=16.0)
    if 'pwm' in change and len(change['pwm']) == 2:
        data['thrust'] = [-1, 0]
    data.update(change)
    with pytest.raises(ValueError, match=match):
        table_from_mapping(data, 'test.yaml')


def test_unknown_key_refused():
    with pytest.raises(ValueError, match="unknown key.*'volts'"):
        table_from_mapping(dict(pwm=[1, 2, 3], thrust=[-1, 0, 1], volts=1), 'x.yaml')


def test_slew_limit():
    np.testing.assert_array_equal(slew([1500.0, 1500.0], [1900.0, 1490.0], 40.0),
                                  [1540.0, 1490.0])
    table = linear_table()
    m = PwmMap([table] * 5, [1, 1, 1, 1, 1], [-90.0] * 5, [135.0] * 5, slew_rate=1000.0)
    pulses = [m.step([75.0, 0, 0, 0, -37.5], 0.1)[0] for _ in range(5)]
    # 100 us per 0.1 s step, to 1900 (4 steps) and 1100 (4 steps), then held
    np.testing.assert_allclose([p[0] for p in pulses], [1600, 1700, 1800, 1900, 1900])
    np.testing.assert_allclose([p[4] for p in pulses], [1400, 1300, 1200, 1100, 1100])
    np.testing.assert_array_equal(m.neutral_now(), 1500.0)


def test_map_direction_limits_and_saturation_flags():
    table = linear_table()
    m = PwmMap([table] * 5, [1, -1, 1, 1, 1], [-30.0] * 5, [135.0] * 5, slew_rate=np.inf)
    # reversed thruster: a +setpoint runs its reverse branch, so it is limited by 37.5 N
    np.testing.assert_array_equal(m.lo, [-30.0, -30.0, -30.0, -30.0, -30.0])
    np.testing.assert_array_equal(m.hi, [75.0, 37.5, 75.0, 75.0, 75.0])
    pulses, applied, sat = m.step([10.0, 10.0, 100.0, -100.0, 0.0], 0.01)
    np.testing.assert_allclose(pulses, [1575.0, 1375.0, 1900.0, 1175.0, 1500.0])
    np.testing.assert_allclose(applied, [10.0, 10.0, 75.0, -30.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(sat, [False, False, True, True, False])
    with pytest.raises(ValueError, match='directions'):
        PwmMap([table] * 5, [1, 0, 1, 1, 1], [-30.0] * 5, [135.0] * 5, 1.0)


@pytest.mark.parametrize('interpolation', ['linear', 'pchip'])
def test_scalar_path_equals_vector_path(interpolation):
    table = load_table(str(T200)) if interpolation == 'pchip' else linear_table()
    p = np.linspace(1050.0, 1950.0, 1801)
    np.testing.assert_allclose([table.thrust_at_scalar(v) for v in p], table.thrust_at(p),
                               rtol=0, atol=1e-12)


def test_through_table_is_identity_within_limits_and_saturates_beyond():
    table = load_table(str(T200))
    inside = np.linspace(-40.21, 51.48, 97)
    np.testing.assert_allclose(through_table(table, inside), inside, atol=1e-9)
    np.testing.assert_allclose(through_table(table, [-135.0, 135.0]), [-40.21, 51.48])
