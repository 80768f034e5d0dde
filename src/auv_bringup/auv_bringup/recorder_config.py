"""Parameters of the ``recorder`` node (spec table). Pure: no rclpy import."""

from __future__ import annotations

from auv_msgs_py.contract import RECORDED_TOPICS
from auv_msgs_py.params import ParamSpec

__all__ = ['PARAMS']

PARAMS = (
    ParamSpec('output', '', 'bag directory to create (required; must not exist)',
              read_only=True),
    ParamSpec('topics', list(RECORDED_TOPICS), 'topics to record (contract names)',
              read_only=True),
    ParamSpec('wait_for', [''], 'topics that must have a publisher before ready is latched '
              "(default [''] = every recorded topic but the manifest)", read_only=True),
    ParamSpec('manifest_file', '', 'JSON file written into the bag as /auv/run_manifest',
              read_only=True),
    ParamSpec('settle_time', 0.5, 'wall time between finding the publishers and ready [s]',
              (0.0, 30.0), read_only=True),
    ParamSpec('chunk_size', 65536, 'MCAP chunk size: the crash-loss window [bytes]',
              (1024, 64 * 1024 * 1024), read_only=True),
)
