"""
Vehicle surrounding monitoring: alignment -> detection -> tracking -> events, per frame pair.

The facade the CLI, the benchmark and the surround_monitor node share; one flat ``MonitorConfig``
holds every stage's parameters. See docs/monitoring.md, "Vehicle surrounding monitoring".
"""
from collections import deque
from dataclasses import dataclass, replace
from itertools import islice
import math
from typing import Optional

import numpy as np

from .alignment import (Alignment, AlignmentConfig, background_motion, estimate_alignment,
                        warp_previous)
from .background import (BackgroundModel, camera_is_still, scene_keeps_still,
                         still_alignment)
from .config import check, part_of, setting
from .contact import ContactTimes, UNKNOWN_CONTACT
from .detection import detect, Detections, horizon_row, uses_camera_model
from .detection_config import DetectionConfig
from .ego_motion import EgoMotionClassifier, EgoMotionConfig
from .events import (distance_on_road, EventClassifier, EventConfig, lateral_offset,
                     time_to_contact, vectors_allow_contact)
from .images import Gray8, resize_matrix, shrink, shrink_factors, to_gray
from .lane_tracks import tracked_lane_vectors
from .motion_cues import (box_contact_times, decisive_matches, lane_vectors, path_bend,
                          path_yaw_px, radial_terms, RadialChains, reads_contact, ResidualChains,
                          road_profile, road_rate, translates)
from .motion_field import MotionField
from .timing import FrameClock, RecentMedian, RecentValues
from .tracking import Tracker, TrackerConfig


ROAD_MEMORY_S = 1.2  # s a road rate is used for after the field last measured it (30 pairs at
# 25 fps)
HORIZON_S = 0.5  # the range gate's horizon: the median focus row over this long, s
# the ego path's yaw: the median over this long of each pair's significant yaw, s (a car's
# yaw rate changes over seconds, a loose mount's jitter within a fraction of one)
PATH_S = 0.5
MAX_SPAN_PAIRS = 10  # most pairs a moving camera's span (moving_span_s) reaches back
# most pairs the lane's corners are tracked across: lane_track_s (0.32 s) at 60 fps
MAX_TRACK_PAIRS = 20


@dataclass(frozen=True)
class MonitorConfig(AlignmentConfig, DetectionConfig, TrackerConfig, EventConfig,
                    EgoMotionConfig):
    """
    Every knob of the monitor, flat: alignment, detection, tracking and event parameters.

    The node's parameters mirror it; each stage reads its own part (``part``). Longer baselines, so
    that a vehicle moving a pixel a frame (closing in slowly, far ahead) changes enough to show:
    with a still camera the current frame is differenced against the frame ``difference_span``
    pairs back (through the chained homographies), at the price of a box spanning its last
    positions. With a moving camera each pixel below the horizon uses the frame furthest back, up
    to ``moving_span_s`` back, through which the background moved at most ``span_motion`` px (see
    ``SurroundMonitor._reference``), and the outlier vectors that confirm a candidate are judged on
    their residuals summed over the same pairs (``motion_cues.ResidualChains``). That span is
    set in time, so a camera at 50 fps sees as much motion over it as one at 25 fps: in whole
    pairs of the stream's frame period, at least one and at most ``MAX_SPAN_PAIRS``. So is
    ``radial_span_s``, over which the radial cues sum each vector's motion along its chain
    (``motion_cues.RadialChains``; 0, the default: the pair alone).
    """

    difference_span: int = setting(3, 'still camera: pairs back the current frame is '
                                      'differenced against (homographies chained)', 1, 10)
    moving_span_s: float = setting(0.04, 'moving camera: how far back a pixel is differenced '
                                         'against and vector residuals are summed, s, in whole '
                                         'pairs (at least one, at most 10: 0.04 = one pair at '
                                         '25 fps, two at 50)', 0.0, 2.0)
    radial_span_s: float = setting(0.0, 'moving camera with a camera model: the radial cues '
                                        '(towards the focus, slower than the road, standing '
                                        'in the path) judge each vector on its motion summed '
                                        'along its chain over this long, s, in whole pairs '
                                        '(at least one, at most 10; 0 = the pair alone)',
                                   0.0, 2.0)
    warn_after_s: float = setting(0.5, 'a confirmed track warns only once it has been seen '
                                       'this long (its events vote all along), s', 0.0, 10.0)
    slowing_warn_after_s: float = setting(0.2, 'a confirmed track whose event is '
                                               'slowing_ahead and whose vectors allow contact '
                                               'within 1 / min_scale_rate warns once seen this '
                                               'long, if that is shorter than warn_after_s, s',
                                          0.0, 10.0)
    span_motion: float = setting(10.0, 'moving camera: a pixel is differenced against an '
                                       'earlier frame only while the chained background moved '
                                       'at most this far, px', 0.0, 1000.0)
    max_range_m: float = setting(40.0, 'moving camera with a camera model: a vehicle whose box '
                                       'bottom is farther than this on the road is tracked but '
                                       'not reported (slowing_ahead at any range), m (0 = any '
                                       'range)', 0.0, 1000.0)
    camera_height_m: float = setting(1.3, "the camera's height above the road, for max_range_m, "
                                          'm', 0.2, 10.0)

    def validate(self):
        check(self)
        for part in (AlignmentConfig, DetectionConfig, TrackerConfig, EventConfig,
                     EgoMotionConfig):
            self.part(part).validate()
        if self.outlier_threshold < self.ransac_threshold:
            raise ValueError(f'outlier_threshold ({self.outlier_threshold}) must be >= '
                             f'ransac_threshold ({self.ransac_threshold}): a background inlier '
                             f'cannot also be an outlier')
        return self

    def part(self, config_class):
        """Return the stage config made of this config's values for that stage's fields."""
        return part_of(self, config_class)


@dataclass(frozen=True)
class VehicleWarning:
    track_id: int
    event: str
    level: str  # 'WARN' or 'ERROR'
    x: float  # box top-left and size, px
    y: float
    width: float
    height: float
    vx: float  # px/s, box centre (per second, as the event rates: any frame rate alike)
    vy: float
    scale_rate: float  # relative size growth per s (> 0: closing in)
    ttc_s: float  # time to contact from the scale change, nan if unknown
    age: int  # frames since the track was born, rounded


@dataclass(frozen=True)
class MonitorResult:
    status: str  # alignment status: 'ok', 'too_few_vectors', 'degenerate'
    homography: Optional[np.ndarray]  # 3x3 previous -> current, None unless status is 'ok'
    inliers: int
    inlier_ratio: float
    detections: list  # boxes.Box, this pair's candidates after the cue combination
    warnings: list  # VehicleWarning for the confirmed tracks seen this frame
    difference_mask: np.ndarray  # uint8, 255 = changed; at the size worked on (the field's)
    camera_still: bool = False


def unshrunk(result: MonitorResult, factors) -> MonitorResult:
    """
    Return a result worked out on shrunk frames in the px of the frames themselves.

    ``factors``: (sx, sy), shrunk px per px (``images.shrink_factors``). Boxes and velocities
    scale; the homography is conjugated (pixel centres as OpenCV's resize places them); the
    difference mask, and a box's changed area in it, stay at the size worked on.
    """
    sx, sy = factors
    if (sx, sy) == (1.0, 1.0):
        return result

    def box(b):
        return replace(b, x=int(round(b.x / sx)), y=int(round(b.y / sy)),
                       width=max(int(round(b.width / sx)), 1),
                       height=max(int(round(b.height / sy)), 1))

    def warning(w):
        return replace(w, x=w.x / sx, y=w.y / sy, width=w.width / sx, height=w.height / sy,
                       vx=w.vx / sx, vy=w.vy / sy)

    homography = result.homography
    if homography is not None:
        to_shrunk = resize_matrix(factors)
        homography = np.linalg.inv(to_shrunk) @ homography @ to_shrunk
        homography = homography / homography[2, 2]
    return replace(result, homography=homography,
                   detections=[box(b) for b in result.detections],
                   warnings=[warning(w) for w in result.warnings])


class SurroundMonitor:
    def __init__(self, config: MonitorConfig = None):
        self.config = (config or MonitorConfig()).validate()
        self.alignment_config = self.config.part(AlignmentConfig)
        self.detection_config = self.config.part(DetectionConfig)
        self.tracker = Tracker(self.config.part(TrackerConfig))
        self.event_config = self.config.part(EventConfig)
        self.events = EventClassifier(self.event_config)
        self.ego = EgoMotionClassifier(self.config.part(EgoMotionConfig))
        self.reset()

    def reset(self):
        """Forget all tracks (after a stamp jump, a loop, a resolution change)."""
        self.ego.reset()
        self.tracker.reset()
        self.events.reset()
        self._clock = FrameClock()
        self._frame_shape = None
        # (stamp ns, (h, w) of the frame, the size worked on, its gray at that size) of the
        # last update's frame: the previous frame of a pair that continues it
        self._last_gray = None
        self._gray8 = Gray8()
        span = max(self.config.difference_span, MAX_SPAN_PAIRS,
                   MAX_TRACK_PAIRS if self.config.lane_corners else 0)
        # (previous gray, its homography onto the next frame, the pair's camera model, frames)
        self._past = deque(maxlen=span)
        self._chains = ResidualChains(MAX_SPAN_PAIRS)
        self._radial_chains = RadialChains(MAX_SPAN_PAIRS)
        self._lane_pool = RecentValues(self.config.lane_pool_s)  # motion_cues.LaneVectors
        self._lane_tracks = None  # lane_tracks.LaneTracks of this pair, when its pool is tracked
        self._horizon = RecentMedian(HORIZON_S)  # the focus rows of the recent camera models
        self._path_yaw = RecentMedian(PATH_S)  # px a frame (path_yaw_px)
        self._road, self._road_age_s = float('nan'), 0.0  # motion_cues.road_rate, per frame
        self._held_s = math.inf  # s the camera has been still with a moving class (_align)
        self._background = (BackgroundModel(self.config.background_frames,
                                            self.config.background_warmup,
                                            self.config.background_ghost_s)
                            if self.config.background_frames else None)

    @staticmethod
    def _span_pairs(span_s: float, pair_s: float, most: int = MAX_SPAN_PAIRS) -> int:
        """
        Return the pairs ``span_s`` spans at ``pair_s`` s a pair, from 1 to ``most``.

        1 while the frame period is unknown.
        """
        if not pair_s > 0:  # nan before the frame period is known
            return 1
        return int(min(most, max(1, round(span_s / pair_s))))

    def _reference(self, gray, still: bool, first_row: int = 0, pairs: int = 1):
        """
        Return the earlier frames warped onto the current one, and where they have a source.

        A still camera differences against the frame ``difference_span`` pairs back. A moving
        camera takes, per pixel below the horizon, the frame furthest back (up to ``pairs``)
        through which the chained background moved at most
        ``span_motion`` px: far ahead, near the focus of expansion, slow relative motion adds
        up over the pairs; up close, where the road moves fast, chained warps magnify its
        texture and displace a vehicle's ghost, and above the horizon the road's homography
        does not hold static structure (trees, hills), so consecutive frames are used there.
        """
        margin = self.alignment_config.valid_margin
        chained, homography = [], np.eye(3)
        # the frames the lane's tracks keep beyond the difference's are not chained
        needed = self.config.difference_span if still else pairs
        for frame, step, _, _ in islice(reversed(self._past), needed):
            homography = homography @ step
            chained.append((frame, homography / homography[2, 2]))
        if still:
            return warp_previous(*chained[min(self.config.difference_span, len(chained)) - 1],
                                 margin)
        warped, valid = warp_previous(*chained[0], margin, first_row)
        below = np.arange(gray.shape[0])[:, None] >= self.config.horizon * gray.shape[0]
        for frame, homography in chained[1:pairs]:
            further, has_source = warp_previous(frame, homography, margin, first_row)
            use = below & (has_source > 0) & (
                background_motion(homography, gray.shape) <= self.config.span_motion)
            warped[use], valid[use] = further[use], has_source[use]
        return warped, valid

    def _pool_lane(self, vectors, stamp_ns: int):
        """
        Return the ``LaneVectors`` of the pairs of the last ``lane_pool_s``, this one's last.

        None when this pair has none (no road rate, no known frame period): the pool restarts.
        """
        if vectors is None:
            self._lane_pool.clear()
            return None
        return self._lane_pool.update(stamp_ns, vectors, self._clock.period_s)

    def _detect(self, prev_gray, gray, field: MotionField, alignment: Alignment, camera,
                still: bool, focus, baseline: int, pair_s: float, stamp_ns: int,
                colour=None) -> Detections:
        """
        Detect this pair's candidates; ``pair_s`` is its span, s (nan while unknown).

        ``colour``: the current frame in colour at the gray's size, or None.
        """
        self._past.append((prev_gray, alignment.homography, camera, baseline))
        first_row = 0
        if uses_camera_model(camera, focus, still):  # the difference is taken below the horizon
            first_row = (horizon_row(focus, gray.shape[0]) - self.detection_config.blur_size // 2
                         - self.alignment_config.valid_margin)
        pairs = self._span_pairs(self.config.moving_span_s, pair_s)
        warped, valid = self._reference(gray, still, first_row, pairs)
        residual = self._chains.update(field, alignment.homography, pairs)
        if not still and self._background is not None:
            self._background.reset()  # the model holds only while the camera stands still
        road, in_path, lane = float('nan'), None, None
        if camera is not None and not still:
            measured = road_rate(field, camera, focus, self.detection_config)
            if np.isfinite(measured):  # per frame of the stream: pairs may span more
                self._road, self._road_age_s = measured / baseline, 0.0
            elif (self._road_age_s + pair_s <= ROAD_MEMORY_S + 1e-9  # False for nan
                  and translates(camera, self.detection_config)):
                self._road_age_s += pair_s  # too few road vectors this pair: the last rate holds
            else:
                self._road = float('nan')  # none for that long, or the camera only turns
            road = self._road * baseline
            image_size = (gray.shape[1], gray.shape[0])
            offsets = lateral_offset(field.cur_points[:, 0], field.cur_points[:, 1], image_size,
                                     self.event_config)
            in_path = np.abs(offsets) <= 1.0
            # the lane at the bottom row (ego_lane_width) narrows to nothing at the focus
            slope = (0.5 * self.event_config.ego_lane_width * gray.shape[1]
                     / max(gray.shape[0] - focus[1], 1.0))
            centre = self.event_config.vanishing_x * gray.shape[1]
            # the ego path bends with the car's yaw (per frame, as the road's rate)
            bend = path_bend(self._path_yaw.update(
                stamp_ns, path_yaw_px(camera, self.detection_config) / baseline,
                self._clock.period_s), self._road)
            profile = vectors = None
            if self.config.lane_ttc_s > 0:
                profile = road_profile(field, camera, focus, measured, centre, slope,
                                       self.detection_config)
                vectors = lane_vectors(field, camera, focus, road, centre, pair_s,
                                       self.detection_config, profile)
            recent = self._pool_lane(vectors, stamp_ns)
            if recent and len(recent) > 1 and self.config.lane_corners > 0:
                recent = self._track_lane(recent, gray, focus, centre, slope, bend, pair_s,
                                          profile)
            lane = (recent, slope, centre, bend) if recent else None
            # a camera that only turns has no focus to chain radial motion on
            radial_pairs = self._span_pairs(self.config.radial_span_s, pair_s)
            earlier = None
            if radial_pairs > 1 and translates(camera, self.detection_config):
                earlier = self._radial_chains.update(
                    field, radial_terms(field, camera, focus, road), radial_pairs,
                    decisive_matches(field, self.detection_config))
            else:
                self._radial_chains.reset()
        else:
            self._lane_pool.clear()
            self._radial_chains.reset()
            earlier = None
        return detect(gray, warped, valid, field, alignment, self.detection_config, focus,
                      residual, still, self._background, camera, road, in_path, lane, earlier,
                      pair_s, colour)

    def _persistent(self, track, event: str, contact: ContactTimes) -> bool:
        """
        Whether a track has been seen for ``warn_after_s`` (or ``slowing_warn_after_s``).

        A pole, a lane mark or a patch of parallax rarely holds together that long, a vehicle does.
        A forward-collision warning cannot wait as long: at 100 km/h half a second is 14 m. A
        slowing_ahead event whose box's vectors allow contact within ``1 / min_scale_rate``
        (``contact``: the times to contact they allow) has evidence of its own besides the
        box's growth, and waits the shorter of the two. Until the stream's frame period is
        known only a zero wait passes.
        """
        confirmed = (event == 'slowing_ahead' and vectors_allow_contact(
            contact, 1.0 / self.config.min_scale_rate) is True)
        wait = self.config.warn_after_s
        if confirmed:
            wait = min(wait, self.config.slowing_warn_after_s)
        seen_s = (track.last_frame - track.first_frame) * self._clock.period_s
        return wait <= 0 or (np.isfinite(seen_s) and seen_s >= wait - 1e-9)

    def _in_range(self, track, event: str, camera, horizon) -> bool:
        """
        Whether a track stands within ``max_range_m`` on the road, as its box's bottom row says.

        Judged only with a camera model (``horizon``: the median focus row of the last
        ``HORIZON_S``, None without one: a still camera looks at no road ahead of it), on its
        nominal focal length (given or assumed, not a turn's own, which moves between pairs);
        a surround monitor warns of the vehicles around the car, and a box of
        distant traffic near the horizon is several cars joined more often than one.
        ``slowing_ahead`` is reported at any range: a forward-collision warning at highway
        speed needs more than 40 m.
        """
        if self.config.max_range_m <= 0 or horizon is None or event == 'slowing_ahead':
            return True
        _, y, _, h = track.box
        return distance_on_road(y + h, horizon, camera.nominal_intrinsics.fy,
                                self.config.camera_height_m) <= self.config.max_range_m

    def _align(self, field: MotionField, motion: str, camera, focus, pair_s: float) -> tuple:
        """
        Return (the background's Alignment, whether the camera stands still) of a pair.

        With a camera model the camera is still while, in this pair, the median vector of at
        least ``still_cell_share`` of the occupied grid cells stays under ``still_motion``, the
        precision a pixel-wise background model needs (a jolted still camera is not still for
        it; a car filling much of the view is, though the camera model may fit its motion),
        and the ego-motion class (which weighs the recent pairs) is stationary or was so at
        most ``still_hold_s`` ago (a class misled by a vehicle's motion does not cost the
        background model). A still camera's homography is the identity (``still_alignment``);
        a moving camera's is the road's, fitted on the static scene below the horizon. Without
        a model, the homography is fitted on the whole field and its inliers decide, but a
        camera still at most ``still_hold_s`` ago stays still while the scene's cells keep
        still (a car entering the view can leave a pair with no model, and a model started
        over warms up for ``background_warmup`` frames).
        ``pair_s``: the pair's span, s (nan while the frame period is unknown).
        """
        limit = self.detection_config.still_motion
        grid = (self.config.evidence_rows, self.config.evidence_cols)
        share = self.detection_config.still_cell_share
        if camera is None:
            alignment = estimate_alignment(field, self.alignment_config)
            if camera_is_still(field, alignment, limit):
                return alignment, True
            if self._hold_still(scene_keeps_still(field, np.ones(len(field), bool), grid,
                                                  limit, share), pair_s):
                return still_alignment(field, limit), True
            return alignment, False
        keeps_still = scene_keeps_still(field, camera.usable, grid, limit, share)
        if keeps_still and motion == 'stationary':
            self._held_s = 0.0
        elif not self._hold_still(keeps_still, pair_s):
            road = camera.inliers & (field.prev_points[:, 1] > focus[1])
            if road.sum() < self.alignment_config.homography_min_vectors:
                road = None
            return estimate_alignment(field, self.alignment_config, road), False
        return still_alignment(field, limit), True

    def _hold_still(self, keeps_still: bool, pair_s: float) -> bool:
        """
        Whether the camera stays still without a stationary class (``still_hold_s``).

        It does while the scene keeps still and it has been held so for at most that long since
        the class was last stationary with the scene still; once not, only that starts the hold
        again (a stream whose pairs never have a camera model is never held).
        """
        if keeps_still and self._held_s + pair_s <= self.config.still_hold_s + 1e-9:
            self._held_s += pair_s  # False for nan: no hold before the period is known
            return True
        self._held_s = math.inf
        return False

    def _track_lane(self, recent: list, gray, focus, centre: float, slope: float,
                    bend: float, pair_s: float, profile=None) -> list:
        """
        Return the lane pool with its corners tracked across ``lane_track_s``, before its last.

        The span ends on this frame and reaches back over the pool's pairs at least, over
        ``lane_track_s`` when more of the frames kept (``MAX_TRACK_PAIRS`` pairs, or
        ``difference_span``) have a camera model; its tracks are read where the pool's centre
        lies in it (``tracked_lane_vectors``). ``centre``, ``slope``, ``bend``: the straight
        lane's centre column, its half-width per row below the focus, the ego path's
        ``path_bend``; ``pair_s``: this pair's span, s; ``profile``: its ``road_profile``.
        """
        pairs = max(len(recent), self._span_pairs(self.config.lane_track_s, pair_s,
                                                  MAX_TRACK_PAIRS))
        span = list(self._past)[-min(pairs, len(self._past)):]
        modelled = [camera is not None for _, _, camera, _ in span]
        if not all(modelled):  # the pool's pairs all have one: the span starts after the last
            span = span[len(span) - modelled[::-1].index(False):]
        frames = sum(pair_frames for _, _, _, pair_frames in span)
        pooled = sum(pair_frames for _, _, _, pair_frames in span[-len(recent):])
        self._lane_tracks = tracked_lane_vectors(
            span[0][0], gray, [camera for _, _, camera, _ in span], focus, self._road, centre,
            slope, frames * self._clock.period_s, frames, self.detection_config, bend,
            1.0 - 0.5 * pooled / frames, profile=profile)
        if self._lane_tracks is None:
            return recent
        return recent[:-1] + [self._lane_tracks.vectors, recent[-1]]

    def _contact_times(self, field, camera, focus, box, pair_s: float) -> ContactTimes:
        """
        Return the times to contact the motion in a box allows (``ContactTimes``).

        The lane's corners tracked across the pool where enough are in the box (``LaneTracks``:
        a far lead car's corners move by the whole span, a pair's vectors on it by a tenth of
        a pixel, which bounds nothing), else this pair's vectors (``box_contact_times``).
        """
        if self._lane_tracks is not None:
            tracked = self._lane_tracks.contact_times(box, self.detection_config)
            if not np.isnan(tracked.soonest):
                return tracked
        return box_contact_times(field, camera, focus, box, pair_s, self.detection_config)

    def _focus(self, shape, camera):
        """
        Return the focus of expansion.

        The camera model's when it has one, else the configured vanishing point (``vanishing_x``,
        ``horizon``).
        """
        if camera is not None and camera.foe is not None:
            return camera.foe
        height, width = shape
        return (self.config.vanishing_x * width, self.config.horizon * height)

    def _colour_frame(self, image, size):
        """
        Return the frame in colour at ``size`` for a still camera's shadow test, or None.

        None for gray or 16-bit frames, or with no background model or shadow test.
        """
        image = np.asarray(image)
        if (self._background is None or self.detection_config.shadow_darkest >= 1.0
                or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4)):
            return None
        return np.ascontiguousarray(shrink(image, size)[:, :, :3])

    def _break_chain(self):
        """Drop the frames and vector chains the next pair cannot be chained with."""
        self._past.clear()
        self._chains.reset()
        self._radial_chains.reset()
        self._lane_pool.clear()

    def _forget(self):
        """Drop the chains and the background model: the next pair cannot be aligned with them."""
        self._break_chain()
        if self._background is not None:
            self._background.reset()

    def update(self, prev_image, image, field: MotionField, stamp_ns: int,
               previous_stamp_ns: int = None) -> MonitorResult:
        """
        One frame pair: prev_image -> image with the field between them; stamp of image.

        ``previous_stamp_ns`` (prev_image's stamp) says when a pair was skipped: if it is not
        the last update's stamp, the chain of earlier frames and vectors cannot continue into
        this pair (tracks and a still camera's background model carry on). If it is, prev_image
        is the last update's image, and its gray, as worked on then, is used again.
        """
        bits = self._gray8.bits
        gray = to_gray(image)
        if field.image_size == (0, 0):  # rebuilt from a message that did not say: the frames do
            field = replace(field, image_size=(gray.shape[1], gray.shape[0]))
        kept = self._last_gray
        if (kept is not None and previous_stamp_ns is not None and previous_stamp_ns == kept[0]
                and kept[1:3] == (gray.shape, field.image_size)
                and np.shape(prev_image)[:2] == gray.shape):
            prev_gray = kept[3]  # the last update's frame, as it was worked on
        else:
            prev_gray = to_gray(prev_image)
            if gray.shape != prev_gray.shape:
                self.reset()
                raise ValueError(f'frame size changed from {prev_gray.shape[::-1]} to '
                                 f'{gray.shape[::-1]}')
        if not field.made_on(gray.shape):  # its vectors point into other frames
            raise ValueError(f'motion field of {field.image_size[0]}x{field.image_size[1]} '
                             f'frames for {gray.shape[1]}x{gray.shape[0]} images')
        # the frames are worked on at the field's size (the estimator's max_pixels), the results
        # reported in the frames' own px
        factors = shrink_factors(gray.shape, field.image_size)
        raw_shape = gray.shape
        prev_gray, gray = shrink(prev_gray, field.image_size), shrink(gray, field.image_size)
        # the frames are kept (this one for the next pair, the previous one among those a
        # still camera differences against): a caller that refills one buffer must not change
        # them under us
        if np.may_share_memory(prev_gray, prev_image):
            prev_gray = prev_gray.copy()
        if np.may_share_memory(gray, image):
            gray = gray.copy()
        self._gray8.observe(prev_gray)
        self._gray8.observe(gray)
        shrunk = gray  # the next pair converts it again, on the stream's scale then
        prev_gray, gray = self._gray8.convert(prev_gray), self._gray8.convert(gray)
        if self._frame_shape not in (None, gray.shape):
            self.reset()  # a new resolution: no track, frame or vote carries over
        self._frame_shape = gray.shape
        self._last_gray = (stamp_ns, raw_shape, field.image_size, shrunk)
        if self._gray8.bits != bits:
            self._forget()  # the frames kept were made on the stream's narrower 16-bit scale
        if previous_stamp_ns is not None and previous_stamp_ns != self._clock.last_stamp_ns:
            self._break_chain()
        frames = self._clock.tick(stamp_ns)
        period_s = self._clock.period_s  # estimated once, in tick; nan before two frames
        ego = self.ego.update(field, stamp_ns, previous_stamp_ns)
        pair_s = ego.baseline_frames * period_s  # the span of this pair
        camera = ego.camera if ego.camera is not None and ego.camera.ok else None
        focus = self._focus(gray.shape, camera)
        alignment, still = self._align(field, ego.motion, camera, focus, pair_s)
        self._lane_tracks = None  # this pair's, when its lane pool is tracked
        if alignment.ok:
            found = self._detect(prev_gray, gray, field, alignment, camera, still, focus,
                                 ego.baseline_frames, pair_s, stamp_ns,
                                 self._colour_frame(image, field.image_size) if still else None)
            boxes, mask, still = found.boxes, found.difference_mask, found.camera_still
        else:
            self._forget()  # the chain of homographies is broken
            boxes, mask, still = [], np.zeros(gray.shape, np.uint8), False
        for ended in self.tracker.update([(b.x, b.y, b.width, b.height) for b in boxes],
                                         frames, period_s=period_s):
            self.events.drop(ended.track_id)
        image_size = (gray.shape[1], gray.shape[0])
        warnings = []
        # one pair's focus can be tens of rows off (a jolt, a translation the field hardly
        # shows), and near the horizon a row is many metres; a car's horizon moves slowly
        model = uses_camera_model(camera, focus, still)
        vectors_read = model and reads_contact(self.detection_config)
        horizon = (self._horizon.update(stamp_ns, focus[1], self._clock.period_s) if model
                   else None)
        for track in self.tracker.confirmed():
            x, y, w, h = track.box
            # only a box in or near the ego lane can be slowing_ahead or an ERROR
            in_reach = abs(lateral_offset(x + w / 2, y + h, image_size, self.event_config)) <= (
                1 + self.event_config.lane_margin)
            contact = (self._contact_times(field, camera, focus, track.box, pair_s)
                       if in_reach and model else UNKNOWN_CONTACT)
            event = self.events.classify(track, image_size, period_s, contact)
            if (not self._persistent(track, event, contact)
                    or not self._in_range(track, event, camera, horizon)):
                continue
            ttc = time_to_contact(track, period_s)
            level = self.events.level(track.track_id, event, ttc, period_s, contact,
                                      vectors_read)
            warnings.append(VehicleWarning(track.track_id, event, level, x, y, w, h,
                                           track.vx / period_s, track.vy / period_s,
                                           track.scale_rate / period_s, ttc, track.age))
        return unshrunk(MonitorResult(alignment.status, alignment.homography, alignment.inliers,
                                      alignment.inlier_ratio, boxes, warnings, mask, still),
                        factors)
