"""
The one main() of every syba_ros node, and the rclpy session of the command-line tools.

See docs/reliability.md, "Nodes" (outside the guarded callbacks).
"""
from contextlib import contextmanager
import os
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
import rclpy.logging
from rclpy.signals import SignalHandlerOptions

from .guard import LOG_THROTTLE_S
from ..errors import one_line
from ..io.signals import HeldSignals, interrupt, STOP_HUNG_EXIT

SPIN_WAKE_S = 0.5  # the spin loop looks at rclpy.ok() at least this often
# A stop that has not ended this long after the node was asked to stop ends the process without
# the rest of the cleanup: `ros2 launch` escalates to SIGTERM after 5 s and SIGKILL after 10
STOP_GRACE_S = 4.0


def run_node(node_class, args=None) -> int:
    """
    Create node_class(), spin until shutdown; return the exit code for the console script.

    rclpy is initialised with ``args``, so ``--ros-args`` remaps, params files and use_sim_time
    apply. The node ends on Ctrl-C, SIGTERM or an external shutdown with exit code 0, also when
    a second Ctrl-C comes during the cleanup (a terminal and ``ros2 launch`` each send one):
    from the stop on, both signals are ignored. A node that cannot start (an invalid parameter,
    rcl refusing its arguments) ends with code 2 and the reason on one line; one that has not
    stopped STOP_GRACE_S after it was asked to (a callback that does not return, a cleanup that
    hangs) is ended by ``StopWatchdog`` with STOP_HUNG_EXIT. Once running, an exception no
    MessageGuard catches (rclpy's own /clock callback on a negative time) is logged and
    counted, and the node carries on (see ``spin``). A node keeps its ``counts`` (a
    NodeCounts), logged in the node's last line.
    """
    def cannot_start(error) -> int:
        print(f'{node_class.__name__}: cannot start: {one_line(error)}', file=sys.stderr)
        return 2

    early = StopWithoutRaising()
    try:
        rclpy.init(args=args)
    except RuntimeError as error:  # rcl's: an unreadable params file, a malformed -p
        return cannot_start(error)
    if early.asked:  # before rclpy's handler was there to shut the context down
        shut_down()
        return 0
    node = None

    def counts() -> str:
        return '' if node is None else node.counts.summary()

    watchdog = StopWatchdog(node_class.__name__, counts)
    stopping = False  # asked to stop (not failing): only then may the cleanup be cut short
    try:
        # made before the node: on a context a stop has already shut down, its guard condition
        # fails half-way, and rclpy prints the half-made executor's traceback when it goes
        executor = SingleThreadedExecutor()
        try:
            node = node_class()
        except (ValueError, ParameterException) as error:
            return cannot_start(error)
        spin(node, executor)
        stopping = True
    except (KeyboardInterrupt, ExternalShutdownException):
        stopping = True
    except Exception:  # rclpy's RuntimeError, NotInitializedException, ...
        if rclpy.ok():
            raise
        stopping = True  # SIGINT/SIGTERM shut the context down while the node was being built
    finally:
        # the stop is under way: a second Ctrl-C (or launch's SIGTERM) must not cut the cleanup
        # short, nor end the process by the signal while Python finalises
        held = HeldSignals()
        held.hold()
        watchdog.stop_watching()  # a failing node's own shutdown below is no stop
        if stopping:
            watchdog.arm()
        try:
            if node is not None:
                name, summary = node.get_name(), counts()
                node.destroy_node()
                # a plain logger: the node's would publish to /rosout of a context shut down
                rclpy.logging.get_logger(name).info(f'stopping; {summary or "no messages"}')
            shut_down()
        finally:
            watchdog.cancel()
            held.ignore()
    return 0


class StopWithoutRaising:
    """
    Python's SIGINT handler for a node: notes the stop, raises nothing.

    rclpy's own handler, installed on top by ``rclpy.init``, shuts the context down and wakes
    the executor, then calls this one, so SIGINT stops a node as SIGTERM does: the callback
    under way finishes, the next wait raises ExternalShutdownException. Python's default
    handler would raise KeyboardInterrupt at whatever line runs, half-way through building one
    of rclpy's objects too (its Task's ``__del__`` then prints a traceback). ``asked`` says a
    SIGINT came before rclpy's handler was installed, when nothing else would stop the node.
    A process that ignores SIGINT (a background job) keeps Python's SIG_IGN; rclpy's handler
    still stops the node.
    """

    def __init__(self):
        self.asked = False
        if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, self._note)

    def _note(self, signum, frame):
        self.asked = True


class StopWatchdog:
    """
    Ends the process with STOP_HUNG_EXIT unless a stop is done within STOP_GRACE_S of its ask.

    A node must stop on SIGINT even when a callback does not return or destroying its DDS
    entities blocks, and a hang is a failure its launcher reports. Armed as soon as the
    context goes down, which rclpy's signal handler does from its own thread while the main
    one may be stuck (a thread looks every ``WATCH_S``), or by ``run_node`` when the spin ended
    in a stop. Its line carries the counts the "stopping" line would have logged (the ROS log
    file may lose its last buffered lines). Once the cleanup has begun the thread arms nothing:
    a node that fails shuts the context down itself and keeps its traceback.
    """

    WATCH_S = 0.1

    def __init__(self, name: str, counts):
        self.name, self.counts = name, counts  # counts: () -> the node's summary so far
        self._lock = threading.Lock()
        self._timer = None
        self._done = False  # cancelled: nothing arms it any more
        self._watching = threading.Event()  # set once the thread is to stop looking
        threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self):
        while not self._watching.wait(self.WATCH_S):
            if not rclpy.ok():
                self.arm(from_watch=True)
                return

    def stop_watching(self):
        self._watching.set()

    def arm(self, from_watch: bool = False):
        with self._lock:
            if self._timer is not None or self._done or (from_watch and self._watching.is_set()):
                return
            self._timer = threading.Timer(STOP_GRACE_S, self._give_up)
            self._timer.daemon = True
            self._timer.start()

    def cancel(self):
        with self._lock:
            self._done = True
            self._watching.set()
            if self._timer is not None:
                self._timer.cancel()

    def _give_up(self):
        try:
            counts = self.counts()
        except RuntimeError:  # a stuck callback changed them while they were read
            counts = 'counts unreadable'
        print(f'{self.name}: the stop took over {STOP_GRACE_S:g} s; ending without the rest of '
              f'the cleanup (exit code {STOP_HUNG_EXIT}); {counts or "no messages"}',
              file=sys.stderr, flush=True)
        os._exit(STOP_HUNG_EXIT)


def spin(node, executor):
    """
    Spin node on executor until shutdown, then shut the executor down.

    MessageGuard keeps the nodes' own callbacks alive; an exception from any other (rclpy's /clock
    subscription raises on a negative time) is logged and counted in ``counts.callback_errors``,
    not fatal.
    """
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
                node.counts.callback_errors += 1
                node.get_logger().error(f'a callback failed ({type(error).__name__}: {error}); '
                                        f'{node.counts.callback_errors} so far',
                                        throttle_duration_sec=LOG_THROTTLE_S)
    finally:
        executor.shutdown()


def shut_down():
    """
    Call rclpy.try_shutdown, which can lose a race with rclpy's own signal handler.

    A SIGINT between its "still running?" check and its shutdown makes rcl say "already called".
    """
    try:
        rclpy.try_shutdown()
    except RuntimeError:  # rclpy's RCLError
        if rclpy.ok():
            raise


def main_for(node_class):
    """Return the console-script entry point for a node class."""
    def main(args=None):
        sys.exit(run_node(node_class, args))
    return main


@contextmanager
def tool_session():
    """
    Rclpy for a command-line tool.

    SIGINT and SIGTERM raise KeyboardInterrupt in Python (the tool decides how to stop cleanly),
    and rclpy is always shut down at the end.
    """
    previous = {number: signal.signal(number, interrupt)
                for number in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield
    finally:
        shut_down()
        for number, handler in previous.items():
            signal.signal(number, handler)
