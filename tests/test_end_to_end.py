"""End to end: the lockstep graph is deterministic, equals the in-process runner, and its
bags give the same analysis when read independently or replayed."""

import dataclasses
import json
import math
import pathlib
import subprocess

from graph_util import DOMAIN_ID, ROOT, ros_env
import numpy as np
from numpy.testing import assert_allclose
import pytest
import yaml

from auv_bringup.analysis import compute_metrics
from auv_bringup.run import run_one
from auv_bringup.run_alignment import load_run
from auv_bringup.scenario import load_controller, load_scenario

pytestmark = pytest.mark.graph


def short(name, duration):
    return dataclasses.replace(load_scenario(name), duration=duration)


def odometry_independent(bag: pathlib.Path):
    """Odometry of a bag read with the `mcap` reader and rclpy's deserializer (not rosbags,
    not the project's bag_io): stamp [ns] -> (x, y, z, theta, psi, u, v, w, q, r)."""
    from mcap.reader import make_reader
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    out = {}
    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as f:
        for _, _channel, message in make_reader(f).iter_messages(topics=['/auv/odometry']):
            m = deserialize_message(message.data, Odometry)
            q = m.pose.pose.orientation
            theta = math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))
            psi = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))
            p, t = m.pose.pose.position, m.twist.twist
            out[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = (
                p.x, p.y, p.z, theta, psi, t.linear.x, t.linear.y, t.linear.z,
                t.angular.y, t.angular.z)
    return out


@pytest.fixture(scope='module')
def graph_runs(tmp_path_factory):
    """The same 3 s scenario twice through the graph, once in process."""
    scenario = short('case1_random', 3.0)
    controller = load_controller('mpc_apso_ntsmc')
    out = {}
    for label, mode in (('graph_a', 'graph'), ('graph_b', 'graph'), ('inproc', 'inprocess')):
        d = tmp_path_factory.mktemp(label)
        out[label] = (d, run_one(scenario, controller, mode, d, figures=False,
                                 progress=False, domain_id=DOMAIN_ID))
    return out


def test_graph_is_deterministic(graph_runs):
    a = odometry_independent(graph_runs['graph_a'][0] / 'bag')
    b = odometry_independent(graph_runs['graph_b'][0] / 'bag')
    assert len(a) == 301 and sorted(a) == sorted(b)
    for k in a:
        assert a[k] == b[k]                        # bit for bit


def test_graph_equals_in_process(graph_runs):
    a = odometry_independent(graph_runs['graph_a'][0] / 'bag')
    c = odometry_independent(graph_runs['inproc'][0] / 'bag')
    assert sorted(a) == sorted(c)
    diff = max(np.abs(np.subtract(a[k], c[k])).max() for k in a)
    assert diff <= 1e-9, diff


def test_no_wall_clock_latency_under_sim_time(graph_runs):
    """The allocator's ``latency`` status field is real time's: NaN in the lockstep graph and
    in process, so both bags stay deterministic and equal."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from auv_msgs_py.conversions import status_from_msg

    for label in ('graph_a', 'inproc'):
        (mcap_file,) = (graph_runs[label][0] / 'bag').glob('*.mcap')
        with open(mcap_file, 'rb') as f:
            latency = [status_from_msg(deserialize_message(m.data, Float64MultiArray))['latency']
                       for *_, m in make_reader(f).iter_messages(
                           topics=['/auv/thrusters/status'])]
        assert len(latency) >= 301 and all(np.isnan(x).all() for x in latency), label


def test_every_topic_recorded_every_step(graph_runs, report):
    """Every step's odometry (301 distinct stamps) and every other topic at least once a
    step. A step the plant re-sent (lockstep: an answer missing within its wait, e.g. on a
    loaded machine) is recorded twice, as it was sent twice, so the message counts may
    exceed 301 by the re-sends."""
    bag = graph_runs['graph_a'][0] / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert len(odometry_independent(bag)) == 301         # each step once, in stamps
    resent = counts['/auv/odometry'] - 301
    assert resent >= 0 and counts['/clock'] >= 301
    report('graph bag of the end-to-end run', {'odometry_messages': counts['/auv/odometry'],
                                               'lockstep_re_sends': resent})
    for name in ('/auv/cmd_vel', '/auv/wrench_cmd', '/auv/thrusters/setpoint',
                 '/auv/disturbance/current', '/auv/guidance/status'):
        assert counts[name] >= 300, (name, counts[name])
    assert counts['/auv/run_manifest'] == 1


def test_nodes_load_their_kernels_before_they_subscribe(graph_runs):
    """The stepping nodes warm their compiled kernels up at start-up (node_main.warm_up;
    tests/test_kernel_warmup.py checks that a warmed run loads none), before their ready
    line, i.e. before their subscriptions exist."""
    for node in ('plant', 'guidance', 'velocity_controller', 'allocator'):
        (log,) = graph_runs['graph_a'][0].glob(f'**/logs/{node}.log')
        lines = log.read_text().splitlines()
        warmed = [i for i, line in enumerate(lines) if 'compiled kernels loaded in' in line]
        assert len(warmed) == 1, (node, lines[:20])
        if node != 'allocator':                # a managed node: no ready line of its own
            ready = [i for i, line in enumerate(lines) if ' ready: ' in line]
            assert ready and warmed[0] < ready[0], (node, lines[:20])


def test_metrics_json_equals_independent_recomputation(tmp_path):
    """MAE after 20 s of metrics.json == a numpy recomputation from the raw bag."""
    from auv_guidance_mpc.trajectories import Case1Helix

    scenario = short('case1_wave', 25.0)
    record = run_one(scenario, load_controller('mpc_qp_ntsmc'), 'inprocess', tmp_path,
                     figures=False, progress=False)
    stored = json.loads((tmp_path / 'metrics.json').read_text())
    for key in ('scenario', 'controller', 'mode', 'seed', 'duration_s', 'wall_s', 'bag',
                'mae_after_20s'):
        assert key in stored
    assert stored['mae_after_20s'] == record['mae_after_20s']
    odom = odometry_independent(tmp_path / stored['bag'])
    stamps = np.array(sorted(odom))
    t = stamps * 1e-9
    x = np.array([odom[s] for s in stamps])[:, :5]
    ref = Case1Helix().eta(t)
    err = x - ref
    err[:, 3:] = (err[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    mae = np.abs(err[t >= 20.0 - 1e-9]).mean(axis=0)
    got = [stored['mae_after_20s'][k] for k in ('x', 'y', 'z', 'theta', 'psi')]
    assert_allclose(got, mae, rtol=1e-9, atol=1e-12)


def test_replayed_bag_gives_the_same_analysis(graph_runs, tmp_path):
    src = graph_runs['graph_a'][0] / 'bag'
    dst = tmp_path / 'replayed'
    env = ros_env()
    rec = subprocess.Popen(
        ['bash', '-c', f'source "{ROOT}/env.sh" && exec '
         f'"{ROOT}/install/auv_bringup/lib/auv_bringup/recorder" --ros-args -p output:={dst}'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        play = subprocess.run(
            ['bash', '-c', f'source "{ROOT}/env.sh" && exec '
             f'"{ROOT}/install/auv_bringup/lib/auv_bringup/replay" {src} --rate 5 '
             '--wait-subscribers 1 --topics /auv/odometry /auv/guidance/reference '
             '/auv/cmd_vel /auv/wrench_cmd /auv/thrusters/setpoint'],
            env=env, capture_output=True, text=True, timeout=120)
        assert play.returncode == 0, play.stdout + play.stderr
    finally:
        rec.send_signal(2)
        rec.wait(20)
    before = compute_metrics(load_run(src), mae_from=0.0)
    after = compute_metrics(load_run(dst), mae_from=0.0)
    assert before['mae'] == after['mae']
    assert before['rmse'] == after['rmse']


def test_replay_refuses_a_missing_bag(tmp_path):
    proc = subprocess.run(
        ['bash', '-c', f'source "{ROOT}/env.sh" && exec '
         f'"{ROOT}/install/auv_bringup/lib/auv_bringup/replay" {tmp_path / "nope"}'],
        env=ros_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'error:' in proc.stderr and 'Traceback' not in proc.stderr
