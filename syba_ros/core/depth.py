"""
Rough depth from vector length (the paper's Figures 6(b) and 7), and time to contact.

Both read the pair's camera-motion model: lengths are measured without its rotation, and the
time to contact comes from its expansion.
See docs/ego_motion.md, "Rough depth (Figures 6(b) and 7) and time to contact".
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .camera_motion import CameraMotion
from .cells import cell_medians
from .config import check, setting
from .motion_field import MotionField


@dataclass(frozen=True)
class DepthConfig:
    thresholds_px: tuple = setting((2.0, 5.0, 10.0, 20.0), 'vector lengths separating the depth '
                                                           'classes, increasing, px', 0.0, 10000.0)
    cell_px: int = setting(32, 'side of the square cells of the depth map, px', 4, 1024)
    min_vectors_per_cell: int = setting(2, 'fewest vectors for a cell to get a class (else '
                                           'unknown) or a time to contact', 1, 1000)
    ttc_min_radius_px: float = setting(20.0, 'time to contact ignores vectors closer than this '
                                             'to the focus of expansion, px', 0.0, 10000.0)
    remove_rotation: bool = setting(True, "measure lengths after taking out the camera's "
                                          "rotation (the pair's camera-motion model)")

    def validate(self):
        check(self)
        thresholds = self.thresholds_px
        if not thresholds:
            raise ValueError('thresholds_px needs at least one threshold')
        if len(thresholds) > 254:
            raise ValueError(f'thresholds_px has {len(thresholds)} values, at most 254')
        if any(b <= a for a, b in zip(thresholds, thresholds[1:])):
            raise ValueError(f'thresholds_px must increase strictly, got {thresholds}')
        return self


@dataclass(frozen=True)
class DepthResult:
    classes: np.ndarray  # (H, W) uint8: 0 = unknown/far ... n_classes - 1 = nearest
    n_classes: int  # len(thresholds_px) + 1
    cell_classes: np.ndarray  # (rows, cols) uint8, the same per cell
    cell_magnitude: np.ndarray  # (rows, cols) float32 median vector length, px; nan = too few
    cell_px: int
    ttc_frames: np.ndarray  # (rows, cols) float32 time to contact in pairs; nan = unknown
    ttc_s: Optional[np.ndarray]  # ttc_frames x the pair's span, or None without a period
    focus_of_expansion: Optional[tuple]  # (x, y) px, the camera model's, or None
    min_ttc_frames: float  # smallest cell time to contact, nan when none


def estimate_depth(field: MotionField, config: DepthConfig = None, period_s: float = None,
                   motion: CameraMotion = None) -> DepthResult:
    """
    Return depth classes per cell and pixel, and time to contact from the camera-motion model.

    Points near the camera move more between frames than far ones, so the field is segmented
    by vector length, per square cell of ``cell_px``: a cell with at least
    ``min_vectors_per_cell`` vectors takes the median length of its vectors, and
    ``thresholds_px`` turn that length into a class (0 = unknown or far ... len(thresholds_px)
    = nearest). Beyond the paper, the lengths are measured after the camera's rotation is
    taken out (``remove_rotation``): a turn adds about the same flow to every point whatever
    its depth and would paint every cell near, while the translation's part is the parallax
    depth explains.

    A static point's expansion about the focus of expansion, s per pair, is its inverse time
    to contact (1 / s - 1/2 pairs from the current frame, s being measured about the pair's
    midpoint), whatever the focal length or its distance; a cell's is the median over its
    inliers at least ``ttc_min_radius_px`` from the FOE (radii near it are dominated by
    noise). Known only while the model has an FOE.

    ``motion``: the pair's ``CameraMotion`` (fitted on this field); without it, or when it did
    not fit, lengths are the raw ones and every time to contact is unknown. ``period_s``, the
    time between the pair's two frames, turns pairs into seconds (``ttc_s``).
    """
    config = (config or DepthConfig()).validate()
    width, height = field.image_size
    if width <= 0 or height <= 0:
        raise ValueError(f'motion field has no image size ({width}x{height})')
    if motion is not None and motion.ok and len(motion.inliers) != len(field):
        raise ValueError(f'camera motion of {len(motion.inliers)} vectors for a field of '
                         f'{len(field)}')
    rows, cols = -(-height // config.cell_px), -(-width // config.cell_px)
    fitted = motion is not None and motion.ok
    displacement = (motion.derotated(field) if fitted and config.remove_rotation
                    else field.displacement)
    cur = field.cur_points
    usable = (np.isfinite(cur).all(axis=1) & np.isfinite(displacement).all(axis=1)
              & (cur >= 0).all(axis=1) & (cur < np.float32([width, height])).all(axis=1))
    cell_col = np.clip((np.nan_to_num(cur[:, 0]) // config.cell_px).astype(np.int64), 0, cols - 1)
    cell_row = np.clip((np.nan_to_num(cur[:, 1]) // config.cell_px).astype(np.int64), 0, rows - 1)
    cells = cell_row * cols + cell_col
    magnitude = np.hypot(*displacement.T)
    cell_magnitude = cell_medians(magnitude[usable], cells[usable], rows * cols,
                                  config.min_vectors_per_cell).reshape(rows, cols)
    known = ~np.isnan(cell_magnitude)
    cell_classes = np.zeros((rows, cols), np.uint8)
    cell_classes[known] = np.searchsorted(np.asarray(config.thresholds_px),
                                          cell_magnitude[known], side='right')
    classes = np.repeat(np.repeat(cell_classes, config.cell_px, axis=0), config.cell_px,
                        axis=1)[:height, :width]

    ttc = np.full((rows, cols), np.nan, np.float32)
    foe = motion.foe if fitted else None
    if foe is not None:
        radius = np.hypot(*(0.5 * (field.prev_points + cur) - np.float32(foe)).T)
        expansion = motion.radial_px / np.maximum(radius, 1e-9)
        counted = (usable & motion.inliers & (radius >= config.ttc_min_radius_px)
                   & (expansion > 0))
        # s is measured about the pair's midpoint radius, (r1 - r0) / ((r0 + r1) / 2): the time
        # to contact from the current frame, r0 / (r1 - r0), is 1 / s - 1/2 pairs
        ttc = cell_medians(1.0 / expansion[counted] - 0.5, cells[counted], rows * cols,
                           config.min_vectors_per_cell).reshape(rows, cols)
    min_ttc = float(np.nanmin(ttc)) if np.any(~np.isnan(ttc)) else float('nan')
    return DepthResult(np.ascontiguousarray(classes), len(config.thresholds_px) + 1, cell_classes,
                       cell_magnitude, config.cell_px, ttc,
                       None if period_s is None else ttc * np.float32(period_s), foe, min_ttc)
