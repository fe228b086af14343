"""
Corners of the ego lane tracked across the lane pool's span: a long baseline for a lead car.

A lead car far ahead sits at the focus of expansion, where one pair moves each of its points by
a tenth of a pixel. Pooling the pairs of the last ``lane_pool_s`` adds independent vectors, so
the evidence grows with the square root of the pairs; one match across the whole span moves
each point by all of it for one match's noise, so it grows with the pairs themselves. See
docs/monitoring.md, "Tracking the lane across the pool".
"""
from typing import Optional

import cv2
import numpy as np

from .detection_config import DetectionConfig
from .motion_cues import LaneVectors, path_centre

LK_WINDOW = (7, 7)  # px: a car 15 px wide far ahead holds a few such windows
LK_LEVELS = 2  # pyramid levels above the frame: the near road moves tens of px over a span
QUALITY = 0.01  # of the strongest corner's response: the weakest corner taken
MIN_DISTANCE_PX = 3.0


def tracked_lane_vectors(earlier: np.ndarray, current: np.ndarray, cameras, focus,
                         rate: float, centre: float, slope: float, span_s: float,
                         frames: float, config: DetectionConfig,
                         yaw_px: float = 0.0) -> Optional[LaneVectors]:
    """
    Return the ego lane's corners of ``earlier`` tracked into ``current`` as ``LaneVectors``.

    ``cameras``: the ``CameraMotion`` of every pair between the two frames; their rotational
    flow is taken out, and the flow each misplaces adds in full to a track's noise. ``rate``:
    the road's expansion per frame and per px below the focus (``road_rate``); ``centre`` and
    ``slope``: the lane's centre column and half-width per row below the focus, px; ``span_s``
    and ``frames``: the time and the frames between the two frames; ``yaw_px``: the car's yaw a
    frame, which bends the lane along its path. Corners are taken where a
    window of the lane pooling can reach (below the focus, within the widest window's
    half-width of the path ``path_centre`` bends the lane to), tracked by pyramidal
    Lucas-Kanade and back; a track that does not come back to within ``moving_sigmas`` of the
    field's noise levels of its start is lost, and the median round trip of the others over
    sqrt 2 (at least the field's noise) is the noise of each. Each track's motion is reported
    as a per-frame rate about its current point, read at its earlier row: radius r1, radial
    motion (r1 - r0) / frames. A flat road then moves by exactly ``rate`` times its earlier row
    times r1 a frame, and an upright surface approached at a constant speed by s r1, s = V / Z
    at the earlier frame: the pooling's two models hold across the span without a first-order
    error (over 0.2 s at 100 km/h the road 10 m ahead grows by a half). None without a corner
    tracked, a road rate or a span.
    """
    if not (np.isfinite(rate) and rate > 0 and span_s > 0 and frames > 0
            and config.lane_corners > 0):
        return None
    height, width = current.shape[:2]
    rows = np.arange(height, dtype=np.float64)[:, None] - focus[1]
    columns = np.abs(np.arange(width, dtype=np.float64)[None, :]
                     - path_centre(rows, centre, yaw_px, rate))
    where = ((rows > 0) & (columns <= 0.5 * slope * (height - focus[1]))).astype(np.uint8) * 255
    corners = cv2.goodFeaturesToTrack(earlier, config.lane_corners, QUALITY, MIN_DISTANCE_PX,
                                      mask=where, blockSize=3)
    if corners is None:
        return None
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    ahead, found, _ = cv2.calcOpticalFlowPyrLK(earlier, current, corners, None,
                                               winSize=LK_WINDOW, maxLevel=LK_LEVELS,
                                               criteria=criteria)
    back, returned, _ = cv2.calcOpticalFlowPyrLK(current, earlier, ahead, None,
                                                 winSize=LK_WINDOW, maxLevel=LK_LEVELS,
                                                 criteria=criteria)
    start, end = corners.reshape(-1, 2).astype(np.float64), ahead.reshape(-1, 2).astype(np.float64)
    midpoints = 0.5 * (start + end)
    rotation = sum(camera.rotational_flow(midpoints) for camera in cameras)
    misplaced = sum(camera.misplaced_share * camera.focal_flow_px(midpoints)
                    for camera in cameras)
    round_trip = np.hypot(*(back.reshape(-1, 2) - start).T)
    # a track lost: it does not come back to within the field's own noise limit
    field_noise = max(camera.noise_px for camera in cameras)
    kept = ((found.ravel() == 1) & (returned.ravel() == 1)
            & (round_trip <= config.moving_sigmas * field_noise))
    if not kept.any():
        return None
    # one way's error: the round trip's over sqrt 2, its median over the tracks kept; at
    # least the field's own noise against the camera model, which holds the model's error
    level = max(float(np.median(round_trip[kept])) / np.sqrt(2.0), field_noise)
    noise = np.hypot(level, misplaced)
    if not kept.any():
        return None
    start, end, rotation, noise = start[kept], end[kept], rotation[kept], noise[kept]
    outward = midpoints[kept] - focus
    outward /= np.maximum(np.hypot(*outward.T), 1e-9)[:, None]
    radial = np.einsum('ij,ij->i', end - start - rotation, outward)
    radius = np.hypot(*(end - focus).T)
    rows_below = start[:, 1] - focus[1]
    path = path_centre(end[:, 1] - focus[1], centre, yaw_px, rate)
    per_s = 1.0 / span_s  # the span's motion as a rate per second
    return LaneVectors(0, np.zeros(0, int), rows_below, end[:, 0] - path, radius,
                       radial * per_s, rate * rows_below * radius * frames * per_s,
                       noise * per_s, rate * frames * per_s,
                       (max(0.02 * height, 2.0), height - focus[1]))
