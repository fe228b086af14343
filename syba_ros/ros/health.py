"""
The node's own health on /diagnostics: is input arriving, does processing keep up, is input bad.

Times are monotonic wall time, not the node clock: a paused /clock must not hide a dead input.
See docs/reliability.md, "Health diagnostics (`/diagnostics`)".
"""
from dataclasses import dataclass
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from . import qos
from .counts import NodeCounts
from ..conversions.diagnostics import diagnostic_array, diagnostic_status
from ..core.config import check, setting

STATUS_PREFIX = 'syba_ros/'


@dataclass(frozen=True)
class HealthConfig:
    """When the node reports itself degraded; parameters ``health.<field>``."""

    period_s: float = setting(1.0, 'seconds between the health reports on /diagnostics',
                              0.1, 60.0)
    stale_input_s: float = setting(3.0, 'WARN when no message arrived for this long, s',
                                   0.1, 3600.0)
    max_load: float = setting(0.9, 'WARN when processing takes more than this share of the '
                              'time (1 = slower than the input)', 0.05, 1.0)
    max_reject_fraction: float = setting(0.5, 'ERROR when more than this share of the last '
                                         "period's messages was rejected as bad input",
                                         0.0, 1.0)

    def validate(self):
        return check(self)


@dataclass(frozen=True)
class HealthStatus:
    level: str  # 'OK', 'WARN' or 'ERROR'
    message: str  # 'ok' or the reasons, '; '-joined
    values: tuple  # (key, value) pairs, in report order


def _nonzero(counter) -> dict:
    return {key: n for key, n in sorted(counter.items()) if n}


def health_status(window_s, durations_s, since_input_s, window_counts: NodeCounts,
                  total_counts: NodeCounts, config: HealthConfig = HealthConfig()) -> HealthStatus:
    """
    Return the level, message and values of one report.

    Worked out from plain numbers, so the rules are testable without a ROS graph. ERROR: more
    than ``max_reject_fraction`` of the period's messages were rejected. WARN: no message for
    ``stale_input_s`` (or none yet); processing took more than ``max_load`` of the period; any
    message rejected or any field dropped in the period; restarts for more than half of the
    period's messages. A restart now and then (a bag looping) is only counted. OK otherwise.

    window_s: length of the period reported on; durations_s: processing time of each message
    handled in it; since_input_s: time since the last message (None: never one);
    window_counts / total_counts: the node's counts during the period / since start.
    """
    handled = len(durations_s)
    rejected = sum(_nonzero(window_counts.rejected).values())
    dropped = sum(_nonzero(window_counts.dropped).values())
    restarts = _nonzero(window_counts.restarts)
    busy_s = float(sum(durations_s))
    load = busy_s / window_s if window_s > 0 else 0.0
    errors, warnings = [], []
    if handled and rejected > config.max_reject_fraction * handled:
        errors.append(f'{rejected} of {handled} messages rejected')
    elif rejected:
        warnings.append(f'{rejected} of {handled} messages rejected')
    if since_input_s is None:
        warnings.append('no input yet')
    elif since_input_s > config.stale_input_s:
        warnings.append(f'no input for {since_input_s:.1f} s')
    if load > config.max_load:
        warnings.append(f'processing {100 * load:.0f} % of the time: slower than the input')
    if dropped:
        warnings.append(f'{dropped} dropped')
    if handled and sum(restarts.values()) > handled / 2:
        causes = ', '.join(f'{cause} {n}' for cause, n in restarts.items())
        warnings.append(f'{sum(restarts.values())} restarts in {handled} messages ({causes}): '
                        f'the history starts over all the time')
    level = 'ERROR' if errors else 'WARN' if warnings else 'OK'
    values = [('input_rate_hz', handled / window_s if window_s > 0 else 0.0),
              ('processing_mean_ms', 1000.0 * busy_s / handled if handled else float('nan')),
              ('processing_max_ms', 1000.0 * max(durations_s) if handled else float('nan')),
              ('load', load),
              ('since_input_s', float('nan') if since_input_s is None else since_input_s),
              ('rejected', sum(_nonzero(total_counts.rejected).values())),
              ('dropped', sum(_nonzero(total_counts.dropped).values())),
              ('restarts', sum(_nonzero(total_counts.restarts).values()))]
    for label, counter in (('rejected', total_counts.rejected),
                           ('dropped', total_counts.dropped)):
        values += [(f'{label} {cause}', n) for cause, n in _nonzero(counter).items()]
    return HealthStatus(level, '; '.join(errors + warnings) or 'ok', tuple(values))


class HealthReporter:
    """
    Publishes ``health_status`` of its node on /diagnostics every ``config.period_s``.

    One status named ``syba_ros/<namespace>/<node name>``, hardware_id the node's fully
    qualified name. The node calls ``record(duration_s)`` once per message it handled (accepted
    or rejected); rejections, drops and restarts come from the node's ``counts`` (a NodeCounts).
    """

    def __init__(self, node, counts: NodeCounts, config: HealthConfig = HealthConfig()):
        self.node, self.counts = node, counts
        self.hardware_id = node.get_fully_qualified_name()
        self.name = STATUS_PREFIX + self.hardware_id.lstrip('/')
        self.publisher = node.create_publisher(DiagnosticArray, '/diagnostics', qos.RESULTS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._durations = []
        self._last_input = None
        self._window_start = time.monotonic()
        self._counts_at_start = counts.copy()
        self.config, self.timer = None, None
        self.configure(config)

    def configure(self, config: HealthConfig):
        """Apply new settings; a new period restarts the timer."""
        if self.timer is None or config.period_s != self.config.period_s:
            if self.timer is not None:
                self.node.destroy_timer(self.timer)
            self.timer = self.node.create_timer(config.period_s, self.publish,
                                                clock=self._steady)
        self.config = config

    def record(self, duration_s: float):
        """Note one message handled (accepted or rejected) in duration_s of processing."""
        self._durations.append(duration_s)
        self._last_input = time.monotonic()

    def publish(self):
        now = time.monotonic()
        window = self.counts.since(self._counts_at_start)
        status = health_status(now - self._window_start, self._durations,
                               None if self._last_input is None else now - self._last_input,
                               window, self.counts, self.config)
        self._durations, self._window_start = [], now
        self._counts_at_start = self.counts.copy()
        header = Header(stamp=self.node.get_clock().now().to_msg())
        self.publisher.publish(diagnostic_array(header, [diagnostic_status(
            self.name, status.level, status.message, self.hardware_id, status.values)]))
