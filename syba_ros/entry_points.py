"""
The console scripts: each loads its command with SIGINT and SIGTERM held.

A signal while rclpy, numpy and OpenCV load (a few tenths of a second) then stops it quietly.
See docs/reliability.md, "Command line", and docs/architecture.md, "Layers".
"""
import functools
import sys

from .io.signals import HeldSignals, tool_interrupted


def _guarded(interrupted_exit):
    """
    Decorate a loader (returns the command's main) into an executable.

    Unheld, a signal during the loading would print a KeyboardInterrupt traceback, kill the
    process by the signal, or, landing in the initialisation of rclpy's C extension, turn into
    an ImportError. A signal held meanwhile stops the executable with ``interrupted_exit()``;
    else the executable hands over and the command installs its own handlers. Nothing in the
    package imports this module (it is the top of the layers).
    """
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


def _node_interrupted():
    return 0  # as a node stopped by Ctrl-C: nothing was started


@_guarded(tool_interrupted)
def syba_ros():
    """Return the `syba_ros` command line, its subcommands loaded too."""
    from .cli.main import build_parser, main
    return functools.partial(main, parser=build_parser())


@_guarded(_node_interrupted)
def feature_matcher():
    """Return the feature_matcher node."""
    from .nodes.feature_matcher import main
    return main


@_guarded(_node_interrupted)
def ego_motion():
    """Return the ego_motion node."""
    from .nodes.ego_motion import main
    return main


@_guarded(_node_interrupted)
def surround_monitor():
    """Return the surround_monitor node."""
    from .nodes.surround_monitor import main
    return main


COMMANDS = {run.__name__: run for run in (syba_ros, feature_matcher, ego_motion,
                                          surround_monitor)}


def run(argv) -> int:
    """
    Run COMMAND [ARGS...] as its console script does.

        python -m syba_ros.entry_points COMMAND [ARGS...]   # as the console script COMMAND runs
    """
    if not argv or argv[0] not in COMMANDS:
        sys.exit(f'usage: python -m syba_ros.entry_points {{{",".join(COMMANDS)}}} [ARGS...]')
    sys.argv[:] = argv  # the command's program name, then its arguments
    return COMMANDS[argv[0]]()


if __name__ == '__main__':
    sys.exit(run(sys.argv[1:]))
