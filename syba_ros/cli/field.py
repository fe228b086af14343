"""
`syba_ros field INPUT -o OUT_DIR`: the SYBA motion field of every consecutive frame pair.

See docs/reliability.md, "Command line".
"""
import contextlib
from pathlib import Path

import numpy as np

from .common import (add_field_options, add_input_options, field_config, frames_and_fields,
                     source_fps)
from ..core.drawing import draw_motion_field
from ..core.field_estimator import MotionFieldEstimator
from ..io.frames import open_frames
from ..io.outputs import (atomic_csv, atomic_folder, AtomicVideo, check_apart,
                          make_output_folder, remove_stale, write_png)
from ..io.signals import HeldSignals

COLUMNS = ('pair', 'stamp_ns', 'x0', 'y0', 'x1', 'y1', 'distance', 'gap', 'magnitude',
           'orientation_deg')
OUTPUTS = ('motion_field.csv', 'frames', 'field.mp4')  # in OUT_DIR


def register(subparsers):
    parser = subparsers.add_parser(
        'field', help='motion field of each frame pair: CSV, annotated frames, summary')
    add_input_options(parser)
    add_field_options(parser)
    parser.add_argument('--frames', choices=('png', 'video', 'both', 'none'), default='png',
                        help='annotated frames as PNGs in OUT_DIR/frames/, OUT_DIR/field.mp4, '
                             'both or none (default png)')
    parser.set_defaults(func=run)


def run(args) -> int:
    config = field_config(args)
    source = open_frames(args.input, args.topic, args.fps)
    out = Path(args.output)
    check_apart(args.input, [out / name for name in OUTPUTS])
    make_output_folder(out)
    estimator = MotionFieldEstimator(config)
    video = AtomicVideo(out / 'field.mp4', source_fps(source)) \
        if args.frames in ('video', 'both') else None
    pairs = vectors = 0
    held = HeldSignals()
    try:
        with atomic_csv(out / 'motion_field.csv', COLUMNS) as rows, (
                atomic_folder(out / 'frames') if args.frames in ('png', 'both')
                else contextlib.nullcontext()) as frames:
            for frame, motion, start in frames_and_fields(source, estimator, args):
                if motion is None:
                    continue
                pair = frame.index - 1  # the pair ending at this frame: a skipped repeat widens it
                write_field_rows(rows, pair, frame.stamp_ns, motion)
                pairs, vectors = pairs + 1, vectors + len(motion)
                if not args.quiet:
                    print(summary_line(pair, motion), flush=True)
                if video is not None or frames is not None:
                    picture = draw_motion_field(frame.image, motion)
                    if frames is not None:
                        write_png(frames / f'pair_{pair:06d}.png', picture)
                    if video is not None:
                        video.write(picture)
            held.hold()  # from here the outputs are put in place whole
            if video is not None:  # checked before the CSV and the frames are put in place
                video.close()
        remove_stale(*([] if frames is not None else [out / 'frames']),
                     *([] if video is not None else [out / 'field.mp4']))
    finally:
        if video is not None:
            video.close(keep=False)  # after a failure: the temporary goes
        held.release()
    if not args.quiet:
        print(f'{pairs} pairs, {vectors} vectors ({vectors / pairs:.0f} per pair); '
              f'wrote {out / "motion_field.csv"}')
    return 0


def write_field_rows(rows, pair, stamp_ns, motion):
    magnitude, orientation = motion.magnitude, motion.orientation_deg
    for k in range(len(motion)):
        x0, y0 = motion.prev_points[k]
        x1, y1 = motion.cur_points[k]
        rows.writerow((pair, stamp_ns, f'{x0:.2f}', f'{y0:.2f}', f'{x1:.2f}', f'{y1:.2f}',
                       int(motion.distance[k]), int(motion.gap[k]), f'{magnitude[k]:.2f}',
                       _one_decimal_angle(orientation[k])))


def _one_decimal_angle(degrees: float) -> str:
    """Return the angle to 0.1 deg, kept in (-180, 180]: -179.96 rounds to 180.0, not -180.0."""
    text = f'{degrees:.1f}'
    return '180.0' if text == '-180.0' else text


def summary_line(pair, motion):
    if not len(motion):
        return f'pair {pair}: 0 vectors'
    s = motion.stats
    median = float(np.median(motion.magnitude))
    return (f'pair {pair}: {len(motion)} vectors from {s.get("keypoints_prev", 0)}/'
            f'{s.get("keypoints_cur", 0)} keypoints, median |v| {median:.1f} px, '
            f'{s.get("elapsed_ms", 0.0):.0f} ms')
