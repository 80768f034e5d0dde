"""Tests of auv_bringup.bag_process: the BagWriter in a child process writes the bag the
BagWriter writes, keeps every batch it received when its parent dies, and reports its own end."""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
from numpy.testing import assert_allclose
import pytest
import yaml

from auv_bringup.bag_io import read_bag, TruncatedBagWarning
from auv_bringup.bag_process import BagWriterProcess
from auv_bringup.bag_writer import BagWriter

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / 'fixtures'))
import make_fixture_bag as fx  # noqa: E402

ODOM, NOTE = '/auv/odometry', '/auv/run_manifest'
ODOM_TYPE = 'nav_msgs/msg/Odometry'


def odometry_stream(n: int):
    t = np.arange(n) * 0.01
    eta, rate = fx.helix(t)
    for i, ti in enumerate(t):
        ns = int(round(ti * 1e9))
        yield ns, fx.TS.serialize_cdr(fx.odometry(ns, eta[i], rate[i]), ODOM_TYPE)


def fill(writer, n: int) -> None:
    """The same calls for both writers: two topics (one with QoS), a message object, bytes."""
    from std_msgs.msg import String

    from auv_msgs_py.qos import qos_for

    writer.add_topic(ODOM, ODOM_TYPE, [qos_for(ODOM)])
    writer.add_topic(NOTE, 'std_msgs/msg/String')
    writer.write_message(NOTE, 0, String(data='{"scenario": "x"}'))
    for ns, data in odometry_stream(n):
        writer.write(ODOM, ns, data)


def test_the_bag_is_the_bytes_the_writer_writes(tmp_path):
    """Oracle: BagWriter in this process, same calls; batches of 7 split the stream."""
    with BagWriter(tmp_path / 'direct' / 'bag') as w:
        fill(w, 3000)
    with BagWriterProcess(tmp_path / 'child' / 'bag', batch=7) as w:
        fill(w, 3000)
        assert w.message_count == 3001
    for name in ('bag_0.mcap', 'metadata.yaml'):
        direct = (tmp_path / 'direct' / 'bag' / name).read_bytes()
        assert (tmp_path / 'child' / 'bag' / name).read_bytes() == direct, name
    assert len(read_bag(tmp_path / 'child' / 'bag')[ODOM]) == 3000


#: A parent that sends ten full batches, keeps 50 messages unsent and is killed once the
#: batches are in the pipe.
PARENT = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, {fixtures!r})
    sys.path.insert(0, {tests!r})
    from test_bag_process import ODOM, ODOM_TYPE, odometry_stream
    from auv_bringup.bag_process import BagWriterProcess
    w = BagWriterProcess({bag!r}, batch=100, flush_period=3600.0)
    w.add_topic(ODOM, ODOM_TYPE)
    for ns, data in odometry_stream(1050):
        w.write(ODOM, ns, data)
    w.drain()                                   # the ten batches are in the pipe
    print(w.pid, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
""")


def test_a_killed_parent_leaves_a_closed_bag_of_every_batch_sent(tmp_path):
    here = pathlib.Path(__file__).resolve().parent
    bag = tmp_path / 'bag'
    code = PARENT.format(fixtures=str(here / 'fixtures'), tests=str(here), bag=str(bag))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    parent = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                            text=True, timeout=120)
    assert parent.returncode == -signal.SIGKILL, parent.stderr
    child = int(parent.stdout.split()[0])
    deadline = time.monotonic() + 60.0
    meta = bag / 'metadata.yaml'
    while (yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']['custom_data']
           ['complete'] != 'true'):
        assert time.monotonic() < deadline, f'writer process {child} did not close the bag'
        time.sleep(0.05)
    with warnings.catch_warnings():
        warnings.simplefilter('error', TruncatedBagWarning)     # closed: summary, footer
        odom = read_bag(bag)[ODOM]
    assert len(odom) == 1000                                     # ten batches of 100
    t = np.arange(1000) * 0.01
    assert_allclose(odom.fields['eta'][:, 0], fx.helix(t)[0][:, 0], atol=1e-12)


def test_a_killed_writer_process_is_reported_naming_the_bag(tmp_path):
    w = BagWriterProcess(tmp_path / 'bag', batch=10)
    w.add_topic(ODOM, ODOM_TYPE)
    stream = odometry_stream(1000)
    for _ in range(20):
        w.write(ODOM, *next(stream))
    os.kill(w.pid, signal.SIGKILL)
    with pytest.raises(RuntimeError, match=r'bag .*bag: its writer process ended with '
                       r'status -9 before the bag was closed'):
        for ns, data in stream:
            w.write(ODOM, ns, data)
    assert w.closed
    w.close()                                    # once reported, closing is a no-op
    with pytest.raises(RuntimeError, match='write on a closed bag'):
        w.write(ODOM, 0, b'')


def test_an_error_of_the_writer_is_reported_with_its_message(tmp_path):
    with pytest.raises(RuntimeError, match=r"its writer process ended with status 1.*"
                       r"compression: expected 'zstd' or 'none', got 'lz4'"):
        with BagWriterProcess(tmp_path / 'bag', compression='lz4') as w:
            fill(w, 10)


def test_the_writer_process_ignores_sigint_and_finishes_on_close(tmp_path):
    """Ctrl-C reaches the whole process group; the runner's close() ends the bag."""
    with BagWriterProcess(tmp_path / 'bag', batch=50) as w:
        fill(w, 100)
        w.flush()
        time.sleep(1.0)                          # the child is up and has read the batch
        os.kill(w.pid, signal.SIGINT)
        time.sleep(0.2)
        for ns, data in odometry_stream(300):
            w.write(ODOM, ns + 10**9, data)
    assert len(read_bag(tmp_path / 'bag')[ODOM]) == 400


def test_bad_arguments_are_refused_before_a_process_starts(tmp_path):
    (tmp_path / 'exists').mkdir()
    with pytest.raises(FileExistsError, match='exists already'):
        BagWriterProcess(tmp_path / 'exists')
    with pytest.raises(ValueError, match='batch: expected an integer >= 1'):
        BagWriterProcess(tmp_path / 'b', batch=0)
    with pytest.raises(ValueError, match='flush_period: expected a time > 0 s'):
        BagWriterProcess(tmp_path / 'b', flush_period=float('nan'))
    with pytest.raises(TypeError, match=r"unknown writer options \['chunk'\]"):
        BagWriterProcess(tmp_path / 'b', chunk=5)
    assert not (tmp_path / 'b').exists()


def test_a_message_on_an_unknown_topic_names_it(tmp_path):
    with BagWriterProcess(tmp_path / 'bag') as w:
        with pytest.raises(KeyError, match='/auv/nowhere: not a topic of bag'):
            w.write('/auv/nowhere', 0, b'\x00\x01\x00\x00')
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] == 0
