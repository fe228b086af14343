"""The executables: a Ctrl-C or SIGTERM while one is still loading stops it quietly.

Loading rclpy, numpy and OpenCV takes a few tenths of a second. A signal in that time (a quick
Ctrl-C, or `syba_ros launch` stopping the other nodes when one cannot start) printed a
KeyboardInterrupt traceback, killed the process by the signal, or, landing in the
initialisation of rclpy's C extension, turned into an ImportError. Each executable here loads
its module with SIGINT and SIGTERM held (``io.signals.HeldSignals``): one that came meanwhile
stops it quietly, else it hands over and the command installs its own handlers.

    python -m syba_ros.entry_points COMMAND [ARGS...]   # as the console script COMMAND runs
"""
import functools
import sys

from .io.signals import HeldSignals


def _guarded(interrupted_exit):
    """Decorate a loader (returns the command's main) into an executable."""
    def wrap(load):
        @functools.wraps(load)
        def run():
            held = HeldSignals()
            held.hold()
            try:
                main = load()
            finally:
                interrupted = held.caught
                if interrupted:
                    held.ignore()  # and any signal that follows: the executable stops anyway
                else:
                    held.release()
            return interrupted_exit() if interrupted else main()
        return run
    return wrap


INTERRUPTED_EXIT = 130  # a `syba_ros` command stopped by Ctrl-C or SIGTERM (nodes exit 0)


def tool_interrupted():
    """What an interrupted `syba_ros` command says, and its exit code."""
    print('syba_ros: interrupted', file=sys.stderr)
    return INTERRUPTED_EXIT


def _node_interrupted():
    return 0  # as a node stopped by Ctrl-C: nothing was started


@_guarded(tool_interrupted)
def syba_ros():
    """The `syba_ros` command line, its subcommands loaded too."""
    from .cli.main import build_parser, main
    return functools.partial(main, parser=build_parser())


@_guarded(_node_interrupted)
def feature_matcher():
    """The feature_matcher node."""
    from .nodes.feature_matcher import main
    return main


@_guarded(_node_interrupted)
def ego_motion():
    """The ego_motion node."""
    from .nodes.ego_motion import main
    return main


@_guarded(_node_interrupted)
def surround_monitor():
    """The surround_monitor node."""
    from .nodes.surround_monitor import main
    return main


COMMANDS = {run.__name__: run for run in (syba_ros, feature_matcher, ego_motion,
                                          surround_monitor)}


def run(argv) -> int:
    """Run COMMAND [ARGS...] as its console script does."""
    if not argv or argv[0] not in COMMANDS:
        sys.exit(f'usage: python -m syba_ros.entry_points {{{",".join(COMMANDS)}}} [ARGS...]')
    sys.argv[:] = argv  # the command's program name, then its arguments
    return COMMANDS[argv[0]]()


def module_command(command, *args):
    """The command line that runs an executable with this interpreter (no install needed).

    Through ``-c``, not ``-m``: under ``-m`` CPython ends the process by SIGINT (exit -2) once
    a KeyboardInterrupt has passed through an ``exec``, as inside a dataclass being created,
    even one the command caught (an interrupted ``syba_ros`` command that reads a bag)."""
    return [sys.executable, '-c', 'import sys; from syba_ros.entry_points import run; '
            'sys.exit(run(sys.argv[1:]))', command, *map(str, args)]


if __name__ == '__main__':
    sys.exit(run(sys.argv[1:]))
