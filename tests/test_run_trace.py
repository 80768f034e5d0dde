"""The in-memory trace of an in-process run equals its bag read back, bit for bit, and gives
the same metrics: what lets a sweep point skip the bag (auv_bringup.run_trace)."""

import dataclasses
import json

import numpy as np
import pytest

from auv_bringup.bag_io import read_bag
from auv_bringup.inprocess import run_inprocess
from auv_bringup.run import run_one
from auv_bringup.scenario import load_controller, load_scenario, node_parameters

#: (scenario, controller, duration [s]): every status field kind, a swarm and a PD, a current
#: at t = 0, the window t >= 20 s of the MAE non-empty.
CASES = [('case1_wave', 'mpc_apso_ntsmc_improved', 21.0), ('case2_random', 'pd_pd', 21.0)]


def _scenario(name, duration):
    return dataclasses.replace(load_scenario(name), duration=duration)


@pytest.mark.parametrize('name, controller, duration', CASES[:1])
def test_trace_equals_the_bag_read_back(tmp_path, name, controller, duration):
    params = node_parameters(_scenario(name, duration), load_controller(controller))
    res = run_inprocess(params, tmp_path / 'bag', manifest='{"scenario": "x"}', trace=True)
    bag, trace = read_bag(tmp_path / 'bag'), res.trace
    assert sorted(trace) == sorted(bag) and len(bag) >= 12
    for topic, want in bag.items():
        got = trace[topic]
        assert got.msgtype == want.msgtype and got.stamp_source == want.stamp_source, topic
        assert np.array_equal(got.stamps, want.stamps), topic
        assert np.array_equal(got.log_times, want.log_times), topic
        assert list(got.fields) == list(want.fields), topic
        for key, value in want.fields.items():
            mine = got.fields[key]
            assert mine.shape == value.shape and mine.dtype == value.dtype, (topic, key)
            if value.dtype == object:
                assert list(mine) == list(value), (topic, key)
            else:
                assert np.array_equal(mine, value, equal_nan=True), (topic, key)
    assert trace.manifest() == {'scenario': 'x'}


@pytest.mark.parametrize('name, controller, duration', CASES)
def test_metrics_without_a_bag_equal_those_of_the_bag(tmp_path, name, controller, duration):
    scenario, ctrl = _scenario(name, duration), load_controller(controller)
    with_bag = run_one(scenario, ctrl, 'inprocess', tmp_path / 'a', figures=False,
                       progress=False)
    without = run_one(scenario, ctrl, 'inprocess', tmp_path / 'b', figures=False,
                      progress=False, bag=False)
    assert (tmp_path / 'a' / 'bag').is_dir() and not (tmp_path / 'b' / 'bag').exists()
    assert without['bag'] is None
    a, b = dict(with_bag['metrics']), dict(without['metrics'])
    assert a.pop('bag') != b.pop('bag')                   # the one field that names the source
    # the solve times are wall clock (two runs, two figures); every other metric is the same
    # and the manifests name the time each run was made
    a['guidance'].pop('solve_time_s'), b['guidance'].pop('solve_time_s')
    a.pop('manifest'), b.pop('manifest')
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert a['mae']['x'] is not None and a['n_window'] > 0
    stored = json.loads((tmp_path / 'b' / 'metrics.json').read_text())
    assert stored['metrics']['mae'] == b['mae']


def test_no_bag_is_refused_outside_the_in_process_mode(tmp_path):
    from auv_msgs_py.config_io import ConfigError

    with pytest.raises(ConfigError, match='only the in-process mode runs without a bag'):
        run_one(_scenario('case1_none', 1.0), load_controller('pd_pd'), 'graph', tmp_path,
                bag=False)
