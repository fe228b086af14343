"""
The moving-evidence cues of a field's vectors.

Against the background homography (plane plus parallax, receding vectors, time to contact,
residual chains) and against the camera model and the road's plane.
See docs/monitoring.md, "Vehicle surrounding monitoring", item 2 (Detection), and
"A moving camera judged against the camera-motion model (the default)".
"""
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from .alignment import residual_vectors, transform_points
from .basis import SBI_SIDE
from .boxes import count_inside, inside_boxes, points_box
from .contact import ContactTimes, UNKNOWN_CONTACT
from .detection_config import DetectionConfig
from .motion_field import chain_links, MotionField

KEYPOINT_ROUNDING_PX = 12 ** -0.5  # sd of a coordinate rounded to the pixel grid
CONFIRMING_SPAN = 0.5  # of a box's width and height the vectors confirming its closing in span


def static_parallax(points: np.ndarray, residual: np.ndarray, focus, max_angle_deg: float):
    """
    Return (N,) bool: the residual is what a static point off the road plane would leave.

    Plane plus parallax: under translation, a static point's residual against the road's
    homography lies on the line through the focus of expansion, pointing away from it when
    the point is nearer than the road at its pixel (anything standing on the road, below the
    horizon) and towards it when beyond (above the horizon, where the road's plane has no
    points in front of the camera: trees and hills far away). So residuals within
    max_angle_deg of outward are parallax everywhere, and of inward above the horizon too.
    """
    if max_angle_deg <= 0 or not len(points):
        return np.zeros(len(points), bool)
    radial = points - np.asarray(focus, np.float64)
    norms = np.linalg.norm(residual, axis=1) * np.linalg.norm(radial, axis=1)
    cosine = np.einsum('ij,ij->i', residual, radial) / np.maximum(norms, 1e-9)
    limit = np.cos(np.radians(max_angle_deg))
    above = points[:, 1] < focus[1]
    return (cosine > limit) | (above & (cosine < -limit))


def _expansion_fit(offsets: np.ndarray, displacement: np.ndarray, tolerance: float):
    """
    Fit displacement = s offsets robustly.

    How a thing moving along the camera's direction (or standing still) moves, offsets from the
    focus of expansion, s its inverse time to contact per frame. Each vector proposes its own s,
    the one most vectors follow within ``tolerance`` px is refitted by least squares on them.

    Returns (inlier mask, s, standard error of s) or None.
    """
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
    """
    Return the horizontal stretch - 1 of the homography at (N, 2) source points.

    The inverse time to contact of a static upright surface whose foot stands there on the fitted
    (road) plane.
    """
    ends = transform_points(np.concatenate([points - [1.0, 0], points + [1.0, 0]]), homography)
    return (ends[len(points):, 0] - ends[:len(points), 0]) / 2.0 - 1.0


def _rotation(homography: np.ndarray, focus: np.ndarray) -> np.ndarray:
    """
    Return the homography's motion at the focus of expansion.

    The camera's rotation, which moves every point, however far, by about as much (the plane at
    infinity's motion).
    """
    return transform_points(focus[None], homography)[0] - focus


def receding_mask(field: MotionField, homography: np.ndarray, focus,
                  config: DetectionConfig) -> np.ndarray:
    """
    Return (N,) bool: vectors below the horizon that move towards the focus of expansion.

    They move towards it beyond the camera's rotation, by more than ``outlier_threshold`` px
    (within ``parallax_angle`` of straight inwards). Under forward motion nothing static does: the
    plane at infinity moves by the rotation alone and anything nearer expands away from the focus,
    the nearer the faster. Such a vector is on something pulling ahead of the camera, whichever
    plane the homography fits. This matters where the fitted plane is not the road: with few
    vectors on a plain road (the dashcam) it is fitted to distant structure and, with nothing near
    to contradict it, bends to a car keeping nearly the ego speed beside the camera, so that car is
    an inlier, leaves no residual and is aligned out of the difference.
    """
    focus = np.asarray(focus, np.float64)
    prev = field.prev_points.astype(np.float64)
    motion = field.cur_points - prev - _rotation(homography, focus)
    radial = prev - focus
    norms = np.linalg.norm(motion, axis=1) * np.linalg.norm(radial, axis=1)
    cosine = np.einsum('ij,ij->i', motion, radial) / np.maximum(norms, 1e-9)
    return ((prev[:, 1] > focus[1]) & (field.magnitude >= config.still_motion)
            & (np.linalg.norm(motion, axis=1) > config.outlier_threshold)
            & (cosine < -np.cos(np.radians(config.parallax_angle))))


def receding_boxes(points: np.ndarray, config: DetectionConfig, mask: np.ndarray) -> np.ndarray:
    """
    Return the (K, 5) boxes of the groups of receding vectors: vehicles pulling ahead.

    Each box is (x, y, w, h, changed pixels of mask inside) of a group of at least
    ``receding_vectors`` receding vectors (their (N, 2) ends: ``receding_mask``) closer than
    ``receding_group`` of the image width: a vehicle pulling ahead, boxed by its vectors. It
    needs no difference, which fades on a car the homography has bent to. The field is sparse
    (a car's vectors sit on its lights, plate, wheels and edges), so it groups over a longer
    distance than a difference's fragments do.
    """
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
        x0, y0, x1, y1 = points_box(members)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, mask.shape[1]), min(y1, mask.shape[0])
        if x1 > x0 and y1 > y0:  # a group wholly outside the image boxes nothing
            rows.append([x0, y0, x1 - x0, y1 - y0, np.count_nonzero(mask[y0:y1, x0:x1])])
    return np.array(rows, np.int64).reshape(-1, 5)


def expansion_support(rows: np.ndarray, field: MotionField, homography: np.ndarray, focus,
                      config: DetectionConfig):
    """
    Return which candidate boxes hold a vehicle moving along the camera's direction.

    (K,) bool: the boxes that hold a vehicle that closes in on the camera (or drives ahead of it)
    along its direction, and (K, 5) the boxes grown to that vehicle's vectors. Such a vehicle moves
    along the lines through the focus of expansion, as static structure does, so its residuals look
    like parallax (``static_parallax``) and near the focus they are sub-pixel. What sets it apart
    is its time to contact. Its image expands about the focus at s per frame (inverse time to
    contact; the camera's rotation, the homography's motion at the focus, added to every vector).
    Whatever stands on the road with its foot at the candidate's bottom row is as far away as the
    road there, so if static it expands exactly as fast as the road at that row (the homography's
    horizontal stretch; faster if its real foot is lower, for a blob covering only part of it), and
    a surface seen in front of the road expands at least as fast as the road under it. A vehicle
    ahead that is itself moving forward expands slower than both; no static surface does.

    Tested: candidates whose bottom is below the horizon, where the fitted plane expands by at
    least ``expansion_road_rate`` per frame (a homography fitted to distant structure rather
    than the road expands little everywhere, and says nothing about a static thing's rate).
    The vectors in their columns from the horizon down to the bottom (things up to the
    camera's height standing there) that follow one such expansion (``_expansion_fit``,
    within ``expansion_tolerance`` px) must be at least ``expansion_vectors``, include enough
    of the candidate's own vectors (as for outlier support: ``min_outlier_vectors``,
    ``min_outlier_share``, ``outlier_margin``), and expand ``expansion_k`` standard errors
    slower than both rates. The box then spans them too: a slow vehicle's difference marks
    mostly its foot, where it departs most from the road.
    """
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
            x0, y0, x1, y1 = points_box(points)
            x0, y0, x1, y1 = min(x0, x), min(y0, y), max(x1, x + w), max(y1, bottom)
            grown[k, :4] = [x0, y0, x1 - x0, y1 - y0]
    return keep, grown


def reads_contact(config: DetectionConfig) -> bool:
    """Whether the vectors in a box are read for its time to contact (``expansion_k`` > 0)."""
    return config.expansion_k > 0


def box_contact_times(field: MotionField, camera, focus, box, pair_s: float,
                      config: DetectionConfig) -> ContactTimes:
    """
    Return the times to contact the vectors in a box allow (``ContactTimes``).

    A vehicle closing in along the camera's direction expands about the focus of expansion at
    its inverse time to contact per pair, as its box should grow; a box grows by joining too (a
    car alongside and the bonnet's edge below it), and its vectors then do not expand, and it
    shrinks to a part of its vehicle, whose vectors still do. Those that end in the box (x, y,
    width, height px), less the camera's rotation, fitted as one expansion
    (``expansion_contact_times``); unknown with ``expansion_k`` 0 (off). ``pair_s``: the pair's
    span, s.
    """
    if not reads_contact(config):
        return UNKNOWN_CONTACT
    cur, prev = field.cur_points.astype(np.float64), field.prev_points.astype(np.float64)
    inside = np.flatnonzero(inside_boxes(cur, [box])[0] & np.isfinite(prev).all(axis=1))
    if len(inside) < config.expansion_vectors or not pair_s > 0:
        return UNKNOWN_CONTACT
    displacement = (cur[inside] - prev[inside]
                    - camera.rotational_flow(0.5 * (prev[inside] + cur[inside])))
    return expansion_contact_times(prev[inside], displacement, focus, pair_s, config, box)


def expansion_contact_times(start: np.ndarray, displacement: np.ndarray, focus, span_s: float,
                            config: DetectionConfig, box) -> ContactTimes:
    """
    Return the times to contact the motion of points over a span allows (``ContactTimes``).

    ``start``: (M, 2) px where they were; ``displacement``: (M, 2) px, the rotation taken out.
    One expansion about the focus (``_expansion_fit``, within ``expansion_tolerance`` px, at
    least ``expansion_vectors`` following it) scales the points by 1 + rate over the span,
    rate = the span over the time to contact at its end for a surface approached at a constant
    speed; the bounds are ``expansion_k`` standard errors either side of that rate. The latest
    confirms that the box (x, y, w, h px) closes in only where the points that follow the
    expansion span ``CONFIRMING_SPAN`` of its width and of its height, as a vehicle's own do:
    else they are a part of what the box holds (inf).
    """
    if len(start) < config.expansion_vectors or not span_s > 0:
        return UNKNOWN_CONTACT
    fit = _expansion_fit(np.asarray(start, np.float64) - np.asarray(focus, np.float64),
                         displacement, config.expansion_tolerance)
    if fit is None or fit[0].sum() < config.expansion_vectors:
        return UNKNOWN_CONTACT
    following, rate, se = fit
    highest, lowest = rate + config.expansion_k * se, rate - config.expansion_k * se
    ends = (np.asarray(start, np.float64) + displacement)[following]
    spans_box = bool(np.all(np.ptp(ends, axis=0) >= CONFIRMING_SPAN * np.asarray(box[2:4], float)))
    return ContactTimes(span_s / highest if highest > 0 else float('inf'),
                        span_s / lowest if lowest > 0 and spans_box else float('inf'))


class VectorChains:
    """
    Per-vector values kept along chains of linked vectors over the last ``span`` pairs.

    A vector continues the one of the previous pair that ended within ``LINK_DISTANCE`` px of
    its start (``chain_links``). Each update keeps, for every vector, its own value and the
    values of its chain's earlier pairs (as many as asked for and kept), oldest first;
    ``ResidualChains`` and ``RadialChains`` sum them.
    """

    columns = 1  # values per vector and pair
    summed = 'values'  # what the chains sum, for the error of an empty span

    def __init__(self, span: int):
        self.span = span
        self.reset()

    def reset(self):
        self._ends = np.zeros((0, 2), np.float32)  # previous pair's vector ends
        self._history = np.zeros((0, self.span, self.columns))  # their values, oldest first

    def _chain(self, field: MotionField, values: np.ndarray, pairs: int,
               reliable: np.ndarray = None, carry=None) -> np.ndarray:
        """
        Return (N, pairs, columns): each vector's chain over at most ``pairs``, its own last.

        Only ``pairs`` are kept for the next update, so one pair links no chains at all.
        ``reliable``: (N,) bool, the vectors a chain runs through (None: all); any other one
        has an empty chain, and the next pair's vector that continues it starts one.
        ``carry(starts, earlier)``: the earlier values of the vectors ``starts`` as this pair
        reads them (None: as they were).
        """
        pairs = min(pairs, self.span)
        if pairs < 1:
            raise ValueError(f'{self.summed} are summed over at least one pair, not {pairs}')
        history = np.zeros((len(field), pairs, self.columns))
        history[:, -1] = values
        if pairs > 1 and len(field) and len(self._ends):
            linked = chain_links(field.prev_points, self._ends)
            earlier = self._history[linked[:, 1], -(pairs - 1):]  # as many as were kept
            if carry is not None:
                earlier = carry(linked[:, 0], earlier)
            history[linked[:, 0], pairs - 1 - earlier.shape[1]:-1] = earlier
        if reliable is not None:
            history[~reliable] = 0.0
        self._ends = np.ascontiguousarray(field.cur_points, np.float32)
        self._history = history
        return history


class ResidualChains(VectorChains):
    """
    Each vector's residual against the background, summed along its chain over ``span`` pairs.

    A vehicle closing in slowly ahead of a moving camera departs from the road's homography by
    well under a pixel a frame, below any per-pair threshold noise allows. Followed back
    through the previous pairs, that steady departure adds up k-fold while a point on the
    background stays at noise level. Earlier residuals are carried into the current frame by
    each pair's homography, so the sum is how far the point is from where the background would
    have put it ``span`` pairs ago; ``update`` may sum fewer (a baseline set in time, at the
    stream's frame period).
    """

    columns = 2
    summed = 'residuals'

    def update(self, field: MotionField, homography: np.ndarray, pairs: int = None) -> np.ndarray:
        """Return (N, 2) the field's residuals accumulated over at most ``pairs`` (<= span)."""
        def carried(starts, earlier):
            # where the background would have been, moved on by this pair's homography
            start = field.prev_points[starts].astype(np.float64)[:, None]
            moved = transform_points((start - earlier).reshape(-1, 2), homography)
            return (transform_points(start.reshape(-1, 2), homography).reshape(start.shape)
                    - moved.reshape(earlier.shape))

        return self._chain(field, residual_vectors(field, homography),
                           self.span if pairs is None else pairs, carry=carried).sum(axis=1)


def misplaced_px(field: MotionField, camera) -> np.ndarray:
    """
    Return (N,) the rotational flow the pair's model misplaces at each vector, px.

    ``CameraMotion.misplaced_share`` of ``focal_flow_px``: in a turn, with an assumed field of
    view or a distorting lens, the model leaves residuals that grow towards the image's edges,
    alike from pair to pair while the turn lasts.
    """
    midpoints = 0.5 * (field.prev_points + field.cur_points)
    return camera.misplaced_share * camera.focal_flow_px(midpoints)


def cue_noise_px(field: MotionField, camera) -> np.ndarray:
    """
    Return (N,) the noise each vector is judged with against the camera model, px.

    The model's noise and the rotational flow it misplaces at the vector (``misplaced_px``).
    """
    return np.hypot(camera.noise_px, misplaced_px(field, camera))


TERMS = 7  # columns of radial_terms
RADIAL, VARIANCE, BIAS, ROAD_RADIAL, ROAD_VARIANCE, ROAD_BIAS, ROAD = range(TERMS)


def radial_terms(field: MotionField, camera, focus, road: float) -> np.ndarray:
    """
    Return (N, 7) what one pair adds to each vector's chain for the radial cues, px and px^2.

    Columns ``RADIAL``, ``VARIANCE``, ``BIAS``: the vector's derotated motion away from the
    focus of expansion, the model's noise squared (independent from pair to pair: it adds up
    in quadrature) and the flow the model misplaces at it (``misplaced_px``, alike from pair
    to pair: it adds up in full), 0 where the model has no radial motion for it;
    ``ROAD_RADIAL``, ``ROAD_VARIANCE``, ``ROAD_BIAS``, ``ROAD``: the same, and the road's own
    motion at the vector's row (``_road_motion`` at ``road``, the pair's ``road_rate``), where
    the pair has a road rate and the vector starts below the focus too (0 elsewhere), so that
    the road cues compare sums over the same pairs. Vectors in cells ignored as overlay add
    nothing.
    """
    known = np.isfinite(camera.radial_px) & camera.usable
    terms = np.zeros((len(field), TERMS))
    terms[known, RADIAL] = camera.radial_px[known]
    terms[known, VARIANCE] = camera.noise_px ** 2
    terms[known, BIAS] = misplaced_px(field, camera)[known]
    if np.isfinite(road):
        rows_below, _, expected = _road_motion(field, focus, road)
        on_road = known & (rows_below > 0)
        terms[on_road, ROAD_RADIAL:ROAD] = terms[on_road, RADIAL:ROAD_RADIAL]
        terms[on_road, ROAD] = expected[on_road]
    return terms


def chained_limit(chained: np.ndarray, config: DetectionConfig, road: bool = False):
    """
    Return (N,) ``moving_sigmas`` of the noise of each vector's chained sums, px.

    Over the pairs with a road rate when ``road``. For one pair, ``moving_sigmas`` of its
    ``cue_noise_px``.
    """
    variance, bias = (ROAD_VARIANCE, ROAD_BIAS) if road else (VARIANCE, BIAS)
    return config.moving_sigmas * np.hypot(np.sqrt(chained[:, variance]), chained[:, bias])


class RadialChains(VectorChains):
    """
    Each vector's ``radial_terms`` summed along its chain over the recent pairs.

    A vehicle that keeps pace, or pulls away, in slow traffic departs from the static scene by
    a fraction of a pixel a pair: under ``moving_sigmas`` of the camera model's noise in any
    one pair. Followed back through the previous pairs, that departure adds up k-fold while
    noise independent from pair to pair adds up sqrt(k)-fold, so the radial cues judge the
    sums: the motion, the road's motion under it, and the noise (``chained_limit``).
    """

    columns = TERMS
    summed = 'radial terms'

    def update(self, field: MotionField, terms: np.ndarray, pairs: int,
               reliable: np.ndarray) -> np.ndarray:
        """
        Return (N, 7) the sums of each vector's chain over at most ``pairs`` - 1 earlier pairs.

        ``terms``: this pair's ``radial_terms``, kept (with as many earlier pairs as the span
        holds) for the next update. ``reliable``: (N,) bool, the vectors a chain runs through
        (``decisive_matches``: on repeated texture a match can end on the next repeat, and
        the chain would go on from there); any other vector, and one that continues no chain,
        has zero sums.
        """
        return self._chain(field, terms, pairs, reliable)[:, :-1].sum(axis=1)


def static_scene_departures(camera, noise: np.ndarray, chained: np.ndarray,
                            config: DetectionConfig) -> tuple:
    """
    Return ((N,) bool, (N,) bool) of a moving camera's field from its camera-motion model.

    The vectors that depart from the static scene across the line through the focus of
    expansion in this pair, by more than ``moving_sigmas`` noise levels (``noise``: the
    vectors' ``cue_noise_px``), and those that move towards the focus along their chains (a
    vehicle pulling ahead, which nothing static does), by more than ``moving_sigmas`` of the
    chained noise (``chained``: ``RadialChains`` sums, this pair's last). Vectors in cells
    ignored as overlay never depart.
    """
    usable = camera.usable & np.isfinite(camera.radial_px)
    towards = usable & (chained[:, RADIAL] < -chained_limit(chained, config))
    across = usable & (np.abs(np.nan_to_num(camera.epipolar_px))
                       > config.moving_sigmas * noise)
    return across, towards


def decisive_matches(field: MotionField, config: DetectionConfig) -> np.ndarray:
    """
    Return (N,) bool: the vectors whose match no other candidate nearly equals.

    A match is decisive when its gap to the second-best candidate is at least ``decisive_ratio``
    times its own L1 distance: on repeated texture (guard-rail posts, fence slats, lane dashes)
    the neighbouring repeat matches about as well, and a vector matched to it departs from the
    static scene by one period along the structure, which going straight runs along a line
    through the focus of expansion: radially. So the radial cues need decisive matches; across
    those lines (in a turn, where the structure no longer runs through the focus) the
    runner-up decides (``moving_evidence``). A field without scores (distance and gap both 0:
    a producer that does not send them) is not judged.
    """
    unscored = (field.distance == 0) & (field.gap == 0)
    return unscored | (field.gap >= config.decisive_ratio * field.distance)


def runner_up_view(field: MotionField, camera) -> tuple:
    """
    Return (field, camera model) of the vectors to each match's runner-up instead.

    The runner-up field's vectors end at the second-best candidates (NaN where there is none),
    and the model's residuals are theirs, so every cue can judge them as it judges the field.
    """
    ends = field.cur_points + field.runner_up
    epipolar, radial = camera.residuals_px(field.prev_points, ends)  # NaN where no runner-up
    known = np.isfinite(ends).all(axis=1)
    view = MotionField(field.prev_points, np.where(known[:, None], ends, field.cur_points),
                       field.distance, field.gap, field.image_size)
    return view, replace(camera, epipolar_px=epipolar, radial_px=radial,
                         noise_px=float(np.hypot(camera.noise_px, KEYPOINT_ROUNDING_PX)))


def model_departures(field: MotionField, camera, focus, road: float, in_path: np.ndarray,
                     config: DetectionConfig, earlier: np.ndarray = None) -> np.ndarray:
    """
    Return (4, N) bool: across, towards, slower, upright, each cue's departures of a field.

    ``static_scene_departures``, ``slower_than_road`` and ``upright_in_path`` against the
    camera model, the road's rate and the ego car's path: across the lines through the focus
    each vector is judged with its ``cue_noise_px``, along them with its ``chained_limit``.
    ``earlier``: (N, 7) the ``RadialChains`` sums of the earlier pairs of each vector's chain
    (None: this pair alone), which the radial cues add to this pair's.
    """
    noise = cue_noise_px(field, camera)
    chained = radial_terms(field, camera, focus, road)
    if earlier is not None:
        chained = chained + earlier
    across, towards = static_scene_departures(camera, noise, chained, config)
    return np.stack([across, towards,
                     slower_than_road(field, camera, focus, road, chained, config),
                     upright_in_path(field, camera, focus, road, in_path, chained, config)])


def moving_evidence(field: MotionField, camera, focus, road: float, in_path: np.ndarray,
                    config: DetectionConfig, earlier: np.ndarray = None) -> np.ndarray:
    """
    Return (4, N) bool: the departures of ``model_departures`` that count as evidence.

    On repeated texture a match can be a repeat's: the radial cues (towards, slower, upright)
    take decisive matches only (``decisive_matches``), and every cue needs the vector to the
    match's runner-up to depart too (``runner_up_view``, on the same chains: ``earlier``), as
    a repeat's true match often is the runner-up. A runner-up less than one of the
    descriptor's cells (``SBI_SIDE`` px) from the match describes the same patch shifted, not
    a repeat, and a vector without a (finite) runner-up keeps its departures. The lane pooling
    (``standing_in_lane``) judges no vector on its own, and takes decisive matches only.
    """
    departs = model_departures(field, camera, focus, road, in_path, config, earlier)
    runner_up_departs = model_departures(*runner_up_view(field, camera), focus, road,
                                         in_path, config, earlier).any(axis=0)
    separate = np.isfinite(field.runner_up).all(axis=1) & (
        np.hypot(*field.runner_up.T) >= SBI_SIDE)
    confirmed = runner_up_departs | ~separate
    departs &= confirmed
    departs[1:] &= decisive_matches(field, config)
    return departs


def translates(camera, config: DetectionConfig) -> bool:
    """Whether the camera's expansion is significant by ``moving_sigmas`` standard errors."""
    return camera.z_expansion >= config.moving_sigmas


def road_rate(field: MotionField, camera, focus, config: DetectionConfig) -> float:
    """
    Return the road plane's expansion per pair and per px below the focus of expansion.

    That is c in s_road(y) = c (y - y_focus), or nan when the field cannot say. A static point at
    row y below the horizon is at most as far as the road seen at that row (it stands on the road,
    in front of where the road meets that row), so its expansion s is at least the road's: every
    static point gives c_i = s_i / (y_i - y_focus) >= c, and road points give c. Taken as the lower
    quartile over the well-measured static points (inliers whose radial motion exceeds
    ``moving_sigmas`` of the model's noise levels) at least a twentieth of the image height
    below the focus: vehicles that keep pace move too little to be measured, and static things
    above the road only raise the upper values. A camera whose expansion is not significant by
    ``moving_sigmas`` standard errors (one that only turns, ``translates``) has no road rate.
    """
    if not translates(camera, config):
        return float('nan')
    rows_below, rates, measured = _static_rates(field, camera, focus, config)
    measured &= rows_below > ROAD_FROM * field.image_size[1]
    if measured.sum() < config.expansion_vectors:
        return float('nan')
    return float(np.percentile(rates[measured], ROAD_PERCENTILE))


ROAD_FROM = 0.05  # of the image height below the focus: where ``road_rate`` reads the road
ROAD_PERCENTILE = 25  # of the static points' rates: the road is their lower bound
PROFILE_FROM = 0.02  # of the image height below the focus: the top of ``road_profile``'s bands
PROFILE_STEP = 1.25  # ratio between the rows that bound one of its bands
ADJACENT_LANES = 3.0  # the road's profile is read out to this many of the ego lane's
# half-widths from its centre: the lane and one more on either side


def _static_rates(field: MotionField, camera, focus, config: DetectionConfig) -> tuple:
    """
    Return every vector's rows below the focus, its rate c_i and whether it is measured.

    ((N,) px, (N,) its radial motion per px from the focus and per row below it, (N,) bool: an
    inlier below the focus whose radial motion exceeds ``moving_sigmas`` of the camera model's
    noise levels).
    """
    rows_below, radius = _about_focus(field, focus)
    radial = np.nan_to_num(camera.radial_px)
    measured = (camera.inliers & (rows_below > 0)
                & (radial > config.moving_sigmas * camera.noise_px))
    rates = radial / np.maximum(radius, 1e-9) / np.maximum(rows_below, 1e-9)
    return rows_below, rates, measured


def road_profile(field: MotionField, camera, focus, rate: float, centre: float, slope: float,
                 config: DetectionConfig):
    """
    Return the road's rate by row as shares of the pair's: ((K,) rows below the focus, (K,)).

    None when the field cannot say. A road that rises ahead (a sag) is nearer than the flat
    road at its rows and expands faster there, one that falls away (a crest) slower: its rate
    c varies with the row. Read as ``road_rate`` reads the whole road (the lower quartile of
    the measured static points' c_i), on the lanes either side of the ego lane (``centre``:
    its column ahead, ``slope``: its half-width per row below the focus, px; the road's
    surface out to ``ADJACENT_LANES`` times that half-width: a grade spans the road's width,
    what stands in the ego lane must not shape the road it is judged against, and the static
    things on the verge beyond, nearer than the road at their rows, would raise it), in bands
    of rows ``PROFILE_STEP`` apart from ``PROFILE_FROM`` of the height below the focus down,
    each with at least ``expansion_vectors`` of them, at the band's median row; as the share
    of ``rate``, the pair's ``road_rate``, within the ``road_share`` band the flat road's model
    allows. A flat road reads 1 in every band; a sag's far bands more.
    """
    if not rate > 0:  # False for nan
        return None
    rows_below, rates, measured = _static_rates(field, camera, focus, config)
    column = np.abs(field.prev_points[:, 0] - centre)
    measured &= (column > slope * rows_below) & (column <= ADJACENT_LANES * slope * rows_below)
    top = PROFILE_FROM * field.image_size[1]
    if not measured.any() or not top > 0:
        return None
    rows, shares, lowest = [], [], rows_below[measured].max()
    while top <= lowest:
        band = measured & (rows_below >= top) & (rows_below < top * PROFILE_STEP)
        if band.sum() >= config.expansion_vectors:
            rows.append(float(np.median(rows_below[band])))
            shares.append(float(np.percentile(rates[band], ROAD_PERCENTILE)) / rate)
        top *= PROFILE_STEP
    if not rows:
        return None
    share = max(config.road_share, 1e-9)
    return np.array(rows), np.clip(shares, share, 1.0 / share)


def road_on_profile(rows_below: np.ndarray, road: np.ndarray, profile) -> np.ndarray:
    """Return the road's motion ``road`` at ``rows_below`` on a ``road_profile`` (None: flat)."""
    return road if profile is None else road * np.interp(rows_below, *profile)


def _about_focus(field: MotionField, focus) -> tuple:
    """
    Return where the road's expansion about the focus is read, for every vector.

    ((N,) rows of each vector's start below the focus of expansion, (N,) distance of its
    midpoint from the focus, px).
    """
    rows_below = field.prev_points[:, 1] - focus[1]
    radius = np.hypot(*(0.5 * (field.prev_points + field.cur_points) - focus).T)
    return rows_below, radius


def _road_motion(field: MotionField, focus, rate: float):
    """
    Return the road's expected motion at each vector's row.

    ((N,) rows below the focus, (N,) distance from the focus, (N,) the road's radial motion
    seen at each vector's row at ``road_rate`` rate, px) of a field.
    """
    rows_below, radius = _about_focus(field, focus)
    return rows_below, radius, rate * np.maximum(rows_below, 0.0) * radius


def slower_than_road(field: MotionField, camera, focus, rate: float, chained: np.ndarray,
                     config: DetectionConfig) -> np.ndarray:
    """
    Return (N,) bool: vectors below the horizon that expand slower than the road under them.

    Slower means by less than ``road_share`` of the road under them (``road_rate``), less
    ``moving_sigmas`` noise levels, where the road itself moves by more than twice that, each
    summed along the vector's chain (``chained``: ``RadialChains`` sums, this pair's last): a
    vehicle keeping pace (no motion where the road beside it expands) or closing in at well
    under the ego car's speed. No static point is slower than the road; the share absorbs the
    flat-road model's error (a sloping or banked road, a horizon off the FOE's row), which
    grows with the motion. Judged only while this pair has a road rate (``rate``); the road's
    motion compared is the one summed in ``chained``.
    """
    if not np.isfinite(rate):
        return np.zeros(len(field), bool)
    rows_below, _ = _about_focus(field, focus)
    radial, expected = chained[:, ROAD_RADIAL], chained[:, ROAD]
    limit = chained_limit(chained, config, road=True)
    return (camera.usable & np.isfinite(camera.radial_px)
            & (rows_below > ROAD_FROM * field.image_size[1]) & (expected > 2 * limit)
            & (radial < config.road_share * expected - limit))


def upright_in_path(field: MotionField, camera, focus, rate: float, in_path: np.ndarray,
                    chained: np.ndarray, config: DetectionConfig) -> np.ndarray:
    """
    Return (N,) bool: vectors in the ego car's path that expand much faster than the road.

    The vectors in the path (``in_path``) below the horizon that expand faster than the road
    seen at their row by more than 1 / ``road_share``, plus ``moving_sigmas`` noise levels,
    each summed along the vector's chain (``chained``: ``RadialChains`` sums, this pair's
    last): the upper part of something standing on the road ahead,
    stopped or moving, as a point at height H of an upright object at depth Z sees the road at
    its row at depth Z h / (h - H) (h: the camera's height). What stands in the path is what a
    forward-collision warning is about, whether it moves or not. Judged only while this pair
    has a road rate (``rate``); the road's motion compared is the one summed in ``chained``.
    """
    if not np.isfinite(rate) or in_path is None:
        return np.zeros(len(field), bool)
    rows_below, _ = _about_focus(field, focus)
    radial, expected = chained[:, ROAD_RADIAL], chained[:, ROAD]
    limit = chained_limit(chained, config, road=True)
    return (camera.usable & np.isfinite(camera.radial_px) & in_path & (rows_below > 0)
            & (radial > expected / max(config.road_share, 1e-9) + limit))


FOOT_STEP = 1.1  # ratio between the foot rows tried by ``standing_in_lane``
WINDOW_SHARE = 0.5  # of the lane's half-width a window reaches either side of its centre
STANDING_VECTORS = 3  # a thing in the lane stands at least as low as this many of its own
# evidence's vectors reach (a stray vector or two does not move it)


@dataclass(frozen=True)
class LaneVectors:
    """
    One pair's vectors as the lane pooling reads them, or the lane's corners tracked across it.

    A pair's: ``lane_vectors``; the tracked corners: ``lane_tracks``, no index into a field and
    size 0. The decisive, usable vectors below the focus of expansion; motion as rates per
    second, so that pairs of any span pool. Of a pooled pair only its vectors are read, the
    latest pair's ``size``, ``index``, ``road_rate`` and ``ladder`` too.
    """

    size: int  # vectors in the pair's field
    index: np.ndarray  # (M,) their indices in it
    rows_below: np.ndarray  # (M,) px below the focus
    offset: np.ndarray  # (M,) px right of the straight lane's centre
    radius: np.ndarray  # (M,) px from the focus (a track's: between its ends', at read_at)
    radial: np.ndarray  # (M,) motion away from the focus, px/s
    road: np.ndarray  # (M,) the road's radial motion at their rows, px/s
    noise: np.ndarray  # (M,) their noise (``cue_noise_px``), px/s
    road_rate: float  # the road's expansion per second and per px below the focus
    ladder: tuple  # (first, last) foot rows below the focus the windows reach down to, px
    current: bool = False  # seen where they are now (tracked into the current frame)
    profiled: bool = False  # ``road`` read on the pair's ``road_profile`` (not the flat road)


def path_bend(yaw_px: float, rate: float) -> float:
    """
    Return how the ego car's path bends: its offset from the straight lane times rows, px rows.

    A car turning at a constant yaw rate w drives a circle of radius V / w; at depth Z its path
    lies Z^2 w / (2 V) to the side of its heading, seen f Z w / (2 V) px from the focus's
    column. On a flat road Z = f h / b at b rows below the focus, and V / (f h) is the road's
    ``rate``, so at the depth of row b the path is ``yaw_px`` / (2 ``rate``) / b px right of the
    straight lane's centre (``yaw_px``: f w, px; both per frame, or both per pair). Anything
    standing at that depth, its roof as much as its foot, is that far off too. 0 without a yaw
    or a road rate.
    """
    if not (np.isfinite(rate) and rate > 0 and np.isfinite(yaw_px)):
        return 0.0
    return float(yaw_px) / (2.0 * rate)


def path_yaw_px(camera, config: DetectionConfig) -> float:
    """
    Return a pair's evidence of the car's yaw, px.

    The camera's, where it is ``moving_sigmas`` standard errors from none (a straight drive's
    noise would swing the path's far end).
    """
    return camera.yaw_px if abs(camera.z_yaw) >= config.moving_sigmas else 0.0


def lane_vectors(field: MotionField, camera, focus, rate: float, centre: float, pair_s: float,
                 config: DetectionConfig,
                 profile: Optional[tuple] = None) -> Optional[LaneVectors]:
    """
    Return a pair's ``LaneVectors`` (None without a road rate or a known pair span).

    ``rate``: the pair's ``road_rate``; ``centre``: the lane's centre column ahead of a straight
    drive, px; ``pair_s``: the time the pair spans; ``profile``: its ``road_profile``, on which
    the road's motion is read (None: the flat road).
    """
    if not np.isfinite(rate) or rate <= 0 or not pair_s > 0:
        return None
    rows_below, radius, road = _road_motion(field, focus, rate)
    noise = cue_noise_px(field, camera)
    radial = camera.radial_px
    index = np.flatnonzero(camera.usable & np.isfinite(radial) & (rows_below > 0)
                           & decisive_matches(field, config))
    per_s = 1.0 / pair_s
    height = field.image_size[1]
    return LaneVectors(len(field), index, rows_below[index],
                       field.prev_points[index, 0] - centre, radius[index],
                       radial[index] * per_s,
                       road_on_profile(rows_below[index], road[index], profile) * per_s,
                       noise[index] * per_s, rate * per_s, lane_ladder(height, focus),
                       profiled=profile is not None)


def lane_ladder(height: int, focus) -> tuple:
    """Return the (first, last) foot rows below the focus the lane's windows reach down to, px."""
    return max(0.02 * height, 2.0), height - focus[1]


def straight_from(bend: float, slope: float) -> float:
    """
    Return the row below the focus from which the straight lane holds a turning car's path, px.

    The path lies ``bend`` / F off the straight lane's centre at the depth of row F
    (``path_bend``): within the windows' reach (``WINDOW_SHARE`` ``slope`` F: half the lane's
    half-width) from F = sqrt(|bend| / (``WINDOW_SHARE`` ``slope``)) down. 0 going straight.
    """
    return float(np.sqrt(abs(bend) / max(WINDOW_SHARE * slope, 1e-12)))


def lane_feet(ladder) -> np.ndarray:
    """Return the foot rows below the focus ``standing_in_lane`` tries, in ``FOOT_STEP`` steps."""
    first, last = ladder
    feet = [first]
    while feet[-1] * FOOT_STEP <= last:
        feet.append(feet[-1] * FOOT_STEP)
    return np.array(feet if first <= last else [], np.float64)


def standing_in_lane(recent, slope: float, config: DetectionConfig, bend: float = 0.0) -> tuple:
    """
    Return what stands in the ego lane, closing in: the latest pair's vectors of it, its extent.

    ((N,) bool over the latest pair's vectors; (left, top, right, foot) of the evidence where it
    is now, px right of the straight lane's centre and below the focus, or None when nothing
    stands or fewer than ``expansion_vectors`` of its vectors are where they are now).

    ``recent``: the ``LaneVectors`` of the pairs pooled, the latest last; ``slope``: the lane's
    half-width per row below the focus, px; ``bend``: the ego path's ``path_bend``, px rows (0:
    straight ahead). A lead car sits at the focus of expansion, where each
    of its vectors moves well under the per-vector limit until it is close; pooled, its vectors
    tell. For each foot row F below the focus (a ladder of ``FOOT_STEP``) the window is what a
    car standing there covers: from the focus down to F, half the lane's width about its centre.
    A turning car's path leaves the straight lane near the focus (``bend`` / F off its centre at
    the depth of row F): windows, and evidence standing (see below), above the row where it
    leaves half the lane's half-width are not read (a turn heads for what its path passes by).
    Its vectors, over the pairs pooled, are fitted two ways: as road (each within a band about
    the road's motion at its own row: ``road_rate`` shaped by its pair's ``road_profile``, so
    that a sag ahead is road, within ``lane_road_share``, the band need only hold the profile's
    error; where a pair had no profile, the flat road within ``road_share``) and as one
    upright surface closing in (radial motion s r about the focus, one s for all: constant
    time to contact over the pool). The window stands when the upright fit explains its vectors
    better by ``moving_sigmas`` noise levels (a likelihood ratio, each vector's part truncated
    at ``moving_sigmas`` noise levels, s fitted on the vectors within that of the window's median
    rate), and s is ``moving_sigmas`` standard errors above 1 / ``lane_ttc_s`` (what is reached
    within that; far static structure closes in more slowly). The vectors returned are the
    latest pair's in the window the upright fit explains best, from the top of its evidence
    down and between the evidence's outermost columns: the car from its roof down to about
    where it stands, not the road beside it. A window whose evidence would not fit in the lane
    at the row where it stands is far structure beside the road, not something in the lane:
    near the focus a close car's roof and a far pole's base share rows. A static thing closing
    at s stands on row s / the latest road rate; a lead car closing more slowly than static
    structure there stands lower, and its evidence reaches down towards its foot: it stands
    on the lower of that row and the row ``STANDING_VECTORS`` (3) of its own evidence reach
    down to, the vectors the upright fit explains (a stray vector or two, or the near road's,
    which fits neither, do not move it; nor does how much more of a car's texture is at its
    roof than at its bumper; static structure's own evidence lies above s / rate, where it
    stands). The pooled pairs' errors are taken as independent: each pair's vectors start at
    keypoints detected afresh in its first frame and are polished on their own, so two pairs'
    vectors do not share an end (the lane's corners tracked across the pool, ``lane_tracks``,
    share the pool's first and last frames with its pairs, but not their keypoints or their
    matching).
    """
    latest = recent[-1]
    members, extent = np.zeros(latest.size, bool), None
    pooled = {name: np.concatenate([getattr(pair, name) for pair in recent])
              for name in ('rows_below', 'offset', 'radius', 'radial', 'road', 'noise')}
    # where the evidence is now: the latest pair's and the tracked corners' places, not the
    # earlier pairs' (the car has grown since)
    pooled['now'] = np.concatenate([np.full(len(pair.radial), pair.current or pair is latest)
                                    for pair in recent])
    # the band about the road: narrower where a pair read it on its profile
    pooled['share'] = np.concatenate([
        np.full(len(pair.radial), config.lane_road_share if pair.profiled else config.road_share)
        for pair in recent])
    # A vector is in every window whose foot row is at least its entry row: the windows
    # nest, each the vectors up to its foot in this order.
    entry = np.maximum(pooled['rows_below'],
                       np.abs(pooled['offset']) / max(WINDOW_SHARE * slope, 1e-12))
    order = np.argsort(entry, kind='stable')
    entry = entry[order]
    rows, offset, radius, radial, road, noise, now, share = (pooled[name][order] for name in (
        'rows_below', 'offset', 'radius', 'radial', 'road', 'noise', 'now', 'share'))
    column = np.abs(offset)
    latest_at = order - (len(order) - len(latest.radial))  # index into latest, < 0: earlier
    share = np.maximum(share, 1e-9)
    off_road = np.maximum.reduce([np.zeros(len(radial)), radial - road / share,
                                  share * road - radial])
    least_closing = 1.0 / config.lane_ttc_s
    sigmas = config.moving_sigmas
    nearest = straight_from(bend, slope)  # nearer the focus a turn heads for what it passes by
    best, tried = -np.inf, 0
    for foot in lane_feet(latest.ladder):
        count = int(np.searchsorted(entry, foot, side='right'))
        if foot < nearest or count < config.expansion_vectors or count == tried:
            continue
        tried = count
        r, v, n = radius[:count], radial[:count], noise[:count]
        # one s for the window, fitted on the vectors near the median's (a vector that keeps
        # still where the road races, an overlay or a car alongside, must not pull it)
        s = float(np.median(v / np.maximum(r, 1e-9)))
        near = np.abs(v - s * r) <= sigmas * n
        if near.sum() < config.expansion_vectors:
            continue
        precision = n[near] ** -2.0
        weight = float(np.sum(r[near] ** 2 * precision))  # s's information
        s = float(np.sum(r[near] * v[near] * precision)) / weight
        # errors in noise levels, truncated: no vector weighs in by more than moving_sigmas
        road_error, upright_error = (off_road[:count] / n) ** 2, ((v - s * r) / n) ** 2
        ratio = float(np.minimum(road_error, sigmas ** 2).sum()
                      - np.minimum(upright_error, sigmas ** 2).sum())
        # A static thing closing at s stands on row s / rate, a car closing more slowly lower,
        # as low as a few of its own evidence's vectors reach (what the one upright surface
        # explains, not a vector of the near road that fits neither): the evidence must fit in
        # the lane there, and the lane must hold the path there. Far structure beside the road
        # (a pole's base near the focus) does not; a car in the lane whose evidence reaches
        # towards its foot does.
        evidence = road_error > upright_error
        beside = False
        if evidence.any():
            stands_at = s / latest.road_rate
            own = evidence & near
            if own.sum() >= STANDING_VECTORS:  # rows grow downwards: the 3rd largest
                stands_at = max(stands_at, float(np.sort(rows[:count][own])[-STANDING_VECTORS]))
            beside = (stands_at < nearest
                      or column[:count][evidence].max() > slope * stands_at)
        if (not beside and ratio >= sigmas ** 2 and ratio > best
                and (s - least_closing) * np.sqrt(weight) >= sigmas):
            best = ratio
            side, top = offset[:count][evidence], rows[:count][evidence]
            placed = now[:count][evidence]
            extent = None if placed.sum() < config.expansion_vectors else (
                float(side[placed].min()), float(top[placed].min()),
                float(side[placed].max()), float(top[placed].max()))
            # the latest pair's vectors where the evidence is: from its top row down to the
            # foot, between its outermost columns (the car, not the road beside it)
            inside = ((offset[:count] >= side.min()) & (offset[:count] <= side.max())
                      & (rows[:count] >= top.min()))
            window_latest = latest_at[:count][inside]
            members[:] = False
            members[latest.index[window_latest[window_latest >= 0]]] = True
    return members, extent


def lane_box(extent, centre: float, focus, points: np.ndarray, shape):
    """
    Return the box (x0, y0, x1, y1) of what stands in the lane, px, within a frame of ``shape``.

    ``extent``: ``standing_in_lane``'s (left, top, right, foot) about the straight lane's centre
    column ``centre`` and the focus; ``points``: (M, 2) the latest pair's vectors of it (their
    ends), which it holds too.
    """
    left, top, right, foot = extent
    corners = np.array([[centre + left, focus[1] + top], [centre + right, focus[1] + foot]])
    x0, y0, x1, y1 = points_box(np.vstack([corners,
                                           np.asarray(points, np.float64).reshape(-1, 2)]))
    height, width = shape
    return (int(np.clip(x0, 0, width - 1)), int(np.clip(y0, 0, height - 1)),
            int(np.clip(x1, 1, width)), int(np.clip(y1, 1, height)))
