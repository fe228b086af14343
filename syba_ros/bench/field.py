"""
`syba_ros bench field`: SYBA motion fields against ORB and Harris+LK on real footage.

KITTI clips with true poses for the field, Graffiti with true homographies for the descriptor
alone. See docs/benchmark.md, "What is measured".
"""
import argparse
from dataclasses import dataclass, replace
from pathlib import Path
import time

import cv2
import numpy as np

from ._data import add_data_option, resolve_data_dir
from ..cli.common import positive_count
from ..core.alignment import transform_points
from ..core.descriptor import describe
from ..core.field_estimator import detect_describable, FieldConfig, MotionFieldEstimator
from ..core.matcher import match, MatchConfig
from ..errors import InputError

KITTI_CLIPS = ('seqA_straight', 'seqB_right_turn')
GRAFFITI_PAIRS = (2, 3)
EPIPOLAR_TOLERANCE_PX = 1.0
HOMOGRAPHY_TOLERANCE_PX = 3.0
ORB_PATCH = 31  # ORB's default patchSize: the keypoint size its descriptor expects
LK_WINDOW = (21, 21)
LK_LEVELS = 3


# ---------------------------------------------------------------- geometry

def skew(t) -> np.ndarray:
    """Return the cross-product matrix [t]x of t: [t]x @ v == cross(t, v)."""
    x, y, z = t
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def fundamental_from_poses(K, pose_a, pose_b) -> np.ndarray:
    """
    F with x_b^T F x_a = 0, from 4x4 camera-to-world poses of the two frames.

    T_rel = inv(T_b) @ T_a maps camera-a points into camera b: X_b = R X_a + t, so E = [t]x R.
    """
    relative = np.linalg.inv(pose_b) @ pose_a
    essential = skew(relative[:3, 3]) @ relative[:3, :3]
    K_inv = np.linalg.inv(K)
    return K_inv.T @ essential @ K_inv


def sampson_distance(F, points_a, points_b) -> np.ndarray:
    """
    Return the Sampson distance (px) of each correspondence a -> b.

    The first-order geometric distance to the epipolar geometry.
    """
    a = np.column_stack([np.asarray(points_a, np.float64), np.ones(len(points_a))])
    b = np.column_stack([np.asarray(points_b, np.float64), np.ones(len(points_b))])
    line_b = a @ F.T  # F x_a: epipolar lines in image b
    line_a = b @ F  # F^T x_b: epipolar lines in image a
    residual = np.einsum('ij,ij->i', b, line_b)
    norm = line_b[:, 0] ** 2 + line_b[:, 1] ** 2 + line_a[:, 0] ** 2 + line_a[:, 1] ** 2
    return np.abs(residual) / np.sqrt(np.maximum(norm, 1e-300))


def reprojection_error(H, points_a, points_b) -> np.ndarray:
    """Return the distance (px) between H applied to a and b."""
    return np.hypot(*(transform_points(points_a, H) - np.asarray(points_b, np.float64)).T)


# ---------------------------------------------------------------- data

@dataclass(frozen=True)
class KittiClip:
    name: str
    images: list  # gray uint8 frames, decoded up front so timing excludes I/O
    K: np.ndarray  # 3x3 intrinsics of the left camera
    poses: np.ndarray  # (N, 4, 4) camera-to-world


def load_kitti(clip_dir) -> KittiClip:
    clip_dir = Path(clip_dir)
    paths = sorted((clip_dir / 'image_l').glob('*.png'))
    if not paths:
        raise InputError(f'{clip_dir}: no image_l/*.png')
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
    P0 = np.loadtxt(clip_dir / 'calib.txt', max_rows=1).reshape(3, 4)
    rows = np.loadtxt(clip_dir / 'poses.txt').reshape(-1, 3, 4)
    if len(rows) != len(images):
        raise InputError(f'{clip_dir}: {len(rows)} poses for {len(images)} images')
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows
    return KittiClip(clip_dir.name, images, P0[:, :3], poses)


# ---------------------------------------------------------------- methods
# Each method splits into describe(frame) -> state (once per frame) and match(prev, cur) ->
# (prev points, cur points), so all are timed the same streaming way.

class SybaMethod:
    def __init__(self, config: FieldConfig = None, name='SYBA', family='SYBA'):
        self.estimator = MotionFieldEstimator(config or FieldConfig())
        self.name = name
        self.family = family  # 'SYBA': the defaults at some keypoint budget

    def describe(self, gray):
        return self.estimator.describe_frame(gray)

    def match(self, prev, cur):
        motion = self.estimator.field_between(prev, cur)
        return motion.prev_points, motion.cur_points

    @staticmethod
    def keypoints(state) -> int:
        return len(state.features)


class OrbMethod:
    family = 'ORB'

    def __init__(self, nfeatures=500, name=None):
        self.orb = cv2.ORB_create(nfeatures=nfeatures)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
        self.name = name or f'ORB({nfeatures})'

    def describe(self, gray):
        keypoints, descriptors = self.orb.detectAndCompute(gray, None)
        points = np.array([k.pt for k in keypoints], np.float32).reshape(-1, 2)
        return points, descriptors

    def match(self, prev, cur):
        (prev_points, prev_desc), (cur_points, cur_desc) = prev, cur
        if prev_desc is None or cur_desc is None:
            return prev_points[:0], cur_points[:0]
        matches = self.matcher.match(prev_desc, cur_desc)
        pairs = np.array([(m.queryIdx, m.trainIdx) for m in matches], np.int64).reshape(-1, 2)
        return prev_points[pairs[:, 0]], cur_points[pairs[:, 1]]

    @staticmethod
    def keypoints(state) -> int:
        return len(state[0])


class HarrisLkMethod:
    """
    Harris corners in every frame, tracked into the next one by pyramidal Lucas-Kanade.

    The corners use SYBA's detector settings (quality, spacing) without its bucketing, so the
    two start from the same kind of points. With ``max_backtrack`` each track is also tracked
    back and dropped when it misses its corner by more than that (px), the veto SYBA's polish
    applies (``refine_max_backtrack``), so the two can be compared with and without it.
    """

    family = 'Harris+LK'

    def __init__(self, max_corners, config: FieldConfig = None, name='Harris+LK',
                 max_backtrack=None):
        self.max_corners = max_corners
        self.config = config or FieldConfig()
        self.name = name
        self.max_backtrack = max_backtrack

    def describe(self, gray):
        corners = cv2.goodFeaturesToTrack(gray, self.max_corners, self.config.quality,
                                          self.config.min_distance, useHarrisDetector=True)
        corners = np.zeros((0, 1, 2), np.float32) if corners is None else corners
        return gray, corners

    def match(self, prev, cur):
        (prev_gray, prev_corners), (cur_gray, _) = prev, cur
        if not len(prev_corners):
            return prev_corners.reshape(-1, 2), prev_corners.reshape(-1, 2)
        tracked, status, _ = cv2.calcOpticalFlowPyrLK(prev_gray, cur_gray, prev_corners, None,
                                                      winSize=LK_WINDOW, maxLevel=LK_LEVELS)
        ok = status.ravel() == 1
        prev_corners, tracked = prev_corners[ok], tracked[ok]
        if self.max_backtrack is not None and len(tracked):
            back, status, _ = cv2.calcOpticalFlowPyrLK(cur_gray, prev_gray, tracked, None,
                                                       winSize=LK_WINDOW, maxLevel=LK_LEVELS)
            miss = np.hypot(*(back - prev_corners).reshape(-1, 2).T)
            ok = (status.ravel() == 1) & (miss <= self.max_backtrack)
            prev_corners, tracked = prev_corners[ok], tracked[ok]
        return prev_corners.reshape(-1, 2), tracked.reshape(-1, 2)

    @staticmethod
    def keypoints(state) -> int:
        return len(state[1])


ORB_DEFAULT_FEATURES = 500
# SYBA's extra budgets below its default 1000, and ORB's budgets up to where it finds as many
# correct vectors as SYBA's default: each family's time can be read off between its budgets
SYBA_BUDGETS = (ORB_DEFAULT_FEATURES, 750)
ORB_LADDER = (ORB_DEFAULT_FEATURES, 750, 1000, 1250, 1500)
CORRECT_FLOOR = 300  # correct vectors per pair the motion field is to give (issue 2's target)


def syba_variants(budgets=SYBA_BUDGETS):
    """
    Return the SYBA rows: the defaults, other keypoint budgets, each beyond-the-paper step undone.

    The budgets are SYBA_BUDGETS unless told.
    """
    default = FieldConfig()
    return ([SybaMethod(default, 'SYBA')]
            + [SybaMethod(replace(default, max_keypoints=budget), f'SYBA max_keypoints={budget}')
               for budget in budgets]
            + [SybaMethod(replace(default, refine=False), 'SYBA refine=False', 'SYBA variant'),
               SybaMethod(replace(default, search_radius=0.0),
                          'SYBA search_radius=0 (brute force)', 'SYBA variant')])


def baseline_methods(syba_keypoints: int):
    """
    Return the baselines: ORB at the budgets of ORB_LADDER and Harris+LK, at SYBA's count.

    ORB also runs at SYBA's keypoint count, unless a budget of the ladder is within 1 % of it;
    Harris+LK at SYBA's, as it comes and with SYBA's back-tracking veto.
    """
    near = any(abs(budget - syba_keypoints) <= 0.01 * syba_keypoints for budget in ORB_LADDER)
    budgets = sorted(set(ORB_LADDER) | (set() if near else {syba_keypoints}))
    backtrack = FieldConfig().refine_max_backtrack
    return [OrbMethod(budget) for budget in budgets] + [
        HarrisLkMethod(syba_keypoints),
        HarrisLkMethod(syba_keypoints, name=f'Harris+LK back-track <= {backtrack:g} px',
                       max_backtrack=backtrack)]


# ---------------------------------------------------------------- KITTI

def evaluate_kitti(clip, methods, pairs=None, repeat=1) -> list:
    """
    Streaming run of methods over a KITTI clip (a folder or a loaded KittiClip).

    The methods run in lockstep, frame by frame (the order rotating each frame), so a slow
    spell of the machine lands on all of them alike and their time ratios stay comparable.
    ``repeat`` passes over the clip pool their times (the vectors are the same every pass).
    One dict per method: pooled fraction_correct (all correct vectors / all vectors),
    per-pair means, the median ms per pair and the mean keypoints per frame.
    """
    if repeat < 1:
        raise ValueError(f'repeat must be at least 1, got {repeat}')
    clip = clip if isinstance(clip, KittiClip) else load_kitti(clip)
    count = len(clip.images) - 1 if pairs is None else min(pairs, len(clip.images) - 1)
    keypoints, vectors, correct, elapsed_ms = ([[] for _ in methods] for _ in range(4))
    for _ in range(repeat):
        previous = [method.describe(clip.images[0]) for method in methods]
        for m, state in enumerate(previous):
            keypoints[m].append(methods[m].keypoints(state))
        for index in range(1, count + 1):
            F = fundamental_from_poses(clip.K, clip.poses[index - 1], clip.poses[index])
            for turn in range(len(methods)):
                m = (index + turn) % len(methods)
                start = time.perf_counter()
                current = methods[m].describe(clip.images[index])
                prev_points, cur_points = methods[m].match(previous[m], current)
                elapsed_ms[m].append(1000.0 * (time.perf_counter() - start))
                error = sampson_distance(F, prev_points, cur_points)
                vectors[m].append(len(error))
                correct[m].append(int(np.count_nonzero(error < EPIPOLAR_TOLERANCE_PX)))
                keypoints[m].append(methods[m].keypoints(current))
                previous[m] = current
    count_all = count * repeat
    rows = []
    for m, method in enumerate(methods):
        total = sum(vectors[m])
        rows.append({'clip': clip.name, 'method': method.name,
                     'family': getattr(method, 'family', method.name),
                     'pairs': count, 'passes': repeat,
                     'keypoints_per_frame': float(np.mean(keypoints[m])),
                     'vectors_per_pair': total / count_all,
                     'correct_per_pair': sum(correct[m]) / count_all,
                     'fraction_correct': sum(correct[m]) / total if total else 0.0,
                     'median_ms': float(np.median(elapsed_ms[m]))})
    return rows


def kitti_table(clip, pairs=None, repeat=1, budgets=SYBA_BUDGETS) -> list:
    """All methods on one clip; the baselines' budgets follow SYBA's keypoint count."""
    clip = clip if isinstance(clip, KittiClip) else load_kitti(clip)
    syba = syba_variants(budgets)
    frames = clip.images if pairs is None else clip.images[:pairs + 1]
    syba_keypoints = int(round(np.mean([syba[0].keypoints(syba[0].describe(image))
                                        for image in frames])))
    rows = evaluate_kitti(clip, syba + baseline_methods(syba_keypoints), pairs, repeat)
    orb_ms = next(r['median_ms'] for r in rows if r['method'] == f'ORB({ORB_DEFAULT_FEATURES})')
    orb_rows = [r for r in rows if r['family'] == 'ORB']
    for row in rows:
        row['ms_vs_orb500'] = row['median_ms'] / orb_ms
        equal = at_correct(orb_rows, 'median_ms', row['correct_per_pair'])
        row['ms_vs_orb_equal'] = None if equal is None else row['median_ms'] / equal
    return rows


def at_correct(rows, key, correct):
    """
    Return ``key`` of one method's rows (its budgets) at ``correct`` correct vectors per pair.

    Read linearly between the two budgets around it; None outside their range. Comparing at equal
    output asks what a correct vector costs: ORB's default 500 features give fewer correct vectors
    than SYBA's default, so their times alone compare unlike fields.
    """
    points = sorted((r['correct_per_pair'], r[key]) for r in rows)
    if not points or not points[0][0] <= correct <= points[-1][0]:
        return None
    return float(np.interp(correct, [p[0] for p in points], [p[1] for p in points]))


def floor_costs(rows, floor=CORRECT_FLOOR) -> dict:
    """
    Return per family (SYBA at its budgets, ORB at its) the cost of ``floor`` correct vectors.

    Keypoints per frame, fraction correct and ms per pair at ``floor`` correct vectors per pair,
    each None outside the budgets.
    """
    costs = {}
    for family in ('SYBA', 'ORB'):
        ladder = [r for r in rows if r['family'] == family]
        costs[family] = {key: at_correct(ladder, key, floor)
                         for key in ('keypoints_per_frame', 'fraction_correct', 'median_ms')}
    return costs


# ---------------------------------------------------------------- Graffiti

def load_graffiti(folder, index):
    folder = Path(folder)
    reference = cv2.imread(str(folder / 'img1.png'), cv2.IMREAD_GRAYSCALE)
    other = cv2.imread(str(folder / f'img{index}.png'), cv2.IMREAD_GRAYSCALE)
    if reference is None or other is None:
        raise InputError(f'{folder}: img1.png or img{index}.png missing')
    return reference, other, np.loadtxt(folder / f'H1to{index}p').reshape(3, 3)


def shared_keypoints(gray, config: FieldConfig, orb):
    """
    SYBA pipeline keypoints that both SYBA and ORB can describe, with both descriptors.

    ORB is given the points upright (angle 0) at its patch size: SYBA has no orientation either,
    so the two descriptors see the same points under the same conditions.
    """
    points, _ = detect_describable(gray, config)
    syba = describe(gray, points)
    keypoints = [cv2.KeyPoint(float(x), float(y), ORB_PATCH, 0.0, 0.0, 0, i)
                 for i, (x, y) in enumerate(syba.points)]
    kept, orb_desc = orb.compute(gray, keypoints)
    orb_kept = np.array([k.class_id for k in kept], np.int64)
    return syba.points[orb_kept], syba.descriptors[orb_kept], orb_desc


def evaluate_graffiti(folder, index, config: FieldConfig = None) -> list:
    """Return img1 -> imgN's mutual-best brute-force matches of SYBA and ORB, same keypoints."""
    config = config or FieldConfig()
    reference, other, H = load_graffiti(folder, index)
    orb = cv2.ORB_create()
    points_a, syba_a, orb_a = shared_keypoints(reference, config, orb)
    points_b, syba_b, orb_b = shared_keypoints(other, config, orb)
    syba = match(syba_a, syba_b, config=MatchConfig(search_radius=0.0))
    orb_matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(orb_a, orb_b)
    orb_pairs = np.array([(m.queryIdx, m.trainIdx) for m in orb_matches], np.int64).reshape(-1, 2)
    rows = []
    for name, idx_a, idx_b in (('SYBA', syba.prev_idx, syba.cur_idx),
                               ('ORB', orb_pairs[:, 0], orb_pairs[:, 1])):
        error = reprojection_error(H, points_a[idx_a], points_b[idx_b])
        correct = int(np.count_nonzero(error < HOMOGRAPHY_TOLERANCE_PX))
        rows.append({'pair': f'img1->img{index}', 'descriptor': name,
                     'keypoints': (len(points_a), len(points_b)), 'matches': len(error),
                     'correct': correct, 'precision': correct / len(error) if len(error) else 0.0})
    return rows


# ---------------------------------------------------------------- output

def kitti_markdown(clip_name, rows) -> str:
    passes = rows[0]['passes']
    lines = [f'### {clip_name} ({rows[0]["pairs"]} pairs; times of {passes} '
             f'pass{"es" if passes != 1 else ""})', '',
             '| method | keypoints/frame | vectors/pair | correct/pair | fraction correct '
             '| median ms/pair | ms / ORB(500) ms | ms / ORB ms at equal correct |',
             '|---|---:|---:|---:|---:|---:|---:|---:|']
    for r in rows:
        equal = r['ms_vs_orb_equal']
        lines.append(f'| {r["method"]} | {r["keypoints_per_frame"]:.0f} | '
                     f'{r["vectors_per_pair"]:.1f} | {r["correct_per_pair"]:.1f} | '
                     f'{r["fraction_correct"]:.3f} | {r["median_ms"]:.1f} | '
                     f'{r["ms_vs_orb500"]:.2f} | {"-" if equal is None else f"{equal:.2f}"} |')
    lines += ['', floor_markdown(floor_costs(rows))]
    return '\n'.join(lines)


def floor_markdown(costs, floor=CORRECT_FLOOR) -> str:
    """Return one line: what SYBA and ORB each need for ``floor`` correct vectors per pair."""
    def cost(family):
        c = costs[family]
        if c['median_ms'] is None:
            return f'{family}: not within its budgets'
        return (f'{family} about {c["keypoints_per_frame"]:.0f} keypoints, '
                f'{c["median_ms"]:.1f} ms, fraction correct {c["fraction_correct"]:.3f}')
    syba_ms, orb_ms = costs['SYBA']['median_ms'], costs['ORB']['median_ms']
    ratio = '' if None in (syba_ms, orb_ms) else f'; SYBA / ORB time {syba_ms / orb_ms:.2f}'
    return (f'{floor} correct vectors per pair (linear between budgets): {cost("SYBA")}; '
            f'{cost("ORB")}{ratio}')


def graffiti_markdown(rows) -> str:
    lines = ['| pair | descriptor | keypoints img1 / imgN | matches | correct | precision |',
             '|---|---|---:|---:|---:|---:|']
    for r in rows:
        lines.append(f'| {r["pair"]} | {r["descriptor"]} | {r["keypoints"][0]} / '
                     f'{r["keypoints"][1]} | {r["matches"]} | {r["correct"]} | '
                     f'{r["precision"]:.3f} |')
    return '\n'.join(lines)


def run(args) -> int:
    """
    Run the motion-field benchmark and print its tables.

    Two questions, each on data with ground truth:

    * KITTI clips (true camera poses): how many motion vectors per frame pair, what fraction of
      them agree with the true relative pose (Sampson epipolar distance < 1 px), and how long
      the whole streaming pipeline takes per pair;
    * Graffiti (true homographies): how well the descriptor alone matches, SYBA against ORB's
      descriptor computed on the very same keypoints, so only the descriptor differs.

    Timing is streaming for every method, as the ROS node runs: each frame is detected and
    described once and matched to the previous frame; a pair's time = detect+describe the
    current frame + match (for SYBA including its sub-pixel polish; for Harris+LK the corner
    detection plus the tracking). Frames are decoded before timing; one thread
    (cv2.setNumThreads(1)); all methods step through a clip together, so they share the
    machine's good and bad moments. ORB runs at several budgets, so that each row's time can
    also be set against ORB's at the same number of correct vectors per pair, and the cost of
    CORRECT_FLOOR correct vectors read off for both (SYBA from its own budget rows).
    """
    cv2.setNumThreads(1)
    data = resolve_data_dir(args.data)
    kitti_root = data / 'kitti_odometry_vo'
    graffiti = data / 'homography_graffiti'
    for path in [kitti_root / c for c in KITTI_CLIPS] + [graffiti]:
        if not path.is_dir():
            raise InputError(f'{path}: benchmark clip not found')
    print(f'# Motion-field benchmark (OpenCV {cv2.__version__}, 1 thread)\n')
    print('Streaming timing for every method: each frame detected+described once and matched to '
          'the previous; ms/pair = detect+describe current frame + match (SYBA: + sub-pixel '
          'polish; Harris+LK: corners + tracking). Correct = Sampson distance to the true '
          f'relative pose < {EPIPOLAR_TOLERANCE_PX:g} px. "At equal correct": ORB\'s time '
          "interpolated between its budgets to the row's correct vectors per pair.\n")
    print('## KITTI\n')
    for clip in KITTI_CLIPS:
        rows = kitti_table(kitti_root / clip, args.pairs, args.repeat, args.budgets)
        print(kitti_markdown(clip, rows) + '\n', flush=True)
    print('## Graffiti: descriptor only (SYBA vs ORB on the same SYBA-pipeline keypoints, '
          f'mutual-best brute force, correct = reprojection error < '
          f'{HOMOGRAPHY_TOLERANCE_PX:g} px)\n')
    rows = [row for index in GRAFFITI_PAIRS for row in evaluate_graffiti(graffiti, index)]
    print(graffiti_markdown(rows))
    return 0


def budget_list(text):
    try:
        budgets = tuple(int(item) for item in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'need comma-separated integers, got {text!r}') from None
    for budget in budgets:
        try:
            FieldConfig(max_keypoints=budget).validate()
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    return budgets


def register(subparsers):
    parser = subparsers.add_parser(
        'field', help='SYBA vs ORB vs Harris+LK motion fields on KITTI (true poses) and '
                      'Graffiti (true homographies)')
    add_data_option(parser)
    parser.add_argument('--pairs', type=positive_count, default=None,
                        help='frame pairs per KITTI clip (default all)')
    parser.add_argument('--repeat', type=positive_count, default=5,
                        help='passes over each KITTI clip; the times of all passes are pooled '
                             '(default 5: a 25-pair median alone moves by 10-20 %% on a '
                             'shared machine)')
    parser.add_argument('--budgets', type=budget_list, default=SYBA_BUDGETS,
                        help='comma-separated max_keypoints for extra SYBA rows (default '
                             f'{",".join(map(str, SYBA_BUDGETS))}, as ORB\'s lowest budgets)')
    parser.set_defaults(func=run)
