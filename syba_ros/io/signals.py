"""
SIGINT and SIGTERM: stopping a run like Ctrl-C, and holding both back for a while.

Imports nothing heavy: the executables use it before numpy, OpenCV and rclpy are loaded. See
docs/reliability.md, "Command line".
"""
import signal
import sys

INTERRUPTED_EXIT = 130  # a `syba_ros` command stopped by Ctrl-C or SIGTERM (nodes exit 0)
STOP_HUNG_EXIT = 124  # a node whose cleanup after a stop did not end in time (as timeout(1))


def tool_interrupted() -> int:
    """Return what an interrupted `syba_ros` command says, and its exit code."""
    print('syba_ros: interrupted', file=sys.stderr)
    return INTERRUPTED_EXIT


def interrupt(signum, frame):
    """
    Raise KeyboardInterrupt: the signal handler that stops a run like Ctrl-C.

    So SIGTERM unwinds a run like Ctrl-C and the temporary files of the outputs are removed.
    """
    raise KeyboardInterrupt


class HeldSignals:
    """
    SIGINT and SIGTERM held back for a while: one that comes is noted instead of raising.

    A run holds them while it puts its outputs in place (renames, and the removal of an
    earlier run's folder, which can take seconds), so an interrupt lands after the last rename
    and the folder holds one run's outputs, never a mix; an executable holds them while it
    loads (see ``entry_points``), where a KeyboardInterrupt inside a C extension's
    initialisation becomes an ImportError; a node holds them while it cleans up after a stop.
    ``hold``, then ``release`` (also after a failure), which lets a noted signal land through
    the handler it would have met, or ``ignore``, when the process stops anyway. A signal the
    process ignores stays ignored. The Python handlers are swapped, not the thread's signal
    mask: a signal can reach any thread (OpenCV's among them), while Python handlers always
    run in the main one.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self._previous, self._caught = None, []

    @property
    def caught(self) -> bool:
        """Whether a signal came while held."""
        return bool(self._caught)

    def hold(self):
        self._caught = []
        self._previous = {number: signal.signal(number, self._catch) for number in self.SIGNALS
                          if signal.getsignal(number) is not signal.SIG_IGN}

    def _catch(self, number, frame):
        self._caught.append(number)

    def release(self):
        if self._previous is None:
            return
        previous, self._previous = self._previous, None
        for number, handler in previous.items():
            signal.signal(number, handler)
        if self._caught:  # the interrupt lands now, through the handler it would have met
            signal.raise_signal(self._caught[0])

    def ignore(self):
        """Stop holding and ignore both signals from now on."""
        self._previous = None
        for number in self.SIGNALS:
            signal.signal(number, signal.SIG_IGN)
