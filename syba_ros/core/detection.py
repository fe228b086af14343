"""Moving-object candidates from two aligned frames and the motion field.

Two independent cues:

* **difference**: |current - warped previous| above a threshold (fixed, or adaptive: a multiple
  of the robust noise level of the difference), cleaned by an opening and a closing, split into
  connected components; a component of at least ``min_area`` px is a candidate box. Pixels the
  warp has no source for are excluded, never counted as change.
* **outlier vectors**: field vectors whose end is more than ``outlier_threshold`` px from where
  the background homography sends their start (something moving against the background).

How they combine: with a **still camera** (the median length of the inlier vectors
is below ``still_motion`` px) the aligned difference is plain frame differencing, which alone
marks moving things, so every candidate is kept. With a **moving camera** the warp is exact only
for the dominant plane; roadside structure off that plane (parallax), small misalignments at
edges and noise leave difference blobs too, so a candidate is kept only when at least
``min_outlier_vectors`` outlier vectors end inside it (grown by ``outlier_margin`` px). A
vehicle is textured and moves against the background, so it carries both cues; a difference blob
without matched outliers, or a lone outlier without a blob, is not a vehicle (a group of
receding vectors is: below). Nor is a blob whose vectors mostly agree with the background (fewer
than ``min_outlier_share`` outliers among the vectors inside it): a vehicle's box holds mostly
its own vectors, while a blob spread over misaligned background (strong parallax in a turn)
holds mostly background ones. Under forward motion a static point off the fitted plane leaves a
residual along the line through the focus of expansion (plane plus parallax): pointing away from
it below the horizon (roadside, lane marks up close: nearer than the road), and either way above
it (trees and hills beyond the road's plane); given the focus, such outliers (within
``parallax_angle``) give no support, and neither do vectors that stay put while the camera moves
(they ride with it). Vehicles that overtake, change lane or come from behind move against that
direction; the price is that a vehicle closing in ahead of a moving camera (whose residual also
points outwards) is not confirmed by this cue, and neither is traffic seen above the horizon
row.
That vehicle is found by its **time to contact** instead (``expansion_support``): it expands
about the focus slower than anything static standing where it stands. And a vehicle pulling
ahead is found by its **receding vectors** (``receding_mask``) whichever plane the homography
fits: beyond the camera's rotation they move towards the focus, which nothing static does;
grouped, they box it without a difference (``receding_boxes``).
"""
from dataclasses import dataclass

import cv2
import numpy as np

from .alignment import Alignment, residual_vectors, transform_points
from .config import check, setting
from .motion_field import MotionField, nearest_within


@dataclass(frozen=True)
class DetectionConfig:
    blur_size: int = setting(5, 'Gaussian blur of both frames before differencing, px (odd; '
                                '1 = off)', 1, 31)
    threshold: int = setting(20, 'difference above which a pixel changed (fixed mode), gray '
                                 'levels', 1, 255)
    adaptive: bool = setting(False, 'threshold at adaptive_k x the robust noise level of the '
                                    'difference instead of the fixed threshold')
    adaptive_k: float = setting(6.0, 'adaptive mode: threshold in robust standard deviations',
                                1.0, 50.0)
    adaptive_floor: int = setting(12, 'adaptive mode: lowest threshold, gray levels', 1, 255)
    open_size: int = setting(3, 'opening kernel side that removes speckle, px (1 = off)', 1, 31)
    close_size: int = setting(5, 'closing kernel side that fills small holes, px (1 = off)',
                              1, 63)
    group_fraction: float = setting(0.025, 'changed fragments closer than this fraction of the '
                                           'image width are one object', 0.0, 0.5)
    min_area: int = setting(120, 'smallest changed component kept as a candidate, px', 1,
                            1000000)
    outlier_threshold: float = setting(2.0, 'residual beyond which a vector moves against the '
                                            'background, px', 0.1, 100.0)
    min_outlier_vectors: int = setting(2, 'moving camera: outlier vectors a candidate needs',
                                       1, 1000)
    min_outlier_share: float = setting(0.25, 'moving camera: least share of the vectors inside a '
                                            'candidate that must be outliers', 0.0, 1.0)
    outlier_margin: int = setting(8, 'px a candidate box grows when counting its outlier '
                                     'vectors', 0, 200)
    parallax_angle: float = setting(40.0, 'moving camera: an outlier whose residual points '
                                          'away from the focus of expansion (above the '
                                          'horizon: or towards it) within this angle is static '
                                          'parallax, no support, deg (0 = off; receding '
                                          'vectors use the same cone)', 0.0, 90.0)
    still_motion: float = setting(0.5, 'a vector shorter than this keeps still, and the camera '
                                       'is still for the background model only while the '
                                       'static scene\'s median vector is shorter, px', 0.0,
                                  20.0)
    moving_sigmas: float = setting(4.0, 'moving camera: a vector departs from the static scene '
                                        'when its motion across the line through the focus of '
                                        'expansion, or towards the focus, exceeds this many of '
                                        'the camera model\'s noise levels', 1.0, 100.0)
    strong_evidence: float = setting(3.0, 'moving camera: how many times the supporting vectors '
                                          'a thin or elongated box, or one centred above the '
                                          'horizon, needs (poles, rails, lane marks, the sky)',
                                     1.0, 100.0)
    road_share: float = setting(0.5, 'moving camera: a vector below the horizon is slower than '
                                     'the road when it expands by less than this share of the '
                                     'road\'s own motion at its row (the flat-road model\'s '
                                     'error grows with the motion, the noise does not)', 0.0,
                                0.95)
    max_aspect: float = setting(3.0, 'moving camera: a box longer than this many times its '
                                     'width (or wider than this many times its height) is '
                                     'thin', 1.0, 100.0)
    expansion_k: float = setting(5.0, 'moving camera: a candidate is also a vehicle (its box '
                                      'grown to it) when the vectors standing on it expand '
                                      'this many standard errors slower than a static object '
                                      'there would (0 = off)', 0.0, 100.0)
    expansion_vectors: int = setting(8, 'moving camera: fewest vectors of one rigid expansion '
                                        'the expansion test needs', 3, 1000)
    expansion_road_rate: float = setting(0.02, 'moving camera: least expansion per frame of '
                                               'the road at a candidate\'s foot for the '
                                               'expansion test (1 / its time to contact in '
                                               'frames; below it the fitted plane is not the '
                                               'road, or the foot too far)', 0.0, 1.0)
    expansion_tolerance: float = setting(0.5, 'moving camera: farthest a vector may be from a '
                                              'rigid expansion and belong to it, px', 0.05, 10.0)
    receding_vectors: int = setting(8, 'moving camera: fewest receding vectors (moving towards '
                                       'the focus of expansion beyond the camera\'s rotation, '
                                       'within parallax_angle of straight at it, as nothing '
                                       'static does) that make a vehicle box on their own '
                                       '(0 = off)', 0, 1000)
    receding_group: float = setting(0.05, 'moving camera: receding vectors closer than this '
                                          'fraction of the image width are one vehicle', 0.0,
                                    0.5)
    background_frames: int = setting(500, 'still camera: frames the background model averages '
                                          'over (0 = off: frame differencing only)', 0, 100000)
    background_warmup: int = setting(50, 'still camera: frames the background model learns '
                                         'from before its silhouettes replace frame '
                                         'differencing', 1, 100000)
    background_k: float = setting(4.0, 'still camera: a pixel departing from the background '
                                       'mean by more than this many of its standard deviations '
                                       'is foreground', 1.0, 50.0)

    def validate(self):
        check(self)
        if self.blur_size % 2 == 0:
            raise ValueError(f'blur_size must be odd, got {self.blur_size}')
        return self


@dataclass(frozen=True)
class Box:
    """A detected moving region: top-left, size (px), changed area and its outlier support."""

    x: int
    y: int
    width: int
    height: int
    area: int  # changed pixels in the component
    outliers: int  # supporting vectors (outlier or receding) ending inside the (grown) box


@dataclass(frozen=True)
class Detections:
    boxes: list
    difference_mask: np.ndarray  # uint8 HxW, 255 = changed (after morphology)
    threshold: float  # the gray-level threshold used
    camera_still: bool
    outlier_mask: np.ndarray  # (N,) bool over the field's vectors


def _blurred(image: np.ndarray, size: int) -> np.ndarray:
    return image if size <= 1 else cv2.GaussianBlur(image, (size, size), 0)


def _cleaned(mask: np.ndarray, config: DetectionConfig) -> np.ndarray:
    """The opening (speckle) and closing (small holes) every change mask gets."""
    if config.open_size > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((config.open_size,) * 2, np.uint8))
    if config.close_size > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                                np.ones((config.close_size,) * 2, np.uint8))
    return mask


def difference_mask(current: np.ndarray, warped_previous: np.ndarray, valid: np.ndarray,
                    config: DetectionConfig):
    """(uint8 mask of changed pixels with a source, threshold used) for two gray frames.

    The frames' median difference over the pixels with a source is taken out first: a change
    of exposure (a shadow over the road, a bridge overhead) shifts every pixel alike and is
    no object."""
    a = _blurred(current, config.blur_size).astype(np.int16)
    b = _blurred(warped_previous, config.blur_size).astype(np.int16)
    signed = a - b
    inside = signed[valid > 0]
    offset = int(np.median(inside)) if inside.size else 0
    difference = np.abs(signed - offset).astype(np.uint16)
    threshold = float(config.threshold)
    if config.adaptive:
        inside = difference[valid > 0]
        sigma = 1.4826 * float(np.median(inside)) if inside.size else 0.0
        threshold = max(float(config.adaptive_floor), config.adaptive_k * sigma)
    mask = np.where((difference > threshold) & (valid > 0), 255, 0).astype(np.uint8)
    return _cleaned(mask, config), threshold


class BackgroundModel:
    """Per-pixel running mean and variance of a still camera's blurred frames.

    Frame differencing marks where a car's image changed: its edges, and a uniform body only
    where it has moved off the road, so a slow or plain car falls apart into fragments.
    Against a background the whole silhouette differs. A pixel is foreground when it departs
    from the mean by more than ``k`` of its standard deviations and by more than the frame
    differencing threshold over sqrt(2) (a frame minus a mean of many has 1/sqrt(2) of the
    noise of a frame minus a frame, so both flag noise equally rarely). The learning rate is
    1/min(frames seen, ``frames``): a plain average at first, then exponential forgetting.
    Only what the detector finally calls background updates the mean, so a passing car does
    not smear into the model, while a ghost (a car that was there when the model started) or a
    car that stopped, having no frame-difference support, is dropped and learnt away at the
    model's rate; the variance learns only from pixels within the limit, so such a ghost does
    not inflate it. A ghost that touches a moving car's silhouette is confirmed with it and
    stays in the model, inside that car's box, until the two part.
    Until ``warmup`` frames are seen the model learns but frame differencing is used (a young
    model still carries the ghosts of what stood in its first frames)."""

    def __init__(self, frames: int, warmup: int):
        self.frames, self.warmup = frames, warmup
        self.reset()

    def reset(self):
        self._mean = self._variance = None
        self._seen = 0

    def fits(self, shape) -> bool:
        """Whether the model has started on frames of this shape."""
        return self._mean is not None and self._mean.shape == tuple(shape)

    @property
    def ready(self) -> bool:
        """Seen enough frames for its variances to mean something."""
        return self._seen >= self.warmup

    def foreground(self, blurred: np.ndarray, floor: float, k: float) -> np.ndarray:
        """uint8 mask (255 = foreground) of a blurred gray frame against the model."""
        limit = np.maximum(k * np.sqrt(self._variance), floor)
        return np.where(np.abs(blurred - self._mean) > limit, 255, 0).astype(np.uint8)

    def start(self, blurred: np.ndarray):
        """Start over from this blurred frame (the first one, or one of a new size)."""
        self._mean = blurred.astype(np.float32)
        self._variance = np.zeros_like(self._mean)
        self._seen = 1

    def learn(self, blurred: np.ndarray, background, quiet):
        """Update the mean where ``background`` (bool HxW) is true, the variance where also
        ``quiet`` (bool HxW: within the foreground limit)."""
        self._seen += 1
        rate = 1.0 / min(self._seen, self.frames)
        deviation = blurred - self._mean
        self._mean = np.where(background, self._mean + rate * deviation, self._mean)
        self._variance = np.where(background & quiet,
                                  self._variance + rate * (deviation ** 2 - self._variance),
                                  self._variance)


def confirmed(mask: np.ndarray, support: np.ndarray) -> np.ndarray:
    """The connected components of mask (uint8) that hold at least one support pixel."""
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    keep = np.bincount(labels[support > 0], minlength=count) > 0
    keep[0] = False
    return np.where(keep[labels], 255, 0).astype(np.uint8)


def components(mask: np.ndarray, min_area: int, group_size: int = 1) -> np.ndarray:
    """(K, 5) int rows x, y, width, height, area of the changed objects with area >= min_area.

    Fragments closer than group_size px (a dilation) form one object; its box is tight around
    its changed pixels, so grouping does not inflate it."""
    grouped = mask if group_size <= 1 else cv2.dilate(mask, np.ones((group_size,) * 2, np.uint8))
    count, labels = cv2.connectedComponents(grouped, connectivity=8)
    ys, xs = np.nonzero(mask)
    label = labels[ys, xs]
    area = np.bincount(label, minlength=count)
    x0, y0 = np.full(count, mask.shape[1]), np.full(count, mask.shape[0])
    x1, y1 = np.full(count, -1), np.full(count, -1)
    np.minimum.at(x0, label, xs)
    np.minimum.at(y0, label, ys)
    np.maximum.at(x1, label, xs)
    np.maximum.at(y1, label, ys)
    rows = merge_overlapping(np.stack([x0, y0, x1 - x0 + 1, y1 - y0 + 1, area], axis=1)[1:])
    return rows[rows[:, 4] >= min_area]


def merge_overlapping(rows: np.ndarray, min_overlap: float = 0.5) -> np.ndarray:
    """Merge boxes (x, y, w, h, area rows) that share at least min_overlap of the smaller box,
    until none do: a fragment inside another object's box is part of it, a neighbour that
    only touches it is not.

    Pairs merge in order (the first box that overlaps a later one takes the first such; then
    the scan starts over, as the grown box may now overlap earlier ones). Each box is tested
    against all later ones at once, so thousands of specks cost milliseconds, not seconds."""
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


def count_inside(points: np.ndarray, rows: np.ndarray, margin: int) -> np.ndarray:
    """For each box row (x, y, w, h, ...) the number of points inside it grown by margin."""
    if not len(rows) or not len(points):
        return np.zeros(len(rows), int)
    x0 = rows[:, 0:1] - margin
    y0 = rows[:, 1:2] - margin
    x1 = rows[:, 0:1] + rows[:, 2:3] + margin
    y1 = rows[:, 1:2] + rows[:, 3:4] + margin
    px, py = points[:, 0][None, :], points[:, 1][None, :]
    return ((px >= x0) & (px < x1) & (py >= y0) & (py < y1)).sum(axis=1)


def camera_is_still(field: MotionField, alignment: Alignment, still_motion: float) -> bool:
    """The background barely moved: the inliers' median displacement is below still_motion."""
    if not alignment.inliers:
        return False
    return float(np.median(field.magnitude[alignment.inlier_mask])) < still_motion


def static_parallax(points: np.ndarray, residual: np.ndarray, focus, max_angle_deg: float):
    """(N,) bool: the residual is what a static point off the road plane would leave.

    Plane plus parallax: under translation, a static point's residual against the road's
    homography lies on the line through the focus of expansion, pointing away from it when
    the point is nearer than the road at its pixel (anything standing on the road, below the
    horizon) and towards it when beyond (above the horizon, where the road's plane has no
    points in front of the camera: trees and hills far away). So residuals within
    max_angle_deg of outward are parallax everywhere, and of inward above the horizon too."""
    if max_angle_deg <= 0 or not len(points):
        return np.zeros(len(points), bool)
    radial = points - np.asarray(focus, np.float64)
    norms = np.linalg.norm(residual, axis=1) * np.linalg.norm(radial, axis=1)
    cosine = np.einsum('ij,ij->i', residual, radial) / np.maximum(norms, 1e-9)
    limit = np.cos(np.radians(max_angle_deg))
    above = points[:, 1] < focus[1]
    return (cosine > limit) | (above & (cosine < -limit))


def _expansion_fit(offsets: np.ndarray, displacement: np.ndarray, tolerance: float):
    """Robust fit of displacement = s offsets: how a thing moving along the camera's direction
    (or standing still) moves, offsets from the focus of expansion, s its inverse time to
    contact per frame. Each vector proposes its own s, the one most vectors follow within
    ``tolerance`` px is refitted by least squares on them.

    Returns (inlier mask, s, standard error of s) or None."""
    moment = np.einsum('ij,ij->i', offsets, offsets)
    rates = np.einsum('ij,ij->i', displacement, offsets) / np.maximum(moment, 1e-9)
    error = np.linalg.norm(displacement[None] - rates[:, None, None] * offsets[None], axis=2)
    inliers = error[np.argmax((error <= tolerance).sum(axis=1))] <= tolerance
    for _ in range(2):  # refit on the inliers, then take the vectors the refit explains
        if inliers.sum() < 2:
            return None
        rate = _rate(offsets[inliers], displacement[inliers])
        inliers = np.linalg.norm(displacement - rate * offsets, axis=1) <= tolerance
    if inliers.sum() < 2:
        return None
    o, d = offsets[inliers], displacement[inliers]
    rate = _rate(o, d)
    rss = float(np.sum((d - rate * o) ** 2))
    se = np.sqrt(rss / max(2 * len(o) - 1, 1) / max(float(np.einsum('ij,ij->', o, o)), 1e-9))
    return inliers, rate, se


def _rate(offsets: np.ndarray, displacement: np.ndarray) -> float:
    """Least-squares s of displacement = s offsets."""
    return float(np.einsum('ij,ij->', displacement, offsets)
                 / max(np.einsum('ij,ij->', offsets, offsets), 1e-9))


def _stretch(homography: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Horizontal stretch - 1 of the homography at (N, 2) source points: the inverse time to
    contact of a static upright surface whose foot stands there on the fitted (road) plane."""
    ends = transform_points(np.concatenate([points - [1.0, 0], points + [1.0, 0]]), homography)
    return (ends[len(points):, 0] - ends[:len(points), 0]) / 2.0 - 1.0


def _rotation(homography: np.ndarray, focus: np.ndarray) -> np.ndarray:
    """The homography's motion at the focus of expansion: the camera's rotation, which moves
    every point, however far, by about as much (the plane at infinity's motion)."""
    return transform_points(focus[None], homography)[0] - focus


def receding_mask(field: MotionField, homography: np.ndarray, focus,
                  config: DetectionConfig) -> np.ndarray:
    """(N,) bool: vectors below the horizon that move towards the focus of expansion, beyond
    the camera's rotation, by more than ``outlier_threshold`` px (within ``parallax_angle`` of
    straight inwards).

    Under forward motion nothing static does: the plane at infinity moves by the rotation
    alone and anything nearer expands away from the focus, the nearer the faster. Such a
    vector is on something pulling ahead of the camera, whichever plane the homography fits.
    This matters where the fitted plane is not the road: with few vectors on a plain road
    (the dashcam) it is fitted to distant structure and, with nothing near to contradict it,
    bends to a car keeping nearly the ego speed beside the camera, so that car is an inlier,
    leaves no residual and is aligned out of the difference."""
    focus = np.asarray(focus, np.float64)
    prev = field.prev_points.astype(np.float64)
    motion = field.cur_points - prev - _rotation(homography, focus)
    radial = prev - focus
    norms = np.linalg.norm(motion, axis=1) * np.linalg.norm(radial, axis=1)
    cosine = np.einsum('ij,ij->i', motion, radial) / np.maximum(norms, 1e-9)
    return ((prev[:, 1] > focus[1]) & (field.magnitude >= config.still_motion)
            & (np.linalg.norm(motion, axis=1) > config.outlier_threshold)
            & (cosine < -np.cos(np.radians(config.parallax_angle))))


def _points_box(points: np.ndarray):
    """(x0, y0, x1, y1) integer bounds holding every point: floor of the least, past the most."""
    x0, y0 = np.floor(points.min(axis=0)).astype(int)
    x1, y1 = np.ceil(points.max(axis=0)).astype(int) + 1
    return x0, y0, x1, y1


def receding_boxes(points: np.ndarray, config: DetectionConfig, mask: np.ndarray) -> np.ndarray:
    """(K, 5) boxes (x, y, w, h, changed pixels of mask inside) of the groups of at least
    ``receding_vectors`` receding vectors (their (N, 2) ends: ``receding_mask``) closer than
    ``receding_group`` of the image width: a vehicle pulling ahead, boxed by its vectors. It
    needs no difference, which fades on a car the homography has bent to. The field is sparse
    (a car's vectors sit on its lights, plate, wheels and edges), so it groups over a longer
    distance than a difference's fragments do."""
    if config.receding_vectors <= 0 or len(points) < config.receding_vectors:
        return np.zeros((0, 5), np.int64)
    size = max(config.receding_group * mask.shape[1], 1.0)
    # Single linkage over the few points: neighbours within size px on both axes (Chebyshev
    # distance) are joined, labels spread as the smallest index reachable.
    near = np.abs(points[:, None] - points[None]).max(axis=2) <= size
    group = np.arange(len(points))
    while True:
        spread = np.where(near, group[None], len(points)).min(axis=1)
        if np.array_equal(spread, group):
            break
        group = spread
    rows = []
    for label in np.unique(group):
        members = points[group == label]
        if len(members) < config.receding_vectors:
            continue
        x0, y0, x1, y1 = _points_box(members)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, mask.shape[1]), min(y1, mask.shape[0])
        if x1 > x0 and y1 > y0:  # a group wholly outside the image boxes nothing
            rows.append([x0, y0, x1 - x0, y1 - y0, np.count_nonzero(mask[y0:y1, x0:x1])])
    return np.array(rows, np.int64).reshape(-1, 5)


def expansion_support(rows: np.ndarray, field: MotionField, homography: np.ndarray, focus,
                      config: DetectionConfig):
    """(K,) bool: which candidate boxes hold a vehicle that closes in on the camera (or drives
    ahead of it) along its direction, and (K, 5) the boxes grown to that vehicle's vectors.

    Such a vehicle moves along the lines through the focus of expansion, as static structure
    does, so its residuals look like parallax (``static_parallax``) and near the focus they are
    sub-pixel. What sets it apart is its time to contact. Its image expands about the focus at
    s per frame (inverse time to contact; the camera's rotation, the homography's motion at
    the focus, added to every vector). Whatever stands on the road with its foot at the
    candidate's bottom row is as far away as the road there, so if static it expands exactly
    as fast as the road at that row (the homography's horizontal stretch; faster if its real
    foot is lower, for a blob covering only part of it), and a surface seen in front of the
    road expands at least as fast as the road under it. A vehicle ahead that is itself moving
    forward expands slower than both; no static surface does.

    Tested: candidates whose bottom is below the horizon, where the fitted plane expands by at
    least ``expansion_road_rate`` per frame (a homography fitted to distant structure rather
    than the road expands little everywhere, and says nothing about a static thing's rate).
    The vectors in their columns from the horizon down to the bottom (things up to the
    camera's height standing there) that follow one such expansion (``_expansion_fit``,
    within ``expansion_tolerance`` px) must be at least ``expansion_vectors``, include enough
    of the candidate's own vectors (as for outlier support: ``min_outlier_vectors``,
    ``min_outlier_share``, ``outlier_margin``), and expand ``expansion_k`` standard errors
    slower than both rates. The box then spans them too: a slow vehicle's difference marks
    mostly its foot, where it departs most from the road."""
    keep = np.zeros(len(rows), bool)
    grown = rows.copy()
    if config.expansion_k <= 0 or not len(rows) or not len(field):
        return keep, grown
    focus = np.asarray(focus, np.float64)
    rotation = _rotation(homography, focus)
    prev = field.prev_points.astype(np.float64)
    cur = field.cur_points.astype(np.float64)
    displacement = cur - prev - rotation
    moving = field.magnitude >= config.still_motion
    margin = config.outlier_margin
    own_vectors = count_inside(cur[moving], rows, margin)
    to_previous = np.linalg.inv(homography)
    for k, (x, y, w, h, _) in enumerate(rows.tolist()):
        bottom = y + h
        if bottom <= focus[1]:
            continue
        inside = np.nonzero(moving & (cur[:, 0] >= x) & (cur[:, 0] < x + w)
                            & (cur[:, 1] >= focus[1]) & (cur[:, 1] <= bottom))[0]
        if len(inside) < config.expansion_vectors:
            continue
        fit = _expansion_fit(prev[inside] - focus, displacement[inside],
                             config.expansion_tolerance)
        if fit is None:
            continue
        inliers, rate, se = fit
        members = inside[inliers]
        points = cur[members]
        follow = count_inside(points, rows[k:k + 1], margin)[0]
        if (len(members) < config.expansion_vectors or follow < config.min_outlier_vectors
                or follow < config.min_outlier_share * own_vectors[k]):
            continue  # too few, or the candidate is not the foot of that motion
        foot = transform_points(np.array([[x + w / 2.0, bottom]], float), to_previous)
        road = float(_stretch(homography, foot)[0])
        if road < config.expansion_road_rate:
            continue  # not the road there, or too far for expansion to tell anything
        # The same fit to the motion the homography gives those vectors: what the road under
        # them (anything on the fitted plane) would show.
        q = prev[members]
        under = _rate(q - focus, transform_points(q, homography) - q - rotation)
        if rate + config.expansion_k * se < min(road, under):
            keep[k] = True
            x0, y0, x1, y1 = _points_box(points)
            x0, y0, x1, y1 = min(x0, x), min(y0, y), max(x1, x + w), max(y1, bottom)
            grown[k, :4] = [x0, y0, x1 - x0, y1 - y0]
    return keep, grown


class ResidualChains:
    """Each vector's residual against the background, summed along its chain over the last
    ``span`` pairs.

    A vehicle closing in slowly ahead of a moving camera departs from the road's homography by
    well under a pixel a frame, below any per-pair threshold noise allows. Followed back
    through the previous pairs (a vector starts where one of the previous pair's vectors ended,
    within ``LINK_DISTANCE`` px), that steady departure adds up k-fold while a point on the
    background stays at noise level. Earlier residuals are carried into the current frame by
    each pair's homography, so the sum is how far the point is from where the background would
    have put it ``span`` pairs ago."""

    def __init__(self, span: int):
        self.span = span
        self.reset()

    def reset(self):
        self._ends = np.zeros((0, 2), np.float32)  # previous pair's vector ends
        self._history = np.zeros((0, self.span, 2))  # their residuals, oldest first

    def update(self, field: MotionField, homography: np.ndarray) -> np.ndarray:
        """(N, 2) the field's residuals accumulated over at most ``span`` pairs."""
        history = np.zeros((len(field), self.span, 2))
        history[:, -1] = residual_vectors(field, homography)
        if self.span > 1 and len(field) and len(self._ends):
            index, distance = nearest_within(field.prev_points.astype(np.float64),
                                             self._ends.astype(np.float64))
            starts = np.flatnonzero(np.isfinite(distance))
            linked = np.column_stack([starts, index[starts]])
            start = field.prev_points[linked[:, 0]].astype(np.float64)[:, None]
            earlier = self._history[linked[:, 1], 1:]
            # Where the background would have been, moved on by this pair's homography.
            moved = transform_points((start - earlier).reshape(-1, 2), homography)
            carried = transform_points(start.reshape(-1, 2), homography).reshape(
                start.shape)
            history[linked[:, 0], :-1] = carried - moved.reshape(earlier.shape)
        self._ends = np.ascontiguousarray(field.cur_points, np.float32)
        self._history = history
        return history.sum(axis=1)


def _still_foreground(current, valid, difference, threshold, background, config):
    """A still camera's background silhouettes that frame differencing confirms (see
    ``BackgroundModel``), or None while the model warms up (it learns all the same)."""
    blurred = _blurred(current, config.blur_size).astype(np.float32)
    if not background.fits(blurred.shape):
        background.start(blurred)
        return None
    silhouettes = background.foreground(blurred, threshold / np.sqrt(2), config.background_k)
    silhouettes = np.where(valid > 0, silhouettes, 0).astype(np.uint8)
    mask = confirmed(_cleaned(silhouettes, config), difference)
    background.learn(blurred, mask == 0, silhouettes == 0)
    return mask if background.ready else None


def static_scene_departures(camera, config: DetectionConfig) -> tuple:
    """((N,) bool, (N,) bool) of a moving camera's field from its camera-motion model: the
    vectors that depart from the static scene (across the line through the focus of
    expansion, or towards it, by more than ``moving_sigmas`` noise levels), and of those the
    ones that move towards the focus (a vehicle pulling ahead, which nothing static does).
    Vectors in cells ignored as overlay never depart."""
    limit = config.moving_sigmas * camera.noise_px
    usable = camera.usable & np.isfinite(camera.radial_px)
    towards = usable & (np.nan_to_num(camera.radial_px) < -limit)
    across = usable & (np.abs(np.nan_to_num(camera.epipolar_px)) > limit)
    return across | towards, towards


def road_rate(field: MotionField, camera, focus, config: DetectionConfig) -> float:
    """The road plane's expansion per pair and per px below the focus of expansion, c in
    s_road(y) = c (y - y_focus), or nan when the field cannot say.

    A static point at row y below the horizon is at most as far as the road seen at that row
    (it stands on the road, in front of where the road meets that row), so its expansion s is
    at least the road's: every static point gives c_i = s_i / (y_i - y_focus) >= c, and road
    points give c. Taken as the lower quartile over the well-measured static points (inliers
    whose radial motion exceeds ``moving_sigmas`` noise levels) at least a twentieth of the
    image height below the focus: vehicles that keep pace move too little to be measured,
    and static things above the road only raise the upper values."""
    rows_below, radius = _about_focus(field, focus)
    radial = np.nan_to_num(camera.radial_px)
    measured = (camera.inliers & (rows_below > 0.05 * field.image_size[1])
                & (radial > config.moving_sigmas * camera.noise_px))
    if measured.sum() < config.expansion_vectors:
        return float('nan')
    rates = radial[measured] / np.maximum(radius[measured], 1e-9) / rows_below[measured]
    return float(np.percentile(rates, 25))


def _about_focus(field: MotionField, focus) -> tuple:
    """((N,) rows of each vector's start below the focus of expansion, (N,) distance of its
    midpoint from the focus, px): where the road's expansion about the focus is read."""
    rows_below = field.prev_points[:, 1] - focus[1]
    radius = np.hypot(*(0.5 * (field.prev_points + field.cur_points) - focus).T)
    return rows_below, radius


def _road_motion(field: MotionField, camera, focus, rate: float, config: DetectionConfig):
    """((N,) rows below the focus, (N,) the road's radial motion seen at each vector's row at
    ``road_rate`` rate, px; the noise limit, px) of a field."""
    rows_below, radius = _about_focus(field, focus)
    return (rows_below, rate * np.maximum(rows_below, 0.0) * radius,
            config.moving_sigmas * camera.noise_px)


def slower_than_road(field: MotionField, camera, focus, rate: float,
                     config: DetectionConfig) -> np.ndarray:
    """(N,) bool: vectors below the horizon that expand by less than ``road_share`` of the
    road under them (``road_rate``), less ``moving_sigmas`` noise levels, where the road itself
    moves by more than twice that: a vehicle keeping pace (no motion where the road beside it
    expands) or closing in at well under the ego car's speed. No static point is slower than
    the road; the share absorbs the flat-road model's error (a sloping or banked road, a
    horizon off the FOE's row), which grows with the motion."""
    if not np.isfinite(rate):
        return np.zeros(len(field), bool)
    rows_below, expected, limit = _road_motion(field, camera, focus, rate, config)
    radial = np.nan_to_num(camera.radial_px, nan=np.inf)
    return (camera.usable & (rows_below > 0.05 * field.image_size[1]) & (expected > 2 * limit)
            & (radial < config.road_share * expected - limit))


def upright_in_path(field: MotionField, camera, focus, rate: float, in_path: np.ndarray,
                    config: DetectionConfig) -> np.ndarray:
    """(N,) bool: vectors in the ego car's path (``in_path``) below the horizon that expand
    faster than the road seen at their row by more than 1 / ``road_share``, plus
    ``moving_sigmas`` noise levels: the upper part of something standing on the road ahead,
    stopped or moving, as a point at height H of an upright object at depth Z sees the road at
    its row at depth Z h / (h - H) (h: the camera's height). What stands in the path is what a
    forward-collision warning is about, whether it moves or not."""
    if not np.isfinite(rate) or in_path is None:
        return np.zeros(len(field), bool)
    rows_below, expected, limit = _road_motion(field, camera, focus, rate, config)
    radial = np.nan_to_num(camera.radial_px, nan=-np.inf)
    return (camera.usable & in_path & (rows_below > 0)
            & (radial > expected / max(config.road_share, 1e-9) + limit))


def _needs_strong_evidence(rows: np.ndarray, horizon_y: float, config: DetectionConfig):
    """(K,) bool: boxes no vehicle on the road makes: thin or elongated ones (poles, rails,
    lane marks), ones centred above the horizon (the sky, bridges), and ones far wider than a
    vehicle whose bottom stands on their bottom row (a vehicle's width in the image is about
    its width over the camera's height, 1-2, times the rows from the horizon down to it)."""
    if not len(rows):
        return np.zeros(0, bool)
    w, h = rows[:, 2].astype(float), rows[:, 3].astype(float)
    thin = (h > config.max_aspect * w) | (w > config.max_aspect * h)
    below = rows[:, 1] + h - horizon_y
    too_wide = w > config.max_aspect * np.maximum(below, 1.0)
    return thin | too_wide | (rows[:, 1] + 0.5 * h < horizon_y)


def _support_needed(rows: np.ndarray, model: bool, focus, config: DetectionConfig):
    """(K,) supporting vectors each box needs: ``min_outlier_vectors``, and under the camera
    model ``strong_evidence`` times that for a shape no vehicle on the road makes."""
    needed = np.full(len(rows), float(config.min_outlier_vectors))
    if model:
        needed[_needs_strong_evidence(rows, focus[1], config)] *= config.strong_evidence
    return needed


def detect(current: np.ndarray, warped_previous: np.ndarray, valid: np.ndarray,
           field: MotionField, alignment: Alignment, config: DetectionConfig = None,
           focus=None, residual=None, still=None, background: BackgroundModel = None,
           camera=None, road=float('nan'), in_path: np.ndarray = None) -> Detections:
    """Candidate boxes of things that move against the background (see the module notes).

    ``focus``: the focus of expansion (x, y) px of a forward-moving camera, or None.
    ``residual``: (N, 2) the field's residuals against the background (accumulated over
    several pairs by ``ResidualChains``); by default this pair's. ``still``: whether the camera
    is still, if the caller already knows. ``background``: a still camera's model, used (and
    updated) only while the camera is still. ``camera``: the pair's ``CameraMotion``; with it
    a moving camera's vectors are judged against the static scene's epipolar geometry
    (``static_scene_departures``) and the road's plane (``slower_than_road``, at ``road``:
    the ``road_rate`` of this pair, or of recent ones when this one cannot say) instead of
    the homography, and the difference is taken only below the horizon, where the road's
    plane models the scene. ``in_path``: (N,) bool, the vectors in the ego car's path, where
    anything standing on the road is evidence (``upright_in_path``)."""
    config = (config or DetectionConfig()).validate()
    model = camera is not None and camera.ok and focus is not None and not still
    if model:
        horizon = int(np.clip(np.floor(focus[1]), 0, valid.shape[0]))
        valid = valid.copy()
        valid[:horizon] = 0  # above the horizon the road's plane models nothing
    mask, threshold = difference_mask(current, warped_previous, valid, config)
    if residual is None:
        residual = residual_vectors(field, alignment.homography)
    if still is None:
        still = camera_is_still(field, alignment, config.still_motion)
    if model:
        outlier_mask, receding = static_scene_departures(camera, config)
        receding &= field.prev_points[:, 1] > focus[1]
        slower = slower_than_road(field, camera, focus, road, config)
        upright = upright_in_path(field, camera, focus, road, in_path, config)
        outlier_mask |= slower | upright
        # boxed by their vectors alike: no difference shows a pace-keeper, and one ahead near
        # the focus of expansion changes too little between two frames
        receding |= slower | upright  # all within outlier_mask: they add boxes, not support
    else:
        outlier_mask = np.hypot(*residual.T) > config.outlier_threshold
        if focus is not None and not still:
            outlier_mask &= ~static_parallax(field.cur_points, residual, focus,
                                             config.parallax_angle)
        receding = (receding_mask(field, alignment.homography, focus, config)
                    if focus is not None and not still and config.receding_vectors
                    else np.zeros(len(field), bool))
        if not still:
            # A point that stays put while the camera moves rides with it (bonnet, mount, dirt
            # on the glass) or keeps the ego speed: background by the paper's assumption 3.
            # The camera model tells them apart instead: what rides with the camera for many
            # pairs is learnt as overlay (not usable), a car keeping pace is slower than the
            # road.
            outlier_mask &= field.magnitude >= config.still_motion
    group_size = max(int(round(config.group_fraction * mask.shape[1])), 1)
    if still and background is not None:
        silhouettes = _still_foreground(current, valid, mask, threshold, background, config)
        if silhouettes is not None:
            # Whole silhouettes need no grouping: that joins a difference's fragments, and
            # would join neighbouring cars too.
            mask, group_size = silhouettes, 1
    rows = components(mask, config.min_area, group_size)
    support = count_inside(field.cur_points[outlier_mask], rows, config.outlier_margin)
    inside = count_inside(field.cur_points, rows, config.outlier_margin)
    keep = np.ones(len(rows), bool) if still else (
        (support >= _support_needed(rows, model, focus, config))
        & (support >= config.min_outlier_share * np.maximum(inside, 1)))
    if not still and focus is not None:
        expanding, rows = expansion_support(rows, field, alignment.homography, focus, config)
        keep |= expanding
        # A vehicle the homography aligned (or the difference missed) boxed by its receding
        # vectors; where it overlaps a candidate they are one object.
        rows = merge_overlapping(np.vstack([rows[keep], receding_boxes(
            field.cur_points[receding], config, mask)]))
        support = count_inside(field.cur_points[outlier_mask | receding], rows,
                               config.outlier_margin)
        keep = np.ones(len(rows), bool)
        if model:  # thin, elongated or sky-high boxes need much stronger evidence
            strong = _needs_strong_evidence(rows, focus[1], config)
            keep = ~strong | (support >= config.strong_evidence * config.min_outlier_vectors)
    boxes = [Box(int(x), int(y), int(w), int(h), int(area), int(n))
             for (x, y, w, h, area), n in zip(rows[keep].tolist(), support[keep].tolist())]
    return Detections(boxes, mask, threshold, still, outlier_mask)
