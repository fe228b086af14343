"""
Candidate boxes: the ``Box`` value, a change mask's objects, their merging and their support.

The support is the vectors inside a box and how many each box needs.
See docs/monitoring.md, "Vehicle surrounding monitoring", item 2 (Detection).
"""
from dataclasses import dataclass

import cv2
import numpy as np

from .detection_config import DetectionConfig
from .images import first_set_row


@dataclass(frozen=True)
class Box:
    """A detected moving region: top-left, size (px), changed area and its outlier support."""

    x: int
    y: int
    width: int
    height: int
    area: int  # changed pixels in the component
    outliers: int  # supporting vectors (outlier or receding) ending inside the (grown) box


def components(mask: np.ndarray, min_area: int, group_size: int = 1) -> np.ndarray:
    """
    Return (K, 5) int rows x, y, width, height, area of the objects with area >= min_area.

    Fragments closer than group_size px (a dilation) form one object; its box is tight around
    its changed pixels, so grouping does not inflate it. Only the rows from the first changed
    one (less the grouping's reach) are labelled: a moving camera's mask is empty above the
    horizon. The objects are listed top to bottom, then left to right.
    """
    top = first_set_row(mask, group_size)
    changed = mask[top:]
    grouped = (changed if group_size <= 1
               else cv2.dilate(changed, np.ones((group_size,) * 2, np.uint8)))
    count, labels = cv2.connectedComponents(grouped, connectivity=8)
    ys, xs = np.nonzero(changed)
    label = labels[ys, xs]
    area = np.bincount(label, minlength=count)
    x0, y0 = np.full(count, mask.shape[1]), np.full(count, mask.shape[0])
    x1, y1 = np.full(count, -1), np.full(count, -1)
    np.minimum.at(x0, label, xs)
    np.minimum.at(y0, label, ys)
    np.maximum.at(x1, label, xs)
    np.maximum.at(y1, label, ys)
    rows = np.stack([x0, y0 + top, x1 - x0 + 1, y1 - y0 + 1, area], axis=1)[1:]
    # the labels' order depends on the labelling's algorithm, its threads and the first row;
    # the merging's on the order
    rows = merge_overlapping(rows[np.lexsort((rows[:, 0], rows[:, 1]))])
    return rows[rows[:, 4] >= min_area]


def merge_overlapping(rows: np.ndarray, min_overlap: float = 0.5) -> np.ndarray:
    """
    Merge boxes (x, y, w, h, area rows) that share at least min_overlap of the smaller box.

    Merging goes on until no two boxes do: a fragment inside another object's box is part of it, a
    neighbour that only touches it is not. Pairs merge in order (the first box that overlaps a
    later one takes the first such; then the scan starts over, as the grown box may now overlap
    earlier ones). Each box is tested against all later ones at once, so thousands of specks cost
    milliseconds, not seconds.
    """
    boxes = np.asarray(rows, np.int64).reshape(-1, 5).copy()
    i = 0
    while i < len(boxes) - 1:
        a, rest = boxes[i], boxes[i + 1:]
        w = np.minimum(a[0] + a[2], rest[:, 0] + rest[:, 2]) - np.maximum(a[0], rest[:, 0])
        h = np.minimum(a[1] + a[3], rest[:, 1] + rest[:, 3]) - np.maximum(a[1], rest[:, 1])
        smaller = np.minimum(a[2] * a[3], rest[:, 2] * rest[:, 3])
        hits = np.flatnonzero((w > 0) & (h > 0) & (w * h >= min_overlap * smaller))
        if not len(hits):
            i += 1
            continue
        j = i + 1 + hits[0]
        b = boxes[j]
        x0, y0 = min(a[0], b[0]), min(a[1], b[1])
        x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
        boxes[i] = [x0, y0, x1 - x0, y1 - y0, a[4] + b[4]]
        boxes = np.delete(boxes, j, axis=0)
        i = 0
    return boxes


def absorb(rows: np.ndarray, box, mask: np.ndarray = None) -> np.ndarray:
    """
    Return rows (x, y, w, h, area) with every row that overlaps box (x0, y0, x1, y1) joined to it.

    For one object whose extent is known (what stands in the lane): its fragments are one
    box, however little each overlaps it. Rows that do not touch it stay as they are. With
    ``mask`` (255 = changed), a box that touches no row is a row of its own, its area the
    changed pixels inside.
    """
    rows = np.asarray(rows, np.int64).reshape(-1, 5)
    x0, y0, x1, y1 = box
    touching = ((rows[:, 0] < x1) & (rows[:, 0] + rows[:, 2] > x0)
                & (rows[:, 1] < y1) & (rows[:, 1] + rows[:, 3] > y0))
    if not touching.any():
        if mask is None:
            return rows
        changed = int(np.count_nonzero(mask[max(y0, 0):max(y1, 0), max(x0, 0):max(x1, 0)]))
        return np.vstack([rows, [x0, y0, x1 - x0, y1 - y0, changed]])
    parts = rows[touching]
    left, top = min(x0, parts[:, 0].min()), min(y0, parts[:, 1].min())
    right = max(x1, (parts[:, 0] + parts[:, 2]).max())
    bottom = max(y1, (parts[:, 1] + parts[:, 3]).max())
    joined = [left, top, right - left, bottom - top, parts[:, 4].sum()]
    return np.vstack([rows[~touching], joined])


VEHICLE_HEIGHTS = 3.0  # the tallest vehicle (a truck, about 4 m) in camera heights (about 1.3 m)


def grow_upwards(rows: np.ndarray, points: np.ndarray, horizon_y: float, reach: float):
    """
    Return rows (x, y, w, h, area) lifted over the points above them in their columns.

    A vehicle taller than the camera rises above the horizon, where no difference is taken,
    so a box that reaches up to within ``reach`` px of the horizon may be only its lower part.
    Its top climbs to each point (the moving evidence, (N, 2)) in its columns that lies above
    it by at most ``reach`` px, and on from there: the vehicle's vectors chain up its body. No
    higher than the tallest vehicle standing on the box's bottom row reaches: at most
    (``VEHICLE_HEIGHTS`` - 1) times (bottom - horizon) px above the horizon.
    """
    rows = np.asarray(rows, np.int64).reshape(-1, 5).copy()
    for row in rows:
        x, y, w, h, _ = row.tolist()
        if y > horizon_y + reach:
            continue
        highest = horizon_y - (VEHICLE_HEIGHTS - 1.0) * max(y + h - horizon_y, 0.0)
        heights = points[(points[:, 0] >= x) & (points[:, 0] < x + w) & (points[:, 1] < y)
                         & (points[:, 1] >= highest), 1]
        top = float(y)
        for height in np.sort(heights)[::-1]:  # upwards from the box
            if top - height > reach:
                break
            top = height
        row[1] = int(np.floor(top))
        row[3] = y + h - row[1]
    return rows


def inside_boxes(points: np.ndarray, rows: np.ndarray, margin: float = 0) -> np.ndarray:
    """
    Return (K, N) bool: which points lie inside each box row (x, y, w, h, ...) grown by margin.

    A box holds its left and top edges, not its right and bottom ones; a NaN point is in none.
    """
    rows = np.asarray(rows, np.float64).reshape(len(rows), -1)
    x0 = rows[:, 0:1] - margin
    y0 = rows[:, 1:2] - margin
    x1 = rows[:, 0:1] + rows[:, 2:3] + margin
    y1 = rows[:, 1:2] + rows[:, 3:4] + margin
    px, py = points[:, 0][None, :], points[:, 1][None, :]
    return (px >= x0) & (px < x1) & (py >= y0) & (py < y1)


def count_inside(points: np.ndarray, rows: np.ndarray, margin: int) -> np.ndarray:
    """Return the number of points inside each box row (x, y, w, h, ...) grown by margin."""
    if not len(rows) or not len(points):
        return np.zeros(len(rows), int)
    return inside_boxes(points, rows, margin).sum(axis=1)


def points_box(points: np.ndarray):
    """(x0, y0, x1, y1) integer bounds holding every point: floor of the least, past the most."""
    x0, y0 = np.floor(points.min(axis=0)).astype(int)
    x1, y1 = np.ceil(points.max(axis=0)).astype(int) + 1
    return x0, y0, x1, y1


def needs_strong_evidence(rows: np.ndarray, horizon_y: float, config: DetectionConfig):
    """
    Return (K,) bool: boxes no vehicle on the road makes.

    Thin or elongated ones (poles, rails, lane marks), ones centred above the horizon (the sky,
    bridges), and ones far wider than a vehicle whose bottom stands on their bottom row (a
    vehicle's width in the image is about its width over the camera's height, 1-2, times the rows
    from the horizon down to it).
    """
    if not len(rows):
        return np.zeros(0, bool)
    w, h = rows[:, 2].astype(float), rows[:, 3].astype(float)
    thin = (h > config.max_aspect * w) | (w > config.max_aspect * h)
    below = rows[:, 1] + h - horizon_y
    too_wide = w > config.max_aspect * np.maximum(below, 1.0)
    return thin | too_wide | (rows[:, 1] + 0.5 * h < horizon_y)


def support_needed(rows: np.ndarray, model: bool, focus, config: DetectionConfig):
    """
    Return (K,) the supporting vectors each box needs.

    ``min_outlier_vectors``, and under the camera model ``strong_evidence`` times that for a shape
    no vehicle on the road makes.
    """
    needed = np.full(len(rows), float(config.min_outlier_vectors))
    if model:
        needed[needs_strong_evidence(rows, focus[1], config)] *= config.strong_evidence
    return needed
