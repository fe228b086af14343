"""
The paper's Table 1: ego-motion from the orientation histograms of the field's two halves.

``EgoMotionClassifier`` runs this as ``method: table1``; the camera-motion model is the default.
See docs/ego_motion.md, "Table 1 (`method: table1`)".
"""
from dataclasses import dataclass
import math

import numpy as np

from .config import check, setting
from .motion_field import MotionField

TABLE_1 = {
    'pan_right': (-90.0, -90.0),
    'pan_left': (90.0, 90.0),
    'approaching': (-90.0, 90.0),
    'receding': (90.0, -90.0),
}
WEIGHTINGS = ('magnitude', 'count')


@dataclass(frozen=True)
class Table1Config:
    bin_width_deg: float = setting(10.0, 'table1: orientation histogram bin width, deg (divides '
                                         '360)', 1.0, 90.0)
    min_magnitude_px: float = setting(1.0, 'table1: vectors shorter than this do not vote (the '
                                           'motion floor), px', 0.0, 1000.0)
    split_x: float = setting(0.5, 'table1: left/right split line as a fraction of the image '
                                  'width', 0.1, 0.9)
    weighting: str = setting('magnitude', 'table1: histogram votes: vector length (magnitude) '
                                          'or one per vector (count, as in the paper)',
                             choices=WEIGHTINGS)
    peak_tolerance_deg: float = setting(45.0, 'table1: a histogram peak within this of -90/+90 '
                                              'counts as pointing left/right, deg', 5.0, 85.0)
    peak_window_deg: float = setting(60.0, 'table1: the peak is the vote-weighted mean '
                                           'direction of the densest sector this wide (one bin '
                                           'width = the plain histogram peak), deg',
                                     1.0, 180.0)
    min_support: float = setting(0.5, "table1: weakest share of a half's votes within the "
                                      "tolerance of its row's direction; below it the pair is "
                                      'uncertain', 0.0, 1.0)
    min_vectors: int = setting(10, 'fewest vectors in the field for a decision (table1: also '
                                   'fewest moving vectors per half)', 1, 100000)
    stationary_fraction: float = setting(0.3, 'table1: stationary when fewer than this share '
                                              'of the vectors move beyond the floor', 0.0, 1.0)
    smoothing_pairs: int = setting(1, 'table1: pool the histograms of the last N pairs (1 = per '
                                      'pair)', 1, 100)

    def validate(self):
        check(self)
        bins = 360.0 / self.bin_width_deg
        if abs(bins - round(bins)) > 1e-9:
            raise ValueError(f'bin_width_deg must divide 360, got {self.bin_width_deg}')
        if self.peak_window_deg < self.bin_width_deg:
            raise ValueError(f'peak_window_deg ({self.peak_window_deg}) must be >= bin_width_deg '
                             f'({self.bin_width_deg})')
        return self

    @property
    def bin_edges_deg(self) -> np.ndarray:
        """
        Bin edges, circular and symmetric about 0 (a field and its mirror image vote alike).

        When the width divides 180, -90 and +90 are bin centres, so a pure pan falls in the middle
        of one bin rather than on the edge of two; otherwise 0 is. The first edge lies in [-180,
        -180 + width); the last bin ends 360 after it, wrapping round.
        """
        width = self.bin_width_deg
        offset = 90.0 - 0.5 * width if (180.0 / width).is_integer() else 0.5 * width
        first = -180.0 + (offset + 180.0) % width
        return np.linspace(first, first + 360.0, int(round(360.0 / width)) + 1)


@dataclass(frozen=True)
class HalfHistograms:
    """What a Table-1 decision needs from one or more pairs; sums of them pool pairs."""

    left_histogram: np.ndarray
    right_histogram: np.ndarray
    n_left: int  # moving vectors (beyond the floor) in the left half
    n_right: int
    n_vectors: int
    median_magnitude: float  # median length of all vectors, px (nan for an empty field)


@dataclass(frozen=True)
class Table1Decision:
    motion: str
    confidence: float
    left_peak_deg: float  # nan when the half has too few moving vectors
    right_peak_deg: float


def wrap_deg(angle):
    """Return the angle wrapped into (-180, 180]."""
    wrapped = np.mod(np.asarray(angle, np.float64) + 180.0, 360.0) - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


def half_histograms(field: MotionField, config: Table1Config) -> HalfHistograms:
    """
    Return the two halves' orientation histograms of a field with a known width.

    The field is split into a left and a right half at ``split_x`` of the width (by the midpoint
    of each vector, so a reversed field keeps every vector in its half). Vectors shorter than
    the magnitude floor do not vote. Each half gets a circular histogram of orientation (0 = up,
    clockwise positive), whose peak gives the half's direction in Table 1's row (``decide``).
    """
    field = field.finite()  # a vector that overflowed says nothing about the camera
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
    return HalfHistograms(histograms[0], histograms[1], int(np.sum(moving & left)),
                          int(np.sum(moving & ~left)), len(field), median)


def pooled(histograms) -> HalfHistograms:
    """Several pairs' histograms as one: counts summed, the median of the medians."""
    medians = [h.median_magnitude for h in histograms if not math.isnan(h.median_magnitude)]
    return HalfHistograms(sum(h.left_histogram for h in histograms),
                          sum(h.right_histogram for h in histograms),
                          sum(h.n_left for h in histograms), sum(h.n_right for h in histograms),
                          sum(h.n_vectors for h in histograms),
                          float(np.median(medians)) if medians else math.nan)


def _sector_overlap(edges: np.ndarray, centre_deg, half_width_deg: float) -> np.ndarray:
    """
    Fraction of each bin inside the circular sector centre +- half width.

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
    """
    Where the votes of a circular histogram concentrate, in deg.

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
    return float(wrap_deg(circular_mean_deg(centres, votes)))


def circular_mean_deg(angles, weights=None) -> float:
    radians = np.radians(angles)
    return float(np.degrees(np.arctan2(np.average(np.sin(radians), weights=weights),
                                       np.average(np.cos(radians), weights=weights))))


def _direction(peak_deg: float, tolerance_deg: float):
    """-90 or +90 when the peak is within tolerance of it, else None."""
    for direction in (-90.0, 90.0):
        if abs(float(wrap_deg(peak_deg - direction))) <= tolerance_deg:
            return direction
    return None


def decide(histograms: HalfHistograms, config: Table1Config) -> Table1Decision:
    """
    Apply Table 1 and the rules beyond it (stationary, uncertain, support) to the histograms.

    The halves' peaks give the row: pan_right (-90, -90), pan_left (+90, +90), approaching
    (-90, +90), receding (+90, -90). The rules beyond the paper (stationary, uncertain,
    support, confidence) are in docs/ego_motion.md, "Table 1 (`method: table1`)".
    """
    edges = config.bin_edges_deg
    n_moving = histograms.n_left + histograms.n_right
    halves = ((histograms.left_histogram, histograms.n_left),
              (histograms.right_histogram, histograms.n_right))
    peaks = [histogram_peak_deg(h, edges, config.peak_window_deg)
             if n >= config.min_vectors else math.nan for h, n in halves]
    uncertain = Table1Decision('uncertain', 0.0, peaks[0], peaks[1])
    if histograms.n_vectors < config.min_vectors:
        return uncertain
    moving_share = n_moving / histograms.n_vectors
    if moving_share < config.stationary_fraction:
        return Table1Decision('stationary',
                              float(1.0 - moving_share / config.stationary_fraction), *peaks)
    if any(math.isnan(p) for p in peaks):
        return uncertain
    directions = tuple(_direction(p, config.peak_tolerance_deg) for p in peaks)
    motion = next((name for name, row in TABLE_1.items() if row == directions), None)
    if motion is None:
        return uncertain
    score = min(sector_share(h, edges, d, config.peak_tolerance_deg)
                for h, d in zip((histograms.left_histogram, histograms.right_histogram),
                                directions))
    if score < config.min_support:
        return uncertain
    return Table1Decision(motion, score, *peaks)
