"""Crash-safe recording: SIGINT/SIGTERM lose nothing; SIGKILL loses at most one chunk."""

import signal
import subprocess
import time

from graph_util import ROOT, ros_context, ros_env, spin_until
import pytest
import yaml

from auv_bringup.bag_io import read_bag

pytestmark = pytest.mark.graph

CHUNK = 16384


def record_and_signal(tmp_path, sig, n=600):
    """Publish n odometry messages to a recorder, then send `sig`; returns (bag, published)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from auv_msgs_py import conversions as cv
    from auv_msgs_py.qos import qos_for

    bag = tmp_path / 'bag'
    proc = subprocess.Popen(
        ['bash', '-c', f'source "{ROOT}/env.sh" && exec '
         f'"{ROOT}/install/auv_bringup/lib/auv_bringup/recorder" --ros-args -p output:={bag} '
         f"-p 'topics:=[/auv/odometry]' -p chunk_size:={CHUNK}"],
        env=ros_env(), stdout=open(tmp_path / 'rec.log', 'w'), stderr=subprocess.STDOUT,
        start_new_session=True)
    with ros_context() as ctx:
        node = Node('crash_pub', context=ctx)
        pub = node.create_publisher(cv.Odometry, '/auv/odometry', qos_for('/auv/odometry'))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        assert spin_until(node, ex, lambda: pub.get_subscription_count() > 0, 20.0)
        for k in range(n):
            pub.publish(cv.odometry_to_msg(k * 10_000_000, [k * 0.01, 0, 0, 0, 0], [0] * 5))
            ex.spin_once(timeout_sec=0.002)
        from rclpy.duration import Duration
        pub.wait_for_all_acked(Duration(seconds=5.0))
        time.sleep(0.3)
        ex.shutdown()
        node.destroy_node()
    proc.send_signal(sig)
    proc.wait(20)
    return bag, n


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_clean_signal_finalises_the_bag_with_every_message(tmp_path, sig, report):
    bag, n = record_and_signal(tmp_path, sig)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data']['complete'] == 'true'
    contents = read_bag(bag)
    assert not contents.truncated
    assert len(contents['/auv/odometry'].stamps) == n        # no loss
    report(f'recorder on {signal.Signals(sig).name}',
           {'published': n, 'recorded': len(contents['/auv/odometry'].stamps)})


def test_sigkill_loses_at_most_one_chunk(tmp_path, report):
    bag, n = record_and_signal(tmp_path, signal.SIGKILL)
    with pytest.warns(UserWarning):
        contents = read_bag(bag)
    got = len(contents['/auv/odometry'].stamps)
    per_chunk = CHUNK // 700 + 1          # an odometry record is ~0.75 KB
    report('recorder on SIGKILL', {'published': n, 'recovered': got, 'lost': n - got,
                                   'chunk_bytes': CHUNK})
    assert contents.truncated
    assert n - per_chunk <= got <= n
    assert list(contents['/auv/odometry'].stamps) == [k * 10_000_000 for k in range(got)]
