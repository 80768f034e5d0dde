"""``replay``: publish a recorded bag back onto its topics with the original timing.

``replay BAG [--rate R] [--start-offset S] [--loop] [--clock [HZ]] [--topics T ...]
[--remap FROM:=TO ...] [--delay S] [--wait-subscribers N] [--domain-id ID]``

The options of ``ros2 bag play`` that a user of this project needs, with its meaning:

* messages go out as the stored serialized CDR bytes (nothing is re-encoded), in log-time
  order, spaced by their recorded log times divided by ``--rate``;
* ``--start-offset S`` starts S seconds (bag time) after the bag's first message;
* ``--loop`` plays the bag again from the start (and the offset) until interrupted;
* ``--clock [HZ]`` publishes ``/clock`` at HZ (default 40, as ``ros2 bag play --clock``)
  with the playback position in bag time (the log times: simulation time for lockstep and
  in-process bags), so nodes with ``use_sim_time:=true`` run on the recording's time; a
  ``/clock`` recorded in the bag is then not replayed (one source of time). Without
  ``--clock`` a recorded ``/clock`` is replayed like any topic;
* ``--topics`` replays only those topics, ``--remap FROM:=TO`` publishes topic FROM
  under the name TO;
* each publisher offers the QoS recorded in ``metadata.yaml`` (``offered_qos_profiles``),
  as ``ros2 bag play`` does, so a latched topic is transient local again; a topic recorded
  without QoS gets the contract's profile (:mod:`auv_msgs_py.qos`). A recorded history of
  ``unknown`` / ``system_default`` (bags of ``ros2 bag record``) becomes keep-last 1000,
  deep enough that a reliable subscriber loses nothing at the recorded rates.

``--wait-subscribers N`` waits until every replayed topic has had N subscribers for a
second before the first message (so a recorder started beside it misses nothing; a
volatile reader that has not matched the writer yet loses what is sent before);
``--delay S`` sleeps S seconds more before playing (each loop), as in ``ros2 bag play``.
A missing or truncated bag
or a bad option ends with ``error: ...`` and exit status 2, not a traceback.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

import yaml

__all__ = ['main', 'read_raw', 'recorded_qos', 'parse_remaps']

#: ``RMW_DURATION_INFINITE`` [ns]: the middleware default, left unset on the publisher.
_INFINITE_NS = 2**63 - 1
_UNKNOWN_HISTORY_DEPTH = 1000
#: Time the subscribers must have been there before the first message [s, wall].
_SETTLE = 1.0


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


def recorded_qos(path: str | pathlib.Path) -> dict[str, list[dict]]:
    """``{topic: [offered profile mapping, ...]}`` from a bag's ``metadata.yaml``.

    Version 9 stores a sequence of mappings, versions 4-8 the same as YAML text (an empty
    text: none recorded). Policies of version-8 integer form are mapped to their names.
    """
    info = yaml.safe_load((pathlib.Path(path) / 'metadata.yaml').read_text())
    out = {}
    for entry in info['rosbag2_bagfile_information'].get('topics_with_message_count') or []:
        meta = entry['topic_metadata']
        profiles = meta.get('offered_qos_profiles') or []
        if isinstance(profiles, str):
            profiles = yaml.safe_load(profiles) or []
        out[meta['name']] = list(profiles)
    return out


_INT_POLICIES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic',
                   'unknown', 'best_available'),
}


def _policy_name(entry: dict, what: str) -> str:
    value = entry.get(what, 'system_default')
    if isinstance(value, int) and not isinstance(value, bool):
        names = _INT_POLICIES[what]
        return names[value] if 0 <= value < len(names) else 'unknown'
    return str(value).lower()


def to_profile(entry: dict):
    """rclpy ``QoSProfile`` of one recorded profile mapping (see :func:`recorded_qos`)."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def policy(enum, what: str, fallback):
        name = _policy_name(entry, what).upper()
        return fallback if name in ('UNKNOWN', 'SYSTEM_DEFAULT') or name not in \
            enum.__members__ else enum[name]

    history = policy(HistoryPolicy, 'history', None)
    depth = int(entry.get('depth') or 0)
    if history is None or (history == HistoryPolicy.KEEP_LAST and depth <= 0):
        history, depth = HistoryPolicy.KEEP_LAST, _UNKNOWN_HISTORY_DEPTH
    kwargs = {}
    for what in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        value = entry.get(what) or {}
        sec, nsec = int(value.get('sec', 0)), int(value.get('nsec', 0))
        if 0 < sec * 1_000_000_000 + nsec and sec < 9223372036:  # else: default (infinite)
            kwargs[what] = Duration(nanoseconds=sec * 1_000_000_000 + nsec)
    return QoSProfile(
        history=history, depth=max(depth, 1),
        reliability=policy(ReliabilityPolicy, 'reliability', ReliabilityPolicy.RELIABLE),
        durability=policy(DurabilityPolicy, 'durability', DurabilityPolicy.VOLATILE),
        liveliness=policy(LivelinessPolicy, 'liveliness', LivelinessPolicy.SYSTEM_DEFAULT),
        avoid_ros_namespace_conventions=bool(entry.get('avoid_ros_namespace_conventions',
                                                       False)),
        **kwargs)


def publisher_qos(name: str, profiles: list[dict]):
    """The profile to offer on ``name``: the recorded one (all publishers agreeing on the
    policies that matter for matching, as ``Rosbag2QoS::adapt_offer_to_recorded_offers``),
    else the contract's."""
    from auv_msgs_py.contract import TOPICS
    from auv_msgs_py.qos import COMMAND_QOS, qos_for

    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    if profiles and all({k: p.get(k) for k in keys} == {k: profiles[0].get(k) for k in keys}
                        for p in profiles):
        return to_profile(profiles[0])
    if profiles:
        print(f'warning: {name}: the recorded publishers offered different QoS; offering the '
              'contract profile', file=sys.stderr)
    return qos_for(name) if name in TOPICS else COMMAND_QOS


def parse_remaps(rules: list[str]) -> dict[str, str]:
    """``['from:=to', ...]`` -> ``{from: to}``; ``ValueError`` names a malformed rule."""
    out = {}
    for rule in rules:
        src, sep, dst = rule.partition(':=')
        if not sep or not src.startswith('/') or not dst.startswith('/'):
            raise ValueError(f'--remap {rule!r}: expected /from:=/to (absolute topic names)')
        out[src] = dst
    return out


def _play(pubs, items, args, clock_pub) -> int:
    """Publish ``items`` (one pass, or passes until interrupted with ``--loop``)."""
    from auv_msgs_py.conversions import clock_msg

    if not items:
        return 0
    t_start = items[0][0] + int(round(args.start_offset * 1e9))
    items = [it for it in items if it[0] >= t_start]
    if not items:
        print(f'warning: nothing to replay {args.start_offset} s into the bag', file=sys.stderr)
        return 0
    period = 1.0 / args.clock if clock_pub is not None else None
    sent = 0
    while True:
        time.sleep(args.delay)
        wall0 = next_tick = time.monotonic()
        for log_time, name, data in items:
            due = wall0 + (log_time - t_start) * 1e-9 / args.rate
            while True:
                now = time.monotonic()
                if period is not None and next_tick <= min(now, due):
                    bag_now = t_start + int((next_tick - wall0) * args.rate * 1e9)
                    clock_pub.publish(clock_msg(min(bag_now, log_time)))
                    next_tick += period
                    if next_tick < now:  # fell behind: no burst of stale ticks
                        next_tick = now + period
                    continue
                wake = due if period is None else min(due, next_tick)
                if wake <= now:
                    break
                time.sleep(wake - now)
            pubs[name].publish(data)
            sent += 1
        if not args.loop:
            return sent


def main(argv: list[str] | None = None) -> int:
    """Command line of ``replay``."""
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.splitlines()[0])
    parser.add_argument('bag')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (> 0)')
    parser.add_argument('--start-offset', type=float, default=0.0,
                        help='start this many seconds (bag time) into the bag (>= 0)')
    parser.add_argument('--loop', action='store_true', help='play again until interrupted')
    parser.add_argument('--clock', type=float, nargs='?', const=40.0, default=None,
                        metavar='HZ', help='publish /clock from the bag at HZ (default 40)')
    parser.add_argument('--topics', nargs='*', default=None, help='replay only these topics')
    parser.add_argument('--remap', nargs='+', action='extend', default=[],
                        metavar='FROM:=TO', help='publish topic FROM as TO')
    parser.add_argument('--delay', type=float, default=0.0,
                        help='sleep this long before playing (each loop) [s]')
    parser.add_argument('--wait-subscribers', type=int, default=0)
    parser.add_argument('--wait-timeout', type=float, default=30.0)
    parser.add_argument('--domain-id', type=int, default=None)
    args = parser.parse_args(argv)
    problems = []
    if not args.rate > 0:
        problems.append(f'--rate must be > 0, got {args.rate}')
    if not args.start_offset >= 0:
        problems.append(f'--start-offset must be >= 0, got {args.start_offset}')
    if not args.delay >= 0:
        problems.append(f'--delay must be >= 0, got {args.delay}')
    if args.clock is not None and not args.clock > 0:
        problems.append(f'--clock must be > 0 Hz, got {args.clock}')
    try:
        remaps = parse_remaps(args.remap)
    except ValueError as exc:
        problems.append(str(exc))
    if problems:
        print(f'error: {"; ".join(problems)}', file=sys.stderr)
        return 2

    from auv_bringup.bag_io import BagError

    try:
        types, items = read_raw(args.bag, args.topics)
        profiles = recorded_qos(args.bag)
    except (BagError, OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.clock is not None and '/clock' in types:
        types.pop('/clock')
        items = [it for it in items if it[1] != '/clock']

    import rclpy
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock

    from auv_msgs_py.contract import message_class
    from auv_msgs_py.qos import qos_for

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(domain_id=args.domain_id)
    node = rclpy.create_node('replay')
    sent = 0
    try:
        pubs = {name: node.create_publisher(message_class(msgtype), remaps.get(name, name),
                                            publisher_qos(name, profiles.get(name, [])))
                for name, msgtype in types.items()}
        clock_pub = (node.create_publisher(Clock, '/clock', qos_for('/clock'))
                     if args.clock is not None else None)
        if args.wait_subscribers > 0:
            end = time.monotonic() + args.wait_timeout
            found = None
            while found is None or time.monotonic() - found < _SETTLE:
                if time.monotonic() > end:
                    print('error: subscribers did not appear in time', file=sys.stderr)
                    return 2
                if any(p.get_subscription_count() < args.wait_subscribers
                       for p in pubs.values()):
                    found = None
                elif found is None:
                    found = time.monotonic()
                rclpy.spin_once(node, timeout_sec=0.05)
        wall0 = time.monotonic()
        sent = _play(pubs, items, args, clock_pub)
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5.0))
        print(f'replayed {sent} messages on {len(pubs)} topics in '
              f'{time.monotonic() - wall0:.1f} s', flush=True)
    except KeyboardInterrupt:
        print('replay interrupted', flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
