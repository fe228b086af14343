"""
Ego-motion class of every frame pair, with abrupt-motion warnings.

The default ``method: model`` reads the pair's camera-motion model; ``method: table1`` is the
paper's histogram rule. See docs/ego_motion.md, "Classes (`method: model`, the default)".
"""
from collections import deque
from dataclasses import dataclass, field as dataclass_field, replace
import math
from typing import Optional

import numpy as np

from .camera_motion import (CameraMotion, CameraMotionConfig, CameraMotionEstimator,
                            expansion_change, Intrinsics, robust_spread)
from .config import check, part_of, setting
from .motion_field import MotionField
from .table1 import (circular_mean_deg, decide, half_histograms, HalfHistograms, pooled,
                     Table1Config, TABLE_1, wrap_deg)
from .timing import FrameClock

MOTIONS = ('pan_left', 'pan_right', 'approaching', 'receding', 'stationary', 'uncertain')
MOVING = ('pan_left', 'pan_right', 'approaching', 'receding')
METHODS = ('model', 'table1')
MIN_CELLS = 4  # fewest grid cells of inliers for a determined model
CONSISTENT_SHARE = 0.75  # share of a window's pairs whose expansion must agree in sign
Z_CAP = 3.0  # a pair's expansion counts up to this many min_z in a window


@dataclass(frozen=True)
class EgoMotionConfig(CameraMotionConfig, Table1Config):
    method: str = setting('model', "classification: the camera-motion model, or the paper's "
                                   "Table 1 on the halves' histograms", choices=METHODS)
    evidence_pairs: int = setting(5, 'model: recent pairs whose evidence a decision pools',
                                  1, 100)
    min_z: float = setting(5.0, 'model: standard errors (pooled) an expansion or a turn needs '
                                'to count as motion', 1.0, 100.0)
    foe_margin: float = setting(0.1, "model: an expansion is the camera's own only while its "
                                     'focus lies within the image grown by this share of its '
                                     "size (else it is an object's)", 0.0, 10.0)
    min_turn_rate_deg_s: float = setting(3.0, 'model: slowest yaw rate called a turn, deg/s '
                                              '(without intrinsics: from the assumed field of '
                                              'view)', 0.0, 360.0)
    turn_dominance: float = setting(1.0, 'model: a turn is the class when its image motion is '
                                         "at least this multiple of the translation's", 0.0,
                                    1000.0)
    max_held_pairs: int = setting(2, 'model: frozen pairs in a row (repeated frames) that hold '
                                     'the previous class; beyond them the camera stopped', 0,
                                  100)
    assumed_frame_rate: float = setting(30.0, 'frames per second assumed for pairs that come '
                                              'without stamps', 0.1, 1000.0)
    history_pairs: int = setting(10, 'recent pairs abrupt motion is judged against', 1, 100)
    min_history: int = setting(3, 'fewest pairs of history before abrupt warnings', 1, 100)
    abrupt_sigmas: float = setting(6.0, 'model: abrupt when the yaw or pitch rate, or the '
                                        'speed, changes from one pair to the next by more than '
                                        'this many robust spreads of the recent changes and '
                                        "the pairs' noise", 1.0, 1000.0)
    min_abrupt_rate_deg_s: float = setting(5.0, 'model: smallest change of the yaw or pitch '
                                                'rate that is abrupt, deg/s', 0.0, 1000.0)
    min_abrupt_expansion: float = setting(0.5, 'model: smallest change of the expansion rate '
                                               'that is abrupt, as a share of its recent '
                                               'median', 0.0, 100.0)
    magnitude_jump_ratio: float = setting(2.5, 'table1: abrupt when the median vector length '
                                               'changes by this factor against history', 1.01,
                                          1000.0)
    orientation_jump_deg: float = setting(60.0, "table1: abrupt when a half's peak turns by "
                                                'more than this against history, deg', 1.0,
                                          180.0)

    def validate(self):
        check(self)
        for part in (CameraMotionConfig, Table1Config):
            part_of(self, part).validate()
        if self.min_history > self.history_pairs:
            raise ValueError(f'min_history ({self.min_history}) must be <= history_pairs '
                             f'({self.history_pairs})')
        return self

    @property
    def bin_edges_deg(self) -> np.ndarray:
        return part_of(self, Table1Config).bin_edges_deg


NAN = math.nan


@dataclass(frozen=True)
class EgoMotionResult:
    motion: str  # one of MOTIONS
    confidence: float  # in [0, 1], see docs/ego_motion.md
    method: str
    n_vectors: int
    # the camera-motion model, per frame of the stream (nan without a model)
    yaw_px: float  # image motion of the principal point by the yaw, px (> 0: turning right)
    pitch_px: float  # by the pitch, px (> 0: nose up)
    yaw_deg_s: float  # the rotation rates, deg/s (nan without intrinsics)
    pitch_deg_s: float
    roll_deg_s: float
    foe: Optional[tuple]  # (x, y) px, None when the translation is not determined
    expansion_rate: float  # the median static point's, 1/frame (> 0: approaching)
    time_to_contact_s: float  # 1 / expansion rate of the median static point (nan unless > 0)
    noise_px: float
    inliers: int
    z_expansion: float  # the expansion's pooled significance, standard errors
    calibrated: bool
    baseline_frames: int  # frames of the scene's motion between the pair's two images
    repeated_frame: bool  # a frozen pair: the previous class held
    # the paper's Table-1 view of the same pair
    left_peak_deg: float  # nan when the half has too few moving vectors
    right_peak_deg: float
    n_left: int  # moving vectors (beyond the Table-1 floor) in the left half
    n_right: int
    n_moving: int
    median_magnitude: float  # median length of all vectors, px (nan for an empty field)
    left_histogram: np.ndarray  # votes per bin: summed lengths (px) or counts, per `weighting`
    right_histogram: np.ndarray
    bin_edges_deg: np.ndarray
    abrupt: bool = False
    abrupt_reason: str = ''
    camera: Optional[CameraMotion] = dataclass_field(default=None, compare=False)


@dataclass(frozen=True)
class _Sample:
    """One pair's model, per frame of the stream and per second."""

    camera: CameraMotion
    yaw_px: float
    pitch_px: float
    yaw_deg_s: float  # yaw_px over the nominal (given or assumed) focal length
    pitch_deg_s: float
    roll_deg_s: float
    expansion_rate: float  # 1/frame
    expansion_per_s: float
    translational_px: float
    rate_noise_deg_s: float  # the pair's own standard error of a rotation rate
    foe_inside: bool
    speed_change: tuple = (0.0, math.inf, 0)  # camera_motion.expansion_change, per frame


def step_px(field: MotionField, camera: CameraMotion) -> float:
    """Return the median length of the static scene's vectors (the model's inliers), px."""
    inliers = camera.inliers
    return float(np.median(field.magnitude[inliers])) if inliers.any() else 0.0


def check_field(field: MotionField) -> MotionField:
    """
    Return the field, or raise ValueError when it cannot be classified.

    Callers check before they change any state for it.
    """
    if len(field) and field.image_size[0] <= 0:
        raise ValueError('motion field has vectors but no image size: the halves need its width')
    return field


def _sample(camera: CameraMotion, baseline: int, period_s: float, config) -> _Sample:
    """
    Return one pair's sample, its rates per frame and per second.

    Without intrinsics the yaw and pitch rates are the image motion at the principal point
    over the assumed focal length, whatever focal length the pair was fitted at (a turn's
    own, ``camera_motion._estimate``), so they compare from pair to pair.
    """
    per_frame = 1.0 / baseline
    to_deg_s = math.degrees(1.0) * per_frame / period_s
    intrinsics = camera.nominal_intrinsics
    focal = min(intrinsics.fx, intrinsics.fy)
    standard_error = camera.noise_px / focal / math.sqrt(max(camera.cells, 1))
    expansion = camera.expansion_rate * per_frame
    return _Sample(camera, camera.yaw_px * per_frame, camera.pitch_px * per_frame,
                   camera.yaw_px / intrinsics.fx * to_deg_s,
                   camera.pitch_px / intrinsics.fy * to_deg_s,
                   float(camera.rotation[2]) * to_deg_s, expansion, expansion / period_s,
                   camera.translational_px * per_frame, standard_error * to_deg_s,
                   camera.foe_inside(config.foe_margin))


def model_abrupt_reasons(current: _Sample, history, config: EgoMotionConfig) -> list:
    """
    Why ``current`` breaks with ``history`` (earlier samples); [] if it doesn't.

    * a yaw or pitch rate that changes from the previous pair's by more than
      ``abrupt_sigmas`` robust spreads (of the history's pair-to-pair changes, with the pairs'
      own noise) and by at least ``min_abrupt_rate_deg_s``: a swerve, a bump;
    * a change of speed: the same static points expand faster or slower than in the previous
      pair (``camera_motion.expansion_change``) by a ratio of at least
      ``min_abrupt_expansion``, departing from the recent ratios by more than
      ``abrupt_sigmas`` robust spreads (of the history, with the pair's standard error): hard
      braking, a crash.
    Nothing fires before ``min_history`` pairs of history.
    """
    if len(history) < config.min_history:
        return []
    reasons = []
    for name, key in (('yaw rate', 'yaw_deg_s'), ('pitch rate', 'pitch_deg_s')):
        earlier = np.array([getattr(s, key) for s in history])
        before, now = float(earlier[-1]), getattr(current, key)
        limit = config.abrupt_sigmas * math.hypot(robust_spread(np.diff(earlier)),
                                                  math.sqrt(2.0) * current.rate_noise_deg_s)
        if abs(now - before) > max(limit, config.min_abrupt_rate_deg_s):
            reasons.append(f'{name} {before:.1f} -> {now:.1f} deg/s')
    change, standard_error, _ = current.speed_change
    earlier = [s.speed_change[0] for s in history if math.isfinite(s.speed_change[1])]
    if math.isfinite(standard_error) and len(earlier) >= config.min_history:
        departure = abs(change - float(np.median(earlier)))
        limit = config.abrupt_sigmas * math.hypot(robust_spread(earlier), standard_error)
        if abs(change) >= math.log1p(config.min_abrupt_expansion) and departure > limit:
            reasons.append(f'speed x{math.exp(change):.2f} in one frame')
    return reasons


def table1_abrupt_reasons(current: EgoMotionResult, history, config: EgoMotionConfig) -> list:
    """
    Why ``current`` (a raw Table-1 pair) breaks with ``history`` (earlier raw pairs).

    * class flip: more than half of the history holds one class (not uncertain) and the
      current pair is another class that is not uncertain;
    * magnitude jump: the median vector length differs from the history's median by
      ``magnitude_jump_ratio`` or more (lengths below the floor count as the floor);
    * orientation jump: the current pair and at least ``min_history`` pairs of the history are
      Table-1 classes, and a half's peak is more than ``orientation_jump_deg`` from the
      circular mean of that half's peaks over those pairs.
    Nothing fires before ``min_history`` pairs of history.
    """
    if len(history) < config.min_history:
        return []
    reasons = []
    classes = [r.motion for r in history if r.motion != 'uncertain']
    if classes and current.motion != 'uncertain':
        usual = max(set(classes), key=classes.count)
        if classes.count(usual) > len(history) / 2 and current.motion != usual:
            reasons.append(f'class {usual} -> {current.motion}')
    medians = [r.median_magnitude for r in history if not math.isnan(r.median_magnitude)]
    if medians and not math.isnan(current.median_magnitude):
        before = float(np.median(medians))
        floor = max(config.min_magnitude_px, 1e-6)
        low, high = sorted((max(before, floor), max(current.median_magnitude, floor)))
        if high / low >= config.magnitude_jump_ratio:
            reasons.append(f'median magnitude {before:.1f} -> {current.median_magnitude:.1f} px')
    if current.motion in TABLE_1:
        decided = [r for r in history if r.motion in TABLE_1]
        for side in ('left', 'right'):
            earlier = [getattr(r, f'{side}_peak_deg') for r in decided]
            if len(earlier) < config.min_history:
                continue
            before, peak = circular_mean_deg(earlier), getattr(current, f'{side}_peak_deg')
            if abs(float(wrap_deg(peak - before))) > config.orientation_jump_deg:
                reasons.append(f'{side} peak {before:.0f} -> {peak:.0f} deg')
    return reasons


def _own(sample: _Sample) -> bool:
    """
    Whether a pair's expansion can be the camera's.

    Its FOE (when known) in view and its rotation not contradicted by cells that keep still.
    """
    camera = sample.camera
    return (camera.foe is None or sample.foe_inside) and not camera.rotation_contradicted


def _model_decision(window, config: EgoMotionConfig, direction: Optional[str]):
    """
    (motion, confidence, pooled z of the expansion) from the recent samples.

    The expansion is the camera's own while the latest known FOE lies in view and the rotation
    is not contradicted. ``direction``: the last translation class decided (approaching or
    receding), which an ambiguous window keeps: the static scene moves significantly in most
    pairs, but the sign of its expansion flips between them (a scene mostly hidden by traffic
    that moves along), and a car does not reverse its direction of travel from one frame to
    the next.
    """
    latest = window[-1]
    if not latest.camera.ok or latest.camera.cells < MIN_CELLS:
        return 'uncertain', 0.0, NAN
    # A pair whose expansion is an object's (its FOE out of view, or its rotation contradicted
    # by a still background) says nothing of the camera's; each pair's say is capped, so one
    # pair cannot carry the window.
    pair_z = np.clip([s.camera.z_expansion if _own(s) else 0.0 for s in window],
                     -Z_CAP * config.min_z, Z_CAP * config.min_z)
    z = float(pair_z.sum()) / math.sqrt(len(window))
    contradicted = latest.camera.rotation_contradicted
    known = [s for s in window if s.camera.foe is not None]
    own = bool(known) and known[-1].foe_inside and not contradicted
    consistent = np.mean(np.sign(pair_z) == np.sign(z)) >= CONSISTENT_SHARE
    translating = own and abs(z) >= config.min_z and consistent
    ambiguous = (own and not translating and direction is not None
                 and float(np.median(np.abs(pair_z))) >= config.min_z)
    yaw_rates = np.array([s.yaw_deg_s for s in window])
    mean_yaw = float(yaw_rates.mean())
    if len(window) >= 3:
        spread = float(yaw_rates.std(ddof=1)) / math.sqrt(len(window))
        yaw_z = abs(mean_yaw) / max(spread, latest.rate_noise_deg_s, 1e-12)
    else:
        yaw_z = abs(latest.camera.z_yaw)
    turning = (abs(mean_yaw) >= config.min_turn_rate_deg_s and yaw_z >= config.min_z
               and not contradicted)
    yaw_px = abs(float(np.mean([s.yaw_px for s in window])))
    translation_px = float(np.median([s.translational_px for s in window]))
    if turning and (not (translating or ambiguous)
                    or yaw_px >= config.turn_dominance * translation_px):
        confidence = min(1.0, abs(mean_yaw) / (2.0 * max(config.min_turn_rate_deg_s, 1e-9)))
        return ('pan_right' if mean_yaw > 0 else 'pan_left'), confidence, z
    if translating:
        return ('approaching' if z > 0 else 'receding'), min(1.0, abs(z) / (2 * config.min_z)), z
    if ambiguous:
        return direction, 0.5 * float(np.mean(np.sign(pair_z) == (
            1.0 if direction == 'approaching' else -1.0))), z
    turn_share = abs(mean_yaw) / max(config.min_turn_rate_deg_s, 1e-9)
    return 'stationary', float(np.clip(1.0 - max(abs(z) / config.min_z, turn_share), 0, 1)), z


def _result(motion, confidence, method, histograms: HalfHistograms, peaks, edges,
            sample: Optional[_Sample], z, baseline, repeated=False) -> EgoMotionResult:
    if sample is None or not sample.camera.ok:
        model = {'yaw_px': NAN, 'pitch_px': NAN, 'yaw_deg_s': NAN, 'pitch_deg_s': NAN,
                 'roll_deg_s': NAN, 'foe': None, 'expansion_rate': NAN,
                 'time_to_contact_s': NAN, 'noise_px': NAN, 'inliers': 0, 'z_expansion': NAN,
                 'calibrated': False, 'camera': None if sample is None else sample.camera}
    else:
        camera = sample.camera
        calibrated = camera.calibrated
        model = {'yaw_px': sample.yaw_px, 'pitch_px': sample.pitch_px,
                 'yaw_deg_s': sample.yaw_deg_s if calibrated else NAN,
                 'pitch_deg_s': sample.pitch_deg_s if calibrated else NAN,
                 'roll_deg_s': sample.roll_deg_s if calibrated else NAN, 'foe': camera.foe,
                 'expansion_rate': sample.expansion_rate,
                 'time_to_contact_s': (1.0 / sample.expansion_per_s
                                       if sample.expansion_per_s > 0 else NAN),
                 'noise_px': camera.noise_px, 'inliers': int(camera.inliers.sum()),
                 'z_expansion': z, 'calibrated': calibrated, 'camera': camera}
    n_moving = histograms.n_left + histograms.n_right
    return EgoMotionResult(motion, float(confidence), method, histograms.n_vectors,
                           baseline_frames=baseline, repeated_frame=repeated,
                           left_peak_deg=peaks[0], right_peak_deg=peaks[1],
                           n_left=histograms.n_left, n_right=histograms.n_right,
                           n_moving=n_moving, median_magnitude=histograms.median_magnitude,
                           left_histogram=histograms.left_histogram,
                           right_histogram=histograms.right_histogram, bin_edges_deg=edges,
                           **model)


class EgoMotionClassifier:
    """
    Per-pair classification over a stream.

    The default ``method: model`` reads the pair's camera-motion model (``camera_motion``),
    pooled over the last ``evidence_pairs`` pairs: a significant expansion whose focus of
    expansion lies in view is ``approaching`` (contraction: ``receding``), a significant turn
    whose image motion outweighs the translation's is ``pan_right``/``pan_left``, neither is
    ``stationary``; ``uncertain`` only when the model is not determined. A frozen pair (a
    repeated frame) holds the previous class. Abrupt motion is a sudden change of the yaw,
    pitch or expansion rate beyond what the recent history and the pair's noise explain.
    ``method: table1`` is the paper's histogram rule (``table1``).

    ``update(field, stamp_ns, previous_stamp_ns)``: the stamps of the pair's two frames give
    its time span and, against the stream's frame period (``FrameClock``), its baseline in
    frames, so rates are per frame and per second whatever frames the producer skipped.
    ``intrinsics`` (``camera_motion.Intrinsics``) make the rates angles; without them the
    rotation stays in px per frame.
    """

    def __init__(self, config: EgoMotionConfig = None, intrinsics: Intrinsics = None):
        self.config = (config or EgoMotionConfig()).validate()
        self.table1 = part_of(self.config, Table1Config)
        self.camera = CameraMotionEstimator(part_of(self.config, CameraMotionConfig),
                                            intrinsics)
        self.reset()

    @property
    def intrinsics(self) -> Optional[Intrinsics]:
        return self.camera.intrinsics

    @intrinsics.setter
    def intrinsics(self, intrinsics: Optional[Intrinsics]):
        """Set new intrinsics: the model's prior and learnt cells start over."""
        if intrinsics != self.camera.intrinsics:
            self.camera.intrinsics = intrinsics
            self.camera.reset()

    def reset(self):
        """Forget the history (after a stamp jump, a loop, a resolution change)."""
        self.camera.reset()
        self._clock = FrameClock()
        self._histograms = deque(maxlen=self.table1.smoothing_pairs)
        self._history = deque(maxlen=self.config.history_pairs)
        self._window = deque(maxlen=self.config.evidence_pairs)
        self._last = None
        self._held = 0
        self._ends = self._ends_expansion = None  # the last pair's vector ends, their expansion
        self._steps = deque(maxlen=self.config.history_pairs)  # moving pairs' step_px per frame
        self._direction = None  # the last translation class decided

    def _timing(self, stamp_ns, previous_stamp_ns):
        """(baseline in frames, seconds per frame) of a pair."""
        if stamp_ns is None:
            return 1, 1.0 / self.config.assumed_frame_rate
        self._clock.tick(stamp_ns)
        span = ((stamp_ns - previous_stamp_ns) * 1e-9
                if previous_stamp_ns is not None and stamp_ns > previous_stamp_ns else NAN)
        period = self._clock.period_s
        if math.isnan(period):
            period = span if not math.isnan(span) else 1.0 / self.config.assumed_frame_rate
        baseline = 1 if math.isnan(span) else max(1, int(round(span / period)))
        return baseline, period

    def _content_frames(self, step: float, noise_px: float, baseline: int) -> int:
        """
        Return the frames of the scene's motion a pair spans: its baseline, or fewer.

        A pair whose stamps span several frames follows frames the producer left out: dropped
        (the scene moved on through them) or repeated (a frame-rate conversion shows a frame
        twice, and the scene moves one step in the two frames). The pair's motion tells them
        apart: the whole field scales with the time it spans, so its median static vector
        (``step``, px) against a moving pair's per frame counts the steps (rounded, 1 to the
        baseline). Fewer than the baseline only when the last moving pair and the recent ones
        (their median) agree: a car braking, or coming out of a turn, moves less than the
        recent pairs did, and one jolt moves more than the last pair's. The stamps' baseline
        holds without recent moving pairs, or while their motion is within ``inlier_sigmas``
        noise levels of none.
        """
        if baseline <= 1 or not self._steps:
            return baseline
        references = (self._steps[-1], float(np.median(self._steps)))
        if not min(references) > self.config.inlier_sigmas * noise_px:
            return baseline
        counts = {int(np.clip(np.rint(step / reference), 1, baseline)) for reference in references}
        return counts.pop() if len(counts) == 1 else baseline

    def update(self, field: MotionField, stamp_ns: int = None,
               previous_stamp_ns: int = None) -> EgoMotionResult:
        check_field(field)
        baseline, period_s = self._timing(stamp_ns, previous_stamp_ns)
        histograms = half_histograms(field, self.table1)
        edges = self.table1.bin_edges_deg
        if self.config.method == 'table1':
            return self._table1(histograms, edges, baseline)
        camera = self.camera.update(field) if field.image_size[0] > 0 else None
        fitted = camera is not None and camera.ok
        step = step_px(field, camera) if fitted else 0.0
        if fitted and not camera.frozen:
            baseline = self._content_frames(step, camera.noise_px, baseline)
        sample = _sample(camera, baseline, period_s, self.config) if fitted else None
        table1 = decide(histograms, self.table1)
        peaks = (table1.left_peak_deg, table1.right_peak_deg)
        frozen_after_motion = (camera is not None and camera.frozen and self._last is not None
                               and self._last.motion in MOVING)
        if (sample is not None and frozen_after_motion
                and self._held < self.config.max_held_pairs):
            self._held += 1  # a repeated frame: the camera did not stop between two frames
            return replace(self.held(), n_vectors=histograms.n_vectors,
                           baseline_frames=baseline, camera=camera)
        self._held = 0
        if frozen_after_motion:
            self._window.clear()  # held no longer: the camera stopped, the pairs before moved
        if sample is None:
            result = replace(_result('uncertain', 0.0, 'model', histograms, peaks, edges, None,
                                     NAN, baseline), camera=camera)
            self._ends = None
        else:
            expansion = camera.point_expansion / baseline
            if self._ends is not None:
                sample = replace(sample, speed_change=expansion_change(
                    self._ends, self._ends_expansion, field, replace(
                        camera, point_expansion=expansion)))
            self._ends, self._ends_expansion = field.cur_points, expansion
            self._window.append(sample)
            motion, confidence, z = _model_decision(list(self._window), self.config,
                                                    self._direction)
            if motion in ('approaching', 'receding'):
                self._direction = motion
            elif motion == 'stationary':
                self._direction = None
            result = _result(motion, confidence, 'model', histograms, peaks, edges, sample, z,
                             baseline)
            if motion in MOVING:  # the camera's own motion: its history and learnt overlay
                reasons = model_abrupt_reasons(sample, self._history, self.config)
                result = replace(result, abrupt=bool(reasons), abrupt_reason='; '.join(reasons))
                self._history.append(sample)
                self._steps.append(step / baseline)
                self.camera.learn_overlay(camera, baseline * period_s)
        if result.motion not in MOVING:
            self._steps.clear()  # after a stop or an undecided pair they tell nothing
        self._last = result
        return result

    def held(self) -> Optional[EgoMotionResult]:
        """
        Return the last result, held for a repeated frame.

        A repeated frame is one the producer skipped, or a frozen pair. Marked
        ``repeated_frame``, never abrupt; None before the first pair.
        """
        if self._last is None:
            return None
        return replace(self._last, repeated_frame=True, abrupt=False, abrupt_reason='')

    def _table1(self, histograms, edges, baseline) -> EgoMotionResult:
        raw = decide(histograms, self.table1)
        raw_result = _result(raw.motion, raw.confidence, 'table1', histograms,
                             (raw.left_peak_deg, raw.right_peak_deg), edges, None, NAN, baseline)
        reasons = table1_abrupt_reasons(raw_result, self._history, self.config)
        self._history.append(raw_result)
        self._histograms.append(histograms)
        if len(self._histograms) > 1:
            smoothed = pooled(self._histograms)
            decision = decide(smoothed, self.table1)
            raw_result = _result(decision.motion, decision.confidence, 'table1', smoothed,
                                 (decision.left_peak_deg, decision.right_peak_deg), edges, None,
                                 NAN, baseline)
        return replace(raw_result, abrupt=bool(reasons), abrupt_reason='; '.join(reasons))


def classify(field: MotionField, config: EgoMotionConfig = None,
             intrinsics: Intrinsics = None) -> EgoMotionResult:
    """Classify one pair's field on its own (no history, never abrupt)."""
    return EgoMotionClassifier(config, intrinsics).update(field)
