"""Rough depth from vector length (the paper's Figures 6(b) and 7), and time to contact.

Points near the camera move more between frames than far ones, so the field is segmented by
vector length. The image is divided into square cells of ``cell_px``; a cell with at least
``min_vectors_per_cell`` vectors (by their current point) takes the median length of its
vectors, and the thresholds turn that length into a class:

* class 0: unknown or far: too few vectors in the cell (sky, road, untextured walls), or a
  median length below ``thresholds_px[0]`` (the paper paints both dark blue);
* class k, 1 <= k < K: ``thresholds_px[k-1] <= median < thresholds_px[k]``;
* class K = len(thresholds_px): median >= the last threshold, the nearest.

so ``n_classes = len(thresholds_px) + 1`` and a larger class is nearer.

Beyond the paper, ``remove_common_motion``: a rotation of the camera (a turn, pitch on a bump)
adds nearly the same flow to every point whatever its depth, about 35 px per pair on the KITTI
right turn, which would paint every cell "nearest". The motion both halves of the image share
is subtracted first (``common_motion``), so the lengths measure parallax, the part of the
motion depth explains. Not the field's median vector: forward motion moves the two halves
apart, and over one-sided scenery (buildings on the right only) its median is a large
expansion vector whose removal would make near points short and far ones long. The cell
classes are spread to full image resolution (every pixel of a cell gets the cell's class).

Beyond the paper, time to contact. For a camera translating towards the scene, the field
expands from the focus of expansion (FOE). A point at radius r0 from the FOE in the previous
frame and r1 in the current one has r = f X / Z, so Z_current / speed = r0 / (r1 - r0) frames:
the time to contact from the current frame, whatever the focal length or the point's distance.
The FOE is the least-squares intersection of the vectors' lines (vectors of at least
``thresholds_px[0]``, fitted three times, each refit without the lines beyond 3x the median
line distance from the last fit). It is
reported only when the lines intersect well (not parallel, as in a pan), the point lies within
the image grown by ``foe_margin`` of its size on each side, and at least ``foe_min_expanding``
of those vectors point away from it; otherwise there is no FOE and every time to contact is nan.
Each cell's time to contact is the median over its expanding vectors at least
``ttc_min_radius_px`` from the FOE (radii near the FOE are dominated by noise).
"""
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from .config import check, setting
from .drawing import as_bgr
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
    foe_min_expanding: float = setting(0.7, 'share of the vectors at least the first threshold '
                                            'long that must point away from the focus of '
                                            'expansion to accept it',
                                       0.5, 1.0)
    remove_common_motion: bool = setting(True, 'measure lengths after subtracting the motion '
                                               'both image halves share (a turn\'s rotation)')
    foe_margin: float = setting(0.5, 'the focus of expansion may lie outside the image by this '
                                     'fraction of its size', 0.0, 10.0)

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
    ttc_frames: np.ndarray  # (rows, cols) float32 time to contact in frames; nan = unknown
    ttc_s: Optional[np.ndarray]  # ttc_frames x frame period, or None without a period
    focus_of_expansion: Optional[tuple]  # (x, y) px in the current frame, or None
    min_ttc_frames: float  # smallest cell time to contact, nan when none


def _cell_medians(values, cells, n_cells, min_count):
    """Median of values per cell index (nan where fewer than min_count values)."""
    medians = np.full(n_cells, np.nan, np.float32)
    if not len(values):
        return medians
    order = np.lexsort((values, cells))
    values, cells = values[order], cells[order]
    unique, start, count = np.unique(cells, return_index=True, return_counts=True)
    median = 0.5 * (values[start + (count - 1) // 2] + values[start + count // 2])
    enough = count >= min_count
    medians[unique[enough]] = median[enough]
    return medians


HALF_SHARE = 0.1  # a half with fewer of the field's vectors cannot speak for its side


def common_motion(field: MotionField) -> np.ndarray:
    """(2,) the motion both image halves share: per axis, the smaller of the left and right
    halves' median displacements when they point the same way, else 0.

    A rotation moves both halves alike; a translation's expansion moves them apart, so forward
    motion shares nothing horizontally however the scenery is spread. A half that holds under
    ``HALF_SHARE`` of the vectors (sky, or three vectors on an oncoming car) cannot say which,
    and nothing is shared: a turn seen in one half then paints its cells near, where the
    field's median would have made the near points of one-sided scenery far (the safe side of
    a choice one half alone cannot make)."""
    middle = 0.5 * (field.image_size[0] - 1)
    left = 0.5 * (field.prev_points[:, 0] + field.cur_points[:, 0]) < middle
    if not len(field) or min(left.sum(), (~left).sum()) < HALF_SHARE * len(field):
        return np.zeros(2, np.float32)
    halves = np.stack([np.median(field.displacement[left], axis=0),
                       np.median(field.displacement[~left], axis=0)])
    same_way = np.sign(halves[0]) == np.sign(halves[1])
    smaller = halves[np.argmin(np.abs(halves), axis=0), [0, 1]]
    return np.where(same_way, smaller, 0.0).astype(np.float32)


def focus_of_expansion(field: MotionField, config: DepthConfig) -> Optional[tuple]:
    """The point the field expands from, or None (see the module docstring)."""
    keep = field.magnitude >= config.thresholds_px[0]
    if np.sum(keep) < 2:
        return None
    start = field.prev_points[keep].astype(np.float64)
    step = field.displacement[keep].astype(np.float64)
    normals = np.stack([-step[:, 1], step[:, 0]], axis=1) / np.hypot(*step.T)[:, None]
    offsets = np.sum(normals * start, axis=1)
    inliers = np.ones(len(start), bool)
    for _ in range(3):
        a, b = normals[inliers], offsets[inliers]
        normal_matrix = a.T @ a
        eigen = np.linalg.eigvalsh(normal_matrix)
        if len(a) < 2 or eigen[0] < 1e-3 * eigen[1]:
            return None  # parallel lines: a pan, no point of expansion
        foe = np.linalg.solve(normal_matrix, a.T @ b)
        distance = np.abs(normals @ foe - offsets)
        inliers = distance <= 3.0 * np.median(distance) + 1e-9
    width, height = field.image_size
    margin_x, margin_y = config.foe_margin * width, config.foe_margin * height
    if not (-margin_x <= foe[0] <= width - 1 + margin_x
            and -margin_y <= foe[1] <= height - 1 + margin_y):
        return None
    expanding = np.sum(step * (start - foe), axis=1) > 0
    if np.mean(expanding) < config.foe_min_expanding:
        return None
    return float(foe[0]), float(foe[1])


def estimate_depth(field: MotionField, config: DepthConfig = None,
                   period_s: float = None) -> DepthResult:
    """Depth classes per cell and pixel, and time to contact when the field expands.

    period_s, the time between the two frames, turns frames into seconds (ttc_s).
    """
    config = (config or DepthConfig()).validate()
    width, height = field.image_size
    if width <= 0 or height <= 0:
        raise ValueError(f'motion field has no image size ({width}x{height})')
    rows, cols = -(-height // config.cell_px), -(-width // config.cell_px)
    field = field.finite()
    inside = ((field.cur_points >= 0) & (field.cur_points < np.float32([width, height]))).all(1)
    field = field if inside.all() else field.select(inside)  # no cell for a vector off the image
    cur = field.cur_points
    cell_col = np.clip((cur[:, 0] // config.cell_px).astype(np.int64), 0, cols - 1)
    cell_row = np.clip((cur[:, 1] // config.cell_px).astype(np.int64), 0, rows - 1)
    cells = cell_row * cols + cell_col
    displacement = field.displacement
    if config.remove_common_motion:
        displacement = displacement - common_motion(field)
    magnitude = np.hypot(*displacement.T)
    cell_magnitude = _cell_medians(magnitude, cells, rows * cols,
                                   config.min_vectors_per_cell).reshape(rows, cols)
    known = ~np.isnan(cell_magnitude)
    cell_classes = np.zeros((rows, cols), np.uint8)
    cell_classes[known] = np.searchsorted(np.asarray(config.thresholds_px),
                                          cell_magnitude[known], side='right')
    classes = np.repeat(np.repeat(cell_classes, config.cell_px, axis=0), config.cell_px,
                        axis=1)[:height, :width]

    ttc = np.full((rows, cols), np.nan, np.float32)
    foe = focus_of_expansion(field, config)
    if foe is not None:
        r0 = np.hypot(*(field.prev_points - np.float32(foe)).T)
        r1 = np.hypot(*(cur - np.float32(foe)).T)
        usable = (r0 >= config.ttc_min_radius_px) & (r1 > r0)
        ttc = _cell_medians(r0[usable] / (r1[usable] - r0[usable]), cells[usable], rows * cols,
                            config.min_vectors_per_cell).reshape(rows, cols)
    min_ttc = float(np.nanmin(ttc)) if np.any(~np.isnan(ttc)) else float('nan')
    return DepthResult(np.ascontiguousarray(classes), len(config.thresholds_px) + 1, cell_classes,
                       cell_magnitude, config.cell_px, ttc,
                       None if period_s is None else ttc * np.float32(period_s), foe, min_ttc)


def depth_palette(n_classes: int) -> np.ndarray:
    """(n_classes, 3) BGR uint8: class 0 dark blue, then blue -> cyan -> yellow -> red (jet)."""
    if n_classes < 1:
        raise ValueError(f'n_classes must be >= 1, got {n_classes}')
    # Jet's 0 is dark blue; its pure red sits at 7/8 of the scale (beyond it turns dark red).
    levels = np.zeros(n_classes, np.uint8)
    if n_classes > 1:
        levels[1:] = np.rint(np.linspace(0.875, 0.25, n_classes - 1)[::-1] * 255).astype(np.uint8)
    return cv2.applyColorMap(levels.reshape(-1, 1), cv2.COLORMAP_JET).reshape(-1, 3)


def colorize_depth(classes: np.ndarray, n_classes: int) -> np.ndarray:
    """A BGR picture of a class map: dark blue for unknown/far, red for the nearest class."""
    classes = np.asarray(classes)
    if classes.size and int(classes.max()) >= n_classes:
        raise ValueError(f'class {int(classes.max())} out of range for {n_classes} classes')
    return depth_palette(n_classes)[classes]


def overlay_depth(image: np.ndarray, result: DepthResult, alpha: float = 0.5) -> np.ndarray:
    """The frame with its depth classes blended over it (alpha = weight of the colours)."""
    canvas = as_bgr(image)
    if canvas.shape[:2] != result.classes.shape:
        raise ValueError(f'image is {canvas.shape[1]}x{canvas.shape[0]}, depth map is '
                         f'{result.classes.shape[1]}x{result.classes.shape[0]}')
    colours = colorize_depth(result.classes, result.n_classes)
    return cv2.addWeighted(colours, alpha, canvas, 1.0 - alpha, 0.0)
