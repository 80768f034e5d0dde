"""auv_msgs_py.validation: the one validator of vectors and scalars, and its message form.

Expectations are written out by hand: the exact message for each defect (quantity, expected
shape or range, what was wrong and where), the exception class asked for, and the returned
values for good input.
"""

import math
import subprocess
import sys

import numpy as np
import pytest

from auv_msgs_py.validation import as_dt, as_scalar, as_tuple, as_vector, check_bound


class MyError(ValueError):
    pass


def test_good_vector_is_a_new_float_array():
    src = np.array([1, 2, 3])
    out = as_vector('x', src, 3)
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0, 3.0]
    out[0] = 9.0
    assert src[0] == 1                                     # a copy, never the caller's array
    assert as_vector('x', (0.5, -0.5), 2).tolist() == [0.5, -0.5]


@pytest.mark.parametrize('value, n, kwargs, message', [
    ([1.0, 2.0], 3, {}, 'x: expected shape (3,), got shape (2,)'),
    ([[1.0, 2.0, 3.0]], 3, {}, 'x: expected shape (3,), got shape (1, 3)'),
    (1.0, 3, {}, 'x: expected shape (3,), got shape ()'),
    ('abc', 3, {}, "x: expected shape (3,) of numbers, got 'abc'"),
    ([1.0, math.nan, 3.0], 3, {},
     'x: expected shape (3,) of finite numbers, got NaN at index 1: [1.0, nan, 3.0]'),
    ([1.0, 2.0, -math.inf], 3, {'unit': 'm'},
     'x: expected shape (3,) of finite numbers [m], got -Inf at index 2: [1.0, 2.0, -inf]'),
    ([1.0, 0.0, 3.0], 3, {'lower': 0.0, 'strict': True},
     'x: expected shape (3,) with every entry > 0, got 0.0 at index 1: [1.0, 0.0, 3.0]'),
    ([1.0, 0.0, -3.0], 3, {'lower': 0.0},
     'x: expected shape (3,) with every entry >= 0, got -3.0 at index 2: [1.0, 0.0, -3.0]'),
    ([1.0, 5.0], 2, {'lower': 0.0, 'upper': 2.0},
     'x: expected shape (2,) with every entry in [0, 2], got 5.0 at index 1: [1.0, 5.0]'),
    ([3.0, 1.0], 2, {'upper': 2.0, 'strict': True},
     'x: expected shape (2,) with every entry < 2, got 3.0 at index 0: [3.0, 1.0]'),
    ([1.0, -30.0], 2, {'bound': 20.0, 'unit': 'N'},
     'x: expected every |entry| <= 20 [N], got -30.0 at index 1: [1.0, -30.0]'),
    ([1.0, 2.0], 3, {'allow_scalar': True},
     'x: expected a scalar or shape (3,), got shape (2,)'),
])
def test_vector_messages(value, n, kwargs, message):
    with pytest.raises(ValueError) as info:
        as_vector('x', value, n, **kwargs)
    assert str(info.value) == message


def test_first_offending_index_is_named():
    with pytest.raises(ValueError, match='got NaN at index 0'):
        as_vector('v', [math.nan, math.inf, 1.0], 3)
    with pytest.raises(ValueError, match='got -2.0 at index 1'):
        as_vector('v', [1.0, -2.0, -3.0], 3, lower=0.0)


def test_bounds_pass_at_the_edges():
    assert as_vector('x', [0.0, 2.0], 2, lower=0.0, upper=2.0).tolist() == [0.0, 2.0]
    assert as_vector('x', [-20.0, 20.0], 2, bound=20.0).tolist() == [-20.0, 20.0]
    with pytest.raises(ValueError):
        as_vector('x', [0.0, 1.0], 2, lower=0.0, strict=True)


def test_scalar_broadcast():
    assert as_vector('s', 0.5, 3, allow_scalar=True).tolist() == [0.5, 0.5, 0.5]
    assert as_tuple('s', 2, 2, allow_scalar=True) == (2.0, 2.0)


def test_tuple_of_python_floats():
    out = as_tuple('g', np.array([1, 2, 3], dtype=np.int64), 3, lower=0.0, strict=True)
    assert out == (1.0, 2.0, 3.0) and all(type(v) is float for v in out)
    hash(out)


def test_error_class_is_the_callers():
    with pytest.raises(MyError, match=r'x: expected shape \(2,\), got shape \(3,\)'):
        as_vector('x', [1, 2, 3], 2, error=MyError)
    with pytest.raises(MyError, match='y: expected a finite number, got NaN'):
        as_scalar('y', math.nan, error=MyError)
    with pytest.raises(MyError, match=r'z: expected every \|entry\| <= 1'):
        check_bound('z', np.array([2.0]), 1.0, error=MyError)


@pytest.mark.parametrize('value, kwargs, message', [
    ('fast', {}, "t: expected a number, got 'fast'"),
    (None, {'unit': 's'}, 't: expected a number [s], got None'),
    (math.nan, {}, 't: expected a finite number, got NaN'),
    (math.inf, {'lower': 0.0}, 't: expected a finite number >= 0, got Inf'),
    (-0.5, {'lower': 0.0, 'unit': 's'}, 't: expected a finite number >= 0 [s], got -0.5'),
    (0.0, {'lower': 0.0, 'strict': True}, 't: expected a finite number > 0, got 0.0'),
    (3.0, {'lower': 0.0, 'upper': 2.0}, 't: expected a finite number in [0, 2], got 3.0'),
    (2.0, {'lower': 0.0, 'upper': 2.0, 'strict': True},
     't: expected a finite number in (0, 2), got 2.0'),
])
def test_scalar_messages(value, kwargs, message):
    with pytest.raises(ValueError) as info:
        as_scalar('t', value, **kwargs)
    assert str(info.value) == message


def test_good_scalars():
    assert as_scalar('t', '1.5') == 1.5
    assert as_scalar('t', np.float32(0.25), lower=0.0, strict=True) == 0.25
    assert as_scalar('t', 0, lower=0.0) == 0.0
    assert as_dt(0.01) == 0.01


@pytest.mark.parametrize('dt, message', [
    (0.0, 'dt: expected a finite number > 0 [s], got 0.0'),
    (-0.01, 'dt: expected a finite number > 0 [s], got -0.01'),
    (math.nan, 'dt: expected a finite number > 0 [s], got NaN'),
])
def test_time_step(dt, message):
    with pytest.raises(ValueError) as info:
        as_dt(dt)
    assert str(info.value) == message


def test_check_bound_any_shape_and_empty():
    values = np.array([[1.0, -3.0], [2.0, 0.0]])
    assert check_bound('m', values, 3.0) is values
    with pytest.raises(ValueError, match=r'm: expected every \|entry\| <= 2, got -3.0 at index 1'):
        check_bound('m', values, 2.0)
    empty = np.zeros(0)
    assert check_bound('m', empty, 0.0) is empty


def test_module_imports_no_ros():
    code = ('import sys, auv_msgs_py.validation; '
            'sys.exit(int(any(m.split(".")[0] in ("rclpy", "rosidl_runtime_py") '
            'for m in sys.modules)))')
    assert subprocess.run([sys.executable, '-c', code], check=False).returncode == 0


def test_stamped_answers_build_the_later_messages_after_the_first_is_out_and_resend_them():
    """A callable message is built just before it is published, after the ones before it
    went out; a repeated stamp gets the very messages sent (not rebuilt)."""
    from auv_msgs_py.input_guards import StampedAnswers

    events = []

    class Pub:
        def __init__(self, name):
            self.name = name

        def publish(self, msg):
            events.append(('publish', self.name, msg))

    class Watch:
        def fresh(self, ns):
            return True

    def build(tag):
        events.append(('build', tag))
        return {'msg': tag}

    answers = StampedAnswers(None, 'sample', Watch())
    command, status = Pub('command'), Pub('status')
    assert answers.admit(10)
    answers.send((command, 'cmd-10'), (status, lambda: build('status-10')))
    assert events == [('publish', 'command', 'cmd-10'), ('build', 'status-10'),
                      ('publish', 'status', {'msg': 'status-10'})]
    sent = events[-1][2]
    events.clear()
    assert not answers.admit(10)                         # a lockstep re-send of stamp 10
    assert events == [('publish', 'command', 'cmd-10'), ('publish', 'status', sent)]
    assert events[1][2] is sent                          # the message sent, not rebuilt


def test_make_executor_chooses_the_events_executor_unless_told_otherwise():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor  # noqa: F401 (this rclpy, 7.1.6, has it)

    from auv_msgs_py.node_main import make_executor, StartupError

    rclpy.init()                   # the nodes' own context: the default one (run_node)
    try:
        for choice in ('', 'events', ' Events '):
            executor, note = make_executor(choice)
            assert type(executor).__name__ == 'EventsExecutor' and note == ''
            executor.shutdown()
        executor, note = make_executor('single')
        assert isinstance(executor, SingleThreadedExecutor) and note == ''
        executor.shutdown()
        with pytest.raises(StartupError, match="AUV_EXECUTOR='threads'"):
            make_executor('threads')
    finally:
        rclpy.try_shutdown()
