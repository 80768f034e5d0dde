"""``recorder`` node: writes every graph topic, as serialized CDR, to a rosbag2 MCAP bag.

Subscriptions are ``raw=True``: messages are never deserialized, so the recorder costs
little and stores exactly the bytes that were on the wire. Every log time, the manifest's
included, is the node's clock at reception: sim time in lockstep runs (``/clock``, 0 before
the first tick), the system clock in real-time runs. The run manifest (JSON) is written
into the bag as ``/auv/run_manifest`` (``std_msgs/String``) at start. Each topic is
registered with the QoS profile its publisher offers (the contract's, :func:`qos_for`).

Readiness: once every recorded topic has a publisher (and ``settle_time`` has passed for the
endpoints to match) the node latches ``/auv/recorder/ready = true``; the lockstep plant waits
for it, so nothing published in the run is missed.

Shutdown: on SIGINT/SIGTERM the bag is closed (MCAP summary + ``metadata.yaml``) and holds
every message received until then. After SIGKILL the MCAP file is readable by a streaming
reader up to the last flushed chunk (see :mod:`auv_bringup.bag_writer`).
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool, String

from auv_bringup.bag_writer import BagWriter
from auv_bringup.recorder_config import PARAMS
from auv_msgs_py.contract import DEFAULT_NAMESPACE, message_class, relative_name, topic
from auv_msgs_py.diagnostics import ERROR, WARN
from auv_msgs_py.diagnostics_node import NodeDiagnostics
from auv_msgs_py.node_main import run_node, StartupError
from auv_msgs_py.params import declare, values
from auv_msgs_py.qos import publisher, qos_for, RECORDER_QOS


class RecorderNode(Node):
    """Thin ROS wrapper of :class:`auv_bringup.bag_writer.BagWriter`."""

    def __init__(self) -> None:
        super().__init__('recorder', namespace=DEFAULT_NAMESPACE)
        declare(self, PARAMS)
        cfg = values(self, PARAMS)
        if not cfg['output']:
            raise StartupError('output: the bag directory parameter is required')
        try:
            contract = [topic(n) for n in cfg['topics']]
            wait_for = [topic(n) for n in cfg['wait_for'] if n]
            self.writer = BagWriter(cfg['output'], chunk_size=cfg['chunk_size'])
        except (KeyError, FileExistsError, OSError, ValueError) as exc:
            raise StartupError(f'recorder: {exc}') from None
        self.cfg = cfg
        self.diag_lost = 0                          # samples the middleware reports lost
        self.diag_mark = (0, 0)                     # (node time, messages) at a report
        self.diag = NodeDiagnostics(self, 'recording', self.diagnostics)
        # Contract names resolve in this node's namespace (and through its remappings): the
        # bag holds the names the topics have on the bus (/auv2/odometry under /auv2).
        names = [self.resolve_topic_name(t.relative) for t in contract]
        manifest = self.resolve_topic_name(relative_name('/auv/run_manifest'))
        for name, info in zip(names, contract, strict=True):
            self.writer.add_topic(name, info.type, [qos_for(info.relative)])
            if name == manifest:
                continue
            qos = qos_for(info.relative) if info.qos == 'latched' else RECORDER_QOS
            self.create_subscription(message_class(info.type), name,
                                     self._callback(name), qos, raw=True,
                                     event_callbacks=self._diag_events())
        if cfg['manifest_file'] and manifest in names:
            text = pathlib.Path(cfg['manifest_file']).read_text()
            json.loads(text)  # refuse a malformed manifest early
            self.writer.write_message(manifest, self.get_clock().now().nanoseconds,
                                      String(data=text))
        wait = ([self.resolve_topic_name(t.relative) for t in wait_for]
                or [n for n in names if n != manifest])
        self.wait_for = wait
        self.found_at: float | None = None
        self.pub_ready = publisher(self, 'recorder/ready')
        self.ready = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self.check_ready, clock=steady)
        # Written chunks reach the OS within 0.2 s even when no message arrives.
        self.create_timer(0.2, self.writer.flush, clock=steady)
        self.get_logger().info(f'recording {len(names)} topics to {cfg["output"]}')

    def _callback(self, name: str):
        def on_message(data: bytes) -> None:
            self.writer.write(name, self.get_clock().now().nanoseconds, data)
        return on_message

    def _diag_events(self):
        from rclpy.event_handler import SubscriptionEventCallbacks

        def lost(info) -> None:
            self.diag_lost += info.total_count_change
        return SubscriptionEventCallbacks(message_lost=lost)

    def diagnostics(self) -> dict:
        """``/diagnostics`` key-values and problems (docs/DESIGN.md)."""
        now, written = self.get_clock().now().nanoseconds, self.writer.message_count
        then, before = self.diag_mark
        self.diag_mark = (now, written)
        problems = []
        if self.diag_lost:
            problems.append((ERROR, f'{self.diag_lost} message(s) lost before recording'))
        if self.writer.closed:
            problems.append((ERROR, 'bag closed'))
        if not self.ready:
            missing = [n for n in self.wait_for if self.count_publishers(n) == 0]
            problems.append((WARN, 'not ready: no publisher yet for ' + ', '.join(missing)
                             if missing else 'not ready: settling'))
        return {'values': {
            'bag': self.cfg['output'], 'ready': self.ready, 'messages written': written,
            'messages lost': self.diag_lost,
            'write rate [msg/s]': (written - before) / ((now - then) * 1e-9)
            if now > then else float('nan'),
            **{f'{name} messages': info.count for name, info in self.writer.topics.items()}},
            'problems': problems}

    def check_ready(self) -> None:
        if self.ready:
            return
        missing = [n for n in self.wait_for if self.count_publishers(n) == 0]
        if missing:
            self.found_at = None
            return
        if self.found_at is None:
            self.found_at = time.monotonic()
        if time.monotonic() - self.found_at >= self.cfg['settle_time']:
            self.ready = True
            self.pub_ready.publish(Bool(data=True))
            self.get_logger().info('ready: a publisher found for every recorded topic')

    def close(self) -> None:
        """Finalise the bag (called on shutdown by :func:`run_node`)."""
        if not self.writer.closed:
            self.writer.close()
            # The ROS context may be shut down already (SIGINT): print, do not log to rosout.
            print(f'[recorder] bag closed: {self.writer.message_count} messages in '
                  f'{self.cfg["output"]}', file=sys.stderr, flush=True)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run auv_bringup recorder``."""
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
