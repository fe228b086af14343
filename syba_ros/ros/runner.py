"""The one main() of every syba_ros node and tool, and the guard that keeps a node alive.

``run_node`` initialises rclpy (so ``--ros-args`` remaps, params files and use_sim_time apply),
spins, and ends cleanly on Ctrl-C / SIGTERM / an external shutdown with exit code 0. A node that
cannot start because of an invalid parameter ends with code 2 and the reason on one line.
"""
import importlib
import re
import signal
import sys
import time
from collections import Counter
from contextlib import contextmanager

import rclpy
import rclpy.logging
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from ..io.frames import InputError, one_line
from ..io.signals import interrupt

LOG_THROTTLE_S = 5.0


class MessageGuard:
    """Wraps callbacks so one bad message is logged (throttled) and counted, never fatal, and
    every message's processing time reaches the node's health reporter.

    Skips are counted in ``counts['skipped <what>']``: the node's own Counter, which the health
    reports read and ``run_node`` logs when the node stops.
    """

    def __init__(self, node, counts: Counter, health):
        self.node, self.counts, self.health = node, counts, health

    def wrap(self, callback, what: str):
        def guarded(msg):
            start = time.perf_counter()
            try:
                return callback(msg)
            except Exception as error:  # any bad message: count it and carry on
                if not self.node.context.ok():
                    return None  # shutting down: publishing failed, the message was fine
                self.counts[f'skipped {what}'] += 1
                self.node.get_logger().warning(
                    f'{what}: skipped a message ({type(error).__name__}: {error}); '
                    f'{self.counts[f"skipped {what}"]} skipped so far',
                    throttle_duration_sec=LOG_THROTTLE_S)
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
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as error:
        return cannot_start(error)
    except RuntimeError:
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM shut the context down while the node was still being built
    finally:
        if node is not None:
            name = node.get_name()
            counts = ', '.join(f'{key}: {value}' for key, value in sorted(node.counts.items()))
            node.destroy_node()
            # a plain logger: the node's would publish to /rosout of a context already shut down
            rclpy.logging.get_logger(name).info(f'stopping; {counts or "no messages"}')
        shut_down()
    return 0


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
