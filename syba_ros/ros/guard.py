"""
Keeping a node alive through bad input.

Each bad message is logged (throttled per cause) and counted, never fatal. See
docs/reliability.md, "Nodes".
"""
import math
import time

from .counts import NodeCounts

LOG_THROTTLE_S = 5.0


class KeyedThrottle:
    """
    At most one log line per ``period_s`` for each key (an input topic, a drop reason).

    Not rclpy's throttle: it is per call site, so one cause would keep another's first line quiet.
    """

    def __init__(self, period_s: float = LOG_THROTTLE_S):
        self.period_s = period_s
        self._logged_at = {}  # key -> time.monotonic() of its last line

    def ready(self, key) -> bool:
        """Return whether a line for key may be logged now (and note that it is)."""
        now = time.monotonic()
        if now - self._logged_at.get(key, -math.inf) < self.period_s:
            return False
        self._logged_at[key] = now
        return True


class MessageGuard:
    """
    Wraps callbacks so one bad message is logged (throttled) and counted, never fatal.

    Every message's processing time also reaches the node's health reporter. A skip is counted
    in ``counts.rejected[what]`` (the node's NodeCounts, which the health reports read and
    ``run_node`` logs when the node stops); its log line is throttled per ``what``, so one
    input's bad messages do not hide another's.
    """

    def __init__(self, node, counts: NodeCounts, health):
        self.node, self.counts, self.health = node, counts, health
        self._throttle = KeyedThrottle()

    def wrap(self, callback, what: str):
        def guarded(msg):
            start = time.perf_counter()
            try:
                return callback(msg)
            except Exception as error:  # any bad message: count it and carry on
                if not self.node.context.ok():
                    return None  # shutting down: publishing failed, the message was fine
                self.counts.rejected[what] += 1
                if self._throttle.ready(what):
                    self.node.get_logger().warning(
                        f'{what}: skipped a message ({type(error).__name__}: {error}); '
                        f'{self.counts.rejected[what]} skipped so far')
            finally:
                self.health.record(time.perf_counter() - start)
        return guarded
