"""Ego-motion classification by the paper's Table 1, with stationary/uncertain and abrupt warnings.

The field is split into a left and a right half at ``split_x`` of the width (by the midpoint of
each vector, so a reversed field keeps every vector in its half). Vectors shorter than the
magnitude floor do not vote. Each half gets a 1-D histogram of orientation (paper convention:
0 = up, clockwise positive, so pointing left = -90 and right = +90; bins symmetric about 0,
centred on +-90 when the width divides 180, see ``EgoMotionConfig.bin_edges_deg``) and its
peak gives the row:

=========== ============= ==============
motion      left peak     right peak
=========== ============= ==============
pan_right   -90           -90            (right turn: everything moves left)
pan_left    +90           +90
approaching -90           +90            (vectors leave the focus of expansion)
receding    +90           -90
=========== ============= ==============

A peak "is" +-90 when it lies within ``peak_tolerance_deg`` of it. Beyond the paper:

* ``stationary`` when fewer than ``stationary_fraction`` of the vectors move beyond the floor: a
  still camera sees only the moving objects move, a moving camera sees the whole scene move.
* ``uncertain`` when a half has too few moving vectors, a peak matches no row, or the row's
  support is weak: the support of a half is the share of its histogram mass within the
  tolerance of the row's direction, and the row's score is the smaller of the two halves'.
  Below ``min_support`` the row is a guess, so it is not reported.
* ``confidence``: the row's score; for ``stationary`` 1 - moving share / stationary_fraction;
  0 for ``uncertain``.
* By default votes are weighted by vector length (``weighting='magnitude'``): near static
  background moves most and speaks for the camera, while short vectors near the focus of
  expansion, far away or on vehicles keeping pace with the camera, carry little information.
  ``weighting='count'`` is the paper's plain histogram.

``EgoMotionClassifier`` adds history: the decision can pool the histograms of the last
``smoothing_pairs`` pairs, and every raw pair is checked against the previous ``history_pairs``
raw pairs for abrupt motion (see ``abrupt_reasons``).
"""
import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from .config import check, setting
from .motion_field import MotionField

MOTIONS = ('pan_left', 'pan_right', 'approaching', 'receding', 'stationary', 'uncertain')

# Table 1: (left-half peak, right-half peak) directions in degrees for each moving class.
TABLE_1 = {
    'pan_right': (-90.0, -90.0),
    'pan_left': (90.0, 90.0),
    'approaching': (-90.0, 90.0),
    'receding': (90.0, -90.0),
}
WEIGHTINGS = ('magnitude', 'count')


@dataclass(frozen=True)
class EgoMotionConfig:
    bin_width_deg: float = setting(10.0, 'orientation histogram bin width, deg (divides 360)',
                                   1.0, 90.0)
    min_magnitude_px: float = setting(1.0, 'vectors shorter than this do not vote (the motion '
                                           'floor), px', 0.0, 1000.0)
    split_x: float = setting(0.5, 'left/right split line as a fraction of the image width',
                             0.1, 0.9)
    weighting: str = setting('magnitude', 'histogram votes: vector length (magnitude) or one '
                                          'per vector (count, as in the paper)',
                             choices=WEIGHTINGS)
    peak_tolerance_deg: float = setting(45.0, 'a histogram peak within this of -90/+90 counts '
                                              'as pointing left/right, deg', 5.0, 85.0)
    peak_window_deg: float = setting(60.0, 'the peak is the vote-weighted mean direction of the '
                                           'densest sector this wide (one bin width = the plain '
                                           'histogram peak), deg',
                                     1.0, 180.0)
    min_support: float = setting(0.5, 'weakest share of a half\'s votes within the tolerance '
                                      'of its row\'s direction; below it the pair is uncertain',
                                 0.0, 1.0)
    min_vectors: int = setting(10, 'fewest vectors in the field, and fewest moving vectors per '
                                   'half, for a decision', 1, 100000)
    stationary_fraction: float = setting(0.3, 'stationary when fewer than this share of the '
                                              'vectors move beyond the floor', 0.0, 1.0)
    smoothing_pairs: int = setting(1, 'classifier: pool the histograms of the last N pairs '
                                      '(1 = per pair)', 1, 100)
    history_pairs: int = setting(5, 'classifier: recent raw pairs abrupt motion is judged '
                                    'against', 1, 100)
    min_history: int = setting(3, 'classifier: fewest pairs of history before abrupt warnings',
                               1, 100)
    magnitude_jump_ratio: float = setting(2.5, 'abrupt when the median vector length changes by '
                                               'this factor against history', 1.01, 1000.0)
    orientation_jump_deg: float = setting(60.0, 'abrupt when a half\'s peak turns by more than '
                                                'this against history, deg', 1.0, 180.0)

    def validate(self):
        check(self)
        bins = 360.0 / self.bin_width_deg
        if abs(bins - round(bins)) > 1e-9:
            raise ValueError(f'bin_width_deg must divide 360, got {self.bin_width_deg}')
        if self.peak_window_deg < self.bin_width_deg:
            raise ValueError(f'peak_window_deg ({self.peak_window_deg}) must be >= bin_width_deg '
                             f'({self.bin_width_deg})')
        if self.min_history > self.history_pairs:
            raise ValueError(f'min_history ({self.min_history}) must be <= history_pairs '
                             f'({self.history_pairs})')
        return self

    @property
    def bin_edges_deg(self) -> np.ndarray:
        """Bin edges, circular and symmetric about 0 (a field and its mirror image vote alike).
        When the width divides 180, -90 and +90 are bin centres, so a pure pan falls in the
        middle of one bin rather than on the edge of two; otherwise 0 is. The first edge lies
        in [-180, -180 + width); the last bin ends 360 after it, wrapping round."""
        width = self.bin_width_deg
        offset = 90.0 - 0.5 * width if (180.0 / width).is_integer() else 0.5 * width
        first = -180.0 + (offset + 180.0) % width
        return np.linspace(first, first + 360.0, int(round(360.0 / width)) + 1)


@dataclass(frozen=True)
class EgoMotionResult:
    motion: str  # one of MOTIONS
    confidence: float  # in [0, 1], see the module docstring
    left_peak_deg: float  # nan when the half has too few moving vectors
    right_peak_deg: float
    n_left: int  # moving vectors (beyond the floor) in the left half
    n_right: int
    n_moving: int
    n_vectors: int
    median_magnitude: float  # median length of all vectors, px (nan for an empty field)
    left_histogram: np.ndarray  # votes per bin: summed lengths (px) or counts, per `weighting`
    right_histogram: np.ndarray
    bin_edges_deg: np.ndarray
    abrupt: bool = False
    abrupt_reason: str = ''


@dataclass(frozen=True)
class _Evidence:
    """What a decision needs from one or more pairs; sums of evidence pool pairs."""

    left_histogram: np.ndarray
    right_histogram: np.ndarray
    n_left: int
    n_right: int
    n_vectors: int
    median_magnitude: float


def _wrap_deg(angle):
    """Angle in (-180, 180]."""
    wrapped = np.mod(np.asarray(angle, np.float64) + 180.0, 360.0) - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


def check_field(field: MotionField) -> MotionField:
    """The field, or ValueError when it cannot be classified (callers check before they
    change any state for it)."""
    if len(field) and field.image_size[0] <= 0:
        raise ValueError('motion field has vectors but no image size: the halves need its width')
    return field


def _evidence(field: MotionField, config: EgoMotionConfig) -> _Evidence:
    field = check_field(field).finite()  # a vector that overflowed says nothing about the camera
    magnitude = field.magnitude
    orientation = field.orientation_deg
    moving = magnitude >= config.min_magnitude_px if config.min_magnitude_px > 0 else magnitude > 0
    mid_x = 0.5 * (field.prev_points[:, 0] + field.cur_points[:, 0])
    left = mid_x < config.split_x * (field.image_size[0] - 1)
    votes = magnitude if config.weighting == 'magnitude' else np.ones_like(magnitude)
    edges = config.bin_edges_deg
    bins = len(edges) - 1
    # [edge, next edge) per bin, circularly
    index = np.floor((orientation - edges[0]) / config.bin_width_deg).astype(np.int64) % bins
    histograms = [np.bincount(index[moving & side], weights=votes[moving & side], minlength=bins)
                  for side in (left, ~left)]
    median = float(np.median(magnitude)) if len(field) else math.nan
    return _Evidence(histograms[0], histograms[1], int(np.sum(moving & left)),
                     int(np.sum(moving & ~left)), len(field), median)


def _pooled(evidence) -> _Evidence:
    medians = [e.median_magnitude for e in evidence if not math.isnan(e.median_magnitude)]
    return _Evidence(sum(e.left_histogram for e in evidence),
                     sum(e.right_histogram for e in evidence),
                     sum(e.n_left for e in evidence), sum(e.n_right for e in evidence),
                     sum(e.n_vectors for e in evidence),
                     float(np.median(medians)) if medians else math.nan)


def _sector_overlap(edges: np.ndarray, centre_deg, half_width_deg: float) -> np.ndarray:
    """Fraction of each bin inside the circular sector centre +- half width.

    One centre gives (bins,); an array of centres gives (centres, bins).
    """
    low, high = edges[:-1], edges[1:]
    centre = np.asarray(centre_deg, np.float64)[..., None]
    overlap = np.zeros(centre.shape[:-1] + low.shape)
    for shift in (-360.0, 0.0, 360.0):  # the sector may wrap around +-180
        a, b = centre - half_width_deg + shift, centre + half_width_deg + shift
        overlap += np.clip(np.minimum(high, b) - np.maximum(low, a), 0.0, None)
    return overlap / (high - low)


def sector_share(histogram: np.ndarray, edges: np.ndarray, centre_deg: float,
                 tolerance_deg: float) -> float:
    """Share of the histogram's mass within tolerance of centre (bins split by overlap)."""
    total = histogram.sum()
    if total <= 0:
        return 0.0
    return float(np.sum(histogram * _sector_overlap(edges, centre_deg, tolerance_deg)) / total)


def histogram_peak_deg(histogram: np.ndarray, edges: np.ndarray, window_deg: float) -> float:
    """Where the votes of a circular histogram concentrate, in deg.

    The densest window_deg-wide sector is found by sliding it over the bin centres, and the
    peak is the circular mean of the bin centres inside it, weighted by their votes: a narrow
    cluster (one passing car) cannot outvote a broad background, and a spread of votes gives a
    peak between the centres. Votes that all fall in one bin give that bin's centre (up to half
    a bin from their direction). A window of one bin width gives the plain histogram's fullest
    bin.
    """
    if histogram.sum() <= 0:
        return math.nan
    centres = 0.5 * (edges[:-1] + edges[1:])
    windows = histogram * _sector_overlap(edges, centres, 0.5 * window_deg)
    votes = windows[int(np.argmax(windows.sum(axis=1)))]
    return float(_wrap_deg(_circular_mean_deg(centres, votes)))


def _circular_mean_deg(angles, weights=None) -> float:
    radians = np.radians(angles)
    return float(np.degrees(np.arctan2(np.average(np.sin(radians), weights=weights),
                                       np.average(np.cos(radians), weights=weights))))


def _direction(peak_deg: float, tolerance_deg: float):
    """-90 or +90 when the peak is within tolerance of it, else None."""
    for direction in (-90.0, 90.0):
        if abs(float(_wrap_deg(peak_deg - direction))) <= tolerance_deg:
            return direction
    return None


def _decide(evidence: _Evidence, config: EgoMotionConfig) -> EgoMotionResult:
    edges = config.bin_edges_deg
    n_moving = evidence.n_left + evidence.n_right
    halves = ((evidence.left_histogram, evidence.n_left),
              (evidence.right_histogram, evidence.n_right))
    peaks = [histogram_peak_deg(h, edges, config.peak_window_deg)
             if n >= config.min_vectors else math.nan for h, n in halves]
    result = EgoMotionResult('uncertain', 0.0, peaks[0], peaks[1], evidence.n_left,
                             evidence.n_right, n_moving, evidence.n_vectors,
                             evidence.median_magnitude, evidence.left_histogram,
                             evidence.right_histogram, edges)
    if evidence.n_vectors < config.min_vectors:
        return result
    moving_share = n_moving / evidence.n_vectors
    if moving_share < config.stationary_fraction:
        return replace(result, motion='stationary',
                       confidence=float(1.0 - moving_share / config.stationary_fraction))
    if any(math.isnan(p) for p in peaks):
        return result
    directions = tuple(_direction(p, config.peak_tolerance_deg) for p in peaks)
    motion = next((name for name, row in TABLE_1.items() if row == directions), None)
    if motion is None:
        return result
    score = min(sector_share(h, edges, d, config.peak_tolerance_deg)
                for h, d in zip((evidence.left_histogram, evidence.right_histogram), directions))
    if score < config.min_support:
        return result
    return replace(result, motion=motion, confidence=score)


def classify(field: MotionField, config: EgoMotionConfig = None) -> EgoMotionResult:
    """Classify one pair's field on its own (no smoothing, never abrupt)."""
    config = (config or EgoMotionConfig()).validate()
    return _decide(_evidence(field, config), config)


def abrupt_reasons(current: EgoMotionResult, history, config: EgoMotionConfig) -> list:
    """Why ``current`` (a raw pair) breaks with ``history`` (earlier raw pairs); [] if it doesn't.

    * class flip: more than half of the history holds one class (not uncertain) and the
      current pair is another class that is not uncertain;
    * magnitude jump: the median vector length differs from the history's median by
      ``magnitude_jump_ratio`` or more (lengths below the floor count as the floor);
    * orientation jump: the current pair and at least ``min_history`` pairs of the history are
      Table-1 classes, and a half's peak is more than ``orientation_jump_deg`` from the
      circular mean of that half's peaks over those pairs (peaks of stationary or uncertain
      pairs describe other vehicles or noise, not the camera).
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
            before, peak = _circular_mean_deg(earlier), getattr(current, f'{side}_peak_deg')
            if abs(float(_wrap_deg(peak - before))) > config.orientation_jump_deg:
                reasons.append(f'{side} peak {before:.0f} -> {peak:.0f} deg')
    return reasons


class EgoMotionClassifier:
    """Per-pair classification over a stream: optional smoothing and abrupt-motion warnings.

    The reported class comes from the histograms pooled over the last ``smoothing_pairs``
    pairs (counts are then sums over the window, the median magnitude the median of the
    pairs' medians). Abrupt motion is always judged on the raw current pair against the
    raw previous ``history_pairs`` pairs, so smoothing never hides or delays a warning.
    """

    def __init__(self, config: EgoMotionConfig = None):
        self.config = (config or EgoMotionConfig()).validate()
        self.reset()

    def reset(self):
        """Forget the history (after a stamp jump, a loop, a resolution change)."""
        self._evidence = deque(maxlen=self.config.smoothing_pairs)
        self._history = deque(maxlen=self.config.history_pairs)

    def update(self, field: MotionField) -> EgoMotionResult:
        evidence = _evidence(field, self.config)
        raw = _decide(evidence, self.config)
        reasons = abrupt_reasons(raw, self._history, self.config)
        self._history.append(raw)
        self._evidence.append(evidence)
        result = raw if len(self._evidence) == 1 else _decide(_pooled(self._evidence), self.config)
        return replace(result, abrupt=bool(reasons), abrupt_reason='; '.join(reasons))
