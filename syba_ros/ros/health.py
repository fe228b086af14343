"""The node's own health on /diagnostics: is input arriving, does processing keep up, is input bad.

Every ``period_s`` the reporter publishes a DiagnosticArray on the absolute topic
``/diagnostics`` (what diagnostic_aggregator and rqt_robot_monitor read) with one status named
``syba_ros/<namespace>/<node name>`` (``syba_ros/feature_matcher`` without a namespace, so two
cars' nodes on one domain stay apart), hardware_id the node's fully qualified name. The node
calls ``record(duration_s)`` once per message it handled (accepted or rejected); rejections,
drops and restarts come from the node's ``counts`` Counter (keys ``skipped <topic>``, ``dropped
<reason>``, ``restart <reason>``). The level is worked out by ``health_status`` from plain
numbers, so the rules are testable without a ROS graph:

* ERROR: more than ``max_reject_fraction`` of the messages of the last period were rejected;
* WARN: no message for ``stale_input_s`` (or none yet); processing took more than ``max_load``
  of the period (slower than the input: the camera queue drops frames); any message rejected
  or any field dropped in the last period; restarts for more than half of the period's
  messages (a camera slower than ``max_stamp_jump`` allows, or stamps that do not advance: the
  matcher then publishes no field, and says so; surround_monitor handles an image and a field
  per pair, so its own restarts reach half at most, and ego_motion then gets no input). A
  restart now and then (a bag looping) is only counted;
* OK otherwise.

Times are monotonic wall time, not the node clock: a paused /clock must not hide a dead input.
"""
import time
from collections import Counter
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from ..core.config import check, setting
from . import qos
from .conversions import _diagnostic_array, _status

STATUS_PREFIX = 'syba_ros/'
REJECTED, DROPPED, RESTARTED = 'skipped ', 'dropped ', 'restart '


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


def _with_prefix(counts, prefix):
    return {key[len(prefix):]: value for key, value in sorted(counts.items())
            if key.startswith(prefix) and value}


def health_status(window_s, durations_s, since_input_s, window_counts, total_counts,
                  config: HealthConfig = HealthConfig()) -> HealthStatus:
    """The level, message and values of one report.

    window_s: length of the period reported on; durations_s: processing time of each message
    handled in it; since_input_s: time since the last message (None: never one);
    window_counts / total_counts: the node's counts during the period / since start.
    """
    handled = len(durations_s)
    rejected = sum(_with_prefix(window_counts, REJECTED).values())
    dropped = sum(_with_prefix(window_counts, DROPPED).values())
    restarts = _with_prefix(window_counts, RESTARTED)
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
              ('rejected', sum(_with_prefix(total_counts, REJECTED).values())),
              ('dropped', sum(_with_prefix(total_counts, DROPPED).values())),
              ('restarts', sum(_with_prefix(total_counts, RESTARTED).values()))]
    for prefix, label in ((REJECTED, 'rejected'), (DROPPED, 'dropped')):
        values += [(f'{label} {cause}', n)
                   for cause, n in _with_prefix(total_counts, prefix).items()]
    return HealthStatus(level, '; '.join(errors + warnings) or 'ok', tuple(values))


class HealthReporter:
    """Publishes ``health_status`` of its node on /diagnostics every ``config.period_s``."""

    def __init__(self, node, counts: Counter, config: HealthConfig = HealthConfig()):
        self.node, self.counts = node, counts
        self.hardware_id = node.get_fully_qualified_name()
        self.name = STATUS_PREFIX + self.hardware_id.lstrip('/')
        self.publisher = node.create_publisher(DiagnosticArray, '/diagnostics', qos.RESULTS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._durations = []
        self._last_input = None
        self._window_start = time.monotonic()
        self._counts_at_start = Counter(counts)
        self.config, self.timer = None, None
        self.configure(config)

    def configure(self, config: HealthConfig):
        """New settings; a new period restarts the timer."""
        if self.timer is None or config.period_s != self.config.period_s:
            if self.timer is not None:
                self.node.destroy_timer(self.timer)
            self.timer = self.node.create_timer(config.period_s, self.publish,
                                                clock=self._steady)
        self.config = config

    def record(self, duration_s: float):
        """One message handled (accepted or rejected) in duration_s of processing."""
        self._durations.append(duration_s)
        self._last_input = time.monotonic()

    def publish(self):
        now = time.monotonic()
        window = self.counts.copy()
        window.subtract(self._counts_at_start)
        status = health_status(now - self._window_start, self._durations,
                               None if self._last_input is None else now - self._last_input,
                               window, self.counts, self.config)
        self._durations, self._window_start = [], now
        self._counts_at_start = Counter(self.counts)
        header = Header(stamp=self.node.get_clock().now().to_msg())
        self.publisher.publish(_diagnostic_array(header, [
            _status(self.name, status.level, status.message, self.hardware_id, status.values)]))
