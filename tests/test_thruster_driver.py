"""The PWM ``thruster_driver`` through its real executable (simulated backend): ESC start-up
neutral, table mapping and saturation, channel map and direction, kill switch and re-arm,
telemetry; configuration errors by name; its parameter file."""

import time

from graph_util import ROOT, ros_context, start_node, stop
import numpy as np
import pytest
import yaml

from auv_dynamics.thrust_table import load_table
from auv_thrust_alloc.driver_config import PARAMS
from auv_thrust_alloc.pwm_backends import parse_record

T200 = load_table(str(ROOT / 'config' / 'thrusters_t200_16v.yaml'))
WAIT = 60.0


def test_param_file_lists_every_parameter():
    data = yaml.safe_load((ROOT / 'config' / 'thruster_driver.yaml').read_text())
    assert set(data['thruster_driver']['ros__parameters']) == {s.name for s in PARAMS}
    for s in PARAMS:
        assert data['thruster_driver']['ros__parameters'][s.name] == s.default, s.name


class Probe:
    def __init__(self, ctx):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_msgs.msg import Bool, Float64MultiArray

        from auv_msgs_py import conversions as cv
        from auv_msgs_py.qos import qos_for
        from auv_thrust_alloc.thruster_driver_node import STATUS_TOPIC

        self.node = Node('driver_probe', context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.status = []
        self.node.create_subscription(
            Float64MultiArray, f'/auv/{STATUS_TOPIC}',   # relative in the default namespace
            lambda m: self.status.append((time.monotonic(), cv.status_from_msg(m))),
            qos_for('/auv/thrusters/applied'))
        self.applied = []
        self.node.create_subscription(
            cv.JointState, '/auv/thrusters/applied',
            lambda m: self.applied.append(cv.thrust_from_msg(m)[1]),
            qos_for('/auv/thrusters/applied'))
        self.pub_sp = self.node.create_publisher(cv.JointState, '/auv/thrusters/setpoint',
                                                 qos_for('/auv/thrusters/setpoint'))
        self.pub_arm = self.node.create_publisher(Bool, '/auv/armed', qos_for('/auv/armed'))
        self.pub_kill = self.node.create_publisher(Bool, '/auv/thrusters/kill', 10)
        self.sp = None
        self._cv, self._bool = cv, Bool

    def spin(self, seconds):
        end = time.monotonic() + seconds
        last = 0.0
        while time.monotonic() < end:
            if self.sp is not None and time.monotonic() - last > 0.02:
                last = time.monotonic()
                self.pub_sp.publish(self._cv.thrust_to_msg(0, self.sp))
            self.ex.spin_once(timeout_sec=0.005)

    def until(self, predicate, timeout=WAIT):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            self.spin(0.01)
        return predicate()

    def arm(self, value=True):
        self.pub_arm.publish(self._bool(data=value))

    def kill(self, value=True):
        self.pub_kill.publish(self._bool(data=value))

    def last(self):
        return self.status[-1][1] if self.status else None

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.mark.graph
def test_pwm_driver_on_the_t200_table(tmp_path):
    record = tmp_path / 'pulses.txt'
    proc = start_node('auv_thrust_alloc', 'thruster_driver', 'thruster_driver', {
        'esc_init_time': 1.5, 'sim_record_file': str(record), 'slew_rate': 1e6,
        'channels': [4, 3, 2, 1, 0], 'directions': [1, -1, 1, 1, 1]}, tmp_path)
    sp = np.array([30.0, 20.0, -20.0, 200.0, -200.0])
    try:
        with ros_context() as ctx:
            p = Probe(ctx)
            assert p.until(lambda: p.last() is not None)
            p.arm()
            p.sp = sp
            assert p.until(lambda: np.any(p.last()['pulse_us'] != 1500.0))
            # neutral while the ESCs start (even armed and fed; the record below checks the
            # whole 1.5 s)
            for _, st in p.status:
                if st['initialising'][0] == 1.0:
                    np.testing.assert_array_equal(st['pulse_us'], 1500.0)
            p.spin(0.2)
            st = p.last()
            # the table, inverted: thruster 1 is reversed (its reverse branch gives +20 N);
            # 200 N saturates to the table's 51.48 N forward / 40.21 N reverse
            own = np.array([30.0, -20.0, -20.0, 51.48, -40.21])
            expected = np.array([T200.pwm_for(v) for v in own])
            np.testing.assert_allclose(st['pulse_us'], expected, atol=1e-6)
            np.testing.assert_allclose(st['thrust'], [30.0, 20.0, -20.0, 51.48, -40.21],
                                       atol=1e-9)
            np.testing.assert_array_equal(st['saturated'], [0, 0, 0, 1, 1])
            np.testing.assert_allclose(p.applied[-1], st['thrust'], atol=1e-9)
            # kill: neutral at once, stays neutral after the release until re-armed
            p.kill(True)
            assert p.until(lambda: p.last()['killed'][0] == 1.0)
            np.testing.assert_array_equal(p.last()['pulse_us'], 1500.0)
            p.arm(True)                                   # ignored while killed
            p.spin(0.3)
            np.testing.assert_array_equal(p.last()['pulse_us'], 1500.0)
            p.kill(False)
            assert p.until(lambda: p.last()['killed'][0] == 0.0)
            p.spin(0.3)
            np.testing.assert_array_equal(p.last()['pulse_us'], 1500.0)
            assert p.last()['armed'][0] == 0.0
            p.arm(False)
            p.arm(True)                                   # re-armed: runs again
            assert p.until(lambda: np.any(p.last()['pulse_us'] != 1500.0))
            p.close()
    finally:
        assert stop(proc) in (0, -2)
    times, pulses, channels = parse_record(str(record))
    assert channels == [4, 3, 2, 1, 0]
    np.testing.assert_array_equal(pulses[0], 1500.0)
    np.testing.assert_array_equal(pulses[-1], 1500.0)            # neutral at exit
    first_run = np.flatnonzero(np.any(pulses != 1500.0, axis=1))[0]
    assert times[first_run] - times[0] >= 1.5 - 1e-3             # ESC start-up held
    assert np.all((pulses >= 1100.0) & (pulses <= 1900.0))


@pytest.mark.graph
def test_slew_limit_on_the_pulses(tmp_path):
    record = tmp_path / 'pulses.txt'
    rate = 500.0                                                  # us/s
    proc = start_node('auv_thrust_alloc', 'thruster_driver', 'thruster_driver', {
        'esc_init_time': 0.0, 'sim_record_file': str(record), 'slew_rate': rate,
        'setpoint_timeout': 5.0}, tmp_path)
    try:
        with ros_context() as ctx:
            p = Probe(ctx)
            assert p.until(lambda: p.last() is not None)
            p.arm()
            p.sp = np.array([51.48, -40.21, 0.0, 0.0, 0.0])      # 1500 -> 1900 / 1100 us
            assert p.until(lambda: p.last()['pulse_us'][0] == 1900.0)
            p.close()
    finally:
        stop(proc)
    times, pulses, _ = parse_record(str(record))
    # the final jump to neutral at exit is immediate by design: leave it out
    end = np.flatnonzero(np.any(pulses != 1500.0, axis=1))[-1] + 1
    times, pulses = times[:end], pulses[:end]
    # no channel moves faster than the rate, over any span of >= 50 ms (the write times
    # carry the driver's scheduling jitter: 20 ms of slack)
    span = times[None, :] - times[:, None]
    change = np.abs(pulses[None, :, 0] - pulses[:, None, 0])
    assert np.all(change[span >= 0.05] <= rate * (span[span >= 0.05] + 0.02))
    moving = np.flatnonzero((pulses[:, 0] > 1500.0) & (pulses[:, 0] < 1900.0))
    assert times[moving[-1]] - times[moving[0]] >= 400.0 / rate * 0.9   # took ~0.8 s


@pytest.mark.parametrize('params, message', [
    ({'backend': 'pca9685'}, 'not implemented'),
    ({'supply_voltage': 12.0}, 'table made at 16 V but supply_voltage is 12 V'),
    ({'channels': [0, 1, 2, 3, 3]}, 'distinct'),
    ({'directions': [1, 1, 0, 1, 1]}, 'directions'),
    ({'backend': 'servo'}, "backend 'servo'"),
])
def test_bad_configuration_fails_at_start_by_name(tmp_path, params, message):
    log = tmp_path / 'driver.log'
    proc = start_node('auv_thrust_alloc', 'thruster_driver', 'thruster_driver', params,
                      tmp_path, log=log)
    try:
        code = proc.wait(WAIT)
    finally:
        stop(proc)
    assert code == 2
    assert message in log.read_text()
