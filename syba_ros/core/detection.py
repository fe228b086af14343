"""
Moving-object candidates from two aligned frames and the motion field.

``detect`` combines the cues of ``difference``, ``background`` (a still camera) and
``motion_cues`` into ``boxes``, with the parameters of ``detection_config``.
See docs/monitoring.md, "Vehicle surrounding monitoring", item 2 (Detection), and
"Design notes: core/detection.py".
"""
from dataclasses import dataclass

import numpy as np

from .alignment import Alignment, residual_vectors
from .background import BackgroundModel, camera_is_still, still_foreground
from .boxes import (absorb, Box, components, count_inside, grow_upwards, merge_overlapping,
                    needs_strong_evidence, points_box, support_needed)
from .detection_config import DetectionConfig
from .difference import difference_mask
from .motion_cues import (expansion_support, lane_box, moving_evidence, receding_boxes,
                          receding_mask, standing_in_lane, static_parallax)
from .motion_field import MotionField


def uses_camera_model(camera, focus, still: bool) -> bool:
    """
    Whether a pair is judged against its camera model (a moving camera with a valid one).

    Its vectors are judged against the static scene's geometry and its difference is taken
    below the horizon only (``horizon_row``).
    """
    return camera is not None and camera.ok and focus is not None and not still


def horizon_row(focus, height: int) -> int:
    """Return the first row a moving camera's difference is taken on: the focus of expansion's."""
    return int(np.clip(np.floor(focus[1]), 0, height))


@dataclass(frozen=True)
class Detections:
    boxes: list  # boxes.Box
    difference_mask: np.ndarray  # uint8 HxW, 255 = changed (after morphology)
    threshold: float  # the gray-level threshold used
    camera_still: bool
    outlier_mask: np.ndarray  # (N,) bool over the field's vectors


def lane_candidate(field: MotionField, lane, focus, shape, config: DetectionConfig) -> tuple:
    """
    Return what stands in the ego lane: (N,) bool of this pair's vectors, its box, its own.

    ``lane``: as ``detect`` takes it (None: not pooled). The box (x0, y0, x1, y1) px, None when
    nothing stands. With the lane's corners tracked into this frame and at least
    ``expansion_vectors`` of the evidence where it is now, it is that evidence's extent
    (``lane_box``): a far car's tracked corners hold its parts that this pair matched no vector
    on, and the box is a candidate of its own (``own``) where no difference touches it. Else
    the box of this pair's vectors of it, which only joins the candidates it touches.
    """
    standing = np.zeros(len(field), bool)
    if lane is None or config.lane_ttc_s <= 0:
        return standing, None, False
    recent, slope, centre, bend = lane
    standing, extent = standing_in_lane(recent, slope, config, bend)
    if extent is not None and any(pair.current for pair in recent):
        return standing, lane_box(extent, centre, focus, field.cur_points[standing], shape), True
    return standing, points_box(field.cur_points[standing]) if standing.any() else None, False


def detect(current: np.ndarray, warped_previous: np.ndarray, valid: np.ndarray,
           field: MotionField, alignment: Alignment, config: DetectionConfig = None,
           focus=None, residual=None, still=None, background: BackgroundModel = None,
           camera=None, road=float('nan'), in_path: np.ndarray = None,
           lane: tuple = None, radial_history: np.ndarray = None,
           pair_s: float = float('nan'), colour: np.ndarray = None) -> Detections:
    """
    Return the candidate boxes of things that move against the background.

    How the cues combine for a still and a moving camera: docs/monitoring.md, item 2
    (Detection).

    ``focus``: the focus of expansion (x, y) px of a forward-moving camera, or None.
    ``residual``: (N, 2) the field's residuals against the background (accumulated over
    several pairs by ``ResidualChains``); by default this pair's. ``still``: whether the camera
    is still, if the caller already knows. ``background``: a still camera's model, used (and
    updated) only while the camera is still. ``camera``: the pair's ``CameraMotion``; with it
    a moving camera's vectors are judged against the static scene's epipolar geometry
    (``static_scene_departures``; ``moving_evidence`` keeps what is unambiguous) and the road's
    plane (``slower_than_road``, at ``road``:
    the ``road_rate`` of this pair, or of recent ones when this one cannot say) instead of
    the homography, and the difference is taken only below the horizon, where the road's
    plane models the scene. ``in_path``: (N,) bool, the vectors in the ego car's path, where
    anything standing on the road is evidence (``upright_in_path``); ``lane``: (the
    ``LaneVectors`` of the pairs pooled, this one's last; the ego lane's half-width per row
    below the focus; the straight lane's centre column; the ego path's ``path_bend``), where
    the vectors of a window are pooled to find what stands in it (``standing_in_lane``), boxed
    by their evidence's extent when the lane's corners are tracked (``lane_corners``).
    ``radial_history``: (N, 7) the ``motion_cues.RadialChains`` sums of the earlier pairs of
    each vector's chain, which the radial cues add to this pair's (None: this pair alone).
    ``pair_s``: the pair's span, s (nan: unknown), at which a still camera's model learns
    its ghosts away. ``colour``: the current frame in colour (uint8 HxWx3) of a still camera,
    whose model then takes the vehicles' shadows out of their silhouettes; None: gray only.
    """
    config = (config or DetectionConfig()).validate()
    model = uses_camera_model(camera, focus, still)
    if model:
        horizon = horizon_row(focus, valid.shape[0])
        valid = valid.copy()
        valid[:horizon] = 0  # above the horizon the road's plane models nothing
    mask, threshold = difference_mask(current, warped_previous, valid, config)
    if residual is None:
        residual = residual_vectors(field, alignment.homography)
    if still is None:
        still = camera_is_still(field, alignment, config.still_motion)
    stands, own = None, False  # what stands in the ego lane: its box, a candidate of its own
    if model:
        across, towards, slower, upright = moving_evidence(field, camera, focus, road,
                                                           in_path, config, radial_history)
        standing, stands, own = lane_candidate(field, lane, focus, mask.shape, config)
        outlier_mask = across | towards | slower | upright | standing
        # boxed by their vectors alike: no difference shows a pace-keeper, one ahead near the
        # focus of expansion changes too little between two frames, and above the horizon no
        # difference is taken (nothing static moves towards the focus there either: the upper
        # body of a lorry or a bus passing close)
        receding = towards | slower | upright | standing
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
        silhouettes = still_foreground(current, valid, mask, threshold, background, config,
                                       pair_s, colour)
        if silhouettes is not None:
            # Whole silhouettes need no grouping: that joins a difference's fragments, and
            # would join neighbouring cars too.
            mask, group_size = silhouettes, 1
    rows = components(mask, config.min_area, group_size)
    support = count_inside(field.cur_points[outlier_mask], rows, config.outlier_margin)
    inside = count_inside(field.cur_points, rows, config.outlier_margin)
    keep = np.ones(len(rows), bool) if still else (
        (support >= support_needed(rows, model, focus, config))
        & (support >= config.min_outlier_share * np.maximum(inside, 1)))
    if not still and focus is not None:
        expanding, rows = expansion_support(rows, field, alignment.homography, focus, config)
        keep |= expanding
        # A vehicle the homography aligned (or the difference missed) boxed by its receding
        # vectors; where it overlaps a candidate they are one object.
        rows = merge_overlapping(np.vstack([rows[keep], receding_boxes(
            field.cur_points[receding], config, mask)]))
        if stands is not None:  # what stands in the lane is one object, in fragments
            # tracked across the pool, its evidence is a box of its own
            rows = absorb(rows, stands, mask if own else None)
        keep = np.ones(len(rows), bool)
        if model:
            # thin, elongated or sky-high boxes need much stronger evidence, judged on what
            # the difference and the vectors below the horizon found; then the vehicle is
            # followed up above the horizon, where no difference is taken (climbing as far
            # as receding vectors group)
            strong = needs_strong_evidence(rows, focus[1], config)
            rows = grow_upwards(rows, field.cur_points[outlier_mask], focus[1],
                                config.receding_group * mask.shape[1])
        support = count_inside(field.cur_points[outlier_mask | receding], rows,
                               config.outlier_margin)
        if model:
            keep = ~strong | (support >= config.strong_evidence * config.min_outlier_vectors)
    boxes = [Box(int(x), int(y), int(w), int(h), int(area), int(n))
             for (x, y, w, h, area), n in zip(rows[keep].tolist(), support[keep].tolist())]
    return Detections(boxes, mask, threshold, still, outlier_mask)
