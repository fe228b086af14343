"""
`syba_ros bench monitor`: the surrounding monitor against ground truth and references.

What each section measures is said in ``run``.
See docs/monitoring.md, "Evaluation (`syba_ros bench monitor`)".
"""
from collections import Counter, defaultdict
import csv
from dataclasses import replace
from pathlib import Path
import time

import cv2
import numpy as np

from ._data import add_data_option, resolve_data_dir
from ..core.field_estimator import FieldConfig, MotionFieldEstimator
from ..core.monitor import MonitorConfig, SurroundMonitor
from ..core.tracking import greedy_pairs, iou_matrix
from ..io.frames import open_frames
from ..sim.rear_end import CASES, rear_end
from ..sim.scene import PROPS, scenario_trajectory, SCENARIOS, Scene, SIZE, Trajectory

IOU = 0.5


def run_pairs(frames, monitor_config=None, field_config=None):
    """
    Yield (frame, MonitorResult, (field s, monitor s)) for every frame that ends a field.

    Each field is paired with the frame it starts on, and that frame's stamp (the estimator's
    kept frame: the one before, or an earlier one where a repeated frame was skipped), as
    `syba_ros monitor` and the surround_monitor node pair them.
    """
    estimator = MotionFieldEstimator(field_config or FieldConfig())
    monitor = SurroundMonitor(monitor_config)
    first = None  # the frame the next field starts on
    for frame in frames:
        start = time.perf_counter()
        field = estimator.push(frame.image)
        middle = time.perf_counter()
        if field is not None:
            result = monitor.update(first.image, frame.image, field, frame.stamp_ns,
                                    first.stamp_ns)
            yield frame, result, (middle - start, time.perf_counter() - middle)
        if estimator.kept:
            first = frame


def _xywh(items):
    return np.array([(b.x, b.y, b.width, b.height) for b in items], float).reshape(-1, 4)


def matched_pairs(truth: np.ndarray, found: np.ndarray):
    """Return one-to-one (truth, found) index pairs with IoU >= 0.5, best first."""
    iou = iou_matrix(truth, found)
    return greedy_pairs(iou, iou >= IOU)


class Score:
    """Counts for recall (relevant truth found), precision (found matching any truth)."""

    def __init__(self):
        self.relevant = self.hit = self.found = self.true = 0

    def add(self, truth, relevant_mask, found):
        pairs = matched_pairs(truth, found)
        self.relevant += int(relevant_mask.sum())
        self.hit += sum(1 for t, _ in pairs if relevant_mask[t])
        self.found += len(found)
        self.true += len(pairs)

    @property
    def recall(self):
        return self.hit / self.relevant if self.relevant else float('nan')

    @property
    def precision(self):
        return self.true / self.found if self.found else float('nan')

    @property
    def false(self):
        return self.found - self.true


def synthetic(event, moving_camera, config=None, seed=0):
    """Return the scores of one scenario: candidates, tracked boxes, frames, event votes."""
    candidates, tracked, frames = Score(), Score(), 0
    votes = defaultdict(Counter)  # track id -> events
    owner = defaultdict(Counter)  # track id -> truth event it overlapped
    scene = Scene(event, moving_camera=moving_camera, seed=seed)
    for frame, result, _ in run_pairs(scene, config):
        truth = _xywh(frame.truth)
        relevant = np.array([t.moving for t in frame.truth], bool)
        candidates.add(truth, relevant, _xywh(result.detections))
        reported = _xywh(result.warnings)
        tracked.add(truth, relevant, reported)
        frames += 1
        for t, f in matched_pairs(truth, reported):
            owner[result.warnings[f].track_id][frame.truth[t].event] += 1
        for warning in result.warnings:
            votes[warning.track_id][warning.event] += 1
    right = sum(1 for track_id, events in owner.items()
                if votes[track_id].most_common(1)[0][0] == events.most_common(1)[0][0])
    events_seen = Counter(v.most_common(1)[0][0] for v in votes.values())
    return candidates, tracked, frames, right, len(owner), events_seen


# (what, m per frame, deg per frame) of the turning drives, at 25 fps
TURNS = (('town turn left, 36 km/h, 20 deg/s', 0.4, -0.8),
         ('town turn right, 36 km/h, 20 deg/s', 0.4, 0.8),
         ('highway bend, 90 km/h, 3.75 deg/s', 1.0, 0.15),
         ('junction, 18 km/h, 30 deg/s', 0.2, 1.2),
         ('turning on the spot, 20 deg/s', 0.0, 0.8))


# (what, at m, rise per m) of the empty road's grade changes ahead, at 25 fps and 90 km/h: a
# highway's design grades stay within about 6 %; the scene changes the grade at once, where a
# vertical curve takes a hundred metres or more
GRADES = (('sag +3 % at 45 m', 45.0, 0.03), ('sag +6 % at 45 m', 45.0, 0.06),
          ('sag +6 % at 80 m', 80.0, 0.06), ('sag +10 % at 45 m', 45.0, 0.10),
          ('sag +15 % at 45 m', 45.0, 0.15), ('crest -3 % at 45 m', 45.0, -0.03),
          ('crest -6 % at 45 m', 45.0, -0.06))


def _false_rates(scenes, config):
    """Return (frames, candidates per frame, warnings per frame) over empty-road scenes."""
    frames = candidates = warnings = 0
    for scene in scenes:
        for _, result, _ in run_pairs(scene, config):
            frames += 1
            candidates += len(result.detections)
            warnings += len(result.warnings)
    return frames, candidates / max(frames, 1), warnings / max(frames, 1)


def props_table(config=None, seeds=3):
    """Return the false boxes per frame on an empty road beside static structures (sim.scene)."""
    lines = ['| roadside structure | frames | candidates/frame | warnings/frame |',
             '|---|---|---|---|']
    for props in ((), ('poles',), ('rail',), PROPS):
        frames, candidates, warnings = _false_rates(
            (Scene('empty', props=props, seed=seed) for seed in range(seeds)), config)
        lines.append(f'| {" + ".join(props) or "none (lane dashes only)"} | {frames} | '
                     f'{candidates:.3f} | {warnings:.3f} |')
    return '\n'.join(lines)


def turns_table(config=None, seeds=3):
    """Return the false boxes per frame of a turning car beside poles and a guard rail."""
    lines = ['| drive | frames | candidates/frame | warnings/frame |', '|---|---|---|---|']
    for what, speed, yaw_deg in TURNS:
        frames, candidates, warnings = _false_rates(
            (Scene('empty', props=PROPS, seed=seed, ego_speed=speed,
                   yaw_rate=np.radians(yaw_deg)) for seed in range(seeds)), config)
        lines.append(f'| {what} | {frames} | {candidates:.3f} | {warnings:.3f} |')
    return '\n'.join(lines)


def grades_table(config=None, seeds=2):
    """Return the false boxes per frame of an empty road that rises or falls ahead (sim.scene)."""
    lines = ['| road ahead | frames | candidates/frame | warnings/frame |', '|---|---|---|---|']
    for what, at, rise in GRADES:
        frames, candidates, warnings = _false_rates(
            (Scene('empty', seed=seed, grade=(at, rise)) for seed in range(seeds)), config)
        lines.append(f'| {what} | {frames} | {candidates:.3f} | {warnings:.3f} |')
    return '\n'.join(lines)


def _pct(value):
    return '-' if value != value else f'{100 * value:.1f}%'


WILSON_Z = 1.96  # standard errors of the 95 % interval


def wilson_interval(hits: int, total: int) -> tuple:
    """
    Return the 95 % Wilson score interval (low, high) of a share of ``hits`` in ``total``.

    For the labelled tables' shares of a few dozen boxes, where the normal approximation's
    interval leaves [0, 1] (7 of 8 true boxes: 65-110 %; this one 53-98 %). Its trials are
    taken as independent; a vehicle's boxes on consecutive labelled frames are not quite, so
    it is a lower bound on the uncertainty. (nan, nan) of none.
    """
    if total <= 0:
        return float('nan'), float('nan')
    share, z2 = hits / total, WILSON_Z ** 2
    centre = (share + z2 / (2 * total)) / (1 + z2 / total)
    half = (WILSON_Z * np.sqrt(share * (1 - share) / total + z2 / (4 * total ** 2))
            / (1 + z2 / total))
    return max(centre - half, 0.0), min(centre + half, 1.0)


def _share(hits: int, total: int) -> str:
    """Return a share as the labelled tables print it: percent (hits/total, 95 % interval)."""
    if total <= 0:
        return '-'
    low, high = wilson_interval(hits, total)
    return f'{100 * hits / total:.1f}% ({hits}/{total}, {100 * low:.0f}-{100 * high:.0f})'


def synthetic_table(config=None):
    lines = ['| camera | scenario | frames | recall (cand.) | precision (cand.) | false/frame '
             '(cand.) | recall (tracked) | precision (tracked) | events right | track events |',
             '|---|---|---|---|---|---|---|---|---|---|']
    totals = defaultdict(float)
    for moving in (True, False):
        for event in SCENARIOS:
            cand, tracked, frames, right, owned, seen = synthetic(event, moving, config)
            lines.append(
                f'| {"moving" if moving else "still"} | {event} | {frames} | {_pct(cand.recall)} '
                f'| {_pct(cand.precision)} | {cand.false / frames:.3f} | {_pct(tracked.recall)} '
                f'| {_pct(tracked.precision)} | {right}/{owned} | '
                f'{", ".join(f"{e}:{n}" for e, n in sorted(seen.items())) or "-"} |')
            for key, value in (('relevant', cand.relevant), ('hit', cand.hit),
                               ('found', cand.found), ('true', cand.true), ('frames', frames),
                               ('t_relevant', tracked.relevant), ('t_hit', tracked.hit),
                               ('t_found', tracked.found), ('t_true', tracked.true),
                               ('right', right), ('owned', owned)):
                totals[key] += value
    t = totals
    lines.append(f'| all | all | {int(t["frames"])} | {_pct(t["hit"] / t["relevant"])} | '
                 f'{_pct(t["true"] / max(t["found"], 1))} | '
                 f'{(t["found"] - t["true"]) / t["frames"]:.3f} | '
                 f'{_pct(t["t_hit"] / t["t_relevant"])} | '
                 f'{_pct(t["t_true"] / max(t["t_found"], 1))} | '
                 f'{int(t["right"])}/{int(t["owned"])} | |')
    return '\n'.join(lines)


FRAME_RATES = (12.5, 25.0, 50.0)  # fps the synthetic drives are filmed at (25: as they are)


def filmed_at(event: str, fps: float, seconds: float = 1.6) -> Scene:
    """
    Return a moving camera's synthetic scenario filmed at ``fps``: the same drive, in time.

    The scenario's 25 fps trajectory and the ego car's 1 m a frame (90 km/h), resampled:
    at 50 fps half the motion a pair, at 12.5 fps twice.
    """
    base_frames = int(round(seconds * 25.0))
    frames = int(round(seconds * fps))
    base = scenario_trajectory(event, base_frames)
    t = np.arange(frames) * 25.0 / fps
    steps = np.arange(base_frames)
    trajectory = Trajectory(event, np.interp(t, steps, base.x), np.interp(t, steps, base.z_rear))
    return Scene(event, frames=frames, fps=fps, ego_speed=25.0 / fps, trajectory=trajectory)


def frame_rate_table(config=None):
    """Return, per scenario and frame rate, the frames tracked with the right event and false."""
    lines = ['| scenario | fps | frames shown | tracked with its event | '
             'reported boxes / frame off the vehicle |', '|---|---|---|---|---|']
    for event in [e for e in SCENARIOS if e != 'empty']:
        for fps in FRAME_RATES:
            shown = right = false = pairs = 0
            for frame, result, _ in run_pairs(filmed_at(event, fps), config):
                truth, reported = _xywh(frame.truth), _xywh(result.warnings)
                pairs += 1
                shown += len(truth) > 0
                matched = matched_pairs(truth, reported)
                right += any(result.warnings[f].event == event for _, f in matched)
                false += len(reported) - len(matched)
            lines.append(f'| {event} | {fps:g} | {shown} | {right} | '
                         f'{false / max(pairs, 1):.2f} |')
    return '\n'.join(lines)


def mog2_blobs(mog2, image, min_area):
    """Return the reference boxes: MOG2 mask without shadows, opened, components >= min_area."""
    mask = mog2.apply(image)
    mask = np.where(mask == 255, 255, 0).astype(np.uint8)  # 127 = shadow
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((9, 9), np.uint8))
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    stats = stats[1:]
    return stats[stats[:, 4] >= min_area][:, :4].astype(float)


# (name, path under the data folder, every how many frames its hand labels cover (labels/
# <stem>.csv and .md), or None)
STATIONARY_CLIPS = (('oblique (bgslibrary video03)', 'traffic_stationary/bgslibrary_video03.avi',
                     None),
                    ('top-down (Intel)', 'traffic_stationary_extra/intel_car_detection.mp4', 5))


class LabelScore(Score):
    """
    ``Score`` against a still clip's hand labels, one-to-one at IoU >= 0.5.

    Recall counts the ``near`` labels (a vehicle in view); a box matched to none of them that
    holds the centre of a partial one (a car at the frame's edge, ``near`` 0) is not counted
    among the boxes found.
    """

    def add(self, labels: list, found: np.ndarray):
        whole = np.array([t[:4] for t in labels if t[4]], float).reshape(-1, 4)
        partial = [t for t in labels if not t[4]]
        matched = {f for _, f in matched_pairs(whole, found)}
        ignored = {f for f in range(len(found)) if f not in matched
                   and any(_inside(_centre(p), found[f]) for p in partial)}
        self.relevant += len(whole)
        self.hit += len(matched)
        self.true += len(matched)
        self.found += len(found) - len(ignored)


def stationary_clip(path: Path, frames=400, warmup=100, config=None, label_step: int = None):
    """
    Return (pairs, camera-still pairs, Score against MOG2, labels) of a still camera's clip.

    On frames warmup..frames (MOG2 learns first). ``labels``: None, or, with the ``label_step``
    of the clip's hand labels (``labels/<stem>.csv``, every that many frames), the (monitor,
    MOG2) ``LabelScore`` on its labelled frames.
    """
    config = config or MonitorConfig()
    mog2 = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=True)
    score, still, pairs = Score(), 0, 0
    truth = read_labels(path.stem)[0] if label_step else None
    by_labels = (LabelScore(), LabelScore()) if label_step else None
    source = (f for f in open_frames(path) if f.index < frames)
    cache = {}

    def teed():
        for frame in source:
            cache[frame.index] = mog2_blobs(mog2, frame.image, config.min_area)
            yield frame

    for frame, result, _ in run_pairs(teed(), config):
        reference = cache.pop(frame.index)
        if frame.index < warmup:
            continue
        pairs += 1
        still += result.camera_still
        found = _xywh(result.detections)
        score.add(reference, np.ones(len(reference), bool), found)
        if by_labels is not None and frame.index % label_step == 0:
            by_labels[0].add(truth.get(frame.index, []), found)
            by_labels[1].add(truth.get(frame.index, []), reference)
    return pairs, still, score, by_labels


def stationary_table(root: Path, frames=400, warmup=100, config=None):
    lines = ['| clip | frames | pairs | camera still | MOG2 blobs | recall | precision | '
             'hand labels: vehicles | recall | precision | MOG2 against them: recall | '
             'precision |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for name, relative, label_step in STATIONARY_CLIPS:
        pairs, still, score, by_labels = stationary_clip(root / relative, frames, warmup,
                                                         config, label_step)
        if by_labels is None:
            labelled = '- | - | - | - | -'
        else:
            ours, reference = by_labels
            labelled = (f'{ours.relevant} | {_share(ours.hit, ours.relevant)} | '
                        f'{_share(ours.true, ours.found)} | '
                        f'{_share(reference.hit, reference.relevant)} | '
                        f'{_share(reference.true, reference.found)}')
        lines.append(f'| {name} | {warmup}-{frames - 1} | {pairs} | {still}/{pairs} | '
                     f'{score.relevant} | {_pct(score.recall)} | {_pct(score.precision)} | '
                     f'{labelled} |')
    return '\n'.join(lines)


def highway_table(root: Path, config=None):
    """
    Return the highway dashcam's table: tracks on the left third, and the boxes elsewhere.

    Tracks whose box centre is in the left third (where the overtaking cars are), with their
    frames and events; and the reported boxes elsewhere (road, roadside, distant traffic), with
    how many of those are labelled passing (the roadside's false flags).
    """
    path = root / 'highway_moving_camera' / 'solidWhiteRight.mp4'
    left = defaultdict(list)  # track id -> [(frame, event)]
    other_boxes, other_passing, boxes, frames = 0, 0, 0, 0
    for frame, result, _ in run_pairs(open_frames(path), config):
        frames += 1
        width = frame.image.shape[1]
        for warning in result.warnings:
            boxes += 1
            if warning.x + warning.width / 2 < width / 3:
                left[warning.track_id].append((frame.index, warning.event))
            else:
                other_boxes += 1
                other_passing += warning.event == 'passing'
    passing = [t for t, seen in left.items() if any(e == 'passing' for _, e in seen)]
    described = '; '.join(
        f'#{t} frames {seen[0][0]}-{seen[-1][0]} '
        f'({", ".join(f"{e}:{n}" for e, n in Counter(e for _, e in seen).most_common())})'
        for t, seen in sorted(left.items()))
    return ('| clip | pairs | reported boxes | tracks on the left | of them labelled passing | '
            'boxes elsewhere / pair | of them labelled passing | left tracks |\n'
            '|---|---|---|---|---|---|---|---|\n'
            f'| solidWhiteRight | {frames} | {boxes} | {len(left)} | {len(passing)} | '
            f'{other_boxes / max(frames, 1):.2f} | {other_passing} | {described or "-"} |')


LABELLED_CLIPS = (('solidWhiteRight', 'highway_moving_camera/solidWhiteRight.mp4'),
                  ('la_freeway_passing_cars', 'dashcam_moving_camera/la_freeway_passing_cars.mp4'),
                  ('india_city_traffic', 'dashcam_moving_camera/india_city_traffic.mp4'))
# the vehicles that overtake or keep pace beside the ego car, and the labelled frames they do it in
ALONGSIDE = {'solidWhiteRight': (('red_suv', 0, 180), ('grey_sedan', 80, 220)),
             'la_freeway_passing_cars': (('silver_suv_left', 150, 240),)}
LABELS = Path(__file__).resolve().parent / 'labels'


def read_labels(name: str):
    """
    Return ({frame: [(x, y, w, h, near, vehicle)]}, [(x0, y0, x1, y1, what)]) of a clip.

    From labels/NAME.csv and the never-a-vehicle rectangles of labels/NAME.md (the fenced block
    whose header is x0,y0,x1,y1,what).
    """
    boxes = defaultdict(list)
    with open(LABELS / f'{name}.csv', newline='') as handle:
        for row in csv.DictReader(handle):
            boxes[int(row['frame'])].append((float(row['x']), float(row['y']),
                                             float(row['width']), float(row['height']),
                                             row['near'] == '1', row['vehicle']))
    text = (LABELS / f'{name}.md').read_text()
    block = text[text.index('x0,y0,x1,y1,what'):].split('```')[0].splitlines()[1:]
    never = [tuple(float(v) for v in line.split(',')[:4]) + (line.split(',', 4)[4],)
             for line in block if line.strip()]
    return dict(boxes), never


def _centre(box):
    x, y, w, h = box[:4]
    return x + w / 2, y + h / 2


def _inside(point, box):
    x, y, w, h = box[:4]
    return x <= point[0] <= x + w and y <= point[1] <= y + h


def same_vehicle(reported, label) -> bool:
    """
    Return whether each box holds the other's centre.

    Tolerant of a rough size (up to about 2x), not of one box spanning several vehicles.
    """
    return _inside(_centre(reported), label) and _inside(_centre(label), reported)


def labelled_clip(name: str, path: Path, config=None, frame_step: int = 1) -> dict:
    """
    Monitor a labelled clip: against its labels (every 10th frame) and never regions.

    ``frame_step`` 2 keeps every 2nd frame (the labelled ones among them): the same drive
    seen by a camera at half the frame rate, twice the motion per pair.
    """
    labels, never = read_labels(name)
    alongside = ALONGSIDE.get(name, ())
    counts = Counter()
    onsets = Counter()  # event -> tracks that warned with it first
    warned = set()
    pairs, stamps = 0, []
    frames = (frame for frame in open_frames(path) if frame.index % frame_step == 0)
    for frame, result, _ in run_pairs(frames, config):
        pairs += 1
        stamps.append(frame.stamp_ns)
        boxes = [(w.x, w.y, w.width, w.height) for w in result.warnings]
        for warning in result.warnings:
            if warning.track_id not in warned:
                warned.add(warning.track_id)
                onsets[warning.event] += 1
        counts['error_frames'] += any(w.level == 'ERROR' for w in result.warnings)
        counts['never'] += sum(any(x0 <= c[0] <= x1 and y0 <= c[1] <= y1
                                   for x0, y0, x1, y1, _ in never)
                               for c in map(_centre, boxes))
        truth = labels.get(frame.index)
        if truth is None:
            continue
        counts['frames'] += 1
        matched = [any(same_vehicle(b, t) for t in truth) for b in boxes]
        counts['reported'] += len(boxes)
        counts['true'] += sum(matched)
        counts['false_frames'] += not all(matched)
        # a false box whose centre is on no labelled vehicle (not a part of one, too small)
        counts['nowhere_frames'] += any(not any(_inside(_centre(b), t) for t in truth)
                                        for b in boxes)
        for t in truth:
            hit = any(same_vehicle(b, t) for b in boxes)
            if t[4]:
                counts['near'] += 1
                counts['near_hit'] += hit
            if any(t[5] == car and first <= frame.index <= last
                   for car, first, last in alongside):
                counts['alongside'] += 1
                events = [w.event for w, b in zip(result.warnings, boxes) if same_vehicle(b, t)]
                counts['alongside_hit'] += bool(events)
                counts['alongside_labelled'] += any(e != 'moving_vehicle' for e in events)
    seconds = (stamps[-1] - stamps[0]) * 1e-9 * pairs / max(pairs - 1, 1) if stamps else 0.0
    return {'counts': counts, 'onsets': onsets, 'pairs': pairs, 'seconds': seconds}


def labelled_table(root: Path, config=None, frame_step: int = 1):
    lines = ['| clip | pairs | labelled frames | precision (true boxes/boxes, 95 % interval) | '
             'recall, near (~20 m) (found/labelled, 95 %) | '
             'overtaking / alongside cars: tracked (frames, 95 %) / with an event | '
             'never-region boxes / frame | labelled frames with a false box (frames, 95 %); '
             'with one centred on no vehicle | '
             'warnings / min (new tracks, by first event) | pairs with an ERROR |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for name, relative in LABELLED_CLIPS:
        run = labelled_clip(name, root / relative, config, frame_step)
        c = run['counts']
        minutes = run['seconds'] / 60.0
        per_minute = sum(run['onsets'].values()) / minutes if minutes > 0 else float('nan')
        events = ', '.join(f'{e} {n}' for e, n in run['onsets'].most_common())
        alongside = (f"{_share(c['alongside_hit'], c['alongside'])} / "
                     f"{_pct(c['alongside_labelled'] / c['alongside'])}"
                     if c['alongside'] else '-')
        lines.append(
            f'| {name} | {run["pairs"]} | {c["frames"]} | '
            f'{_share(c["true"], c["reported"])} | {_share(c["near_hit"], c["near"])} | '
            f'{alongside} | '
            f'{c["never"] / max(run["pairs"], 1):.3f} | '
            f'{_share(c["false_frames"], c["frames"])}; '
            f'{_pct(c["nowhere_frames"] / max(c["frames"], 1))} | '
            f'{per_minute:.1f} ({events or "none"}) | {c["error_frames"]} |')
    return '\n'.join(lines)


FCW_SPEEDS_KMH = (50.0, 75.0, 100.0)
HD_SIZE = (1280, 720)  # px: the replays again, as a 720p dashcam films them


def rear_end_replay(case: str, ego_kmh: float, config=None, size=SIZE, field_config=None,
                    fps: float = 25.0):
    """
    Return (TTC at the first slowing_ahead, TTC at the first warning, warnings, frames).

    Of one replay filmed at ``size`` and ``fps``: the true time to contact when slowing_ahead
    first warns on the lead car, and when any warning first does (nan: never), the
    slowing_ahead warnings on it, the frames.
    """
    replay = rear_end(case, ego_kmh, fps=fps)
    scene = replay.scene(size)
    first_slowing = first_any = float('nan')
    flagged = 0
    for frame, result, _ in run_pairs(scene, config, field_config):
        truth = _xywh(frame.truth)
        for warning in result.warnings:
            box = np.array([[warning.x, warning.y, warning.width, warning.height]])
            if not (len(truth) and len(matched_pairs(truth, box))):
                continue
            ttc = float(replay.ttc_s[frame.index])
            if first_any != first_any:
                first_any = ttc
            if warning.event == 'slowing_ahead':
                flagged += 1
                if first_slowing != first_slowing:
                    first_slowing = ttc
    return first_slowing, first_any, flagged, replay.frames


def _seconds(value: float) -> str:
    return '-' if value != value else ('inf' if np.isinf(value) else f'{value:.2f}')


def fcw_table(config=None, size=SIZE, field_config=None, fps: float = 25.0):
    lines = ['| case | ego km/h | frames | true TTC at the first slowing_ahead, s | '
             'at the first warning of any event, s | slowing_ahead warnings on the lead |',
             '|---|---|---|---|---|---|']
    for case in CASES:
        for speed in FCW_SPEEDS_KMH:
            slowing, first, flagged, frames = rear_end_replay(case, speed, config, size,
                                                              field_config, fps)
            lines.append(f'| {case} | {speed:.0f} | {frames} | {_seconds(slowing)} | '
                         f'{_seconds(first)} | {flagged} |')
    return '\n'.join(lines)


def timing_table(root: Path, pairs=20, config=None):
    rows = ['| input | size | pairs | field + monitor ms/frame (median) | monitor only ms |',
            '|---|---|---|---|---|']
    dashcam = root / 'highway_moving_camera' / 'solidWhiteRight.mp4'
    clips = (('kitti seqB_right_turn', root / 'kitti_odometry_vo' / 'seqB_right_turn' / 'image_l',
              1.0),
             ('highway dashcam', dashcam, 1.0),
             ('highway dashcam, resized (cubic) as a 1080p camera', dashcam, 2.0))
    for name, path, scale in clips:
        frames = [f if scale == 1.0 else replace(f, image=cv2.resize(
                      f.image, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC))
                  for f in open_frames(path) if f.index <= pairs]
        times = np.array([spent for _, _, spent in run_pairs(frames, config)])
        totals, monitor_times = times.sum(axis=1), times[:, 1]
        height, width = frames[0].image.shape[:2]
        rows.append(f'| {name} | {width}x{height} | {len(totals)} | '
                    f'{1000 * np.median(totals):.1f} | {1000 * np.median(monitor_times):.1f} |')
    return '\n'.join(rows)


def run(args) -> int:
    """
    Run the monitor benchmark (or its ``--only`` section) and print a table per section.

    * synthetic scenarios (moving and still camera, exact truth): recall and precision of the
      candidate boxes and of the tracked (reported) boxes at IoU >= 0.5, false boxes per frame,
      and the share of tracks whose (majority) event is the scenario's;
    * an empty road beside lamp poles and a guard rail (forward motion): false boxes per frame;
    * the same road seen from a turning car (``TURNS``): false boxes per frame;
    * the empty road rising or falling ahead (``GRADES``): false boxes per frame;
    * the stationary traffic clips (oblique and top-down) against OpenCV MOG2 foreground blobs
      above the minimum area;
    * the highway dashcam: tracks on the left labelled ``passing``, and boxes elsewhere;
    * three real dashcams against hand labels (``labels/``: vehicle boxes every 10th frame, and
      regions where no vehicle ever is): precision, recall of the vehicles within about 20 m,
      false boxes in the never-a-vehicle regions, the overtaking / alongside car, warnings per
      minute; and the same at half the frame rate (every 2nd frame);
    * the moving camera's synthetic scenarios filmed at 12.5, 25 and 50 fps: frames tracked
      with the scenario's event, and reported boxes off the vehicle;
    * forward-collision-warning rear-end replays (``sim.rear_end``): the true time to contact
      when ``slowing_ahead`` first fires on the lead car, at 640x360 and again at 1280x720,
      worked on shrunk (the default) and at that size, and filmed at 30 and 50 fps at either
      size;
    * time per frame (field + monitor) at the KITTI and dashcam sizes.
    """
    cv2.setNumThreads(1)
    root = resolve_data_dir(args.data)
    sections = (('Synthetic scenarios', lambda: synthetic_table()),
                ('Synthetic roadside structure', lambda: props_table()),
                ('Synthetic turns', lambda: turns_table()),
                ('Synthetic grade changes', lambda: grades_table()),
                ('Stationary traffic camera vs MOG2', lambda: stationary_table(
                    root, args.stationary_frames)),
                ('Highway dashcam', lambda: highway_table(root)),
                ('Labelled dashcams', lambda: labelled_table(root)),
                ('Labelled dashcams at half the frame rate (every 2nd frame)',
                 lambda: labelled_table(root, frame_step=2)),
                ('Synthetic scenarios filmed at other frame rates', lambda: frame_rate_table()),
                ('Forward-collision rear-end replays', lambda: fcw_table()),
                ('Forward-collision rear-end replays filmed at 1280x720 (a 720p dashcam), '
                 'worked on shrunk to 960x540 (the default max_pixels)',
                 lambda: fcw_table(size=HD_SIZE)),
                ('Forward-collision rear-end replays filmed at 1280x720, worked on at that '
                 'size (max_pixels 0)',
                 lambda: fcw_table(size=HD_SIZE, field_config=FieldConfig(max_pixels=0))),
                ('Forward-collision rear-end replays filmed at 30 fps',
                 lambda: fcw_table(fps=30.0)),
                ('Forward-collision rear-end replays filmed at 50 fps',
                 lambda: fcw_table(fps=50.0)),
                ('Forward-collision rear-end replays filmed at 1280x720 and 30 fps, worked on '
                 'at 960x540', lambda: fcw_table(size=HD_SIZE, fps=30.0)),
                ('Forward-collision rear-end replays filmed at 1280x720 and 50 fps, worked on '
                 'at 960x540', lambda: fcw_table(size=HD_SIZE, fps=50.0)),
                ('Forward-collision rear-end replays, lane pooling off (lane_ttc_s 0)',
                 lambda: fcw_table(MonitorConfig(lane_ttc_s=0.0))),
                ('Timing', lambda: timing_table(root)))
    for title, table in sections:
        if args.only and args.only not in title.lower():
            continue
        print(f'### {title}\n\n{table()}\n', flush=True)
    return 0


def register(subparsers):
    parser = subparsers.add_parser('monitor', help='surrounding monitor: synthetic truth, MOG2 '
                                                   'agreement, dashcam, timing')
    add_data_option(parser)
    parser.add_argument('--stationary-frames', type=int, default=400,
                        help='frames of the traffic clip to use (default 400)')
    parser.add_argument('--only', choices=('synthetic', 'stationary', 'highway', 'labelled',
                                           'forward-collision', 'timing'),
                        help='run one section')
    parser.set_defaults(func=run)
