"""The one main() of every syba_ros node, and the guard that keeps a node alive on bad input.

``run_node`` initialises rclpy (so ``--ros-args`` remaps, params files and use_sim_time apply),
spins, and ends cleanly on Ctrl-C / SIGTERM / an external shutdown with exit code 0. A node that
cannot start because of an invalid parameter ends with code 2 and the reason on one line.
"""
import sys
from collections import Counter

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

LOG_THROTTLE_S = 5.0


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class MessageGuard:
    """Wraps callbacks so one bad message is logged (throttled) and counted, never fatal."""

    def __init__(self, node):
        self.node = node
        self.skipped = Counter()

    def wrap(self, callback, what: str):
        def guarded(msg):
            try:
                return callback(msg)
            except Exception as error:  # any bad message: count it and carry on
                self.skipped[what] += 1
                self.node.get_logger().warning(
                    f'{what}: skipped a message ({type(error).__name__}: {error}); '
                    f'{self.skipped[what]} skipped so far', throttle_duration_sec=LOG_THROTTLE_S)
        return guarded


def run_node(node_class, args=None) -> int:
    """Create node_class(), spin until shutdown; the exit code for the console script."""
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as error:
        name = node_class.__name__
        print(f'{name}: cannot start: {str(error).strip().splitlines()[0]}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(node_class):
    """The console-script entry point for a node class."""
    def main(args=None):
        sys.exit(run_node(node_class, args))
    return main
