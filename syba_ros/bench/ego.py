"""
`syba_ros bench ego`: ego-motion on real footage and on synthetic drives with exact truth.

What each table measures is said in ``run``. See docs/ego_motion.md, "Evaluation".
"""
from collections import Counter
import csv
from dataclasses import replace
import math
from pathlib import Path
import time

import cv2
import numpy as np

from ._data import add_data_option, resolve_data_dir
from ..cli.common import count
from ..core.camera_motion import CameraMotionEstimator, Intrinsics
from ..core.depth import estimate_depth
from ..core.ego_motion import EgoMotionClassifier, EgoMotionConfig, MOTIONS
from ..core.field_estimator import MotionFieldEstimator
from ..errors import InputError
from ..io.frames import open_frames
from ..sim.drive import drive, DriveConfig

KITTI_CLIPS = ('seqA_straight', 'seqB_right_turn')
LABELS = {'forward': 'approaching', 'turn_right': 'pan_right', 'turn_left': 'pan_left'}
MIRRORED = {'pan_right': 'pan_left', 'pan_left': 'pan_right'}
REVERSED = {'approaching': 'receding', 'receding': 'approaching', 'pan_right': 'pan_left',
            'pan_left': 'pan_right'}
VARIANTS = ('original', 'mirrored', 'reversed', 'mirrored+reversed')
SCALES = (1, 2, 3)
KITTI_PERIOD_NS = 100_000_000  # 10 Hz
# (name, path in the data folder, scales, classes that are right for every pair, target share)
VIDEOS = (
    ('US freeway (solidWhiteRight)', 'highway_moving_camera/solidWhiteRight.mp4', SCALES,
     ('approaching',), 0.95),
    ('LA freeway', 'dashcam_moving_camera/la_freeway_passing_cars.mp4', (1,),
     ('approaching',), 0.95),
    ('India city traffic', 'dashcam_moving_camera/india_city_traffic.mp4', (1,),
     ('approaching', 'pan_right'), 0.90),
    ('still camera (bgslibrary video03)', 'traffic_stationary/bgslibrary_video03.avi', (1,),
     ('stationary',), 0.98),
    ('still camera, top-down (Intel)', 'traffic_stationary_extra/intel_car_detection.mp4', (1,),
     ('stationary',), 0.98),
)
STEADY = ('US freeway (solidWhiteRight)', 'LA freeway')  # steady driving for abrupt warnings
TARGET_KITTI = 0.98
TARGET_ABRUPT = 0.01
TARGET_ROTATION_DEG = 0.1
METHODS = (('model', EgoMotionConfig(), False), ('model + intrinsics', EgoMotionConfig(), True),
           ('table1', EgoMotionConfig(method='table1'), False))


def stream_fields(images):
    """Return (fields, (start, end) frame indices of each) of a stream, repeated frames skipped."""
    estimator = MotionFieldEstimator()
    fields, spans, kept = [], [], None
    for index, image in enumerate(images):
        field = estimator.push(image)
        if field is not None:
            fields.append(field)
            spans.append((kept, index))
        if estimator.kept:
            kept = index
    return fields, spans


def classify_stream(fields, spans, period_ns, config=None, intrinsics=None):
    """
    Run each field through one classifier and the depth estimate, as the node does.

    Return (results, ms of classifier + depth per pair).
    """
    classifier, results, times = EgoMotionClassifier(config, intrinsics), [], []
    for field, (start, end) in zip(fields, spans):
        begin = time.perf_counter()
        result = classifier.update(field, end * period_ns, start * period_ns)
        estimate_depth(field, period_s=(end - start) * period_ns * 1e-9, motion=result.camera)
        times.append(1e3 * (time.perf_counter() - begin))
        results.append(result)
    return results, float(np.median(times))


def kitti_labels(clip_dir: Path) -> list:
    path = clip_dir / 'motion_labels.csv'
    with open(path, newline='') as handle:
        rows = list(csv.DictReader(handle))
    try:
        return [LABELS[row['label']] for row in rows]
    except KeyError as error:
        raise InputError(f'{path}: no label column, or a label other than '
                         f'{", ".join(LABELS)} ({error})') from None


def kitti_calibration(clip_dir: Path) -> np.ndarray:
    """Return the left camera's 3x3 matrix from the clip's calib.txt (first line, P0)."""
    values = [float(v) for v in (clip_dir / 'calib.txt').read_text().split('\n')[0].split()
              if not v.endswith(':')]
    return np.ascontiguousarray(np.array(values).reshape(3, 4)[:, :3])


def kitti_poses(clip_dir: Path) -> np.ndarray:
    """Return the (frames, 4, 4) camera-to-world poses."""
    rows = np.loadtxt(clip_dir / 'poses.txt').reshape(-1, 3, 4)
    return np.concatenate([rows, np.tile([[[0, 0, 0, 1.0]]], (len(rows), 1, 1))], axis=1)


def variant_of(images, labels, variant):
    """Return the images and per-pair labels of a variant, derived exactly from the original."""
    if 'mirrored' in variant:
        images = [np.ascontiguousarray(image[:, ::-1]) for image in images]
        labels = [MIRRORED.get(label, label) for label in labels]
    if 'reversed' in variant:
        images = images[::-1]
        labels = [REVERSED.get(label, label) for label in labels[::-1]]
    return images, labels


def scaled_intrinsics(matrix, factors, width, mirrored) -> Intrinsics:
    """Return the intrinsics of a clip resized by ``factors`` (mirrored: x -> width - 1 - x)."""
    camera = Intrinsics.from_matrix(matrix).resized(factors)
    return replace(camera, cx=width - 1 - camera.cx) if mirrored else camera


def resized(image, scale):
    if scale == 1:
        return image
    height, width = image.shape[:2]
    return cv2.resize(image, (width // scale, height // scale), interpolation=cv2.INTER_AREA)


def kitti_rows(data: Path):
    """Return one dict per clip, variant and scale: accuracy per method."""
    rows = []
    for clip in KITTI_CLIPS:
        clip_dir = data / 'kitti_odometry_vo' / clip
        paths = sorted((clip_dir / 'image_l').glob('*.png'))
        if not paths:
            raise InputError(f'{clip_dir}: no image_l/*.png')
        images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
        labels = kitti_labels(clip_dir)
        if len(labels) != len(images) - 1:
            raise InputError(f'{clip_dir}: {len(labels)} labels for {len(images)} frames')
        matrix = kitti_calibration(clip_dir)
        for scale in SCALES:
            for variant in VARIANTS:
                frames, truth = variant_of([resized(i, scale) for i in images], labels, variant)
                fields, spans = stream_fields(frames)
                height, width = frames[0].shape[:2]
                factors = (width / images[0].shape[1], height / images[0].shape[0])
                row = {'clip': clip, 'variant': variant, 'scale': scale, 'pairs': len(truth)}
                for name, config, calibrated in METHODS:
                    intrinsics = (scaled_intrinsics(matrix, factors, width, 'mirrored' in variant)
                                  .for_frames((width, height), fields[0].image_size)
                                  if calibrated else None)
                    results, _ = classify_stream(fields, spans, KITTI_PERIOD_NS, config,
                                                 intrinsics)
                    row[name] = sum(r.motion == t for r, t in zip(results, truth))
                rows.append(row)
    return rows


def video_frames(path: Path):
    source = open_frames(path)
    return [frame.image for frame in source], source.period_ns


def video_rows(data: Path):
    """Return one dict per video and scale: the class counts per method, right share, abrupt."""
    rows = []
    for name, relative, scales, right, target in VIDEOS:
        images, period_ns = video_frames(data / relative)
        for scale in scales:
            fields, spans = stream_fields([resized(i, scale) for i in images])
            row = {'name': name, 'scale': scale, 'pairs': len(fields), 'right': right,
                   'target': target, 'frames': len(images)}
            for method, config, calibrated in METHODS:
                if calibrated:
                    continue  # these clips come without intrinsics
                results, cost = classify_stream(fields, spans, period_ns, config)
                counts = Counter(r.motion for r in results)
                row[method] = {'counts': counts,
                               'share': sum(counts[c] for c in right) / len(results),
                               'abrupt': sum(r.abrupt for r in results), 'ms': cost}
            rows.append(row)
    return rows


def rotation_rows(data: Path):
    """
    Return per KITTI clip the rotation errors of the model and of OpenCV's essential matrix.

    The calibrated model's and the essential matrix's, deg per frame, against the poses'
    relative rotations.
    """
    rows = []
    for clip in KITTI_CLIPS:
        clip_dir = data / 'kitti_odometry_vo' / clip
        images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
                  for p in sorted((clip_dir / 'image_l').glob('*.png'))]
        matrix, poses = kitti_calibration(clip_dir), kitti_poses(clip_dir)
        fields, spans = stream_fields(images)
        height, width = images[0].shape[:2]  # the field's frames are shrunk to max_pixels
        intrinsics = Intrinsics.from_matrix(matrix).for_frames((width, height),
                                                               fields[0].image_size)
        estimator = CameraMotionEstimator(intrinsics=intrinsics)
        model, essential = [], []
        for field, (start, end) in zip(fields, spans):
            truth = cv2.Rodrigues((np.linalg.inv(poses[start]) @ poses[end])[:3, :3])[0].ravel()
            motion = estimator.update(field)
            model.append(np.degrees(np.linalg.norm(motion.rotation - truth)))
            prev, cur = field.prev_points.astype(np.float64), field.cur_points.astype(np.float64)
            e, mask = cv2.findEssentialMat(prev, cur, intrinsics.matrix, cv2.USAC_MAGSAC, 0.999,
                                           1.0)
            if e is None or e.shape != (3, 3):
                essential.append(math.nan)
                continue
            _, rotation, _, _ = cv2.recoverPose(e, prev, cur, intrinsics.matrix, mask=mask)
            # recoverPose maps previous-camera points into the current camera: the camera
            # itself turned the other way
            estimate = -cv2.Rodrigues(rotation)[0].ravel()
            essential.append(np.degrees(np.linalg.norm(estimate - truth)))
        rows.append({'clip': clip, 'pairs': len(fields), 'model': np.array(model),
                     'essential': np.array(essential)})
    return rows


def step_rows(seeds=10, pairs=40, step_at=20):
    """
    Return the abrupt-motion rows of synthetic drives (``sim.drive``).

    Share of steps flagged within two pairs, and of pairs of steady driving that were flagged.
    """
    steady_yaw, steady_speed = 0.002, 1.0
    cases = (('steady', [steady_yaw] * pairs, [steady_speed] * pairs),
             ('yaw step 0.1 -> 1.7 deg/frame', [steady_yaw] * step_at + [0.03] * (pairs - step_at),
              [steady_speed] * pairs),
             ('swerve (one frame of -0.6 deg)', [steady_yaw] * step_at + [-0.01]
              + [steady_yaw] * (pairs - step_at - 1), [steady_speed] * pairs),
             ('speed step x2', [steady_yaw] * pairs,
              [steady_speed] * step_at + [2.0] * (pairs - step_at)),
             ('hard braking x0.6', [steady_yaw] * pairs,
              [steady_speed] * step_at + [0.6] * (pairs - step_at)))
    rows = []
    for name, yaw_rates, speeds in cases:
        flagged = false = total = 0
        for seed in range(seeds):
            config = DriveConfig(seed=seed)
            classifier = EgoMotionClassifier()
            results = [classifier.update(f, (k + 1) * 33_333_333, k * 33_333_333)
                       for k, f in enumerate(drive(yaw_rates, speeds, config))]
            abrupt = [k for k, r in enumerate(results) if r.abrupt]
            if name == 'steady':
                false += len(abrupt)
                total += len(results)
            else:
                flagged += any(step_at <= k < step_at + 2 for k in abrupt)
                false += sum(not step_at <= k < step_at + 2 for k in abrupt)
                total += len(results) - 2
        rows.append({'name': name, 'seeds': seeds, 'flagged': flagged, 'false': false,
                     'pairs': total})
    return rows


def cost_row(data: Path, passes=5):
    """Return the median ms per pair of the camera model alone at KITTI's size (best of passes)."""
    clip_dir = data / 'kitti_odometry_vo' / KITTI_CLIPS[1]
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
              for p in sorted((clip_dir / 'image_l').glob('*.png'))]
    fields, _ = stream_fields(images)
    best = math.inf
    for _ in range(passes):
        estimator, times = CameraMotionEstimator(), []
        for field in fields:
            begin = time.perf_counter()
            estimator.update(field)
            times.append(1e3 * (time.perf_counter() - begin))
        best = min(best, float(np.median(times)))
    vectors = float(np.median([len(f) for f in fields]))
    return {'size': fields[0].image_size, 'ms': best, 'vectors': vectors}


def kitti_markdown(rows) -> str:
    names = [name for name, _, _ in METHODS]
    lines = ['| clip | variant | scale | pairs | ' + ' | '.join(names) + ' |',
             '|---|---|---:|---:|' + '---:|' * len(names)]
    for r in rows:
        lines.append(f'| {r["clip"]} | {r["variant"]} | 1/{r["scale"]} | {r["pairs"]} | '
                     + ' | '.join(f'{100 * r[n] / r["pairs"]:.0f} %' for n in names) + ' |')
    return '\n'.join(lines)


def video_markdown(rows) -> str:
    lines = ['| clip | scale | pairs | right class | model: right | model: ' + ' / '.join(MOTIONS)
             + ' | abrupt | table1: right |', '|---|---:|---:|---|---:|---|---:|---:|']
    for r in rows:
        model = r['model']
        counts = ' / '.join(str(model['counts'][m]) for m in MOTIONS)
        lines.append(f'| {r["name"]} | 1/{r["scale"]} | {r["pairs"]} | '
                     f'{" or ".join(r["right"])} | {100 * model["share"]:.1f} % | {counts} | '
                     f'{model["abrupt"]} | {100 * r["table1"]["share"]:.1f} % |')
    return '\n'.join(lines)


def rotation_markdown(rows) -> str:
    lines = ['| clip | pairs | model: median / p95 deg | findEssentialMat + recoverPose: median '
             '/ p95 deg |', '|---|---:|---:|---:|']
    for r in rows:
        lines.append(f'| {r["clip"]} | {r["pairs"]} | {np.median(r["model"]):.3f} / '
                     f'{np.percentile(r["model"], 95):.3f} | {np.nanmedian(r["essential"]):.3f} '
                     f'/ {np.nanpercentile(r["essential"], 95):.3f} |')
    return '\n'.join(lines)


def step_markdown(rows) -> str:
    lines = ['| synthetic drive | drives | step flagged within 2 pairs | other pairs flagged |',
             '|---|---:|---:|---:|']
    for r in rows:
        flagged = '-' if r['name'] == 'steady' else f'{r["flagged"]} / {r["seeds"]}'
        lines.append(f'| {r["name"]} | {r["seeds"]} | {flagged} | {r["false"]} / {r["pairs"]} |')
    return '\n'.join(lines)


def verdict(kitti, videos, rotation, steps, cost, kitti_abrupt) -> list:
    """Return one line per target of the issue: the reading and met / NOT met."""
    def line(text, met):
        return f'- {text}: {"met" if met else "NOT met"}'

    worst = min(r['model'] / r['pairs'] for r in kitti)
    lines = [line(f'KITTI, every clip, variant and scale >= {100 * TARGET_KITTI:.0f} % '
                  f'(worst {100 * worst:.0f} %)', worst >= TARGET_KITTI)]
    for r in videos:
        lines.append(line(f'{r["name"]} at 1/{r["scale"]}: {" or ".join(r["right"])} >= '
                          f'{100 * r["target"]:.0f} % ({100 * r["model"]["share"]:.1f} %)',
                          r['model']['share'] >= r['target']))
    steady = [r for r in videos if r['name'] in STEADY]
    warned = sum(r['model']['abrupt'] for r in steady) + kitti_abrupt[0]
    pairs = sum(r['pairs'] for r in steady) + kitti_abrupt[1]
    lines.append(line(f'abrupt warnings on steady driving (US freeway at every scale, LA '
                      f'freeway, KITTI) <= {100 * TARGET_ABRUPT:.0f} % ({warned} of {pairs} '
                      f'pairs, {100 * warned / pairs:.2f} %)', warned <= TARGET_ABRUPT * pairs))
    worst_rotation = max(float(np.median(r['model'])) for r in rotation)
    lines.append(line(f"rotation against KITTI's poses < {TARGET_ROTATION_DEG} deg per frame "
                      f'(median, worst clip {worst_rotation:.3f})',
                      worst_rotation < TARGET_ROTATION_DEG))
    missed = [r['name'] for r in steps if r['name'] != 'steady' and r['flagged'] < r['seeds']]
    lines.append(line('every synthetic step flagged within 2 pairs'
                      + (f' (missed: {", ".join(missed)})' if missed else ''), not missed))
    lines.append(line(f'the model adds <= 3 ms per pair at {cost["size"][0]}x{cost["size"][1]} '
                      f'({cost["ms"]:.2f} ms)', cost['ms'] <= 3.0))
    return lines


def run(args) -> int:
    """
    Run the ego-motion benchmark and print its tables and the targets.

    * KITTI clips, labels from their poses (forward = approaching, turn_right = pan_right), in
      four variants whose labels follow exactly (mirrored, reversed, both), at full, 1/2 and 1/3
      scale: accuracy of the camera-motion model without and with intrinsics, and of Table 1.
    * Real videos with the class every pair should have (the folders' SOURCE.md): the US
      freeway at three scales, the LA freeway, the India city clip (approaching or pan_right),
      and two still traffic cameras (stationary); repeated frames are skipped by the matcher,
      as the node does, so shares are of the clip's non-duplicate pairs.
    * The rotation against KITTI's poses (deg per frame), beside OpenCV's findEssentialMat
      (USAC_MAGSAC) + recoverPose on the same fields.
    * Abrupt-motion warnings on steady driving, and on synthetic drives with a step in yaw rate
      or speed (``sim.drive``): whether each step is flagged within two pairs.
    * The cost of the model per pair at KITTI's 1241x376, one OpenCV thread.

    Frames are decoded and fields computed before anything is timed.
    """
    cv2.setNumThreads(1)
    data = resolve_data_dir(args.data)
    print(f'# Ego-motion benchmark (OpenCV {cv2.__version__}, 1 thread, default configs)\n')
    kitti = kitti_rows(data)
    print('## KITTI: share of pairs classified as labelled\n')
    print(kitti_markdown(kitti) + '\n', flush=True)
    videos = video_rows(data)
    print('## Real videos: the class every pair should have\n')
    print(video_markdown(videos) + '\n', flush=True)
    rotation = rotation_rows(data)
    print("## Rotation against KITTI's poses (calibrated), error per frame\n")
    print(rotation_markdown(rotation) + '\n', flush=True)
    steps = step_rows(args.seeds)
    print('## Abrupt-motion warnings on synthetic drives (sim.drive, 40 pairs, step at 20)\n')
    print(step_markdown(steps) + '\n', flush=True)
    kitti_abrupt = [sum(values) for values in zip(*(_abrupt_kitti(data, clip)
                                                    for clip in KITTI_CLIPS))]
    print(f'KITTI clips (original, full scale): {kitti_abrupt[0]} abrupt warnings in '
          f'{kitti_abrupt[1]} pairs\n')
    cost = cost_row(data)
    print(f'Cost of the camera model: {cost["ms"]:.2f} ms per pair at {cost["size"][0]}x'
          f'{cost["size"][1]} ({cost["vectors"]:.0f} vectors), median of the best of 5 passes; '
          f'classifier + depth as the node runs them: '
          + ', '.join(f'{r["name"]} {r["model"]["ms"]:.1f} ms' for r in videos) + '\n')
    print('## Targets\n')
    print('\n'.join(verdict(kitti, videos, rotation, steps, cost, kitti_abrupt)))
    return 0


def _abrupt_kitti(data: Path, clip: str) -> tuple:
    """Return (abrupt warnings, pairs) of a KITTI clip as recorded."""
    clip_dir = data / 'kitti_odometry_vo' / clip
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
              for p in sorted((clip_dir / 'image_l').glob('*.png'))]
    fields, spans = stream_fields(images)
    results, _ = classify_stream(fields, spans, KITTI_PERIOD_NS)
    return sum(r.abrupt for r in results), len(results)


def register(subparsers):
    parser = subparsers.add_parser('ego', help='ego-motion on KITTI (variants, scales, rotation '
                                               'against the poses), real videos, synthetic '
                                               'steps and cost')
    add_data_option(parser)
    parser.add_argument('--seeds', type=count, default=10,
                        help='synthetic drives per step case (default 10)')
    parser.set_defaults(func=run)
