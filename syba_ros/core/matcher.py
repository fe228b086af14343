"""Mutual-best L1 matching of SYBA descriptors, as the paper defines it.

Feature i of the previous frame and j of the current frame match when j is i's nearest
descriptor (L1) and i is j's. Each match carries the gap between i's best and second-best L1
distance in the current frame: a small gap means an ambiguous match, and thresholds on it (or on
the best/second ratio) trade matches for precision. When i has no second candidate, the gap is
measured against the largest possible distance (324 x 13).

Beyond the paper, an optional search radius R keeps only candidate pairs whose image positions
are at most R px apart (a point moves at most R px between consecutive frames). Candidates are
pruned before any distance is computed, through OpenCV's matcher mask; "best" then means best
within the radius, in both directions. With no radius the result is exactly brute force.
Ties go to the lower index, as with numpy's argmin.
"""
from dataclasses import dataclass

import cv2
import numpy as np

from .config import check, setting
from .descriptor import DESCRIPTOR_LENGTH

MAX_DISTANCE = DESCRIPTOR_LENGTH * 13


@dataclass(frozen=True)
class MatchConfig:
    search_radius: float = setting(80.0, 'most px a point moves between frames; 0 = unbounded '
                                         '(brute force)', 0.0, 10000.0)
    min_gap: int = setting(0, 'reject matches whose second-best minus best L1 distance is '
                              'smaller', 0, MAX_DISTANCE)
    max_ratio: float = setting(1.0, 'reject matches with best > max_ratio x second-best L1 '
                                    'distance (1 = off)', 0.01, 1.0)

    def validate(self):
        return check(self)


@dataclass(frozen=True)
class Matches:
    """Index pairs into the previous and current keypoints, with L1 distance and gap."""

    prev_idx: np.ndarray  # (K,) int64
    cur_idx: np.ndarray  # (K,) int64
    distance: np.ndarray  # (K,) int32
    gap: np.ndarray  # (K,) int32

    def __len__(self):
        return len(self.prev_idx)

    def select(self, keep):
        return Matches(self.prev_idx[keep], self.cur_idx[keep], self.distance[keep], self.gap[keep])


def _empty():
    z = np.zeros(0, np.int64)
    return Matches(z, z, z.astype(np.int32), z.astype(np.int32))


def radius_mask(prev_points, cur_points, radius):
    """(P, C) uint8 mask of candidate pairs at most radius px apart, or None when unbounded."""
    if not radius:
        return None
    prev_points = np.asarray(prev_points, np.float32)
    cur_points = np.asarray(cur_points, np.float32)
    dx = np.subtract.outer(prev_points[:, 0], cur_points[:, 0])
    dy = np.subtract.outer(prev_points[:, 1], cur_points[:, 1])
    dx *= dx
    dy *= dy
    dx += dy
    return (dx <= np.float32(radius) ** 2).view(np.uint8)


def _knn_arrays(knn, n_rows, k):
    """Best-k train indices and distances per query row from OpenCV's DMatch lists."""
    idx = np.full((n_rows, k), -1, np.int64)
    dist = np.full((n_rows, k), MAX_DISTANCE, np.int32)
    for row, found in enumerate(knn):
        for rank, m in enumerate(found):
            idx[row, rank] = m.trainIdx
            dist[row, rank] = int(round(m.distance))
    return idx, dist


def match(prev_desc, cur_desc, prev_points=None, cur_points=None,
          config: MatchConfig = MatchConfig()) -> Matches:
    """Mutual-best L1 matches between two descriptor sets (uint8, one row each)."""
    prev_desc = np.ascontiguousarray(prev_desc, np.uint8)
    cur_desc = np.ascontiguousarray(cur_desc, np.uint8)
    n_prev, n_cur = len(prev_desc), len(cur_desc)
    if n_prev == 0 or n_cur == 0:
        return _empty()
    mask = None
    if config.search_radius:
        if prev_points is None or cur_points is None:
            raise ValueError('a search radius needs the keypoint positions')
        mask = radius_mask(np.asarray(prev_points), np.asarray(cur_points), config.search_radius)
    matcher = cv2.BFMatcher(cv2.NORM_L1)
    forward = matcher.knnMatch(prev_desc, cur_desc, k=2, mask=mask)
    best_idx, best_dist = _knn_arrays(forward, n_prev, 2)
    prev_idx = np.flatnonzero(best_idx[:, 0] >= 0)
    cur_idx = best_idx[prev_idx, 0]
    # Only current points that some previous point chose can be mutual: search back from those.
    targets = np.unique(cur_idx)
    back_mask = None if mask is None else np.ascontiguousarray(mask[:, targets].T)
    backward = matcher.knnMatch(np.ascontiguousarray(cur_desc[targets]), prev_desc, k=1,
                                mask=back_mask)
    back_idx = np.full(n_cur, -1, np.int64)
    back_idx[targets] = _knn_arrays(backward, len(targets), 1)[0][:, 0]
    mutual = back_idx[cur_idx] == prev_idx
    prev_idx, cur_idx = prev_idx[mutual], cur_idx[mutual]
    distance = best_dist[prev_idx, 0]
    second = best_dist[prev_idx, 1]
    result = Matches(prev_idx, cur_idx, distance, second - distance)
    keep = result.gap >= config.min_gap
    if config.max_ratio < 1.0:
        keep &= distance <= config.max_ratio * second
    return result.select(keep)
