"""``replay``: publish a recorded bag back onto its topics with the original timing.

``replay BAG [--rate R] [--topics T ...] [--wait-subscribers N] [--domain-id ID]``

Like ``ros2 bag play``: messages go out as the stored serialized CDR bytes (nothing is
re-encoded), spaced by their recorded log times divided by ``--rate``. ``/clock`` is
replayed too when it was recorded, so sim-time nodes follow the bag's time.
``--wait-subscribers N`` waits until every replayed topic has N subscribers before the
first message (so a recorder started beside it misses nothing). A missing or truncated bag
ends with ``error: ...`` and exit status 2, not a traceback.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

__all__ = ['main', 'read_raw']


def read_raw(path: str | pathlib.Path, topics: list[str] | None = None):
    """``(connections {topic: msgtype}, [(log_time_ns, topic, bytes), ...])`` of a bag.

    Raises
    ------
    auv_bringup.bag_io.BagError
        Missing, malformed or truncated bag (the message names the path and the problem).
    """
    from rosbags.rosbag2 import Reader

    from auv_bringup.bag_io import BagError

    path = pathlib.Path(path)
    if not (path / 'metadata.yaml').exists():
        raise BagError(f'{path}: not a rosbag2 directory (no metadata.yaml)')
    try:
        with Reader(path) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            types = {c.topic: c.msgtype for c in conns}
            items = [(t, c.topic, bytes(raw)) for c, t, raw in reader.messages(connections=conns)]
    except Exception as exc:  # rosbags raises several types for damaged files
        raise BagError(f'{path}: cannot be read ({type(exc).__name__}: {exc}); a bag cut off '
                       'by a crash can be salvaged with `analyze`, which reads what is left') \
            from None
    items.sort(key=lambda item: item[0])
    return types, items


def main(argv: list[str] | None = None) -> int:
    """Command line of ``replay``."""
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.splitlines()[0])
    parser.add_argument('bag')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (> 0)')
    parser.add_argument('--topics', nargs='*', default=None)
    parser.add_argument('--wait-subscribers', type=int, default=0)
    parser.add_argument('--wait-timeout', type=float, default=30.0)
    parser.add_argument('--domain-id', type=int, default=None)
    args = parser.parse_args(argv)
    if not args.rate > 0:
        print(f'error: --rate must be > 0, got {args.rate}', file=sys.stderr)
        return 2

    from auv_bringup.bag_io import BagError

    try:
        types, items = read_raw(args.bag, args.topics)
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2

    import rclpy
    from rclpy.duration import Duration

    from auv_msgs_py.contract import TOPICS
    from auv_msgs_py.qos import COMMAND_QOS, qos_for
    from auv_msgs_py.shared import message_class

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(domain_id=args.domain_id)
    node = rclpy.create_node('replay')
    try:
        pubs = {name: node.create_publisher(message_class(msgtype), name,
                                            qos_for(name) if name in TOPICS else COMMAND_QOS)
                for name, msgtype in types.items()}
        if args.wait_subscribers > 0:
            end = time.monotonic() + args.wait_timeout
            while any(p.get_subscription_count() < args.wait_subscribers
                      for p in pubs.values()):
                if time.monotonic() > end:
                    print('error: subscribers did not appear in time', file=sys.stderr)
                    return 2
                rclpy.spin_once(node, timeout_sec=0.05)
            time.sleep(0.5)
        t_bag0 = items[0][0] if items else 0
        t_wall0 = time.monotonic()
        for log_time, name, data in items:
            due = t_wall0 + (log_time - t_bag0) * 1e-9 / args.rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pubs[name].publish(data)
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5.0))
        print(f'replayed {len(items)} messages on {len(pubs)} topics in '
              f'{time.monotonic() - t_wall0:.1f} s')
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
