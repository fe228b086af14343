"""Tests of the ego lane's corners tracked across the lane pool (core/lane_tracks.py)."""
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from syba_ros.bench.monitor import rear_end_replay
from syba_ros.core.detection_config import DetectionConfig
from syba_ros.core.lane_tracks import lane_region, span_lane_vectors, tracked_lane_vectors
from syba_ros.core.monitor import MonitorConfig
from syba_ros.core.motion_cues import lane_box, lane_feet, lane_ladder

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
    current = cv2.warpPerspective(earlier, np.asarray(matrix, np.float64), (640, 360),
                                  flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
    tracked = tracked_lane_vectors(earlier, current, cameras or [camera()] * FRAMES, FOCUS, rate,
                                   FOCUS[0], SLOPE, SPAN_S, FRAMES, config)
    return None if tracked is None else tracked.vectors


def test_a_span_is_read_exactly_as_the_road_and_an_upright_surface_move_across_it():
    """
    Test ``span_lane_vectors`` on exact points: the road, an upright surface, a turn.

    Five frames at rate c = 7.6e-4: a road point b0 rows below the focus reaches
    b1 = b0 / (1 - 5 c b0), every coordinate about the focus scaled alike; its reported motion
    is the road's to the last digit (a first-order model would be off by up to a half at the
    bottom). An upright surface approached from 1.1 times the distance scales by 1.1: each point
    reads s r1, s = (1 - 1 / 1.1) / 5 a frame, and bounds the time to contact at 2 s. The pairs
    turn the view, the points and the focus alike: the rotation is taken out and the motion read
    about where the focus was (about the current one, the turn would pass for expansion). The
    last pair's camera model gives its focus at its vectors' midpoints, half its turn before
    the current frame; rows and columns are the current point's about that focus.
    """
    rate = 7.6e-4
    rng = np.random.default_rng(1)
    start = np.column_stack([rng.uniform(200, 440, 50), rng.uniform(185, 280, 50)])
    about = start - FOCUS
    grown = 1.0 / (1.0 - FRAMES * rate * about[:, 1])
    road_end = FOCUS + about * grown[:, None]
    # the pairs turn the view by `shift` each: the points and the focus of expansion with them
    shift = np.array([0.8, -0.3])
    turned_end, turned_focus = road_end + FRAMES * shift, np.add(FOCUS, (FRAMES - 0.5) * shift)
    road = span_lane_vectors(start, turned_end, [camera(shift)] * FRAMES, turned_focus, rate,
                             FOCUS[0], SPAN_S, FRAMES, 0.1, 360).vectors
    np.testing.assert_allclose(road.radial, road.road, rtol=1e-9)
    assert (grown > 1.3).any()  # the near road: first order would be far off there
    np.testing.assert_allclose(road.rows_below, turned_end[:, 1] - turned_focus[1])
    np.testing.assert_allclose(road.offset, turned_end[:, 0] - FOCUS[0])
    # read about the current focus, the turn's 4 px would pass for expansion
    unturned = span_lane_vectors(start, turned_end, [camera(shift)] * FRAMES, np.array(FOCUS),
                                 rate, FOCUS[0], SPAN_S, FRAMES, 0.1, 360)
    assert np.abs(unturned.vectors.radial - unturned.vectors.road).max() > 1.0 / SPAN_S
    np.testing.assert_allclose(road.noise, 0.1 / SPAN_S)
    # what each pair's model misplaces (a share of the flow that depends on the focal length)
    # is alike from pair to pair: five pairs misplacing 0.2 px each add 1 px to the noise
    misplacing = SimpleNamespace(**{**vars(camera(shift)), 'misplaced_share': 0.5,
                                    'focal_flow_px': lambda points: np.full(len(points), 0.4)})
    loose = span_lane_vectors(start, turned_end, [misplacing] * FRAMES, turned_focus, rate,
                              FOCUS[0], SPAN_S, FRAMES, 0.1, 360).vectors
    np.testing.assert_allclose(loose.noise, np.hypot(0.1, 1.0) / SPAN_S)
    np.testing.assert_allclose(loose.radial, road.radial)
    upright_end = FOCUS + 1.1 * about + FRAMES * shift
    upright_tracks = span_lane_vectors(start, upright_end, [camera(shift)] * FRAMES,
                                       turned_focus, rate, FOCUS[0], SPAN_S, FRAMES, 0.1, 360)
    upright = upright_tracks.vectors
    s = (1 - 1 / 1.1) / FRAMES
    np.testing.assert_allclose(upright.radial / upright.radius * SPAN_S / FRAMES, s, rtol=1e-9)
    assert upright.road_rate == pytest.approx(rate * FRAMES / SPAN_S)
    # 1.1 times nearer over 0.2 s at a constant speed: contact 2 s after the span's end, which
    # the tracks in a box bound exactly; a box holding too few of them cannot say
    config = DetectionConfig()
    assert upright_tracks.least_time_to_contact((0, 0, 640, 360), config) == pytest.approx(2.0)
    assert np.isnan(upright_tracks.least_time_to_contact((0, 0, 5, 5), config))
    assert np.isnan(upright_tracks.least_time_to_contact((0, 0, 640, 360),
                                                         DetectionConfig(expansion_k=0.0)))


def test_the_lane_region_covers_every_window_read():
    """
    Test that corners are sought wherever a window of the lane pool is read.

    Each foot F of the ladder: the window from the focus down to F, half the lane's half-width
    either side of its centre, lies inside the region, which holds nothing above the focus. A
    turn whose path leaves the straight lane at every foot leaves nothing to read.
    """
    top, bottom, left, right = lane_region((360, 640), FOCUS, FOCUS[0], SLOPE, 0.0)
    feet = lane_feet(lane_ladder(360, FOCUS))
    assert top == int(FOCUS[1]) + 1 and bottom == int(FOCUS[1] + feet[-1]) + 1
    for foot in lane_feet(lane_ladder(360, FOCUS)):
        half = 0.5 * SLOPE * foot
        assert left <= np.ceil(FOCUS[0] - half) and np.floor(FOCUS[0] + half) < right
        assert FOCUS[1] + foot < bottom
    assert lane_region((360, 640), FOCUS, FOCUS[0], SLOPE, 1e6) is None


def test_a_lane_box_holds_the_evidence_and_its_vectors_within_the_frame():
    """Test ``lane_box``: the extent about the lane's centre and focus, the vectors, clipped."""
    box = lane_box((-10.0, 2.0, 12.0, 30.0), 320.0, FOCUS, np.array([[305.0, 200.0]]), (360, 640))
    assert box == (305, 182, 333, 211)
    assert lane_box((-400.0, 2.0, 12.0, 300.0), 320.0, FOCUS, np.zeros((0, 2)),
                    (360, 640)) == (0, 182, 333, 360)


def test_tracks_read_the_road_and_an_upright_surface_at_their_per_frame_rates():
    """
    Test tracking on exact warps of one textured frame: the road and an upright surface.

    The flat road of 50 km/h (rate 7.6e-4) warped over five frames, and the frame scaled by 1.1
    about the focus (an upright surface approached from 1.1 times the distance): Lucas-Kanade
    across the span finds corners down to 30 rows below the focus and more, and the tracks
    read the road's motion and the surface's s = (1 - 1 / 1.1) / 5 a frame, each to within a
    twentieth in the median.
    """
    rate = 7.6e-4
    road = tracks(about_focus([[1, 0, 0], [0, 1, 0], [0, -FRAMES * rate, 1]]), rate)
    assert road is not None and len(road.radial) >= 30
    near = road.rows_below > 30  # tracked this far: the road 30 rows below grows by an eighth
    assert near.sum() >= 10
    error = road.radial - road.road
    assert np.median(np.abs(error)) <= 0.05 * np.median(road.road[near])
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


def test_a_pitching_view_keeps_the_corners_just_below_the_focus():
    """
    Test that corners are sought where the lane was in the span's first frame.

    An upright surface 1.1 times nearer at the span's end, the view pitched down by 8 px over
    the five pairs: corners taken about the current focus would miss the rows just below the
    focus in the first frame, where a far lead car is (12 tracks there instead of 44); about
    where the pitch had the focus then, as many are tracked as without the pitch, at the
    surface's rate.
    """
    rate, grow = 7.6e-4, about_focus(np.diag([1.1, 1.1, 1.0]))
    near = {}
    for pitch in (0.0, 8.0):
        current = cv2.warpPerspective(texture(), np.array([[1, 0, 0], [0, 1, pitch], [0, 0, 1]])
                                      @ grow, (640, 360), flags=cv2.INTER_CUBIC,
                                      borderMode=cv2.BORDER_REFLECT)
        step = (0.0, pitch / FRAMES)
        focus = (FOCUS[0], FOCUS[1] + (FRAMES - 0.5) * step[1])  # the last pair's, mid-pair
        tracked = tracked_lane_vectors(texture(), current, [camera(step)] * FRAMES, focus, rate,
                                       FOCUS[0], SLOPE, SPAN_S, FRAMES,
                                       DetectionConfig(lane_corners=1000)).vectors
        near[pitch] = int((tracked.rows_below <= 12).sum())
        rates = tracked.radial / tracked.radius * SPAN_S / FRAMES
        assert np.median(np.abs(rates - (1 - 1 / 1.1) / FRAMES)) <= 0.05 * (1 - 1 / 1.1) / FRAMES
    assert near[0.0] >= 30 and near[8.0] >= 0.9 * near[0.0]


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

    The stopped lead is 16 px wide 2 s before contact: the pooled pairs alone (``lane_corners``
    0) find it about a second before contact; tracked across the pool, its corners find it a
    third of a second or more earlier. The lead at the ego speed never warns.
    """
    first = rear_end_replay('stationary', 100.0)[0]
    assert first >= rear_end_replay('stationary', 100.0, MonitorConfig(lane_corners=0))[0] + 0.3
    assert rear_end_replay('same_speed', 100.0)[2] == 0
