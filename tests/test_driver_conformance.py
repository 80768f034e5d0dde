"""Conformance of a thruster driver with docs/DRIVERS.md (default: the shipped mock driver).

Set AUV_DRIVER_EXECUTABLE to run the same checks against another driver executable.
"""

import os
import subprocess
import time

from graph_util import ROOT, ros_context, ros_env, spin_until, stop
import numpy as np
import pytest

pytestmark = pytest.mark.graph

PERIOD = 0.01
TIMEOUT = 0.2


@pytest.fixture
def driver(tmp_path):
    exe = os.environ.get('AUV_DRIVER_EXECUTABLE',
                         str(ROOT / 'install/auv_thrust_alloc/lib/auv_thrust_alloc/mock_driver'))
    log = open(tmp_path / 'driver.log', 'w')  # noqa: SIM115
    proc = subprocess.Popen(['bash', '-c', f'source "{ROOT}/env.sh" && exec "{exe}" --ros-args '
                             f'-p period:={PERIOD} -p setpoint_timeout:={TIMEOUT}'],
                            env=ros_env(), stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    yield proc, tmp_path / 'driver.log'
    assert stop(proc) in (0, -2), 'driver did not stop cleanly on SIGINT'
    log.close()


def test_driver_contract(driver):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Bool

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    proc, log = driver
    applied = []
    with ros_context() as ctx:
        node = Node('conformance', context=ctx)
        pub_sp = node.create_publisher(cv.JointState, '/auv/thrusters/setpoint',
                                       qos_for('/auv/thrusters/setpoint'))
        pub_arm = node.create_publisher(Bool, '/auv/armed', qos_for('/auv/armed'))
        node.create_subscription(cv.JointState, '/auv/thrusters/applied',
                                 lambda m: applied.append((time.monotonic(),
                                                           cv.thrust_from_msg(m)[1])),
                                 qos_for('/auv/thrusters/applied'))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def spin(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.005)

        def feed(thrust, seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                pub_sp.publish(cv.thrust_to_msg(0, thrust))
                spin(0.02)

        def latest_after(t0):
            later = [a for t, a in applied if t >= t0]
            return later[-1] if later else None

        assert spin_until(node, ex, lambda: len(applied) > 5, 20.0), 'no /auv/thrusters/applied'
        sp = np.array([50.0, 20.0, -30.0, 10.0, 0.0])
        feed(sp, 0.3)
        np.testing.assert_allclose(latest_after(time.monotonic() - 0.05), 0.0)   # rule 2
        pub_arm.publish(Bool(data=True))
        feed(sp, 0.3)
        np.testing.assert_allclose(latest_after(time.monotonic() - 0.05), sp)    # armed
        feed(np.array([500.0, -500.0, 0.0, 0.0, 0.0]), 0.2)                       # rule 5
        np.testing.assert_allclose(latest_after(time.monotonic() - 0.05)[:2], [135.0, -90.0])
        feed(sp, 0.2)
        bad = cv.thrust_to_msg(0, sp)
        bad.effort = [float('nan')] * 5
        for _ in range(10):
            pub_sp.publish(bad)
            spin(0.01)
        np.testing.assert_allclose(latest_after(time.monotonic() - 0.03), sp)     # rule 4
        t_stop = time.monotonic()                                                   # rule 3
        spin(TIMEOUT + 0.15)
        zero_at = next(t for t, a in applied if t > t_stop and not np.any(a))
        assert zero_at - t_stop <= TIMEOUT + 3 * PERIOD + 0.05
        feed(sp, 0.2)
        t_disarm = time.monotonic()                                                 # rule 6
        pub_arm.publish(Bool(data=False))
        spin(0.1)
        zero_at = next(t for t, a in applied if t > t_disarm and not np.any(a))
        assert zero_at - t_disarm <= 2 * PERIOD + 0.1     # + scheduling slack of the probe
        ex.shutdown()
        node.destroy_node()
    assert proc.poll() is None, 'driver died'
    assert 'rejected setpoint' in log.read_text()
