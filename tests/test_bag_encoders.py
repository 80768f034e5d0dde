"""The in-process runner's CDR encoders write the bytes of the message path (issue 16).

Two independent oracles for each encoder of :data:`auv_bringup.bag_encoders.ENCODERS`: the
canonical CDR ``rosbags`` serializes from the builder's message
(:func:`auv_bringup.bag_writer.cdr_bytes`, byte for byte), and rclpy's own deserializer,
which must give back the builder's message. Frame ids of every length modulo 8 move every
field after them across the alignment boundaries. Last, a short in-process run with the
encoders and one with the message path write the same bag.
"""

import dataclasses

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from auv_bringup import bag_encoders as enc
from auv_bringup.bag_writer import cdr_bytes
from auv_msgs_py import conversions as cv
from auv_msgs_py.contract import THRUSTER_NAMES, WORLD_FRAME

TS = get_typestore(Stores.ROS2_JAZZY)


def msgtype(msg):
    """``pkg/msg/Type`` of an rclpy message."""
    return f'{type(msg).__module__.split(".")[0]}/msg/{type(msg).__name__}'


def check(builder, *args):
    """The encoder's bytes are the message path's, and rclpy reads the builder's message."""
    msg = builder(*args)
    data = enc.ENCODERS[builder](*args)
    assert data == cdr_bytes(msg, msgtype(msg)), builder.__name__
    assert deserialize_message(data, type(msg)) == msg, builder.__name__
    return data


FRAMES = ['', 'a', 'ab', 'abc', 'odom', 'base_', 'ref123', 'odom_ne', 'odom_ned',
          'base_link_frd', 'äöü']
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 123_456_789_012, 2**31 * 10**9 - 1]


def test_every_builder_of_the_runner_has_its_encoder():
    from auv_bringup import inprocess, run_trace

    assert set(enc.ENCODERS) == set(run_trace.ROWS)      # the builders the runner records
    assert inprocess.ENCODERS is enc.ENCODERS


@pytest.mark.parametrize('ns', STAMPS)
def test_clock(ns):
    assert len(check(cv.clock_msg, ns)) == 12


@pytest.mark.parametrize('frame', FRAMES)
def test_stamped_messages_at_every_alignment(frame):
    rng = np.random.default_rng(len(frame))
    for ns in STAMPS:
        eta, nu = rng.normal(size=5) * [50, 50, 20, 0.5, 9], rng.normal(size=5)
        check(cv.odometry_to_msg, ns, eta, nu, frame, frame[::-1] + 'x')
        check(cv.odometry_to_msg, ns, eta, nu, WORLD_FRAME, frame)
        check(cv.twist_to_msg, ns, rng.normal(size=5), frame)
        check(cv.wrench_to_msg, ns, rng.normal(size=5) * 100, frame)
    check(cv.odometry_to_msg, 5, [0.0] * 5, [0.0] * 5)
    check(cv.current_to_msg, 5, rng.normal(size=3))
    check(cv.twist_to_msg, 5, [1, 2, 3, 4, 5])                   # integers, as floats


def test_extreme_and_special_numbers():
    for value in (0.0, -0.0, 5e-324, 1.7976931348623157e308, float('inf'), float('-inf')):
        check(cv.wrench_to_msg, 7, [value, 1.0, -value, 2.0, value])
        check(cv.status_to_msg, {'stamp': 7e-9, 'v': value, 'w': [value, -value]})
    nan = enc.encode_status({'x': float('nan')})
    assert np.isnan(cv.status_from_msg(TS.deserialize_cdr(
        nan, 'std_msgs/msg/Float64MultiArray'))['x'][0])


def test_thrust_setpoints():
    rng = np.random.default_rng(3)
    for _ in range(20):
        check(cv.thrust_to_msg, 1_000, rng.uniform(-90.0, 135.0, 5))
    check(cv.thrust_to_msg, 1, [1, 2, 3, 4, 5], THRUSTER_NAMES[::-1])
    check(cv.thrust_to_msg, 1, [1.5, -2.5], ('a', 'bcdef'))
    check(cv.thrust_to_msg, 1, [], ())


def test_status_of_every_value_kind():
    fields = {'stamp': 12.5, 'count': 3, 'flag': True, 'np_scalar': np.float64(0.1),
              'np_bool': np.bool_(False), 'zero_d': np.array(2.0), 'vector': np.arange(5.0),
              'matrix': np.arange(6.0).reshape(2, 3), 'bools': np.array([True, False]),
              'empty': np.zeros(0), 'listed': [1.0, 2.0], 'label_with_7': 1.0,
              'ints': np.arange(3), 'f32': np.array([0.1, 0.2], dtype=np.float32),
              'rounded': np.array([2**53 + 1, -(2**62) - 1]), 'f32_scalar': np.float32(0.3)}
    check(cv.status_to_msg, fields)
    for n in range(1, 9):            # label lengths across the alignment
        check(cv.status_to_msg, {'x' * n: 1.0, 'y' * (n + 1): np.ones(n), 'z': 2.0})
    check(cv.status_to_msg, {})
    check(cv.status_to_msg, {'only_empty': []})


def test_a_run_records_the_bytes_of_the_message_path(tmp_path, monkeypatch):
    """The in-process bag with the encoders equals the bag written through message objects
    and ``cdr_bytes``; only the solver's wall-clock time differs between the two runs."""
    from auv_bringup import inprocess
    from auv_bringup.scenario import load_controller, load_scenario, node_parameters

    scenario = dataclasses.replace(load_scenario('case1_wave'), duration=0.5)
    params = node_parameters(scenario, load_controller('mpc_apso_ntsmc'), 'lockstep')
    inprocess.run_inprocess(params, tmp_path / 'encoded', manifest='{}')
    message_path = {builder: (lambda *args, b=builder: cdr_bytes(b(*args), msgtype(b(*args))))
                    for builder in enc.ENCODERS}
    monkeypatch.setattr(inprocess, 'ENCODERS', message_path)
    inprocess.run_inprocess(params, tmp_path / 'messages', manifest='{}')
    raw = []
    for name in ('encoded', 'messages'):
        with Reader(tmp_path / name) as reader:
            raw.append([(c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages()])
    assert len(raw[0]) == len(raw[1]) == 11 * 51 + 2
    for (ta, mt, sa, da), (tb, _, sb, db) in zip(*raw, strict=True):
        assert (ta, sa, len(da)) == (tb, sb, len(db))
        if ta == '/auv/guidance/status':
            a, b = (cv.status_from_msg(TS.deserialize_cdr(d, mt)) for d in (da, db))
            assert a.keys() == b.keys()
            for key in a.keys() - {'solve_time_s'}:
                np.testing.assert_array_equal(a[key], b[key])
        else:
            assert da == db, ta
        assert bytes(TS.serialize_cdr(TS.deserialize_cdr(da, mt), mt)) == da  # canonical
    assert {t for t, *_ in raw[0]} >= {'/clock', '/auv/odometry', '/auv/thrusters/setpoint'}
