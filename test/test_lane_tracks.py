"""Tests of the ego lane's corners tracked across the lane pool (core/lane_tracks.py)."""
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from syba_ros.core.detection_config import DetectionConfig
from syba_ros.core.lane_tracks import tracked_lane_vectors
from syba_ros.core.monitor import MonitorConfig
from syba_ros.bench.monitor import rear_end_replay

FOCUS = (320.0, 180.0)
SLOPE = 0.5 * 0.7 * 640 / 180  # the lane's half-width per row below the focus, 640x360
FRAMES, SPAN_S = 5, 0.2  # five pairs at 25 fps


def texture(seed=3):
    """Return a 640x360 frame of blurred blobs: corners everywhere, no repeats."""
    rng = np.random.default_rng(seed)
    image = cv2.resize(rng.uniform(0, 255, (45, 80)).astype(np.float32), (640, 360),
                       interpolation=cv2.INTER_CUBIC)
    return np.clip(cv2.GaussianBlur(image, (0, 0), 1.5), 0, 255).astype(np.uint8)


def about_focus(matrix):
    """Return ``matrix`` (of focus-centred coordinates) in px."""
    shift = np.array([[1, 0, FOCUS[0]], [0, 1, FOCUS[1]], [0, 0, 1]], np.float64)
    return shift @ np.asarray(matrix, np.float64) @ np.linalg.inv(shift)


def camera(shift=(0.0, 0.0), noise=0.1):
    """Return a pair's camera model stand-in: its rotation moves every point by ``shift``."""
    return SimpleNamespace(noise_px=noise, misplaced_share=0.0, yaw_px=0.0, z_yaw=0.0,
                           focal_flow_px=lambda points: np.zeros(len(points)),
                           rotational_flow=lambda points: np.tile(shift, (len(points), 1)))


def tracks(matrix, rate, cameras=None, config=DetectionConfig(lane_corners=200)):
    earlier = texture()
    current = cv2.warpPerspective(earlier, np.asarray(matrix, np.float64), (640, 360), flags=cv2.INTER_CUBIC,
                                  borderMode=cv2.BORDER_REFLECT)
    return tracked_lane_vectors(earlier, current, cameras or [camera()] * FRAMES, FOCUS, rate,
                                FOCUS[0], SLOPE, SPAN_S, FRAMES, config)


def test_tracks_read_the_road_and_an_upright_surface_at_their_per_frame_rates():
    """
    Test the rates a span's tracks report, against exact warps of one frame.

    The road: a flat road 1.5 m below a camera at 50 km/h (rate 7.6e-4 a frame and px below
    the focus) takes a row b below the focus to b / (1 - 5 rate b) over five frames; each
    track's motion is then exactly the road's at its earlier row, which 30 rows below the
    focus and further is an eighth and more above five times one pair's. An upright surface approached from 1.1 times the
    distance: every point 1.1 times as far from the focus, the surface's s = (1 - 1 / 1.1) / 5
    a frame; a track reads s r.
    """
    rate = 7.6e-4
    road = tracks(about_focus([[1, 0, 0], [0, 1, 0], [0, -FRAMES * rate, 1]]), rate)
    assert road is not None and len(road.radial) >= 30
    near = road.rows_below > 30  # tracked this far: the road 30 rows below grows by an eighth
    assert near.sum() >= 10
    error = road.radial - road.road
    assert np.median(np.abs(error)) <= 0.05 * np.median(road.road[near])
    first_order = rate * road.rows_below * (road.radius - road.radial * SPAN_S) * FRAMES / SPAN_S
    assert np.median(road.road[near] / first_order[near]) >= 1.1  # the span's own, not 5 pairs'
    upright = tracks(about_focus(np.diag([1.1, 1.1, 1.0])), rate)
    s = (1 - 1 / 1.1) / FRAMES
    rates = upright.radial / upright.radius * SPAN_S / FRAMES
    assert np.median(np.abs(rates - s)) <= 0.05 * s
    # the noise a track is judged with: at least the field's own, per second of the span
    assert (upright.noise >= 0.1 / SPAN_S - 1e-9).all()
    assert upright.road_rate == pytest.approx(rate * FRAMES / SPAN_S)


def test_tracks_take_the_rotation_out_and_keep_to_the_lane():
    """
    Test that the pairs' rotation is taken out and only the lane below the focus is tracked.

    Five pairs each turning the view by 1.5 px to the right: the frame shifted by 7.5 px moves
    no track radially once the rotation is taken out, and by up to the shift without it.
    """
    shifted = [[1, 0, 7.5], [0, 1, 0], [0, 0, 1]]
    turned = tracks(shifted, 7.6e-4, [camera((1.5, 0.0))] * FRAMES)
    assert np.abs(turned.radial * SPAN_S).max() <= 0.3
    unturned = tracks(shifted, 7.6e-4)
    assert np.percentile(np.abs(unturned.radial * SPAN_S), 90) >= 3.0
    assert (turned.rows_below > 0).all()
    assert (np.abs(turned.offset) <= 0.5 * SLOPE * (360 - FOCUS[1]) + 8).all()


def test_no_tracks_without_a_road_rate_a_span_or_corners_to_track():
    """Test the cases that give no tracks: no road rate, no span, the option off, a blank frame."""
    identity = np.eye(3)
    assert tracks(identity, float('nan')) is None
    assert tracks(identity, 0.0) is None
    assert tracks(identity, 7.6e-4, config=DetectionConfig(lane_corners=0)) is None
    blank = np.full((360, 640), 128, np.uint8)
    assert tracked_lane_vectors(blank, blank, [camera()], FOCUS, 7.6e-4, FOCUS[0], SLOPE, 0.04,
                                1, DetectionConfig(lane_corners=100)) is None
    assert tracked_lane_vectors(texture(), texture(), [camera()], FOCUS, 7.6e-4, FOCUS[0], SLOPE,
                                0.0, 1, DetectionConfig(lane_corners=100)) is None


@pytest.mark.slow
def test_tracking_the_lane_warns_of_a_stopped_car_earlier_and_never_of_one_keeping_pace():
    """
    Test the rear-end replays at 100 km/h with the lane tracked across the pool.

    The stopped lead is 16 px wide 2 s before contact: pooled pairs find it about a second
    before contact; tracked across the pool, its corners find it a third of a second or more
    earlier. The lead at the ego speed never warns.
    """
    tracked = MonitorConfig(lane_corners=100)
    first = rear_end_replay('stationary', 100.0, tracked)[0]
    assert first >= rear_end_replay('stationary', 100.0)[0] + 0.3
    assert rear_end_replay('same_speed', 100.0, tracked)[2] == 0
