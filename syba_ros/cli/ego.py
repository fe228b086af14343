"""
`syba_ros ego INPUT -o OUT_DIR`: ego-motion class, rates, abrupt warnings and rough depth per pair.

Writes ego_motion.csv, the depth pictures and, with --plots, the paper's Figure 6 panels. See
docs/ego_motion.md, "Command line".
"""
from collections import Counter
import contextlib
import math
from pathlib import Path

from .common import (add_config_options, add_field_options, add_input_options, config_from_args,
                     csv_number, field_config, frames_and_fields, note)
from ..core.depth import DepthConfig, estimate_depth
from ..core.drawing import depth_picture, figure6
from ..core.ego_motion import EgoMotionClassifier, EgoMotionConfig, MOTIONS
from ..core.field_estimator import MotionFieldEstimator
from ..io.calibration import bag_calibration, camera_info_topic_of, read_calibration_yaml
from ..io.frames import BagImages, open_frames
from ..io.outputs import (atomic_csv, atomic_folder, check_apart, make_output_folder,
                          remove_stale, write_png)
from ..io.signals import HeldSignals

COLUMNS = ('pair', 'stamp_ns', 'baseline_frames', 'motion', 'confidence', 'method', 'yaw_px',
           'pitch_px', 'yaw_deg_s', 'pitch_deg_s', 'roll_deg_s', 'expansion_rate',
           'z_expansion', 'noise_px', 'inliers', 'repeated_frame', 'abrupt', 'abrupt_reason',
           'foe_x', 'foe_y', 'min_ttc_frames', 'min_ttc_s', 'left_peak_deg', 'right_peak_deg',
           'n_left', 'n_right', 'n_moving', 'n_vectors', 'median_magnitude')
DEPTH_PREFIX = 'depth_'
OUTPUTS = ('ego_motion.csv', 'depth', 'plots')  # in OUT_DIR


def register(subparsers):
    parser = subparsers.add_parser(
        'ego', help='ego-motion class, abrupt-motion warnings and rough depth of each frame pair')
    add_input_options(parser)
    add_field_options(parser)
    add_config_options(parser, EgoMotionConfig, 'ego-motion')
    add_config_options(parser, DepthConfig, 'depth', DEPTH_PREFIX)
    parser.add_argument('--calib', metavar='YAML',
                        help="camera_info YAML of the camera (default: the bag's camera_info "
                             'when it has one; else uncalibrated, rates in px per frame)')
    parser.add_argument('--plots', action='store_true',
                        help='also write Figure-6 panels (field, depth, histograms) to '
                             'OUT_DIR/plots/')
    parser.set_defaults(func=run)


def intrinsics_for(args, source):
    """Return (Intrinsics, (width, height), where from) of the run, or (None, None, None)."""
    if args.calib:
        return (*read_calibration_yaml(args.calib), args.calib)
    if isinstance(source, BagImages):
        found = bag_calibration(args.input, source.topic)
        if found is not None:
            return (*found, f'{camera_info_topic_of(source.topic)} in the bag')
    return None, None, None


def run(args) -> int:
    """
    Run `syba_ros ego`: the CSV row, depth picture and optional plot of every pair.

    Writes OUT_DIR/ego_motion.csv (one row per frame pair), OUT_DIR/depth/pair_NNNNNN.png (the
    depth classes over the frame) and, with --plots, OUT_DIR/plots/pair_NNNNNN.png: the paper's
    Figure 6 panels (field, depth, left and right orientation histograms). Intrinsics come from
    --calib (a camera_info YAML) or the bag's own camera_info; without them the rotation stays
    in px per frame. A repeated frame the matcher skipped gets a row holding the previous class
    (``repeated_frame`` 1). Time to contact is written only for pairs classified `approaching`.
    """
    estimator = MotionFieldEstimator(field_config(args))
    classifier = EgoMotionClassifier(config_from_args(args, EgoMotionConfig))
    depth_config = config_from_args(args, DepthConfig, DEPTH_PREFIX)
    source = open_frames(args.input, args.topic, args.fps)
    intrinsics, calibrated_size, origin = intrinsics_for(args, source)
    out = Path(args.output)
    check_apart(args.input, [out / name for name in OUTPUTS])
    make_output_folder(out)
    if intrinsics is not None and not args.quiet:
        print(f'intrinsics from {origin}: fx {intrinsics.fx:.1f} fy {intrinsics.fy:.1f} '
              f'cx {intrinsics.cx:.1f} cy {intrinsics.cy:.1f} ({calibrated_size[0]}x'
              f'{calibrated_size[1]})', flush=True)
    counts, abrupt, last = Counter(), 0, None
    held = HeldSignals()
    try:
        with atomic_csv(out / 'ego_motion.csv', COLUMNS) as rows, \
                atomic_folder(out / 'depth') as depth_folder, \
                (atomic_folder(out / 'plots') if args.plots
                 else contextlib.nullcontext()) as plots:
            for frame, field, start in frames_and_fields(source, estimator, args):
                if field is None:
                    if estimator.repeated and classifier.held() is not None:
                        result = classifier.held()  # a repeated frame: the class holds
                        rows.writerow(csv_row(frame.index - 1, frame.stamp_ns, result, None,
                                              None))
                        counts[result.motion] += 1
                        if not args.quiet:
                            print(summary_line(frame.index - 1, result), flush=True)
                    elif not estimator.repeated:
                        classifier.reset()
                    last = frame
                    continue
                last = frame
                pair = frame.index - 1  # the pair ending at this frame
                period_s = ((frame.stamp_ns - start.stamp_ns) * 1e-9
                            if frame.stamp_ns > start.stamp_ns else None)
                classifier.intrinsics = (intrinsics.for_frames(calibrated_size,
                                                               field.image_size)
                                         if intrinsics is not None else None)
                result = classifier.update(field, frame.stamp_ns, start.stamp_ns)
                depth = estimate_depth(field, depth_config, period_s, result.camera)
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
    if intrinsics is not None and calibrated_size != last_size(last):
        note(f'{origin} is for {calibrated_size[0]}x{calibrated_size[1]} images, the input '
             f'{last_size(last)[0]}x{last_size(last)[1]}: ran uncalibrated')
    classes = ', '.join(f'{name} {counts[name]}' for name in MOTIONS if counts[name])
    print(f'{sum(counts.values())} pairs: {classes}; {abrupt} abrupt; '
          f'wrote {out / "ego_motion.csv"}')
    return 0


def last_size(frame):
    return None if frame is None else (frame.image.shape[1], frame.image.shape[0])


def csv_row(pair, stamp_ns, result, depth, period_s):
    """Return one CSV row; depth None for a held (repeated) pair."""
    approaching = result.motion == 'approaching' and depth is not None
    foe = result.foe if approaching else None
    ttc = depth.min_ttc_frames if approaching else math.nan
    ttc_s = ttc * period_s if period_s else math.nan
    return (pair, stamp_ns, result.baseline_frames, result.motion, f'{result.confidence:.3f}',
            result.method, csv_number(result.yaw_px, 3), csv_number(result.pitch_px, 3),
            csv_number(result.yaw_deg_s, 2), csv_number(result.pitch_deg_s, 2),
            csv_number(result.roll_deg_s, 2), csv_number(result.expansion_rate, 5),
            csv_number(result.z_expansion, 1), csv_number(result.noise_px, 3), result.inliers,
            int(result.repeated_frame), int(result.abrupt), result.abrupt_reason,
            csv_number(foe[0] if foe else None, 1), csv_number(foe[1] if foe else None, 1),
            csv_number(ttc, 1), csv_number(ttc_s, 2), csv_number(result.left_peak_deg, 1),
            csv_number(result.right_peak_deg, 1), result.n_left, result.n_right, result.n_moving,
            result.n_vectors, csv_number(result.median_magnitude, 2))


def summary_line(pair, result):
    if result.method == 'table1' or math.isnan(result.yaw_px):
        rates = (f'peaks left {csv_number(result.left_peak_deg, 0) or "-"} right '
                 f'{csv_number(result.right_peak_deg, 0) or "-"} deg')
    elif result.calibrated:
        rates = f'yaw {result.yaw_deg_s:+.1f} deg/s, expansion {result.expansion_rate:+.4f}/frame'
    else:
        rates = f'yaw {result.yaw_px:+.2f} px/frame, expansion {result.expansion_rate:+.4f}/frame'
    text = (f'pair {pair}: {result.motion} ({result.confidence:.2f}), {rates}, '
            f'{result.n_vectors} vectors')
    if result.repeated_frame:
        text += ', repeated frame: held'
    return text + (f', ABRUPT: {result.abrupt_reason}' if result.abrupt else '')
