"""Tests of auv_bringup.bag_io (decoding, stamps, errors, damaged bags) and of
auv_bringup.run_alignment (the stamp join)."""

import os
import pathlib
import shutil
import subprocess
import sys
import warnings

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

from auv_bringup.bag_io import BagError, read_bag, TruncatedBagWarning
from auv_bringup.run_alignment import RunData

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / 'fixtures'))
import make_fixture_bag as fx  # noqa: E402

ODOM, REF, CMD = '/auv/odometry', '/auv/guidance/reference', '/auv/cmd_vel'


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@pytest.fixture
def full_bag(tmp_path):
    arrays = fx.fixture_arrays()
    return fx.write_run_bag(tmp_path / 'run', **arrays), arrays


def helix_bag(path, n, dt=0.01, **kw):
    t = np.arange(n) * dt
    eta, rate = fx.helix(t)
    return fx.write_run_bag(path, t, eta, rate, eta_ref=eta, **kw), t, eta


# --- decoding and stamps -------------------------------------------------------------------

def test_every_topic_decoded_with_header_and_status_stamps(full_bag):
    path, a = full_bag
    bag = read_bag(path)
    ns = np.round(a['t'] * 1e9).astype(np.int64)
    assert not bag.truncated and bag.notes == []
    expected = {ODOM, REF, CMD, '/auv/wrench_cmd', '/auv/thrusters/setpoint',
                '/auv/disturbance/current', '/auv/disturbance/wrench', '/auv/thrusters/status',
                '/auv/velocity_controller/status', '/auv/guidance/status', '/auv/run_manifest'}
    assert set(bag) == expected
    for topic in expected - {'/auv/run_manifest'}:
        series = bag[topic]
        assert_array_equal(series.stamps, ns, err_msg=topic)  # stamps, not the log times
        assert_array_equal(series.log_times, ns + fx.LOG_LAG_NS, err_msg=topic)
    assert bag[ODOM].stamp_source == 'header'
    assert bag['/auv/guidance/status'].stamp_source == 'status'
    odom = bag[ODOM].fields
    assert_allclose(odom['eta'][:, :4], a['eta'][:, :4], atol=1e-12)
    assert_allclose(wrap(odom['eta'][:, 4] - a['eta'][:, 4]), 0.0, atol=1e-12)
    assert np.all(np.abs(odom['eta'][:, 4]) <= np.pi)  # psi comes back wrapped
    assert_allclose(odom['twist5'], a['nu'], atol=1e-15)
    assert_allclose(odom['phi'], 0.0, atol=1e-12)
    assert_allclose(bag[REF].fields['twist5'], a['eta_ref_dot'], atol=1e-15)
    assert_allclose(bag['/auv/thrusters/setpoint'].fields['effort'], a['thrust'])
    assert_allclose(bag['/auv/wrench_cmd'].fields['wrench5'], a['tau_cmd'])
    status = bag['/auv/thrusters/status'].fields
    assert status['thrust'].shape == (a['t'].size, 5) and status['scale'].shape == (a['t'].size,)
    assert_allclose(status['saturated'], a['saturated'])
    assert bag.manifest() == a['manifest']
    assert bag.expected_counts[ODOM] == a['t'].size


def test_thruster_names_reordered_to_contract_order(tmp_path):
    names = ('heave_aft', 'surge', 'sway_aft', 'heave_fwd', 'sway_fwd')
    msg = fx.joint_state(5, [5.0, 1.0, 3.0, 4.0, 2.0], names=names)
    with Writer(tmp_path / 'b', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/auv/thrusters/setpoint', 'sensor_msgs/msg/JointState',
                             typestore=fx.TS)
        w.write(c, 5, fx.TS.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
    effort = read_bag(tmp_path / 'b')['/auv/thrusters/setpoint'].fields['effort']
    assert_array_equal(effort, [[1.0, 2.0, 3.0, 4.0, 5.0]])


def test_missing_topics_are_absent_and_nan_in_rundata(tmp_path):
    path, t, _ = helix_bag(tmp_path / 'bare', 50)
    bag = read_bag(path)
    assert set(bag) == {ODOM, REF}
    run = RunData.from_bag(path)
    assert run.t.size == 50
    for name in ('v_cmd', 'tau_cmd', 'thrust', 'thrust_saturated', 'wrench_dist',
                 'disturbance_estimate'):
        values = getattr(run, name)
        assert values.shape == (50, 5) and np.isnan(values).all(), name
    assert run.current.shape == (50, 3) and np.isnan(run.current).all()
    assert run.guidance is None and run.velocity_status is None and run.manifest is None
    assert run.coverage[CMD] == 0.0 and run.coverage[REF] == 1.0
    assert run.label == 'bare'


def test_bare_mcap_file_can_be_read(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 10)
    bag = read_bag(path / 'b.mcap')
    assert len(bag[ODOM]) == 10


# --- stamp join ---------------------------------------------------------------------------

def test_stamp_join_is_an_inner_join_independent_of_message_order(tmp_path):
    t = np.arange(20) * 0.1
    ns = np.round(t * 1e9).astype(np.int64)
    eta, rate = fx.helix(t)
    ref_idx = [i for i in range(20) if i not in (3, 4, 11)]  # missing references
    rng = np.random.default_rng(1)
    shuffled = rng.permutation(ref_idx)
    extra_ns = int(ns[-1] + 5_000_000)  # a reference no odometry matches
    cmd_idx = [i for i in range(20) if i % 4 != 1]
    with Writer(tmp_path / 'j', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        co = w.add_connection(ODOM, 'nav_msgs/msg/Odometry', typestore=fx.TS)
        cr = w.add_connection(REF, 'nav_msgs/msg/Odometry', typestore=fx.TS)
        cc = w.add_connection(CMD, 'geometry_msgs/msg/TwistStamped', typestore=fx.TS)
        log = 10**9
        for i in range(20):
            w.write(co, log + i, fx.TS.serialize_cdr(fx.odometry(ns[i], eta[i] + 0.5, rate[i]),
                                                     'nav_msgs/msg/Odometry'))
        for k, i in enumerate(shuffled):  # recorded out of stamp order
            w.write(cr, log + 100 + k, fx.TS.serialize_cdr(
                fx.odometry(ns[i], eta[i], rate[i]), 'nav_msgs/msg/Odometry'))
        w.write(cr, log + 200, fx.TS.serialize_cdr(fx.odometry(extra_ns, eta[0], rate[0]),
                                                   'nav_msgs/msg/Odometry'))
        for i in cmd_idx:
            w.write(cc, log + 300 + i, fx.TS.serialize_cdr(fx.twist(ns[i], [i, 0, 0, 0, 0]),
                                                           'geometry_msgs/msg/TwistStamped'))
    run = RunData.from_bag(tmp_path / 'j')
    assert_array_equal(run.stamps_ns, ns[ref_idx])
    assert_allclose(run.eta_ref[:, :3], eta[ref_idx, :3], atol=1e-12)
    assert_allclose(run.eta[:, :3] - run.eta_ref[:, :3], 0.5, atol=1e-12)
    assert any('3 of 20 odometry samples' in n for n in run.notes)
    expected_cmd = np.array([float(i) if i in cmd_idx else np.nan for i in ref_idx])
    assert_array_equal(run.v_cmd[:, 0], expected_cmd)
    assert run.coverage[CMD] == pytest.approx(np.isfinite(expected_cmd).mean())
    held = RunData.from_bag(tmp_path / 'j', join='hold', hold_max=0.15)
    expected_hold = [float(max(c for c in cmd_idx if c <= i)) for i in ref_idx]
    assert_array_equal(held.v_cmd[:, 0], expected_hold)


def test_rundata_rejects_unknown_join_and_bag_without_odometry(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 5)
    with pytest.raises(ValueError, match="join must be 'exact' or 'hold'"):
        RunData.from_bag(path, join='nearest')
    with Writer(tmp_path / 'no_odom', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection(CMD, 'geometry_msgs/msg/TwistStamped', typestore=fx.TS)
        w.write(c, 1, fx.TS.serialize_cdr(fx.twist(1, [0] * 5), 'geometry_msgs/msg/TwistStamped'))
    with pytest.raises(BagError, match=r'no_odom: no /auv/odometry messages'):
        RunData.from_bag(tmp_path / 'no_odom')


# --- errors -------------------------------------------------------------------------------

def _no_metadata(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 5)
    (path / 'metadata.yaml').unlink()
    return path


def _bad_yaml(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 5)
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n')
    return path


def _junk_mcap(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 5)
    (path / 'b.mcap').write_bytes(b'this is not an mcap file at all' * 10)
    return path


def _missing_storage(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 5)
    (path / 'b.mcap').unlink()
    return path


def _only_header(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 5)
    data = (path / 'b.mcap').read_bytes()
    (path / 'b.mcap').write_bytes(data[:120])  # header record, then a cut-off chunk
    return path


@pytest.mark.parametrize('make, message', [
    (lambda tmp: tmp / 'does_not_exist', r'does_not_exist: no such bag'),
    (_no_metadata, r'b: not a rosbag2 bag directory \(no metadata.yaml\).*b.mcap'),
    (_bad_yaml, r'b: unreadable metadata.yaml'),
    (_junk_mcap, r'b.mcap: not a readable MCAP file'),
    (_missing_storage, r'b: storage files listed in metadata.yaml are missing'),
    (_only_header, r'b: damaged storage, no message could be recovered'),
    (lambda tmp: (tmp / 'x.txt').write_text('x') and tmp / 'x.txt', r'x.txt: not a bag'),
], ids=['missing', 'no-metadata', 'bad-yaml', 'junk-mcap', 'missing-storage', 'only-header',
        'not-a-bag'])
def test_errors_name_the_path_and_the_problem(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(BagError, match=message) as info:
        read_bag(path)
    assert str(path) in str(info.value)


# --- damaged bags -------------------------------------------------------------------------

@pytest.mark.parametrize('n', [200, 2500], ids=['one-chunk', 'several-chunks'])
def test_truncated_bag_returns_the_readable_prefix_and_says_so(tmp_path, n):
    """Chop the .mcap at 60 %: rosbags refuses it, the mcap stream reader keeps a prefix."""
    path, t, eta = helix_bag(tmp_path / 'cut', n)
    mcap = path / 'cut.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(0.6 * len(data))])
    with pytest.warns(TruncatedBagWarning, match='only the readable prefix'):
        bag = read_bag(path)
    assert bag.truncated
    assert any('rosbags could not read' in note for note in bag.notes)
    assert any('messages lost per topic' in note for note in bag.notes)
    odom = bag[ODOM]
    k = len(odom)
    assert 0.3 * n < k < 0.9 * n
    ns = np.round(t * 1e9).astype(np.int64)
    assert_array_equal(odom.stamps, ns[:k])  # a prefix, nothing invented
    assert_allclose(odom.fields['eta'][:, :3], eta[:k, :3], atol=1e-12)
    with pytest.warns(TruncatedBagWarning):
        run = RunData.from_bag(path)
    assert run.truncated and run.t.size == min(k, len(bag[REF]))


def test_corrupt_chunk_is_flagged_not_silently_short(tmp_path):
    """Garbage inside a chunk: rosbags reads on but returns fewer messages than metadata."""
    path, t, eta = helix_bag(tmp_path / 'bad', 2500)
    mcap = path / 'bad.mcap'
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3:len(data) // 3 + 200] = b'\xff' * 200
    mcap.write_bytes(bytes(data))
    with pytest.warns(TruncatedBagWarning, match='fewer messages than metadata.yaml'):
        bag = read_bag(path)
    assert bag.truncated
    odom = bag[ODOM]
    assert 1000 < len(odom) < 2500
    index = np.round(odom.stamps * 1e-7).astype(int)  # stamps are k * 10 ms
    assert_allclose(odom.fields['eta'][:, 0], eta[index, 0], atol=1e-12)


def test_bag_marked_unclosed_but_complete_is_read_whole(tmp_path):
    path, _, _ = helix_bag(tmp_path / 'b', 30)
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    meta['rosbag2_bagfile_information']['custom_data'] = {'complete': 'false'}
    (path / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    with warnings.catch_warnings():
        warnings.simplefilter('error', TruncatedBagWarning)
        bag = read_bag(path)
    assert not bag.truncated and len(bag[ODOM]) == 30
    assert any('did not close the bag' in note for note in bag.notes)


def test_unclosed_bag_of_the_project_writer_is_read_up_to_the_crash(tmp_path):
    """auv_bringup.bag_writer (zstd chunks, provisional metadata) killed before close()."""
    from auv_bringup.bag_writer import BagWriter
    t = np.arange(3000) * 0.01
    eta, rate = fx.helix(t)
    writer = BagWriter(tmp_path / 'crashed')
    writer.add_topic(ODOM, 'nav_msgs/msg/Odometry')
    for i, ti in enumerate(t):
        ns = int(round(ti * 1e9))
        writer.write(ODOM, ns, fx.TS.serialize_cdr(fx.odometry(ns, eta[i], rate[i]),
                                                   'nav_msgs/msg/Odometry'))
    writer.flush()  # no close(): no summary, no footer, metadata says incomplete
    with pytest.warns(TruncatedBagWarning):
        bag = read_bag(tmp_path / 'crashed')
    k = len(bag[ODOM])
    assert 2000 < k <= 3000
    assert_allclose(bag[ODOM].fields['eta'][:, 0], eta[:k, 0], atol=1e-12)
    writer.close()
    assert len(read_bag(tmp_path / 'crashed')[ODOM]) == 3000  # closed: complete, no warning


def test_copy_of_a_bag_keeps_working(tmp_path, full_bag):
    path, a = full_bag
    copy = shutil.copytree(path, tmp_path / 'copy')
    assert len(read_bag(copy)[ODOM]) == a['t'].size


def test_analysis_modules_do_not_import_rclpy(repo_root):
    code = ('import sys\n'
            'import auv_bringup.bag_io, auv_bringup.run_alignment, auv_bringup.analysis\n'
            'import auv_bringup.figures\n'
            'import auv_bringup.tables, auv_bringup.analysis_cli\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'std_msgs', 'nav_msgs', 'geometry_msgs', 'sensor_msgs'))\n"
            'assert not bad, bad\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, '-c', code], check=True, env=env, cwd=repo_root)


def test_undecodable_topic_fails_loudly_naming_it(tmp_path):
    """An intact bag with messages rosbags refuses (the old in-process JointState: 8 bytes
    of surplus) is a writer bug: BagError names the topic, nothing is dropped silently."""
    from auv_bringup.bag_writer import BagWriter, cdr_bytes
    from auv_msgs_py import conversions as cv

    with BagWriter(tmp_path / 'b') as w:
        w.add_topic(ODOM, 'nav_msgs/msg/Odometry')
        w.add_topic('/auv/thrusters/setpoint', 'sensor_msgs/msg/JointState')
        for k in range(3):
            w.write_message(ODOM, k, cv.odometry_to_msg(k, [0.0] * 5, [0.0] * 5))
            data = cdr_bytes(cv.thrust_to_msg(k, [1.0] * 5), 'sensor_msgs/msg/JointState')
            w.write('/auv/thrusters/setpoint', k, data + b'\x28\x56\x00\x00\xe0\xc7\x85\x3b')
    with pytest.raises(BagError, match=r'undecodable messages on /auv/thrusters/setpoint '
                       r'\(sensor_msgs/msg/JointState\): 3 of 3'):
        read_bag(tmp_path / 'b')
