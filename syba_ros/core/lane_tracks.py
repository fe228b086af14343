"""
Corners of the ego lane tracked across the lane pool's span: a long baseline for a lead car.

A lead car far ahead sits at the focus of expansion, where one pair moves each of its points by
a tenth of a pixel. Pooling the pairs of the last ``lane_pool_s`` adds independent vectors, so
the evidence grows with the square root of the pairs; one match across the whole span moves
each point by all of it for one match's noise, so it grows with the pairs themselves. See
docs/monitoring.md, "Tracking the lane across the pool".
"""
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from .boxes import inside_boxes
from .camera_motion import robust_spread
from .contact import ContactTimes, UNKNOWN_CONTACT
from .detection_config import DetectionConfig
from .images import lucas_kanade
from .motion_cues import (expansion_contact_times, lane_feet, lane_ladder, LaneVectors,
                          reads_contact, road_on_profile, straight_from, WINDOW_SHARE)

LK_WINDOW = 7  # px square: a car 15 px wide far ahead holds a few such windows
LK_LEVELS = 2  # pyramid levels above the frame: the near road moves tens of px over a span
LK_ITERATIONS = 30
QUALITY = 0.01  # of the strongest corner's response: the weakest corner taken
MIN_DISTANCE_PX = 3.0
CROP_MARGIN = 8  # px about the lane's box: beyond the corner response's reach
LK_REACH = 32  # px about it: further than Lucas-Kanade follows with these windows and levels
ACROSS_TRACKS = 5  # fewest tracks near the focus whose spread across its lines is read


def lane_region(shape, focus, centre: float, slope: float, bend: float):
    """
    Return (top, bottom, left, right) px of the box the lane's windows cover, or None.

    The union of the windows ``standing_in_lane`` reads: each window of foot F reaches from the
    focus down to F, half the lane's half-width at F either side of ``centre``, so the widest,
    the last foot's, holds them all; none when the straight lane holds a turning car's path
    from no foot of the ladder on (``straight_from``).
    """
    height, width = shape
    feet = lane_feet(lane_ladder(height, focus))
    if not len(feet) or feet[-1] < straight_from(bend, slope):
        return None
    reach = WINDOW_SHARE * slope * feet[-1]
    top = max(int(np.floor(focus[1])) + 1, 0)
    bottom = int(min(np.floor(focus[1] + feet[-1]) + 1, height))
    left = int(max(np.ceil(centre - reach), 0))
    right = int(min(np.floor(centre + reach) + 1, width))
    if top >= bottom or left >= right:
        return None
    return top, bottom, left, right


@dataclass(frozen=True)
class LaneTracks:
    """The lane's corners tracked across a span: as the pool reads them, and as points."""

    vectors: LaneVectors
    start: np.ndarray  # (M, 2) px in the span's first frame
    end: np.ndarray  # (M, 2) px in the current frame
    moved: np.ndarray  # (M, 2) px, the motion over the span less the rotation
    focus: tuple  # (x, y) px: the focus of expansion in the span's first frame
    span_s: float
    focus_row: float  # px, the current frame's focus row: the corners are taken below it

    def contact_times(self, box, config: DetectionConfig) -> ContactTimes:
        """
        Return the times to contact the tracks now in ``box`` (x, y, w, h) allow.

        ``expansion_contact_times`` over the span: one match over it moves a far car by all of
        it, where a pair's vectors say little (unknown when too few are in the box, or with
        ``expansion_k`` 0: off, as ``box_contact_times``). They span what they can of the box:
        its part below the focus row, where they are taken (a van's or a bus's box rises
        above it).
        """
        if not reads_contact(config):
            return UNKNOWN_CONTACT
        inside = inside_boxes(self.end, [box])[0]
        x, y, width, height = box[:4]
        top = max(y, self.focus_row)
        return expansion_contact_times(self.start[inside], self.moved[inside], self.focus,
                                       self.span_s, config,
                                       (x, top, width, max(y + height - top, 0.0)))


def span_flows(cameras, point) -> list:
    """Return each pair's rotational flow at ``point`` (x, y) px, the span's first pair first."""
    point = np.asarray(point, np.float64).reshape(1, 2)
    return [camera.rotational_flow(point)[0] for camera in cameras]


def first_focus(cameras, focus) -> np.ndarray:
    """
    Return the focus of expansion of the span's whole motion, in its first frame, px.

    ``focus``: the last pair's, which its camera model fits about its vectors' midpoints. A
    pitch is the camera's own (the car keeps to the road): it moves the focus with the scene,
    by every earlier pair's rotation and half the last one's. A yaw is the car's (it drives
    where it heads): each pair's focus stays at the heading's column, and the span's chord
    through a turn lies half the turn from the first heading. Read along rows and columns.
    """
    flows = span_flows(cameras, focus)
    total = sum(flows, np.zeros(2))
    return np.asarray(focus, np.float64) - np.array([0.5 * total[0],
                                                     total[1] - 0.5 * flows[-1][1]])


def across_level(start: np.ndarray, moved: np.ndarray, focus) -> float:
    """
    Return the tracks' noise as their motion across the lines through the focus shows it, px.

    ``start``: (M, 2) px where each track starts; ``moved``: (M, 2) its motion over the span
    without the rotation; ``focus``: the span's focus of expansion in its first frame. The
    static scene and a lead car closing in move along the line through the focus and their
    start, so off it a track moves by its error alone (and the error of the focus): the robust
    spread of that about 0, of the half of the tracks that start nearest the focus, where a lead
    car is (the near road's texture changes more over a span, and the road's band absorbs its
    errors there); chosen by where they start, not by how far they move, which holds the error
    measured. 0 (nothing measured) with fewer than ``ACROSS_TRACKS`` of them. It grows with the
    span, not with the frame rate: over 0.32 s a track on a lead car errs by about 0.18 px
    whether the span holds 8 pairs or 16, while a pair's noise halves from 25 to 50 fps.
    """
    line = start - np.asarray(focus, np.float64)
    radius = np.hypot(*line.T)
    line /= np.maximum(radius, 1e-9)[:, None]
    across = line[:, 0] * moved[:, 1] - line[:, 1] * moved[:, 0]
    measured = np.isfinite(across)
    nearest = measured & (radius <= np.median(radius[measured])) if measured.any() else measured
    if nearest.sum() < ACROSS_TRACKS:
        return 0.0
    return robust_spread(across[nearest], centre=0.0)


def span_lane_vectors(start: np.ndarray, end: np.ndarray, cameras, focus, rate: float,
                      centre: float, span_s: float, frames: float, noise_px: float,
                      height: int, read_at: float = 0.5, profile=None) -> LaneTracks:
    """
    Return the tracks from ``start`` to ``end`` (M, 2) px across a span as ``LaneTracks``.

    Those where the road moves by at most ``LK_REACH`` over the span: beyond, Lucas-Kanade
    cannot have followed the road, and a track that kept still there is as likely stuck as on
    something keeping pace (the pairs' vectors read that near road).

    ``cameras``: the ``CameraMotion`` of every pair of the span; their rotational flow is taken
    out, and the flow each misplaces adds in full to the track's noise, with the tracks' level:
    ``noise_px`` or, when more, what the tracks nearest the focus move across the lines through
    the focus (``across_level``).
    ``focus``: the current pair's focus of expansion; the span's motion without the rotation is
    read about the focus of the span's whole motion in its first frame (``first_focus``).
    ``rate``: the road's expansion per frame and per px below
    the focus. The motion is reported as rates per second over ``span_s``: radial motion
    r1 - r0, the road's read at each track's earlier row, ``rate`` b0 r1 ``frames``, and the
    radius (1 - u) r1 + u r0, u = ``read_at``. A flat road takes b0 to b1 = b0 / (1 - frames
    rate b0), so that is exactly its motion, and an upright surface approached at a constant
    speed moves by s ((1 - u) r1 + u r0) over the span, s = V / Z at the fraction u of it
    (1 / r runs linearly in time): the pool's centre, where its pairs, each read about its
    midpoints at its own middle, read it on the whole; a span as long as the pool's has it at
    its middle, 0.5. The pooling's two models hold across the span without a first-order
    error (over 0.2 s at 100 km/h the road 10 m ahead grows by a half). Rows are the current
    point's below ``focus``, columns right of ``centre``. ``profile``: the current pair's
    ``road_profile``, on which the road is read at those current rows (None: the flat road).
    """
    focus = np.asarray(focus, np.float64)
    span_focus = first_focus(cameras, focus)
    midpoints = 0.5 * (start + end)
    # where the translation alone took each point
    derotated = end - sum(camera.rotational_flow(midpoints) for camera in cameras)
    radius = np.hypot(*(derotated - span_focus).T)
    road = rate * (start[:, 1] - span_focus[1]) * radius * frames
    # where the road moves further over the span than Lucas-Kanade follows (the near road), a
    # track that kept still may be one that stuck on it: none is read there
    followed = road <= LK_REACH
    start, end, midpoints, derotated, radius, road = (
        values[followed] for values in (start, end, midpoints, derotated, radius, road))
    misplaced = sum(camera.misplaced_share * camera.focal_flow_px(midpoints)
                    for camera in cameras)
    outward = (derotated - span_focus) / np.maximum(radius, 1e-9)[:, None]
    radial = np.einsum('ij,ij->i', derotated - start, outward)
    level = max(noise_px, across_level(start, derotated - start, span_focus))
    per_s = 1.0 / span_s  # the span's motion as a rate per second
    rows_below = end[:, 1] - focus[1]
    vectors = LaneVectors(
        size=0, index=np.zeros(0, int), rows_below=rows_below, offset=end[:, 0] - centre,
        radius=(1.0 - read_at) * radius + read_at * np.hypot(*(start - span_focus).T),
        radial=radial * per_s, road=road_on_profile(rows_below, road, profile) * per_s,
        noise=np.hypot(level, misplaced) * per_s, road_rate=rate * frames * per_s,
        ladder=lane_ladder(height, focus), current=True, profiled=profile is not None)
    return LaneTracks(vectors, start, end, derotated - start, tuple(span_focus), span_s,
                      float(focus[1]))


def tracked_lane_vectors(earlier: np.ndarray, current: np.ndarray, cameras, focus,
                         rate: float, centre: float, slope: float, span_s: float,
                         frames: float, config: DetectionConfig, bend: float = 0.0,
                         read_at: float = 0.5, profile=None) -> Optional[LaneTracks]:
    """
    Return the ego lane's corners of ``earlier`` tracked into ``current`` (``LaneTracks``).

    ``cameras``: the ``CameraMotion`` of every pair between the two frames; ``rate``: the road's
    expansion per frame and per px below the focus (``road_rate``); ``centre`` and ``slope``:
    the straight lane's centre column and half-width per row below the focus, px; ``span_s``
    and ``frames``: the time and the frames between the two frames; ``bend``: the ego path's
    ``path_bend``; ``read_at``: the fraction of the span where the lane pool's centre lies;
    ``profile``: the current pair's ``road_profile`` (both ``span_lane_vectors``). Corners are
    taken where a window of the lane pooling is read (``lane_region``, where the span's
    rotation had that lane in ``earlier``), tracked by pyramidal Lucas-Kanade from where the
    rotation took them, and back; a track that does not come back to within
    ``moving_sigmas`` of the field's noise levels of its start is lost, and
    the median round trip of the others over sqrt 2 (at least the field's noise, which holds
    the camera model's error) is the least noise of each (``span_lane_vectors``). None without a
    camera model for every pair, a road rate, a span, a finite focus, ``lane_corners`` or a
    window to read (a turn), or a corner tracked where the road can be followed.
    """
    if not (cameras and all(camera is not None for camera in cameras)
            and np.isfinite(rate) and rate > 0 and span_s > 0 and frames > 0
            and np.isfinite(focus).all() and config.lane_corners > 0):
        return None
    # the scene moved by every pair's whole rotation since the first frame
    turn = sum(span_flows(cameras, focus), np.zeros(2))
    region = lane_region(earlier.shape[:2], np.asarray(focus, np.float64) - turn,
                         centre - turn[0], slope, bend)
    if region is None:
        return None
    top, bottom, left, right = region
    # the corners of the windows' box only (a frame's whole response costs ten times more), the
    # box grown so that its border does not reach the corners inside
    height, width = current.shape[:2]
    cy, cx = max(top - CROP_MARGIN, 0), max(left - CROP_MARGIN, 0)
    mask = np.zeros((min(bottom + CROP_MARGIN, height) - cy,
                     min(right + CROP_MARGIN, width) - cx), np.uint8)
    mask[top - cy:bottom - cy, left - cx:right - cx] = 255
    corners = cv2.goodFeaturesToTrack(
        np.ascontiguousarray(earlier[cy:cy + mask.shape[0], cx:cx + mask.shape[1]]),
        config.lane_corners, QUALITY, MIN_DISTANCE_PX, mask=mask, blockSize=3)
    if corners is None:
        return None
    # tracked within the box grown by what Lucas-Kanade can follow and the rotation moved it:
    # its pyramids cost less
    reach = LK_REACH + int(np.ceil(np.abs(turn).max()))
    y0, x0 = max(top - reach, 0), max(left - reach, 0)
    x1 = min(right + reach, width)
    offset = np.array([x0, y0], np.float64)
    corners = corners + np.array([cx - x0, cy - y0], np.float32)
    # each corner sought where the span's rotation took it (and back): Lucas-Kanade follows
    # the rest, which a turn of more than about 12 px over the span would otherwise exceed
    rotated = sum(camera.rotational_flow(corners.reshape(-1, 2) + offset) for camera in cameras)
    earlier, current = (np.ascontiguousarray(image[y0:, x0:x1]) for image in (earlier, current))
    corners = corners.reshape(-1, 2)
    ahead, found = lucas_kanade(earlier, current, corners, corners + rotated, LK_WINDOW,
                                LK_LEVELS, LK_ITERATIONS)
    back, returned = lucas_kanade(current, earlier, ahead, ahead - rotated, LK_WINDOW,
                                  LK_LEVELS, LK_ITERATIONS)
    start = corners.astype(np.float64) + offset
    ahead = ahead.astype(np.float64) + offset
    round_trip = np.hypot(*(back + offset - start).T)
    field_noise = max(camera.noise_px for camera in cameras)
    kept = (found & returned
            & (round_trip <= config.moving_sigmas * field_noise)
            & (ahead[:, 1] > focus[1]))  # below the focus, as the pairs' lane vectors
    if not kept.any():
        return None
    # one way's error: the round trip's over sqrt 2, its median over the tracks kept
    level = max(float(np.median(round_trip[kept])) / np.sqrt(2.0), field_noise)
    tracks = span_lane_vectors(start[kept], ahead[kept], cameras, focus, rate, centre, span_s,
                               frames, level, height, read_at, profile)
    return tracks if len(tracks.start) else None
