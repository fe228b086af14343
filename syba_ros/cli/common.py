"""Options and helpers shared by the frame-processing subcommands (field, ego, monitor)."""
import dataclasses
import sys

from ..core.field_estimator import FieldConfig
from ..core.keypoints import DETECTORS


def add_input_options(parser):
    parser.add_argument('input', help='image folder (sorted by name), video file, or rosbag2 '
                                      '(folder or .mcap/.db3)')
    parser.add_argument('-o', '--output', required=True, help='output folder (created)')
    parser.add_argument('--topic', help='image topic in a bag (Image or CompressedImage); '
                                        'needed only when the bag has several')
    parser.add_argument('--fps', type=float, default=10.0,
                        help='frame rate assumed for an image folder (default 10)')
    parser.add_argument('--max-frames', type=int, default=0, help='stop after N frames (0 = all)')
    parser.add_argument('--quiet', action='store_true', help='no per-pair lines, no progress bar')


def add_field_options(parser):
    """Motion-field options, one per FieldConfig field, defaults from FieldConfig."""
    defaults = FieldConfig()
    group = parser.add_argument_group('motion field')
    group.add_argument('--detector', choices=DETECTORS, default=defaults.detector)
    group.add_argument('--max-keypoints', type=int, default=defaults.max_keypoints)
    group.add_argument('--grid', type=int, nargs=2, metavar=('ROWS', 'COLS'),
                       default=(defaults.grid_rows, defaults.grid_cols),
                       help='bucketing grid (default %(default)s)')
    group.add_argument('--search-radius', type=float, default=defaults.search_radius,
                       help='max px a point moves between frames; 0 = unbounded '
                            '(default %(default)s)')
    group.add_argument('--min-gap', type=int, default=defaults.min_gap,
                       help='reject matches whose best/second-best L1 gap is smaller')
    group.add_argument('--max-ratio', type=float, default=defaults.max_ratio,
                       help='reject matches with best > ratio x second best (1 = off)')
    group.add_argument('--no-refine', dest='refine', action='store_false', default=defaults.refine,
                       help='skip the sub-pixel refinement of matched points')


def field_config(args) -> FieldConfig:
    """The FieldConfig the options describe (validated: ValueError on a bad value)."""
    values = dict(detector=args.detector, max_keypoints=args.max_keypoints,
                  grid_rows=args.grid[0], grid_cols=args.grid[1],
                  search_radius=args.search_radius, min_gap=args.min_gap,
                  max_ratio=args.max_ratio, refine=args.refine)
    return dataclasses.replace(FieldConfig(), **values).validate()


class Progress:
    """A one-line progress bar on stderr, shown only on a terminal and when not quiet."""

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

    def close(self):
        if self.enabled:
            sys.stderr.write('\n')


def frames_and_fields(source, estimator, args):
    """(frame, motion field or None) per input frame, up to --max-frames, with the progress bar.

    The field is None for the first frame (nothing to match yet); the caller decides what a
    frame without a field means for it.
    """
    total = min(len(source), args.max_frames) if args.max_frames else len(source)
    progress = Progress(total, not args.quiet)
    try:
        for frame in source:
            if args.max_frames and frame.index >= args.max_frames:
                break
            progress.step()
            yield frame, estimator.push(frame.image)
    finally:
        progress.close()
