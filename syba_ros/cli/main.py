"""
`syba_ros`: one command with subcommands, the way `ros2 bag` works.

Errors the user can fix end the run with exit code 2 and one line on stderr (``--debug``: the
traceback). See docs/reliability.md, "Command line".
"""
import argparse
import importlib
import os
import signal
import sys

# FFmpeg and OpenCV print their own complaints about a bad file straight to stderr; our one-line
# reason says it better. Set before cv2 loads its video backend.
os.environ.setdefault('OPENCV_FFMPEG_LOGLEVEL', '-8')
os.environ.setdefault('OPENCV_LOG_LEVEL', 'ERROR')

from .common import RenamedOption  # noqa: E402
from ..errors import InputError, one_line  # noqa: E402
from ..io.outputs import removed_if_left_empty  # noqa: E402
from ..io.signals import HeldSignals, interrupt, tool_interrupted  # noqa: E402

SUBCOMMANDS = ('field', 'ego', 'monitor', 'play', 'record', 'launch', 'bench')


class OneLineParser(argparse.ArgumentParser):
    """
    A usage error is one line too (the usage is what -h prints), exit code 2.

    Options are spelled out: a prefix of one is an error, not that option (an option renamed
    to a longer name, ``--moving-span`` to ``--moving-span-s``, would otherwise be taken
    silently, in other units).
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault('allow_abbrev', False)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message}\n')


def build_parser():
    """
    Return the `syba_ros` parser with every subcommand's parser.

    Each subcommand lives in its own module exposing ``register(subparsers)``; it sets
    ``func(args) -> int`` on its parser, and ``needs_ros=True`` when it uses rclpy.
    """
    parser = OneLineParser(
        prog='syba_ros', description='SYBA motion fields, ego-motion and surrounding monitoring.')
    parser.add_argument('--debug', action='store_true', help='show tracebacks on errors')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f'{__package__}.{name}')
        except ModuleNotFoundError as error:
            if error.name != f'{__package__}.{name}':
                raise
            continue  # a subcommand not built yet
        module.register(subparsers)
    _accept_debug(subparsers)
    return parser


def _accept_debug(subparsers):
    """Accept --debug after a (sub)command as well as before it."""
    for subparser in subparsers.choices.values():
        subparser.add_argument('--debug', action='store_true', default=argparse.SUPPRESS,
                               help='show tracebacks on errors')
        for action in subparser._actions:
            if isinstance(action, argparse._SubParsersAction):
                _accept_debug(action)


def _load_rclpy():
    """
    Import rclpy with SIGINT and SIGTERM held.

    A signal inside the initialisation of its C extension turns into an ImportError ("C extension
    isn't present"); held, it lands after.
    """
    held = HeldSignals()
    held.hold()
    try:
        import rclpy  # noqa: F401 (the commands import it again, from the module cache)
    finally:
        held.release()


def main(argv=None, parser=None) -> int:
    """
    Run one command; ``parser`` is build_parser()'s, when the caller built it already.

    Errors the user can fix (``InputError``, ``ValueError`` from a bad option, ``OSError``) end
    the run with exit code 2 and one line on stderr; ``--debug`` raises them instead.
    """
    signal.signal(signal.SIGTERM, interrupt)  # stop like Ctrl-C: temporary files go
    try:
        args = (parser or build_parser()).parse_args(argv)  # loads the subcommands' modules
        if getattr(args, 'needs_ros', False):
            _load_rclpy()
    except KeyboardInterrupt:
        return tool_interrupted()
    except RenamedOption as renamed:  # argparse would only call it unrecognised
        print(f'syba_ros: error: {renamed}', file=sys.stderr)
        return 2
    try:
        with removed_if_left_empty(getattr(args, 'output', None)):
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return tool_interrupted()
    except (InputError, ValueError, OSError) as error:
        if args.debug:
            raise
        print(f'syba_ros {args.command}: error: {one_line(error)}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
