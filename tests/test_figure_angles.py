"""The tracking figure draws angles continuous, the actual one on the reference's branch.

Oracle: synthetic runs whose unwrapped truth is known (a reference yaw that winds past +-pi,
stored wrapped as a quaternion round trip would give it, and a vehicle heading that starts
reversed and converges).
"""

import numpy as np
from numpy.testing import assert_allclose

from auv_bringup.figures import display_error, plot_tracking
from auv_bringup.run_alignment import RunData


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _run(t, eta, eta_ref):
    n = t.size
    nan = np.full((n, 5), np.nan)
    return RunData(path='memory', stamps_ns=np.round(t * 1e9).astype(np.int64), t=t, eta=eta,
                   nu=np.zeros((n, 5)), eta_ref=eta_ref, eta_ref_dot=nan, v_cmd=nan,
                   tau_cmd=nan, thrust=nan, thrust_saturated=nan,
                   current=np.full((n, 3), np.nan), wrench_dist=nan,
                   disturbance_estimate=nan)


T = np.round(np.arange(0, 100.01, 0.01), 2)


def test_yaw_error_is_continuous_where_the_wrapped_curves_jump(tmp_path):
    psi_ref = 0.1 * T + 3.0                      # winds past +pi at t = 1.4 s, 7 turns
    err_true = 2.8 * np.exp(-T / 10.0)           # starts almost reversed, converges
    eta_ref = np.zeros((T.size, 5))
    eta = np.zeros((T.size, 5))
    eta_ref[:, 4] = _wrap(psi_ref)
    eta[:, 4] = _wrap(psi_ref + err_true)
    run = _run(T, eta, eta_ref)
    err = display_error(run)
    assert_allclose(err[:, 4], err_true, atol=1e-9)
    assert np.max(np.abs(np.diff(err[:, 4]))) < 0.05       # no 2 pi step in the error curve
    # the wrapped inputs do jump: the test would catch a figure that plots them as they are
    assert np.max(np.abs(np.diff(eta[:, 4]))) > 6.0
    assert plot_tracking(run, tmp_path / 'tracking.png').stat().st_size > 0


def test_a_full_turn_of_the_vehicle_stays_visible():
    # the vehicle makes one extra turn between t = 70 s and 80 s: ssa would hide it
    extra = 2.0 * np.pi * np.clip((T - 70.0) / 10.0, 0.0, 1.0)
    eta_ref = np.zeros((T.size, 5))
    eta = np.zeros((T.size, 5))
    eta[:, 4] = _wrap(extra)
    err = display_error(_run(T, eta, eta_ref))
    assert_allclose(err[:, 4], extra, atol=1e-9)
    assert np.ptp(err[:, 4]) > 6.0
