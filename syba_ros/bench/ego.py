"""`syba_ros bench ego`: ego-motion classification on real driving footage, as issue 4 asks.

* KITTI clips with labels from their poses (motion_labels.csv: forward = approaching,
  turn_right = pan_right), in four variants whose labels follow exactly from the original's:
  original; mirrored (every image flipped left-right and the fields recomputed: pan_right <->
  pan_left, approaching stays); reversed (the frames fed last to first, so each pair runs from
  the later frame to the earlier and the fields are recomputed: approaching <-> receding,
  pan_right <-> pan_left); mirrored + reversed. Accuracy, confusion matrix, abrupt warnings
  and time per pair.
* The stationary traffic camera: the share of pairs called `stationary`.
* The highway dashcam (no labels; the car drives forward on a straight freeway): the class
  distribution, per pair and with smoothing over 3 pairs.

Every other stream runs through the default EgoMotionClassifier and the default depth
estimate, as the node does. Frames are decoded before timing; one OpenCV thread.
"""
import csv
import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from ..cli.common import count
from ..core.depth import estimate_depth
from ..core.ego_motion import MOTIONS, EgoMotionClassifier, EgoMotionConfig
from ..core.field_estimator import MotionFieldEstimator
from ..io.frames import InputError, open_frames
from ._data import add_data_option, resolve_data_dir

KITTI_CLIPS = ('seqA_straight', 'seqB_right_turn')
LABELS = {'forward': 'approaching', 'turn_right': 'pan_right', 'turn_left': 'pan_left'}
MIRRORED = {'pan_right': 'pan_left', 'pan_left': 'pan_right'}
REVERSED = {'approaching': 'receding', 'receding': 'approaching', 'pan_right': 'pan_left',
            'pan_left': 'pan_right'}
VARIANTS = ('original', 'mirrored', 'reversed', 'mirrored+reversed')
STATIONARY_VIDEO = Path('traffic_stationary') / 'bgslibrary_video03.avi'
HIGHWAY_VIDEO = Path('highway_moving_camera') / 'solidWhiteRight.mp4'
TARGET_ACCURACY, TARGET_STATIONARY = 0.98, 0.95
SMOOTHED = EgoMotionConfig(smoothing_pairs=3)  # the optional smoothing, shown on the highway


# The sensitivity table of docs/ego_motion.md: one classifier setting changed at a time.
SENSITIVITY = ((None, None), ('weighting', 'count'), ('bin_width_deg', 5.0),
               ('bin_width_deg', 20.0), ('peak_window_deg', 10.0), ('peak_window_deg', 90.0),
               ('peak_tolerance_deg', 30.0), ('peak_tolerance_deg', 60.0),
               ('min_magnitude_px', 0.5), ('min_magnitude_px', 2.0),
               ('stationary_fraction', 0.2), ('stationary_fraction', 0.4),
               ('min_support', 0.4), ('min_support', 0.55), ('min_support', 0.6),
               ('split_x', 0.4), ('split_x', 0.6), ('smoothing_pairs', 3))


def stream_fields(images):
    """The motion field of every consecutive pair, and the mean field ms per pair."""
    estimator, fields, field_ms = MotionFieldEstimator(), [], []
    for image in images:
        start = time.perf_counter()
        field = estimator.push(image)
        if field is not None:
            fields.append(field)
            field_ms.append(1e3 * (time.perf_counter() - start))
    return fields, float(np.mean(field_ms))


def classify_stream(fields, period_s, config=None):
    """Each field through one classifier and the depth estimate, as the node does: (results,
    mean ego+depth ms per pair)."""
    classifier, results, ego_ms = EgoMotionClassifier(config), [], []
    for field in fields:
        start = time.perf_counter()
        results.append(classifier.update(field))
        estimate_depth(field, period_s=period_s)
        ego_ms.append(1e3 * (time.perf_counter() - start))
    return results, float(np.mean(ego_ms))


def run_stream(images, period_s, config=None):
    """Classify every consecutive pair: (results, field ms per pair, ego+depth ms per pair)."""
    fields, field_ms = stream_fields(images)
    results, ego_ms = classify_stream(fields, period_s, config)
    return results, field_ms, ego_ms


def kitti_labels(clip_dir: Path) -> list:
    path = clip_dir / 'motion_labels.csv'
    with open(path, newline='') as handle:
        rows = list(csv.DictReader(handle))
    try:
        return [LABELS[row['label']] for row in rows]
    except KeyError as error:
        raise InputError(f'{path}: no label column, or a label other than '
                         f'{", ".join(LABELS)} ({error})') from None


def variant_of(images, labels, variant):
    """Images and per-pair labels of a variant, derived exactly from the original clip."""
    if 'mirrored' in variant:
        images = [np.ascontiguousarray(image[:, ::-1]) for image in images]
        labels = [MIRRORED.get(label, label) for label in labels]
    if 'reversed' in variant:
        images = images[::-1]
        labels = [REVERSED.get(label, label) for label in labels[::-1]]
    return images, labels


def kitti_streams(data: Path):
    """(clip, variant, images, per-pair labels) of every KITTI clip and variant."""
    for clip in KITTI_CLIPS:
        clip_dir = data / 'kitti_odometry_vo' / clip
        paths = sorted((clip_dir / 'image_l').glob('*.png'))
        if not paths:
            raise InputError(f'{clip_dir}: no image_l/*.png')
        images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
        labels = kitti_labels(clip_dir)
        if len(labels) != len(images) - 1:
            raise InputError(f'{clip_dir}: {len(labels)} labels for {len(images)} frames')
        for variant in VARIANTS:
            yield (clip, variant) + variant_of(images, labels, variant)


def kitti_rows(data: Path):
    """One dict per clip and variant: accuracy, confusion counts, timing."""
    rows = []
    for clip, variant, frames, truth in kitti_streams(data):
        results, field_ms, ego_ms = run_stream(frames, period_s=0.1)
        called = [r.motion for r in results]
        rows.append(dict(clip=clip, variant=variant, pairs=len(called),
                         correct=sum(c == t for c, t in zip(called, truth)),
                         stationary=called.count('stationary'),
                         abrupt=sum(r.abrupt for r in results),
                         confidence=float(np.median([r.confidence for r in results])),
                         confusion=Counter(zip(truth, called)), field_ms=field_ms,
                         ego_ms=ego_ms))
    return rows


def sensitivity_markdown(data: Path, stationary_frames: int) -> str:
    """The classifier settings of SENSITIVITY, one at a time, on the same fields: the worst
    KITTI clip/variant, the stationary camera's share called stationary and the highway's
    calls. The fields are computed once; only the classifier runs per setting."""
    kitti = [(stream_fields(frames)[0], truth) for _, _, frames, truth in kitti_streams(data)]
    stationary = stream_fields(video_frames(data / STATIONARY_VIDEO, stationary_frames)[0])[0]
    highway = stream_fields(video_frames(data / HIGHWAY_VIDEO, 0)[0])[0]
    shown = ('approaching', 'uncertain', 'pan_left')
    lines = [f'| change | worst KITTI clip/variant | traffic: stationary ({len(stationary)} '
             f'pairs) | highway: {" / ".join(shown)} (of {len(highway)}) |', '|---|---:|---:|---|']
    for name, value in SENSITIVITY:
        config = EgoMotionConfig(**({} if name is None else {name: value}))

        def calls(fields):
            classifier = EgoMotionClassifier(config)
            return [classifier.update(field).motion for field in fields]

        worst = min(sum(c == t for c, t in zip(calls(fields), truth)) / len(truth)
                    for fields, truth in kitti)
        still = calls(stationary).count('stationary') / len(stationary)
        counts = Counter(calls(highway))
        others = ''.join(f', {counts[m]} {m}' for m in MOTIONS if m not in shown and counts[m])
        lines.append(f'| `{"defaults" if name is None else f"{name}={value}"}` | '
                     f'{100 * worst:.0f} % | {100 * still:.1f} % | '
                     f'{" / ".join(str(counts[m]) for m in shown)}{others} |')
    return '\n'.join(lines)


def video_frames(path: Path, limit: int):
    frames, source = [], open_frames(path)
    for frame in source:
        if limit and frame.index >= limit:
            break
        frames.append(frame.image)
    return frames, source.period_ns * 1e-9


def video_row(name, path: Path, limit: int, config=None):
    images, period_s = video_frames(path, limit)
    results, field_ms, ego_ms = run_stream(images, period_s, config)
    return dict(name=name, pairs=len(results), counts=Counter(r.motion for r in results),
                abrupt=sum(r.abrupt for r in results), field_ms=field_ms, ego_ms=ego_ms)


def kitti_markdown(rows) -> str:
    lines = ['| clip | variant | pairs | correct | accuracy | called stationary | abrupt | '
             'median confidence | field ms/pair | ego+depth ms/pair |',
             '|---|---|---:|---:|---:|---:|---:|---:|---:|---:|']
    for r in rows:
        lines.append(f'| {r["clip"]} | {r["variant"]} | {r["pairs"]} | {r["correct"]} | '
                     f'{100 * r["correct"] / r["pairs"]:.1f} % | {r["stationary"]} | '
                     f'{r["abrupt"]} | {r["confidence"]:.2f} | {r["field_ms"]:.1f} | '
                     f'{r["ego_ms"]:.1f} |')
    return '\n'.join(lines)


def confusion_markdown(rows) -> str:
    """All clips and variants, one line per (clip, variant, true class): calls per class."""
    lines = ['| clip | variant | true | ' + ' | '.join(MOTIONS) + ' |',
             '|---|---|---|' + '---:|' * len(MOTIONS)]
    for r in rows:
        for truth in MOTIONS:
            calls = [r['confusion'][(truth, called)] for called in MOTIONS]
            if sum(calls):
                lines.append(f'| {r["clip"]} | {r["variant"]} | {truth} | '
                             + ' | '.join(map(str, calls)) + ' |')
    return '\n'.join(lines)


def video_markdown(rows) -> str:
    lines = ['| clip | pairs | ' + ' | '.join(MOTIONS) + ' | abrupt | field ms/pair | '
             'ego+depth ms/pair |', '|---|---:|' + '---:|' * (len(MOTIONS) + 3)]
    for r in rows:
        shares = [f'{r["counts"][m]} ({100 * r["counts"][m] / r["pairs"]:.1f} %)'
                  for m in MOTIONS]
        lines.append(f'| {r["name"]} | {r["pairs"]} | ' + ' | '.join(shares)
                     + f' | {r["abrupt"]} | {r["field_ms"]:.1f} | {r["ego_ms"]:.1f} |')
    return '\n'.join(lines)


def verdict(kitti, stationary) -> str:
    worst = min(r['correct'] / r['pairs'] for r in kitti)
    moving_as_stationary = sum(r['stationary'] for r in kitti)
    still = stationary['counts']['stationary'] / stationary['pairs']
    met = (worst >= TARGET_ACCURACY and moving_as_stationary == 0
           and still >= TARGET_STATIONARY)
    return (f'Targets {"met" if met else "NOT met"}: worst KITTI clip/variant '
            f'{100 * worst:.1f} % (target >= {100 * TARGET_ACCURACY:.0f} %), moving pairs called '
            f'stationary {moving_as_stationary} (target 0), stationary camera '
            f'{100 * still:.1f} % stationary (target >= {100 * TARGET_STATIONARY:.0f} %).')


def run(args) -> int:
    cv2.setNumThreads(1)
    if args.stationary_frames == 1:
        raise ValueError('--stationary-frames needs at least 2 frames (0 = all)')
    data = resolve_data_dir(args.data)
    print(f'# Ego-motion benchmark (OpenCV {cv2.__version__}, 1 thread, default configs)\n')
    kitti = kitti_rows(data)
    print('## KITTI: accuracy per clip and variant\n')
    print(kitti_markdown(kitti) + '\n')
    print('## KITTI: confusion (rows: true class, columns: calls)\n')
    print(confusion_markdown(kitti) + '\n', flush=True)
    stationary = video_row('traffic_stationary (stationary camera)', data / STATIONARY_VIDEO,
                           args.stationary_frames)
    highway = video_row('highway_moving_camera (forward, straight freeway)',
                        data / HIGHWAY_VIDEO, 0)
    smoothed = video_row(f'highway_moving_camera, smoothing_pairs={SMOOTHED.smoothing_pairs}',
                         data / HIGHWAY_VIDEO, 0, SMOOTHED)
    print('## Videos without labels: class distribution\n')
    print(video_markdown([stationary, highway, smoothed]) + '\n')
    print(verdict(kitti, stationary), flush=True)
    if args.sensitivity:
        print('\n## Sensitivity: one classifier setting changed at a time, the same fields\n')
        print(sensitivity_markdown(data, args.stationary_frames))
    return 0


def register(subparsers):
    parser = subparsers.add_parser('ego', help='ego-motion accuracy on KITTI (original, '
                                               'mirrored, reversed), stationary and highway clips')
    add_data_option(parser)
    parser.add_argument('--stationary-frames', type=count, default=0,
                        help='frames of the stationary traffic video to use (0 = all 1699)')
    parser.add_argument('--sensitivity', action='store_true',
                        help='also the table of classifier settings changed one at a time')
    parser.set_defaults(func=run)
