"""`syba_ros ego INPUT -o OUT_DIR`: ego-motion class, abrupt warnings and rough depth per pair.

Writes OUT_DIR/ego_motion.csv (one row per frame pair), OUT_DIR/depth/pair_NNNNNN.png (the
depth classes over the frame) and, with --plots, OUT_DIR/plots/pair_NNNNNN.png: the paper's
Figure 6 panels (field, depth, left and right orientation histograms). Time to contact is
written only for pairs classified `approaching`: it assumes a camera translating forward.
"""
import contextlib
import math
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from ..core.depth import DepthConfig, colorize_depth, estimate_depth, overlay_depth
from ..core.drawing import draw_motion_field
from ..core.ego_motion import MOTIONS, EgoMotionClassifier, EgoMotionConfig
from ..core.field_estimator import MotionFieldEstimator
from ..io.frames import open_frames
from ..io.outputs import (atomic_csv, atomic_folder, check_apart, make_output_folder,
                          remove_stale, write_png)
from ..io.signals import HeldSignals
from .common import (add_config_options, add_field_options, add_input_options, config_from_args,
                     field_config, frames_and_fields)

COLUMNS = ('pair', 'stamp_ns', 'motion', 'confidence', 'left_peak_deg', 'right_peak_deg',
           'n_left', 'n_right', 'n_moving', 'n_vectors', 'median_magnitude', 'abrupt',
           'abrupt_reason', 'foe_x', 'foe_y', 'min_ttc_frames', 'min_ttc_s')
DEPTH_PREFIX = 'depth_'
WHITE, GRAY, CYAN = (255, 255, 255), (110, 110, 110), (255, 255, 0)
OUTPUTS = ('ego_motion.csv', 'depth', 'plots')  # in OUT_DIR


def register(subparsers):
    parser = subparsers.add_parser(
        'ego', help='ego-motion class, abrupt-motion warnings and rough depth of each frame pair')
    add_input_options(parser)
    add_field_options(parser)
    add_config_options(parser, EgoMotionConfig, 'ego-motion')
    add_config_options(parser, DepthConfig, 'depth', DEPTH_PREFIX)
    parser.add_argument('--plots', action='store_true',
                        help='also write Figure-6 panels (field, depth, histograms) to '
                             'OUT_DIR/plots/')
    parser.set_defaults(func=run)


def run(args) -> int:
    estimator = MotionFieldEstimator(field_config(args))
    classifier = EgoMotionClassifier(config_from_args(args, EgoMotionConfig))
    depth_config = config_from_args(args, DepthConfig, DEPTH_PREFIX)
    source = open_frames(args.input, args.topic, args.fps)
    out = Path(args.output)
    check_apart(args.input, [out / name for name in OUTPUTS])
    make_output_folder(out)
    counts, abrupt, previous_stamp = Counter(), 0, None
    held = HeldSignals()
    try:
        with atomic_csv(out / 'ego_motion.csv', COLUMNS) as rows, \
                atomic_folder(out / 'depth') as depth_folder, \
                (atomic_folder(out / 'plots') if args.plots else contextlib.nullcontext()) as plots:
            for frame, field in frames_and_fields(source, estimator, args):
                stamp, previous_stamp = previous_stamp, frame.stamp_ns
                if field is None:
                    classifier.reset()
                    continue
                pair = frame.index - 1
                period_s = (frame.stamp_ns - stamp) * 1e-9 if frame.stamp_ns > stamp else None
                result = classifier.update(field)
                depth = estimate_depth(field, depth_config, period_s)
                rows.writerow(csv_row(pair, frame.stamp_ns, result, depth, period_s))
                counts[result.motion] += 1
                abrupt += result.abrupt
                if not args.quiet:
                    print(summary_line(pair, result), flush=True)
                write_png(depth_folder / f'pair_{pair:06d}.png',
                          depth_picture(frame.image, depth, result.motion))
                if plots is not None:
                    write_png(plots / f'pair_{pair:06d}.png',
                              figure6(frame.image, field, result, depth))
            held.hold()  # from here the outputs are put in place whole
        if plots is None:
            remove_stale(out / 'plots')
    finally:
        held.release()
    classes = ', '.join(f'{name} {counts[name]}' for name in MOTIONS if counts[name])
    print(f'{sum(counts.values())} pairs: {classes}; {abrupt} abrupt; wrote {out / "ego_motion.csv"}')
    return 0


def _number(value, digits):
    return '' if value is None or math.isnan(value) else f'{value:.{digits}f}'


def csv_row(pair, stamp_ns, result, depth, period_s):
    approaching = result.motion == 'approaching'
    foe = depth.focus_of_expansion if approaching else None
    ttc = depth.min_ttc_frames if approaching else math.nan
    ttc_s = ttc * period_s if period_s else math.nan
    return (pair, stamp_ns, result.motion, f'{result.confidence:.3f}',
            _number(result.left_peak_deg, 1), _number(result.right_peak_deg, 1), result.n_left,
            result.n_right, result.n_moving, result.n_vectors,
            _number(result.median_magnitude, 2), int(result.abrupt), result.abrupt_reason,
            _number(foe[0] if foe else None, 1), _number(foe[1] if foe else None, 1),
            _number(ttc, 1), _number(ttc_s, 2))


def summary_line(pair, result):
    text = (f'pair {pair}: {result.motion} ({result.confidence:.2f}), peaks left '
            f'{_number(result.left_peak_deg, 0) or "-"} right '
            f'{_number(result.right_peak_deg, 0) or "-"} deg, {result.n_moving}/'
            f'{result.n_vectors} moving, median |v| {_number(result.median_magnitude, 1)} px')
    return text + (f', ABRUPT: {result.abrupt_reason}' if result.abrupt else '')


def depth_picture(image, depth, motion):
    """The depth overlay, with the focus of expansion marked when approaching."""
    picture = overlay_depth(image, depth)
    if motion == 'approaching' and depth.focus_of_expansion is not None:
        x, y = (int(round(c)) for c in depth.focus_of_expansion)
        cv2.drawMarker(picture, (x, y), WHITE, cv2.MARKER_TILTED_CROSS, 16, 2)
    return picture


def draw_histogram(histogram, edges, size, title, peak_deg):
    """A bar chart of an orientation histogram over its bins' own circle (from the first edge
    round to it again), with ticks at -90, 0, 90 and 180 deg."""
    width, height = size
    canvas = np.zeros((height, width, 3), np.uint8)
    left, right, top, bottom = 40, width - 15, 30, height - 30

    def x_of(angle):  # angles wrap round into the chart's circle, as the votes did
        return int(round(left + ((angle - edges[0]) % 360.0) / 360.0 * (right - left)))

    histogram = np.nan_to_num(np.asarray(histogram, np.float64), nan=0.0, neginf=0.0,
                              posinf=np.finfo(np.float64).max)  # an overflowed vote: the top
    peak_value = float(histogram.max()) if len(histogram) and histogram.max() > 0 else 1.0
    for k, value in enumerate(histogram):
        bar_top = int(round(bottom - value / peak_value * (bottom - top)))
        bar_left = x_of(edges[k])
        bar_right = bar_left + int(round((edges[k + 1] - edges[k]) / 360.0 * (right - left)))
        cv2.rectangle(canvas, (bar_left, bar_top), (bar_right - 1, bottom), WHITE, -1)
    for tick in (-90, 0, 90, 180):
        cv2.line(canvas, (x_of(tick), bottom), (x_of(tick), bottom + 5), GRAY, 1)
        cv2.putText(canvas, str(tick), (x_of(tick) - 15, bottom + 20),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, GRAY, 1, cv2.LINE_AA)
    if math.isfinite(peak_deg):
        cv2.line(canvas, (x_of(peak_deg), top), (x_of(peak_deg), bottom), CYAN, 1)
    cv2.putText(canvas, title, (left, top - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, WHITE, 1,
                cv2.LINE_AA)
    return canvas


def figure6(image, field, result, depth):
    """The paper's Figure 6 as one PNG: (a) field, (b) depth, (c) left and (d) right histograms."""
    field_panel = draw_motion_field(image, field)
    height, width = field_panel.shape[:2]
    label = f'{result.motion} ({result.confidence:.2f})' + (' ABRUPT' if result.abrupt else '')
    (text_width, text_height), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.7, 2)
    cv2.rectangle(field_panel, (4, 4), (16 + text_width, 16 + text_height), (0, 0, 0), -1)
    cv2.putText(field_panel, label, (10, 10 + text_height), cv2.FONT_HERSHEY_SIMPLEX, 0.7, CYAN,
                2, cv2.LINE_AA)
    depth_panel = colorize_depth(depth.classes, depth.n_classes)
    histograms = [draw_histogram(h, result.bin_edges_deg, (width, height),
                                 f'{side} half: peak {_number(peak, 0) or "-"} deg', peak)
                  for side, h, peak in (('left', result.left_histogram, result.left_peak_deg),
                                        ('right', result.right_histogram,
                                         result.right_peak_deg))]
    return np.vstack([np.hstack([field_panel, depth_panel]), np.hstack(histograms)])

