"""
Frame-to-frame alignment: the background's homography from the motion field, and the warp.

A fit the field does not support is reported as a status instead of a matrix.
See docs/monitoring.md, "Vehicle surrounding monitoring", item 1 (Alignment).
"""
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from .config import check, setting
from .motion_field import MotionField

OK, TOO_FEW_VECTORS, DEGENERATE = 'ok', 'too_few_vectors', 'degenerate'


SUBPIXEL_BITS = 4  # fixed-point fraction of the polygon a source mask is filled from
RANSAC_CONFIDENCE = 0.995  # findHomography's own default, fixed: ransac_iterations caps the work


@dataclass(frozen=True)
class AlignmentConfig:
    ransac_threshold: float = setting(1.0, 'RANSAC reprojection error for a background inlier, '
                                           'px', 0.1, 50.0)
    ransac_iterations: int = setting(2000, 'most RANSAC iterations', 10, 100000)
    balance_rows: int = setting(6, 'rows of the grid that balances the RANSAC sample', 1, 64)
    balance_cols: int = setting(8, 'columns of the grid that balances the RANSAC sample', 1,
                                64)
    balance_per_cell: int = setting(4, 'most vectors per grid cell in the RANSAC sample', 1,
                                    10000)
    homography_min_vectors: int = setting(12, 'fewest field vectors to fit a homography', 4,
                                          10000)
    homography_min_inliers: int = setting(12, 'fewest inliers a homography needs (any 4 vectors '
                                              'fit exactly)', 4, 10000)
    min_inlier_ratio: float = setting(0.3, 'below this inlier fraction the fit is degenerate',
                                      0.0, 1.0)
    max_scale_change: float = setting(2.0, 'largest area change per frame a plausible background '
                                           "warp makes at the inliers' centre (ratio, either "
                                           'way)', 1.01, 10.0)
    valid_margin: int = setting(2, "px shaved off the warped frame's border (interpolation "
                                   'reads outside there)', 0, 50)

    def validate(self):
        check(self)
        return self


@dataclass(frozen=True)
class Alignment:
    """The background model between two frames, or a status saying why there is none."""

    status: str  # OK, TOO_FEW_VECTORS or DEGENERATE
    homography: Optional[np.ndarray]  # 3x3 float64 previous -> current, None unless OK
    inlier_mask: np.ndarray  # (N,) bool over the field's vectors (all False unless fitted)
    inliers: int
    inlier_ratio: float

    @property
    def ok(self) -> bool:
        return self.status == OK


def _plausible(homography: np.ndarray, points: np.ndarray, config: AlignmentConfig) -> bool:
    """
    Return whether the homography is a plausible background warp.

    A camera that moved between two frames cannot fold, mirror or collapse the background: the
    warp keeps every inlier in front (same sign of w) and changes area moderately there.
    """
    if not np.all(np.isfinite(homography)):
        return False
    w = points @ homography[2, :2] + homography[2, 2]
    if not (np.all(w > 0) or np.all(w < 0)):
        return False
    centre_w = np.append(points.mean(axis=0), 1.0) @ homography[2]
    area_change = np.linalg.det(homography) / centre_w ** 3
    return 1.0 / config.max_scale_change <= area_change <= config.max_scale_change


def balanced_sample(field: MotionField, rows: int, cols: int, per_cell: int) -> np.ndarray:
    """
    Return the indices of at most per_cell best-matched (lowest distance) vectors per grid cell.

    The grid spans the image, or the points' extent when the field does not know its size.
    """
    points = field.prev_points
    width, height = field.image_size
    if not (width and height) and len(points):
        width, height = points.max(axis=0) + 1
    col = np.clip((points[:, 0] * cols / max(width, 1)).astype(np.int64), 0, cols - 1)
    row = np.clip((points[:, 1] * rows / max(height, 1)).astype(np.int64), 0, rows - 1)
    cell = row * cols + col
    order = np.lexsort((field.distance, cell))
    sorted_cells = cell[order]
    rank = np.arange(len(order)) - np.searchsorted(sorted_cells, sorted_cells, side='left')
    return np.sort(order[rank < per_cell])


def estimate_alignment(field: MotionField, config: AlignmentConfig = None,
                       subset: np.ndarray = None) -> Alignment:
    """
    Fit the RANSAC homography of the field's dominant (background) motion.

    The paper's first two assumptions: most vectors belong to the background, so RANSAC's
    consensus is the background's motion and the vectors it rejects are candidates for moving
    things. "Most" is counted over the image, not over vectors: a near, textured vehicle can
    carry more vectors than the road, so RANSAC runs on a spatially balanced sample
    (``balanced_sample``: at most ``balance_per_cell`` of the best-matched vectors per cell of a
    ``balance_rows`` x ``balance_cols`` grid), then the model is refitted by least squares on
    all the vectors it explains. A fit is trusted only when its inliers number at least
    ``homography_min_inliers`` and ``min_inlier_ratio`` of the vectors: any 4 vectors fit a
    homography exactly, and RANSAC finds a consensus of 4 to 7 in a field of pure noise
    (measured at 12 to 200 vectors), which passes a ratio alone on a small one (4 of 13 is
    0.3). A fit that cannot be trusted is reported as a status ('too_few_vectors',
    'degenerate') instead of a matrix, so a caller does not difference two frames through a
    warp the field does not support.

    ``subset``: (N,) bool, the vectors the plane is fitted on (the static scene's below the
    horizon: the road), when not all; inliers are counted among them, the inlier mask spans
    the field.
    """
    config = (config or AlignmentConfig()).validate()
    n = len(field)
    if subset is not None:
        chosen = np.flatnonzero(subset)
        fitted = estimate_alignment(field.select(chosen), config)
        mask = np.zeros(n, bool)
        mask[chosen[fitted.inlier_mask]] = True
        return Alignment(fitted.status, fitted.homography, mask, fitted.inliers,
                         fitted.inlier_ratio)
    none = np.zeros(n, bool)
    if n < config.homography_min_vectors:
        return Alignment(TOO_FEW_VECTORS, None, none, 0, 0.0)
    sample = balanced_sample(field, config.balance_rows, config.balance_cols,
                             config.balance_per_cell)
    if len(sample) < 4:
        return Alignment(TOO_FEW_VECTORS, None, none, 0, 0.0)
    prev, cur = field.prev_points.astype(np.float64), field.cur_points.astype(np.float64)
    homography, _ = cv2.findHomography(prev[sample], cur[sample], cv2.RANSAC,
                                       config.ransac_threshold,
                                       maxIters=config.ransac_iterations,
                                       confidence=RANSAC_CONFIDENCE)
    if homography is None:
        return Alignment(DEGENERATE, None, none, 0, 0.0)
    inlier_mask = residuals(field, homography) <= config.ransac_threshold
    if inlier_mask.sum() >= 4:
        refit, _ = cv2.findHomography(prev[inlier_mask], cur[inlier_mask], 0)
        if refit is not None:
            homography = refit
            inlier_mask = residuals(field, homography) <= config.ransac_threshold
    inliers = int(inlier_mask.sum())
    ratio = inliers / n
    if (inliers < max(config.homography_min_inliers, config.min_inlier_ratio * n)
            or not _plausible(homography, prev[inlier_mask], config)):
        return Alignment(DEGENERATE, None, none, inliers, ratio)
    return Alignment(OK, homography / homography[2, 2], inlier_mask, inliers, ratio)


def transform_points(points: np.ndarray, homography: np.ndarray) -> np.ndarray:
    """(N, 2) float64 images of (N, 2) points under the homography."""
    if not len(points):
        return np.zeros((0, 2))
    return cv2.perspectiveTransform(np.asarray(points, np.float64).reshape(-1, 1, 2),
                                    homography).reshape(-1, 2)


def residual_vectors(field: MotionField, homography: np.ndarray) -> np.ndarray:
    """(N, 2) each vector's end minus where the homography sends its start, px."""
    return field.cur_points - transform_points(field.prev_points, homography)


def residuals(field: MotionField, homography: np.ndarray) -> np.ndarray:
    """(N,) px distance between each vector's end and where the homography sends its start."""
    return np.hypot(*residual_vectors(field, homography).T).astype(np.float32)


def background_motion(homography: np.ndarray, shape) -> np.ndarray:
    """
    Return how far each current pixel moved since the frame the warp comes from.

    (H, W) float32 px; inf where that pixel's source is at infinity.
    """
    height, width = shape
    inverse = np.linalg.inv(homography).astype(np.float32)
    xs = np.arange(width, dtype=np.float32)[None, :]
    ys = np.arange(height, dtype=np.float32)[:, None]
    w = inverse[2, 0] * xs + inverse[2, 1] * ys + inverse[2, 2]
    w = np.where(np.abs(w) > 1e-9, w, np.float32(np.nan))
    source_x = (inverse[0, 0] * xs + inverse[0, 1] * ys + inverse[0, 2]) / w
    source_y = (inverse[1, 0] * xs + inverse[1, 1] * ys + inverse[1, 2]) / w
    motion = np.hypot(source_x - xs, source_y - ys)
    return np.where(np.isfinite(motion), motion, np.float32(np.inf))


def source_mask(shape, homography: np.ndarray) -> np.ndarray:
    """
    Return a uint8 mask (255 = has a source) of where a warp of a frame of ``shape`` lands.

    The image of the quadrilateral through the frame's outermost pixel centres, filled: as
    warping a frame of 255s would give it (to a pixel along the edges), a tenth of the cost.
    A homography that sends part of the frame beyond the horizon has no such quadrilateral;
    that frame of 255s is warped then.
    """
    height, width = shape
    corners = np.array([[0, 0, 1], [width - 1, 0, 1], [width - 1, height - 1, 1],
                        [0, height - 1, 1]], np.float64) @ np.asarray(homography).T
    if (corners[:, 2] <= 1e-9).any():
        return cv2.warpPerspective(np.full(shape, 255, np.uint8), homography, (width, height),
                                   flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                                   borderValue=0)
    mask = np.zeros(shape, np.uint8)
    fixed = np.round(corners[:, :2] / corners[:, 2:] * (1 << SUBPIXEL_BITS))
    cv2.fillConvexPoly(mask, np.clip(fixed, -2 ** 30, 2 ** 30).astype(np.int32), 255,
                       cv2.LINE_8, SUBPIXEL_BITS)
    return mask


def warp_previous(previous: np.ndarray, homography: np.ndarray, margin: int = 2,
                  first_row: int = 0):
    """
    Return the previous frame seen from the current viewpoint, and a uint8 mask (255 = has source).

    Pixels the warp fills from outside the previous frame have no source; the mask excludes
    them (eroded by ``margin`` so interpolated border pixels go too). Only the rows from
    ``first_row`` down are warped (the rest: 0, no source), when no more is wanted.
    """
    height, width = previous.shape[:2]
    first_row = int(np.clip(first_row, 0, height))
    below = np.array([[1, 0, 0], [0, 1, -first_row], [0, 0, 1]], np.float64) @ homography
    warped = np.zeros_like(previous)
    valid = np.zeros((height, width), np.uint8)
    if first_row < height:
        size = (width, height - first_row)
        warped[first_row:] = cv2.warpPerspective(previous, below, size, flags=cv2.INTER_LINEAR,
                                                 borderMode=cv2.BORDER_REPLICATE)
        valid[first_row:] = source_mask((height, width), homography)[first_row:]
    if margin:
        valid = cv2.erode(valid, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8),
                          borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return warped, valid
