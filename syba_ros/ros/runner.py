"""The one main() of every syba_ros node and tool, and the guard that keeps a node alive.

``run_node`` initialises rclpy (so ``--ros-args`` remaps, params files and use_sim_time apply),
spins, and ends cleanly on Ctrl-C / SIGTERM / an external shutdown with exit code 0, also when a
second Ctrl-C comes during the cleanup (a terminal and ``ros2 launch`` each send one): from the
stop on, both signals are ignored, as the process is ending. A node
that cannot start (an invalid parameter, rcl refusing its arguments) ends with code 2 and the
reason on one line; once running, an exception no MessageGuard catches (rclpy's own /clock
callback on a negative time) is logged and counted, and the node carries on.
"""
import importlib
import math
import os
import re
import signal
import sys
import threading
import time
from collections import Counter
from contextlib import contextmanager

import rclpy
import rclpy.logging
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ..io.frames import InputError, one_line
from ..io.signals import HeldSignals, interrupt

LOG_THROTTLE_S = 5.0
SPIN_WAKE_S = 0.5  # the spin loop looks at rclpy.ok() at least this often
# A stop that has not ended this long after the node was asked to stop ends the process without
# the rest of the cleanup: `ros2 launch` escalates to SIGTERM after 5 s and SIGKILL after 10
STOP_GRACE_S = 4.0


class KeyedThrottle:
    """At most one log line per ``period_s`` for each key (an input topic, a drop reason):
    rclpy's throttle is per call site, so one cause kept another's first line quiet."""

    def __init__(self, period_s: float = LOG_THROTTLE_S):
        self.period_s = period_s
        self._logged_at = {}  # key -> time.monotonic() of its last line

    def ready(self, key) -> bool:
        """Whether a line for key may be logged now (and note that it is)."""
        now = time.monotonic()
        if now - self._logged_at.get(key, -math.inf) < self.period_s:
            return False
        self._logged_at[key] = now
        return True


class MessageGuard:
    """Wraps callbacks so one bad message is logged (throttled) and counted, never fatal, and
    every message's processing time reaches the node's health reporter.

    Skips are counted in ``counts['skipped <what>']``: the node's own Counter, which the health
    reports read and ``run_node`` logs when the node stops. The log line is throttled per
    ``what`` (a bad cloud 1 s after a bad image went unlogged).
    """

    def __init__(self, node, counts: Counter, health):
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
                self.counts[f'skipped {what}'] += 1
                if self._throttle.ready(what):
                    self.node.get_logger().warning(
                        f'{what}: skipped a message ({type(error).__name__}: {error}); '
                        f'{self.counts[f"skipped {what}"]} skipped so far')
            finally:
                self.health.record(time.perf_counter() - start)
        return guarded


def run_node(node_class, args=None) -> int:
    """Create node_class(), spin until shutdown; the exit code for the console script.

    A node keeps a ``counts`` Counter (messages in and out, skips, restarts, drops).
    """
    def cannot_start(error) -> int:
        print(f'{node_class.__name__}: cannot start: {one_line(error)}', file=sys.stderr)
        return 2

    try:
        rclpy.init(args=args)
    except RuntimeError as error:  # rcl's: an unreadable params file, a malformed -p
        return cannot_start(error)
    node = None
    stopping = False  # asked to stop (not failing): only then may the cleanup be cut short
    try:
        try:
            node = node_class()
        except (ValueError, ParameterException) as error:
            return cannot_start(error)
        spin(node)
        stopping = True
    except (KeyboardInterrupt, ExternalShutdownException):
        stopping = True
    except RuntimeError:
        if rclpy.ok():
            raise
        stopping = True  # SIGINT/SIGTERM shut the context down while the node was being built
    finally:
        # the stop is under way: a second Ctrl-C (or launch's SIGTERM) must not cut the cleanup
        # short, nor end the process by the signal while Python finalises
        held = HeldSignals()
        held.hold()
        counts = '' if node is None else ', '.join(
            f'{key}: {value}' for key, value in sorted(node.counts.items()))
        watchdog = _stop_watchdog(node_class.__name__, counts) if stopping else None
        try:
            if node is not None:
                name = node.get_name()
                node.destroy_node()
                # a plain logger: the node's would publish to /rosout of a context shut down
                rclpy.logging.get_logger(name).info(f'stopping; {counts or "no messages"}')
            shut_down()
        finally:
            if watchdog is not None:
                watchdog.cancel()
            held.ignore()
    return 0


def _stop_watchdog(name, counts):
    """A timer that ends the process (exit 0: it was asked to stop) when the cleanup has not
    finished within STOP_GRACE_S: a node must stop on SIGINT even when destroying its DDS
    entities blocks. Its line carries the counts the "stopping" line would have logged (the
    ROS log file may lose its last buffered lines). Cancelled once the cleanup is done; only
    armed for a stop, so a node that fails still shows its traceback."""
    def give_up():
        print(f'{name}: the stop took over {STOP_GRACE_S:g} s; ending without the rest of '
              f'the cleanup; {counts or "no messages"}', file=sys.stderr, flush=True)
        os._exit(0)

    watchdog = threading.Timer(STOP_GRACE_S, give_up)
    watchdog.daemon = True
    watchdog.start()
    return watchdog


def spin(node):
    """Spin until shutdown. MessageGuard keeps the nodes' own callbacks alive; an exception
    from any other (rclpy's /clock subscription raises on a negative time) is logged and
    counted in ``counts['callback errors']``, not fatal."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            try:
                executor.spin_once(timeout_sec=SPIN_WAKE_S)
            except ExternalShutdownException:  # the stop (KeyboardInterrupt is no Exception)
                raise
            except Exception as error:
                if not rclpy.ok():
                    break
                node.counts['callback errors'] += 1
                node.get_logger().error(f'a callback failed ({type(error).__name__}: {error}); '
                                        f'{node.counts["callback errors"]} so far',
                                        throttle_duration_sec=LOG_THROTTLE_S)
    finally:
        executor.shutdown()


def shut_down():
    """rclpy.try_shutdown, which can lose a race with rclpy's own signal handler: a SIGINT
    between its "still running?" check and its shutdown makes rcl say "already called"."""
    try:
        rclpy.try_shutdown()
    except RuntimeError:  # rclpy's RCLError
        if rclpy.ok():
            raise


def main_for(node_class):
    """The console-script entry point for a node class."""
    def main(args=None):
        sys.exit(run_node(node_class, args))
    return main


@contextmanager
def tool_session():
    """rclpy for a command-line tool: SIGINT and SIGTERM raise KeyboardInterrupt in Python (the
    tool decides how to stop cleanly), and rclpy is always shut down at the end."""
    previous = {number: signal.signal(number, interrupt)
                for number in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield
    finally:
        shut_down()
        for number, handler in previous.items():
            signal.signal(number, handler)


def check_topic_names(topics):
    """InputError naming the first topic that is no valid ROS name (it would carry nothing)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    for topic in topics:
        try:
            validate_full_topic_name(topic)
        except InvalidTopicNameException:
            raise InputError(f'{topic}: not a valid topic name') from None


MESSAGE_TYPE = re.compile(r'([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)')


def message_class(msgtype: str):
    """'sensor_msgs/msg/Image' -> the rclpy message class (rosidl_runtime_py is not a wheel).

    The name comes from a bag or the graph, so only <package>/msg/<Type> is imported, and only
    a ROS message class is returned.
    """
    match = MESSAGE_TYPE.fullmatch(msgtype)
    if not match:
        raise ValueError(f'{msgtype!r} is not a message type name (<package>/msg/<Type>)')
    package, name = match.groups()
    try:
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {msgtype} is not installed') from None
    if not hasattr(cls, '__import_type_support__'):
        raise ValueError(f'{msgtype} is not a ROS message class')
    return cls
