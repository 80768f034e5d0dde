"""The velocity loop restarting after a gap in its input (latest command mode)."""

import numpy as np
from numpy.testing import assert_allclose

from auv_velocity_ntsmc.loop import VelocityLoop, VelocitySettings

NS = 1_000_000_000
CMD = np.array([0.1, 0.0, 0.0, 0.0, 0.0])       # small: the output box is not reached


def _run(resume):
    loop = VelocityLoop(VelocitySettings())
    eta, nu = np.zeros(5), np.zeros(5)
    loop.update(0, eta, nu, CMD)
    loop.update(NS // 100, eta, nu, CMD)
    if resume:
        loop.resume(nu)
    loop.update(10 * NS, eta, nu, CMD)                # 10 s later (a teleop pause)
    return loop


def test_resume_steps_over_the_configured_dt_not_the_gap():
    gap = _run(False)
    # without resume the error integral takes one Euler step over the whole 10 s gap
    assert gap.controller.eps[0] < -0.05
    resumed = _run(True)
    fresh = VelocityLoop(VelocitySettings())
    # with it the step after the gap is a first step: the integral of e over dt = 0.01 s
    # with the prefilter starting at the measured velocity: a fresh loop's first step
    fresh.update(0, np.zeros(5), np.zeros(5), CMD)
    assert_allclose(resumed.controller.eps, fresh.controller.eps, atol=1e-12)
    assert abs(resumed.controller.eps[0]) < 1e-3


def test_resume_keeps_the_learned_weights():
    loop = _run(False)
    w = loop.controller.rbf.weights.copy()
    loop.resume(np.zeros(5))
    assert_allclose(loop.controller.rbf.weights, w)
