"""auv_dynamics.thrusters: the plant's thruster model (geometry, limits, setpoints -> wrench).

Oracles: the wrench of single thrusters worked out by hand from the geometry of spec 4.1
(a sway thruster at x = +l_y pushing +y gives Y = T and N = +l_y T; a heave thruster at
x = +l_z pushing +z (down) gives Z = T and M = -l_z T), the clip to the limits elementwise,
and the thrust table's own forward/inverse maps.
"""

from graph_util import ROOT
import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from auv_dynamics.thrust_table import load_table
from auv_dynamics.thrusters import (
    allocation_matrix,
    T_MAX,
    T_MIN,
    thruster_geometry,
    ThrusterGeometry,
    ThrusterModel,
)

T200 = ROOT / 'config' / 'thrusters_t200_16v.yaml'


@pytest.mark.parametrize('i, thrust, tau', [
    (0, 10.0, [10.0, 0, 0, 0, 0]),                     # surge on the centre line
    (1, 10.0, [0, 10.0, 0, 0, 0.5 * 10.0]),            # sway fwd, x = +0.5: N = +x T
    (2, 10.0, [0, 10.0, 0, 0, -0.5 * 10.0]),           # sway aft, x = -0.5
    (3, 10.0, [0, 0, 10.0, -0.7 * 10.0, 0]),           # heave fwd, x = +0.7: M = -x T
    (4, -10.0, [0, 0, -10.0, -0.7 * 10.0, 0]),         # heave aft pushing up, x = -0.7
])
def test_single_thruster_wrench(i, thrust, tau):
    model = ThrusterModel(ThrusterGeometry(l_y=0.5, l_z=0.7))
    setpoints = np.zeros(5)
    setpoints[i] = thrust
    applied, wrench = model.apply(setpoints)
    assert_array_equal(applied, setpoints)
    assert_allclose(wrench, tau, atol=1e-15)
    assert_allclose(allocation_matrix(0.5, 0.7) @ setpoints, tau, atol=1e-15)


def test_setpoints_are_clipped_to_the_limits_before_the_matrix():
    geometry = ThrusterGeometry(t_min=(-90.0, -50.0, -90.0, -90.0, -10.0),
                                t_max=(135.0, 135.0, 20.0, 135.0, 135.0))
    model = ThrusterModel(geometry)
    applied, wrench = model.apply([200.0, -60.0, 30.0, 5.0, -11.0])
    assert applied.tolist() == [135.0, -50.0, 20.0, 5.0, -10.0]
    assert_allclose(wrench, allocation_matrix(0.8, 0.8) @ applied, rtol=0, atol=0)


def test_defaults_are_the_paper_limits():
    g = ThrusterGeometry()
    assert (T_MIN, T_MAX) == (-90.0, 135.0)
    assert g.t_min == (-90.0,) * 5 and g.t_max == (135.0,) * 5 and (g.l_y, g.l_z) == (0.8, 0.8)


def test_table_gives_the_thrust_of_the_pulse():
    table = load_table(str(T200))
    model = ThrusterModel(ThrusterGeometry(), table)
    lo, hi = table.limits
    applied, wrench = model.apply([0.5 * hi, 1000.0, -1000.0, 0.0, 0.5 * lo])
    # within the table: the setpoint itself; beyond it: the table's end thrust
    assert_allclose(applied, [0.5 * hi, hi, lo, 0.0, 0.5 * lo], rtol=1e-9, atol=1e-9)
    assert_allclose(wrench, allocation_matrix(0.8, 0.8) @ applied, rtol=0, atol=0)


def test_geometry_from_the_vehicle_section():
    g = thruster_geometry({'l_y': 0.6, 't_max': [100.0] * 5})
    assert (g.l_y, g.l_z, g.t_max) == (0.6, 0.8, (100.0,) * 5)
    with pytest.raises(ValueError, match=r"thrusters: unknown key\(s\) \['lx'\]"):
        thruster_geometry({'lx': 1.0})
    with pytest.raises(ValueError, match=r"thruster 1 \('sway_fwd'\) needs t_min\[1\] < 0"):
        ThrusterGeometry(t_min=(-90.0, 1.0, -90.0, -90.0, -90.0))
    with pytest.raises(ValueError, match=r'l_z: .*singular allocation matrix'):
        ThrusterGeometry(l_z=0.0)
