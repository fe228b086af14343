"""
When a node's input stream starts over (a bag loop, a gap, a new resolution).

And the one way every node counts and logs it. See docs/reliability.md, "Nodes", and
docs/ros_interface.md, "`motion_field` (sensor_msgs/PointCloud2)".
"""
from dataclasses import dataclass
from typing import Optional

from .counts import NodeCounts
from .guard import KeyedThrottle
from ..core.config import check, setting


@dataclass(frozen=True)
class ContinuityOptions:
    """When a node forgets its history and starts over."""

    max_stamp_jump: float = setting(0.5, 'start over when consecutive stamps are further apart '
                                    'than this, s (a stamp going backwards always does)',
                                    0.001, 3600.0)

    def validate(self):
        return check(self)


def discontinuity(previous_stamp, stamp, max_jump_s, previous_size=None, size=None):
    """Return why a stream restarts between the previous frame and this one, or None (ns)."""
    if previous_stamp is None:
        return None
    if size != previous_size:
        return 'resolution_change'
    if stamp <= previous_stamp:
        return 'stamp_backwards'
    if stamp - previous_stamp > max_jump_s * 1e9:
        return 'stamp_jump'
    return None


class RestartWatch:
    """
    A node's check of its stream.

    Each restart is counted by reason in ``counts.restarts`` and logged as "starting over:
    <reason>", at most one line per reason per LOG_THROTTLE_S.
    """

    def __init__(self, node, counts: NodeCounts):
        self.node, self.counts = node, counts
        self._log = KeyedThrottle()

    def restarted(self, previous_stamp, stamp, max_jump_s, previous_size=None,
                  size=None) -> Optional[str]:
        """Return the reason the stream restarts before this frame (``discontinuity``), or None."""
        reason = discontinuity(previous_stamp, stamp, max_jump_s, previous_size, size)
        if reason:
            self.counts.restarts[reason] += 1
            if self._log.ready(reason):
                self.node.get_logger().info(f'starting over: {reason}')
        return reason
