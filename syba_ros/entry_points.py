"""The executables: a Ctrl-C or SIGTERM while one is still loading stops it quietly.

Loading rclpy, numpy and OpenCV takes a few tenths of a second. A signal in that time (a quick
Ctrl-C, or `syba_ros launch` stopping the other nodes when one cannot start) printed a
KeyboardInterrupt traceback, killed the process by the signal, or, landing in the
initialisation of rclpy's C extension, turned into an ImportError. Each executable here loads
its module with SIGINT and SIGTERM held (where the platform can hold signals), lets one that
came meanwhile stop it quietly, then hands over: the command installs its own handlers.

    python -m syba_ros.entry_points COMMAND [ARGS...]   # as the console script COMMAND runs
"""
import functools
import signal
import sys


_HELD = {signal.SIGINT, signal.SIGTERM}


def _load_with_signals_held(load):
    """load(), with SIGINT and SIGTERM held until it returns; one that came meanwhile is raised
    as KeyboardInterrupt when they are let through (pthread_sigmask runs the handlers)."""
    if not hasattr(signal, 'pthread_sigmask'):  # Windows: no holding, a signal raises at once
        return load()
    signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        return load()
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)


def _guarded(interrupted_exit):
    """Decorate a loader (returns the command's main) into an executable."""
    def wrap(load):
        @functools.wraps(load)
        def run():
            previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
            try:
                main = _load_with_signals_held(load)
            except KeyboardInterrupt:
                return interrupted_exit()
            finally:
                signal.signal(signal.SIGTERM, previous)
            return main()
        return run
    return wrap


def tool_interrupted():
    """What an interrupted `syba_ros` command says, and its exit code."""
    print('syba_ros: interrupted', file=sys.stderr)
    return 130


def _node_interrupted():
    return 0  # as a node stopped by Ctrl-C: nothing was started


@_guarded(tool_interrupted)
def syba_ros():
    """The `syba_ros` command line."""
    from .cli.main import main
    return main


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


def module_command(command, *args):
    """The command line that runs an executable with this interpreter (no install needed)."""
    return [sys.executable, '-m', __name__, command, *map(str, args)]


if __name__ == '__main__':
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f'usage: python -m {__spec__.name} {{{",".join(COMMANDS)}}} [ARGS...]')
    command = sys.argv.pop(1)
    sys.argv[0] = command  # what the command reports as its program name
    sys.exit(COMMANDS[command]())
