"""
Options and helpers shared by the frame-processing subcommands (field, ego, monitor).

See docs/reliability.md, "Command line".
"""
import argparse
import dataclasses
import sys

from ..core.config import RENAMED
from ..core.descriptor import REGION_SIZE
from ..core.field_estimator import FieldConfig
from ..io.outputs import VIDEO_FPS_RANGE


def csv_number(value, digits=2) -> str:
    """Format a number for a CSV cell with ``digits`` decimals; '' for None or NaN."""
    return '' if value is None or value != value else f'{value:.{digits}f}'  # NaN != NaN


def add_input_options(parser):
    parser.add_argument('input', type=path_text,
                        help='image folder (sorted by name), video file, or rosbag2 (folder or '
                             '.mcap/.db3)')
    parser.add_argument('-o', '--output', type=path_text, required=True,
                        help='output folder (created)')
    parser.add_argument('--topic', help='image topic in a bag (Image or CompressedImage); '
                                        'needed only when the bag has several')
    parser.add_argument('--fps', type=positive_number, default=10.0,
                        help='frame rate assumed for an image folder (default 10)')
    parser.add_argument('--max-frames', type=count, default=0,
                        help='stop after N frames (0 = all)')
    parser.add_argument('--quiet', action='store_true', help='no per-pair lines, no progress bar')


def _number(cast, text, ok, wanted):
    try:
        value = cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected {wanted}, got {text!r}') from None
    if not ok(value):  # NaN fails every comparison, so it lands here too
        raise argparse.ArgumentTypeError(f'expected {wanted}, got {text!r}')
    return value


# Option values stay within what timers, sleeps and queues can take (1e-300 fps would be a
# frame period OpenCV and time.sleep overflow on): a finite number from 1e-6 up to 1e6.
_SMALLEST, _LARGEST = 1e-6, 1e6


def count(text: str) -> int:
    """Argparse type: an integer >= 0 (a frame or subscriber count: no size overflows)."""
    return _number(int, text, lambda v: v >= 0, 'an integer >= 0')


def positive_count(text: str) -> int:
    """Argparse type: an integer from 1 to 1e6."""
    return _number(int, text, lambda v: 1 <= v <= _LARGEST, 'an integer from 1 to 1000000')


def positive_number(text: str) -> float:
    """Argparse type: a number from 1e-6 to 1e6."""
    return _number(float, text, lambda v: _SMALLEST <= v <= _LARGEST,
                   'a number from 1e-06 to 1e+06')


def non_negative_number(text: str) -> float:
    """Argparse type: 0 or a number from 1e-6 to 1e6."""
    return _number(float, text, lambda v: v == 0 or _SMALLEST <= v <= _LARGEST,
                   '0 or a number from 1e-06 to 1e+06')


def video_rate(text: str) -> float:
    """Argparse type: 0 (the input's rate) or a video frame rate mp4v plays."""
    low, high = VIDEO_FPS_RANGE
    return _number(float, text, lambda v: v == 0 or low <= v <= high,
                   f'0 or a number from {low:g} to {high:g}')


def path_text(text: str) -> str:
    """Argparse type: a path, not the empty string (which would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('expected a path, got an empty string')
    return text


def parse_bool(text: str) -> bool:
    """'true'/'false' (also yes/no, on/off, 1/0) for boolean settings on the command line."""
    value = text.strip().lower()
    if value in ('true', 'yes', 'on', '1'):
        return True
    if value in ('false', 'no', 'off', '0'):
        return False
    raise argparse.ArgumentTypeError(f'expected true or false, got {text!r}')


class RenamedOption(Exception):
    """An option that was renamed was given: the message names its successor, in one line."""


class _Renamed(argparse.Action):
    """Refuse a renamed option (hidden from --help), naming what took its place (``const``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        raise RenamedOption(self.const)


def _option_flag(prefix: str, name: str) -> str:
    """Return the command-line option of a setting: --{prefix}{name}, dashed."""
    return f'--{(prefix + name).replace("_", "-")}'


def add_config_options(parser, config_class, title, prefix=''):
    """
    One option per setting of a config dataclass: --{prefix}{name}, typed by its default.

    A setting of it that was renamed (``core.config.RENAMED``) keeps its old option, which is
    refused with its successor named (``RenamedOption``).
    """
    group = parser.add_argument_group(title)
    names = {f.name for f in dataclasses.fields(config_class)}
    for old, (_, successor, what) in RENAMED.items():
        if successor in names:
            flag, new = _option_flag(prefix, old), _option_flag(prefix, successor)
            group.add_argument(flag, nargs='?', action=_Renamed, const=f'{flag} is now {new}, '
                               f'{what}', default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    for f in dataclasses.fields(config_class):
        help_text = f'{f.metadata["description"]} (default %(default)s)'
        flag = _option_flag(prefix, f.name)
        dest = prefix + f.name
        if isinstance(f.default, tuple):
            group.add_argument(flag, dest=dest, type=float, nargs='+', default=f.default,
                               help=help_text)
        else:
            kind = parse_bool if isinstance(f.default, bool) else type(f.default)
            group.add_argument(flag, dest=dest, type=kind, default=f.default,
                               choices=f.metadata.get('choices'), help=help_text)


def config_from_args(args, config_class, prefix=''):
    """Return the validated config the options describe (ValueError on a bad value)."""
    values = {f.name: getattr(args, prefix + f.name) for f in dataclasses.fields(config_class)}
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return config_class(**values).validate()


def add_field_options(parser):
    add_config_options(parser, FieldConfig, 'motion field')


def field_config(args) -> FieldConfig:
    return config_from_args(args, FieldConfig)


def source_fps(source, fallback=10.0) -> float:
    """Return the frame rate of a frame source, from its frame period (fallback when unknown)."""
    period_ns = getattr(source, 'period_ns', 0)
    return 1e9 / period_ns if period_ns else fallback


class Progress:
    """
    A one-line progress bar on stderr, shown only on a terminal and when not quiet.

    It is drawn while a frame is processed and erased before the caller prints its line, so
    the per-pair lines start at the left margin, untouched by the bar.
    """

    def __init__(self, total: int, enabled: bool, width: int = 30):
        self.total, self.width = max(total, 0), width
        self.enabled = enabled and sys.stderr.isatty() and self.total > 1
        self.done = 0

    def step(self):
        self.done += 1
        if self.enabled:
            filled = int(self.width * min(self.done, self.total) / self.total)
            sys.stderr.write(f'\r[{"#" * filled}{" " * (self.width - filled)}] '
                             f'{self.done}/{self.total}')
            sys.stderr.flush()

    def clear(self):
        if self.enabled:
            sys.stderr.write('\r\033[K')  # carriage return, erase to the end of the line
            sys.stderr.flush()


_NAMED_SKIPS = 3  # skipped frames named in the note; the rest are counted


def frames_and_fields(source, estimator, args):
    """
    Yield (frame, motion field or None, the frame the field starts from or None) per frame.

    Up to --max-frames, with the progress bar. The field is None for the first frame (nothing to
    match yet), for a frame whose size differs from the one before (matching starts again) and for
    a repeated frame the estimator skipped (``estimator.repeated``; the next field starts from the
    frame before it); the caller decides what a frame without a field means for it. What the input
    lost is said on stderr, whatever --quiet: a size change or frames too small for a feature
    region when they start, undecodable frames and an input shorter than its header at the end. An
    input that gives no field at all ends in ValueError, raised inside the caller's loop, so its
    atomic outputs never appear.
    """
    total = min(len(source), args.max_frames) if args.max_frames else len(source)
    progress = Progress(total, not args.quiet)
    fields = read = 0
    size = kept = None  # kept: the last frame the estimator kept, where the next field starts
    try:
        for frame in source:
            if args.max_frames and frame.index >= args.max_frames:
                break
            progress.step()
            try:
                field = estimator.push(frame.image)
            except ValueError as error:  # a frame the pipeline cannot take (a float TIFF)
                raise ValueError(f'{args.input}: frame {frame.index}: {error}') from None
            progress.clear()
            fields += field is not None
            read += 1
            previous_size, size = size, frame.image.shape[1::-1]
            if previous_size not in (None, size):
                note(f'{args.input}: frame {frame.index} is {size[0]}x{size[1]}, the one before '
                     f'{previous_size[0]}x{previous_size[1]}: no field for pair '
                     f'{frame.index - 1}; matching starts again')
            if size != previous_size and min(size) < REGION_SIZE:
                note(f'{args.input}: frame {frame.index} is {size[0]}x{size[1]}, smaller than '
                     f'the {REGION_SIZE}x{REGION_SIZE} feature region: no vectors at this size')
            start = kept if field is not None else None
            if estimator.kept:
                kept = frame
            yield frame, field, start
        else:
            if source.skipped:
                named = ', '.join(source.skipped[:_NAMED_SKIPS])
                more = ', ...' if len(source.skipped) > _NAMED_SKIPS else ''
                note(f'{args.input}: {len(source.skipped)} undecodable frames skipped '
                     f'({named}{more}); {source.skipped[0]}: {source.first_skip_reason}')
            if read + len(source.skipped) < len(source):
                note(f'{args.input}: the input ended after {read + len(source.skipped)} frames; '
                     f'its header lists {len(source)} (truncated?)')
    finally:
        progress.clear()
    if not fields:
        why = (f' ({len(source.skipped)} undecodable; {source.skipped[0]}: '
               f'{source.first_skip_reason})' if source.skipped else '')
        raise ValueError(f'{args.input}: fewer than two frames{why}, no motion field')


def note(text):
    """Print a line on stderr about what the input lost (said whatever --quiet)."""
    print(f'syba_ros: note: {text}', file=sys.stderr, flush=True)
