"""
Mutual-best L1 matching of SYBA descriptors, as the paper defines it.

Beyond the paper, an optional search radius prunes candidates, and the L1 distance is computed
exactly as a Hamming distance of thermometer codes. See docs/benchmark.md, "What is measured".
"""
from dataclasses import dataclass

import cv2
import numpy as np

from .config import check, setting
from .descriptor import DESCRIPTOR_LENGTH

MAX_DISTANCE = DESCRIPTOR_LENGTH * 13
MAX_COORDINATE = 2.0 ** 31  # px; a search radius needs positions within it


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
    """
    Index pairs into the previous and current keypoints, with L1 distance and gap.

    ``runner_up``: the current keypoint the gap is measured to (-1 where there is none).
    """

    prev_idx: np.ndarray  # (K,) int64
    cur_idx: np.ndarray  # (K,) int64
    distance: np.ndarray  # (K,) int32
    gap: np.ndarray  # (K,) int32
    runner_up: np.ndarray  # (K,) int64

    def __len__(self):
        return len(self.prev_idx)

    def select(self, keep):
        return Matches(self.prev_idx[keep], self.cur_idx[keep], self.distance[keep],
                       self.gap[keep], self.runner_up[keep])


def _empty():
    z = np.zeros(0, np.int64)
    return Matches(z, z, z.astype(np.int32), z.astype(np.int32), z)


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


def _code_bytes(ssm_count):
    """
    Bytes of one descriptor's codes.

    8 + 4 + 1 bits per SSM, byte-aligned per part, then zero-padded to a multiple of 16 bytes
    (OpenCV's Hamming kernel counts a ragged tail byte by byte: 528 bytes measure faster than 527).
    """
    return -(-(ssm_count + ssm_count // 2 + -(-ssm_count // 8)) // 16) * 16


def _checked_ssms(descriptors) -> np.ndarray:
    """
    Return (K, even count <= 324) uint8 SSMs of 0..13, or raise ValueError before a cast wraps.

    At most 324 (36 cells x 9 SBIs): a gap without a second candidate is measured against
    MAX_DISTANCE = 324 x 13, which a longer descriptor could exceed.
    """
    descriptors = np.asarray(descriptors)
    if (descriptors.ndim != 2 or descriptors.shape[1] % 2
            or descriptors.shape[1] > DESCRIPTOR_LENGTH):
        raise ValueError(f'descriptors must be (K, even count up to {DESCRIPTOR_LENGTH}) SSMs, '
                         f'got shape {descriptors.shape}')
    if descriptors.size and (descriptors.dtype.kind not in 'iub' or descriptors.min() < 0
                             or descriptors.max() > 13):
        raise ValueError(f'SSMs are integers 0..13, got {descriptors.dtype} '
                         f'{descriptors.min()}..{descriptors.max()}')
    return np.ascontiguousarray(descriptors, np.uint8)


_LEVELS = np.arange(256)
_LOW = ((1 << np.minimum(_LEVELS, 8)) - 1).astype(np.uint8)  # thermometer of min(v, 8)
_MID = ((1 << np.clip(_LEVELS - 8, 0, 4)) - 1).astype(np.uint8)  # of min(max(v - 8, 0), 4)


def thermometer_codes(descriptors: np.ndarray) -> np.ndarray:
    """
    (K, 324) SSMs -> (K, 528) bytes whose Hamming distances are the SSMs' L1 distances.

    The L1 distance is computed exactly, as a Hamming distance: OpenCV's Hamming kernel is
    vectorised (XOR + popcount, as hardware would do it) while its uint8 L1 kernel is not; on
    1000 x 1000 descriptors this is about 3x faster, with identical results.

    SSM v (0..13) is cut at 8 and 12 into three thermometer codes of 8, 4 and 1 bits, each with
    its low bits set up to the part of v it covers; |a - b| is the sum of the parts'
    differences, so L1 = popcount(code(a) xor code(b)). Stored as one byte per SSM, two 4-bit
    codes per byte and eight 1-bit codes per byte: 13 bits per SSM, the fewest an exact L1
    embedding of 0..13 needs (brute force reads every byte), then zero bytes up to a multiple
    of 16 (for 324 SSMs: 527 bytes and one of padding).
    """
    descriptors = _checked_ssms(descriptors)
    if descriptors.size == 0:
        return np.zeros((len(descriptors), _code_bytes(descriptors.shape[1])), np.uint8)
    low = cv2.LUT(descriptors, _LOW)
    mid = cv2.LUT(descriptors, _MID)
    mid_pairs = (mid[:, 0::2] << 4) | mid[:, 1::2]
    top = np.packbits(descriptors == 13, axis=1)
    padding = np.zeros((len(descriptors), _code_bytes(descriptors.shape[1]) - low.shape[1]
                        - mid_pairs.shape[1] - top.shape[1]), np.uint8)
    return np.concatenate([low, mid_pairs, top, padding], axis=1)


def _knn(query, train, k, mask=None):
    """Best-k train indices (-1: none) and Hamming distances per query row, as arrays."""
    masked = {} if mask is None else {'mask': mask}  # an empty array is not "no mask" here
    distance, found = cv2.batchDistance(query, train, cv2.CV_32S, normType=cv2.NORM_HAMMING,
                                        K=k, **masked)
    index = np.full((len(query), k), -1, np.int64)
    index[:, :found.shape[1]] = found  # OpenCV gives min(k, len(train)) columns
    padded = np.full((len(query), k), MAX_DISTANCE, np.int32)
    padded[:, :found.shape[1]] = distance
    return index, np.where(index >= 0, padded, MAX_DISTANCE).astype(np.int32)


_MIN_STRIP = 64.0
_NO_CANDIDATE = np.iinfo(np.int32).max  # batchDistance's distance where a row has no candidate


def _ascending(order):
    """Whether a stable argsort left every index in place."""
    return bool(np.array_equal(order, np.arange(len(order))))


def _bound_mask(query_bound, train_bound):
    """Pairs whose train point's bound does not exceed the query's (uint8)."""
    return (train_bound[None, :] <= query_bound[:, None]).view(np.uint8)


def _nearest(query_desc, train_desc, k, query_points=None, train_points=None, radius=0.0,
             query_bound=None, train_bound=None):
    """
    Best-k train indices and distances per query row of codes, optionally within radius px.

    With a radius, queries are cut into vertical strips (one radius wide, at least
    ``_MIN_STRIP`` px so a small radius does not cost a Python loop of many strips); a strip
    only meets the train points whose x lies within a radius of it, so neither the distances
    nor the mask cover the whole image. Train subsets keep their original order: ties still go
    to the lower index, exactly as without strips. With bounds, a pair is only measured when
    train_bound[col] <= query_bound[row] (see ``_mutual``).
    """
    if not radius:
        return _knn(query_desc, train_desc, k, None if query_bound is None
                    else _bound_mask(query_bound, train_bound))
    idx = np.full((len(query_desc), k), -1, np.int64)
    dist = np.full((len(query_desc), k), _NO_CANDIDATE, np.int32)
    width = max(radius, _MIN_STRIP)
    strip = np.floor(query_points[:, 0].astype(np.float64) / width).astype(np.int64)
    query_order = np.argsort(strip, kind='stable')
    strips, starts = np.unique(strip[query_order], return_index=True)
    ends = np.append(starts[1:], len(query_order))
    train_order = np.argsort(train_points[:, 0], kind='stable')
    train_x = train_points[train_order, 0]
    # the limits are widened by a hair: the float32 mask, not float64 rounding, decides
    slack = radius * 1e-5 + 1e-3
    los = np.searchsorted(train_x, strips * width - radius - slack)
    his = np.searchsorted(train_x, (strips + 1) * width + radius + slack)
    # Points sorted by x (as MotionFieldEstimator keeps them) make every block a pair of slices.
    query_sorted, train_sorted = _ascending(query_order), _ascending(train_order)
    for start, end, lo, hi in zip(starts.tolist(), ends.tolist(), los.tolist(), his.tolist()):
        if lo == hi:
            continue
        rows = slice(start, end) if query_sorted else query_order[start:end]
        cols = slice(lo, hi) if train_sorted else np.sort(train_order[lo:hi])
        mask = radius_mask(query_points[rows], train_points[cols], radius)
        if query_bound is not None:
            mask &= _bound_mask(query_bound[rows], train_bound[cols])
        block_dist, block_idx = cv2.batchDistance(query_desc[rows], train_desc[cols], cv2.CV_32S,
                                                  normType=cv2.NORM_HAMMING, K=k, mask=mask)
        found = block_idx.shape[1]  # min(k, hi - lo); -1 and _NO_CANDIDATE where none
        idx[rows, :found] = block_idx + lo if train_sorted else cols[block_idx]
        dist[rows, :found] = block_dist
    none = dist == _NO_CANDIDATE  # the block's -1 became lo - 1 or cols[-1]: reset once here
    idx[none] = -1
    dist[none] = MAX_DISTANCE
    return idx, dist


def _mutual(prev_codes, cur_codes, prev_points, cur_points, radius, best_idx, best_dist):
    """
    (previous, current) index pairs that are each other's best, previous index ascending.

    Only current points that some previous point chose can be mutual, each with its closest
    chooser i (lowest index among equals) at distance t. A previous point i' that did not
    choose j is at least its own second-best distance from j, so only those whose second-best
    is <= t can beat or tie i: the search back measures just those pairs, exactly, and j is
    mutual with i when none of them comes first in (distance, index) order.
    """
    chooser = np.flatnonzero(best_idx >= 0)
    order = np.lexsort((chooser, best_dist[chooser, 0], best_idx[chooser]))
    chosen = best_idx[chooser[order]]
    first = np.ones(len(order), bool)
    first[1:] = chosen[1:] != chosen[:-1]
    chooser, target = chooser[order[first]], chosen[first]
    closest = best_dist[chooser, 0]
    back_idx, back_dist = _nearest(np.ascontiguousarray(cur_codes[target]), prev_codes, 1,
                                   None if not radius else cur_points[target], prev_points,
                                   radius, closest, best_dist[:, 1])
    back_idx, back_dist = back_idx[:, 0], back_dist[:, 0]
    wins = ((back_idx < 0) | (closest < back_dist)
            | ((closest == back_dist) & (chooser <= back_idx)))
    ascending = np.argsort(chooser[wins])
    return chooser[wins][ascending], target[wins][ascending]


def match(prev_desc, cur_desc, prev_points=None, cur_points=None,
          config: MatchConfig = MatchConfig()) -> Matches:
    """
    Return the mutual-best L1 matches between two descriptor sets (uint8 SSMs, one row each).

    Feature i of the previous frame and j of the current frame match when j is i's nearest
    descriptor (L1) and i is j's. Each match carries the gap between i's best and second-best L1
    distance in the current frame: a small gap means an ambiguous match, and thresholds on it
    (or on the best/second ratio) trade matches for precision. When i has no second candidate,
    the gap is measured against the largest possible distance (324 x 13).

    Beyond the paper, an optional search radius R keeps only candidate pairs whose image
    positions are at most R px apart (a point moves at most R px between consecutive frames).
    Candidates are pruned before any distance is computed (vertical strips, then OpenCV's
    matcher mask); "best" then means best within the radius, in both directions, and so does
    the second best the gap is measured to (the paper's is over the whole frame: for a match it
    would make too, the gap can only grow). With no radius the result is exactly brute force.
    Ties go to the lower index, as with numpy's argmin. The ratio test (``max_ratio``) is also
    beyond the paper, off by default.
    """
    return match_codes(thermometer_codes(prev_desc), thermometer_codes(cur_desc),
                       prev_points, cur_points, config)


def match_codes(prev_codes, cur_codes, prev_points=None, cur_points=None,
                config: MatchConfig = MatchConfig()) -> Matches:
    """``match`` on thermometer codes, for callers that keep each frame's codes."""
    n_prev, n_cur = len(prev_codes), len(cur_codes)
    if n_prev == 0 or n_cur == 0:
        return _empty()
    radius = float(config.search_radius)
    if radius:
        if prev_points is None or cur_points is None:
            raise ValueError('a search radius needs the keypoint positions')
        prev_points = np.asarray(prev_points, np.float64).reshape(-1, 2)
        cur_points = np.asarray(cur_points, np.float64).reshape(-1, 2)
        if len(prev_points) != n_prev or len(cur_points) != n_cur:
            raise ValueError(f'{len(prev_points)} and {len(cur_points)} points for {n_prev} '
                             f'and {n_cur} descriptors')
        for points in (prev_points, cur_points):  # the strips' float64 limits hold there
            if not (np.abs(points) < MAX_COORDINATE).all():  # False for NaN too
                raise ValueError(f'keypoint positions must be finite and within '
                                 f'+-{MAX_COORDINATE:g} px for a search radius')
        # checked before the cast: float32 rounds 2147483600 up to 2**31, and 1e39 overflows
        prev_points, cur_points = prev_points.astype(np.float32), cur_points.astype(np.float32)
    best_idx, best_dist = _nearest(prev_codes, cur_codes, 2, prev_points, cur_points, radius)
    prev_idx, cur_idx = _mutual(prev_codes, cur_codes, prev_points, cur_points, radius,
                                best_idx[:, 0], best_dist)
    distance = best_dist[prev_idx, 0]
    second = best_dist[prev_idx, 1]
    result = Matches(prev_idx, cur_idx, distance, second - distance, best_idx[prev_idx, 1])
    keep = result.gap >= config.min_gap
    if config.max_ratio < 1.0:
        keep &= distance <= config.max_ratio * second
    return result.select(keep)
