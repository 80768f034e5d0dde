"""The NTSMC linear zone (an improvement over the paper): no sampled-data chatter."""

import numpy as np
from numpy.testing import assert_allclose
import pytest
from velocity_util import closed_loop

from auv_dynamics.model import VehicleModel
from auv_dynamics.params import VehicleParams
from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
from auv_velocity_ntsmc.sig import sig


def step_response(linear_zone, steps=1500, dt=0.01):
    ctrl = NtsmcController(NtsmcConfig(linear_zone=linear_zone), VehicleModel(VehicleParams()))
    log = closed_loop(ctrl, [0.5, 0.0, 0.0, 0.0, 0.05], steps * dt, dt=dt)
    return log['e'], log['tau']

def test_linear_zone_removes_the_force_chatter_without_losing_accuracy(report):
    e0, tau0 = step_response(0.0)
    e1, tau1 = step_response(0.5)
    window = slice(1000, None)                                 # t in [10, 15] s
    chatter0 = np.abs(np.diff(tau0[window], axis=0)).max(axis=0)[[0, 4]]
    chatter1 = np.abs(np.diff(tau1[window], axis=0)).max(axis=0)[[0, 4]]
    err0 = np.abs(e0[window]).max(axis=0)[[0, 4]]
    err1 = np.abs(e1[window]).max(axis=0)[[0, 4]]
    assert np.all(chatter0 > 1.0)                              # the paper law chatters
    assert np.all(chatter1 < 1e-3 * chatter0)                  # ... the linear zone does not
    assert np.all(err1 <= err0)                                # and tracks no worse
    report('NTSMC step surge/yaw, t in [10,15] s', {
        'max_dtau_paper_N': float(chatter0[0]), 'max_dtau_linear_zone_N': float(chatter1[0]),
        'max_err_paper': float(err0[0]), 'max_err_linear_zone': float(err1[0])})


def test_terminal_term_is_continuous_and_linear_inside_the_zone():
    ctrl = NtsmcController(NtsmcConfig(linear_zone=0.5), VehicleModel(VehicleParams()))
    dt, p = 0.01, 5.0 / 3.0
    c = np.array(ctrl.config.delta) * 3.0 / 5.0
    e0 = (0.5 / (dt * c)) ** (-1.0 / (p - 1.0))
    z = ctrl.zone_edge(dt)
    assert_allclose(z, e0, rtol=1e-13)
    for sign in (1.0, -1.0):
        inside = ctrl._terminal(sign * e0 * (1 - 1e-12), z)
        outside = ctrl._terminal(sign * e0 * (1 + 1e-12), z)
        assert_allclose(inside, outside, rtol=1e-9)
        assert_allclose(outside, sig(sign * e0, 2.0 - p), rtol=1e-9)
    half = ctrl._terminal(0.5 * e0, z)
    assert_allclose(half, 0.5 * ctrl._terminal(e0 * (1 - 1e-15), z), rtol=1e-9)
    # the discrete gain asked for: dt c times the controller's own slope inside the zone
    slope = ctrl._terminal(0.25 * z, z) / (0.25 * z)
    assert_allclose(dt * c * slope, 0.5, rtol=1e-12)
    off = NtsmcController(NtsmcConfig(), VehicleModel(VehicleParams()))
    assert_allclose(off.zone_edge(dt), 0.0, atol=0.0)
    assert_allclose(off._terminal(0.3 * e0, off.zone_edge(dt)), sig(0.3 * e0, 2.0 - p))


@pytest.mark.parametrize('value', [-0.1, 2.0, float('nan'), True])
def test_linear_zone_range(value):
    with pytest.raises(ValueError, match='linear_zone'):
        NtsmcConfig(linear_zone=value)
