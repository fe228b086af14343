"""
`syba_ros monitor INPUT -o OUT_DIR`: vehicle surrounding monitoring over a recording.

Writes detections.csv, homography.csv and monitor.mp4, each whole or not at all. See
docs/monitoring.md, "Outputs of `syba_ros monitor`".
"""
from pathlib import Path

from .common import (add_config_options, add_field_options, add_input_options, config_from_args,
                     csv_number, field_config, frames_and_fields, source_fps, video_rate)
from ..core.drawing import as_bgr, draw_monitor
from ..core.field_estimator import MotionFieldEstimator
from ..core.monitor import MonitorConfig, SurroundMonitor
from ..io.frames import open_frames
from ..io.outputs import atomic_csv, AtomicVideo, check_apart, make_output_folder
from ..io.signals import HeldSignals

DETECTION_COLUMNS = ('frame', 'track_id', 'x', 'y', 'width', 'height', 'event', 'level', 'vx',
                     'vy', 'scale_rate', 'ttc_s', 'age')
HOMOGRAPHY_COLUMNS = ('pair', 'frame', 'status', 'vectors', 'inliers', 'inlier_ratio',
                      'detections', *(f'h{i}{j}' for i in range(3) for j in range(3)))
OUTPUTS = ('detections.csv', 'homography.csv', 'monitor.mp4')  # in OUT_DIR


def run(args) -> int:
    """
    Run `syba_ros monitor`: detections, homographies and the annotated video of a recording.

    Writes OUT_DIR/detections.csv (one row per reported vehicle per frame; ``frame`` is the
    0-based index of the frames read: an undecodable frame, skipped, is not counted),
    OUT_DIR/homography.csv (per pair, numbered as ``syba_ros field`` and ``ego`` number them:
    pair k ends at frame k + 1 and starts at frame k, or earlier where a repeated frame was
    skipped; alignment status, inlier count and ratio, the 3x3 homography row-major) and
    OUT_DIR/monitor.mp4 (boxes, track ids, events, the difference mask inset). Files appear
    whole or not at all.
    """
    config = field_config(args)
    monitor_config = config_from_args(args, MonitorConfig)
    source = open_frames(args.input, args.topic, args.fps)
    out = Path(args.output)
    check_apart(args.input, [out / name for name in OUTPUTS])
    make_output_folder(out)
    estimator = MotionFieldEstimator(config)
    monitor = SurroundMonitor(monitor_config)
    video = AtomicVideo(out / 'monitor.mp4', args.video_fps or source_fps(source))
    pairs = 0
    held = HeldSignals()
    try:
        with atomic_csv(out / 'detections.csv', DETECTION_COLUMNS) as detections, \
                atomic_csv(out / 'homography.csv', HOMOGRAPHY_COLUMNS) as homographies:
            for frame, field, start in frames_and_fields(source, estimator, args):
                if field is None:
                    video.write(as_bgr(frame.image))
                    continue
                result = monitor.update(start.image, frame.image, field, frame.stamp_ns,
                                        start.stamp_ns)
                pair = frame.index - 1  # the pair ending at this frame, as field and ego number it
                matrix = (result.homography.ravel().tolist() if result.homography is not None
                          else [None] * 9)
                homographies.writerow([pair, frame.index, result.status, len(field),
                                       result.inliers, csv_number(result.inlier_ratio, 4),
                                       len(result.detections),
                                       *(csv_number(v, 8) for v in matrix)])
                for w in result.warnings:
                    detections.writerow([
                        frame.index, w.track_id, csv_number(w.x, 1), csv_number(w.y, 1),
                        csv_number(w.width, 1), csv_number(w.height, 1), w.event, w.level,
                        csv_number(w.vx), csv_number(w.vy), csv_number(w.scale_rate, 4),
                        csv_number(w.ttc_s), w.age])
                video.write(draw_monitor(frame.image, result))
                if not args.quiet:
                    events = ', '.join(f'#{w.track_id} {w.event} {w.level}'
                                       for w in result.warnings) or '-'
                    progress_line = (f'pair {pair} frame {frame.index}: {result.status} inliers '
                                     f'{result.inliers}/{len(field)} '
                                     f'candidates {len(result.detections)} vehicles: {events}')
                    print(progress_line, flush=True)
                pairs += 1
            held.hold()  # from here the outputs are put in place whole
            video.close()  # checked before the CSVs are put in place
    finally:
        video.close(keep=False)  # after a failure: the temporary goes
        held.release()
    if not args.quiet:
        print(f'{pairs} pairs -> {out}/detections.csv, homography.csv, monitor.mp4')
    return 0


def register(subparsers):
    parser = subparsers.add_parser('monitor', help='detect and track moving vehicles around the '
                                                   'ego vehicle; warnings per frame')
    add_input_options(parser)
    add_field_options(parser)
    add_config_options(parser, MonitorConfig, 'monitor')
    group = parser.add_argument_group('output')
    group.add_argument('--video-fps', type=video_rate, default=0.0,
                       help="frame rate of monitor.mp4, 1 to 120 (default 0: the input's, "
                            'kept within 1 to 120)')
    parser.set_defaults(func=run)
