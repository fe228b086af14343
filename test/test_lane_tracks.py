"""Tests of the ego lane's corners tracked across the lane pool (core/lane_tracks.py)."""
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from syba_ros.bench.monitor import rear_end_replay
from syba_ros.core.detection_config import DetectionConfig
from syba_ros.core.lane_tracks import (across_level, first_focus, lane_region, LK_REACH,
                                       span_lane_vectors, tracked_lane_vectors)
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


def tracks(matrix, rate, cameras=None, config=DetectionConfig(lane_corners=200), focus=FOCUS):
    earlier = texture()
    current = cv2.warpPerspective(earlier, np.asarray(matrix, np.float64), (640, 360),
                                  flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
    tracked = tracked_lane_vectors(earlier, current, cameras or [camera()] * FRAMES, focus, rate,
                                   FOCUS[0], SLOPE, SPAN_S, FRAMES, config)
    return None if tracked is None else tracked.vectors


NEARER = about_focus(np.diag([1.1, 1.1, 1.0]))  # an upright surface 1.1 times nearer


NEARER_RATE = 2 * (1.1 - 1) / (FRAMES * (1.1 + 1))  # V / Z a frame at the span's middle


def assert_reads_the_nearer_surface(vectors):
    """Assert that tracks of ``NEARER`` read its rate at the span's middle to 2.5 %."""
    s = NEARER_RATE  # at the span's first frame it is 4.5 % less
    rates = vectors.radial / vectors.radius * SPAN_S / FRAMES
    assert np.median(np.abs(rates - s)) <= 0.025 * s


def test_a_span_is_read_exactly_as_the_road_and_an_upright_surface_move_across_it():
    """
    Test ``span_lane_vectors`` on exact points: the road, an upright surface, a turn.

    Five frames at rate c = 7.6e-4: a road point b0 rows below the focus reaches
    b1 = b0 / (1 - 5 c b0), every coordinate about the focus scaled alike; its reported motion
    is the road's to the last digit (a first-order model would be off by up to a half at the
    bottom), where the road moves by at most ``LK_REACH`` over the span; no track is read
    where it moves further. An upright surface approached from 1.1 times the distance scales
    by 1.1: each point reads s about its mean radius, s = V / Z at the span's middle (the
    pairs read theirs there), 2 (1.1 - 1) / (5 (1.1 + 1)) a frame, not V / Z at its start,
    (1 - 1 / 1.1) / 5, and read three quarters into the span, V / Z there; and bounds the time
    to contact at 2 s.
    The pairs turn the view: the rotation is taken out and the motion read about the focus of
    the span's motion in its first frame (about the current one, the turn would pass for
    expansion). A pitch moves the focus with the points: the last pair's camera model gives it
    at its vectors' midpoints, 4.5 pairs' pitch on. A yaw turns the car's heading, where each
    pair's focus stays: the span's chord lies half the turn from it, 2.5 pairs' yaw. Rows are the
    current point's below the last pair's focus, columns right of the lane's centre.
    """
    rate = 7.6e-4
    rng = np.random.default_rng(1)
    start = np.column_stack([rng.uniform(200, 440, 50), rng.uniform(185, 280, 50)])
    about = start - FOCUS
    grown = 1.0 / (1.0 - FRAMES * rate * about[:, 1])
    road_end = FOCUS + about * grown[:, None]
    # the pairs turn the view by `shift` each, the points with them; the last pair's focus
    shift = np.array([0.8, -0.3])
    turned_end = road_end + FRAMES * shift
    turned_focus = np.add(FOCUS, [0.5 * FRAMES * shift[0], (FRAMES - 0.5) * shift[1]])
    road_tracks = span_lane_vectors(start, turned_end, [camera(shift)] * FRAMES, turned_focus,
                                    rate, FOCUS[0], SPAN_S, FRAMES, 0.1, 360)
    road = road_tracks.vectors
    # read where the road moves by at most LK_REACH over the span (beyond, a track may be stuck)
    followed = np.hypot(*(road_end - start).T) <= LK_REACH
    assert 0 < followed.sum() < len(start)
    np.testing.assert_allclose(road_tracks.start, start[followed])
    np.testing.assert_allclose(road.radial, road.road, rtol=1e-9)
    assert (grown[followed] > 1.3).any()  # the near road: first order would be far off there
    np.testing.assert_allclose(road.rows_below, turned_end[followed, 1] - turned_focus[1])
    np.testing.assert_allclose(road.offset, turned_end[followed, 0] - FOCUS[0])
    assert not road.profiled
    # read on a profile (the road 1.5 times the flat road's at every row): its road is that
    faster = span_lane_vectors(start, turned_end, [camera(shift)] * FRAMES, turned_focus, rate,
                               FOCUS[0], SPAN_S, FRAMES, 0.1, 360,
                               profile=(np.array([0.0, 200.0]), np.array([1.5, 1.5]))).vectors
    np.testing.assert_allclose(faster.road, 1.5 * road.road)
    assert faster.profiled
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
    np.testing.assert_allclose(upright.radial / upright.radius * SPAN_S / FRAMES, NEARER_RATE,
                               rtol=1e-9)
    # read three quarters into the span (a pool's centre in a longer span): V / Z there
    later = span_lane_vectors(start, upright_end, [camera(shift)] * FRAMES, turned_focus, rate,
                              FOCUS[0], SPAN_S, FRAMES, 0.1, 360, read_at=0.75).vectors
    np.testing.assert_allclose(later.radial / later.radius * SPAN_S / FRAMES,
                               0.1 / FRAMES / (1.1 - 0.75 * 0.1), rtol=1e-9)
    np.testing.assert_allclose(later.road, upright.road)
    assert upright.road_rate == pytest.approx(rate * FRAMES / SPAN_S)
    # 1.1 times nearer over 0.2 s at a constant speed: contact 2 s after the span's end, which
    # the tracks in their box bound exactly; in a box of the whole frame, of which they span
    # less than half, they allow it but do not confirm it; a box holding too few of them
    # cannot say
    config = DetectionConfig()
    (x0, y0), (x1, y1) = upright_tracks.end.min(axis=0) - 1, upright_tracks.end.max(axis=0) + 1
    bounds = upright_tracks.contact_times((x0, y0, x1 - x0, y1 - y0), config)
    assert bounds.soonest == pytest.approx(2.0) and bounds.latest == pytest.approx(2.0)
    frame = upright_tracks.contact_times((0, 0, 640, 360), config)
    assert frame.soonest == pytest.approx(2.0) and frame.latest == float('inf')
    # a box rising twice as far above the focus row as the tracks reach below it (a bus's):
    # the tracks, taken below that row, span its part there
    row = upright_tracks.focus_row
    tall = upright_tracks.contact_times((x0, row - 2 * (y1 - row), x1 - x0, 3 * (y1 - row)),
                                        config)
    assert tall.latest == pytest.approx(2.0)
    assert np.isnan(upright_tracks.contact_times((0, 0, 5, 5), config).soonest)
    assert np.isnan(upright_tracks.contact_times((0, 0, 640, 360),
                                                 DetectionConfig(expansion_k=0.0)).soonest)


def _yaw_camera(yaw: float, f: float = 500.0):
    """Return a pair's camera model stand-in whose rotation is an exact yaw (rad, to the right)."""
    def rotational_flow(points):
        points = np.asarray(points, np.float64).reshape(-1, 2)
        rays = np.column_stack([(points - FOCUS) / f, np.ones(len(points))])
        return _project(rays @ _yawed(yaw), f) - points

    return SimpleNamespace(noise_px=0.1, misplaced_share=0.0, yaw_px=0.0, z_yaw=0.0,
                           focal_flow_px=lambda points: np.zeros(len(points)),
                           rotational_flow=rotational_flow)


def _yawed(angle: float) -> np.ndarray:
    """Return the rotation of a camera yawed by ``angle`` to the right (camera to world)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _project(points: np.ndarray, f: float) -> np.ndarray:
    return FOCUS + f * points[:, :2] / points[:, 2:]


@pytest.mark.parametrize('speed, yaw', [(0.4, 0.014), (1.0, 0.0026)])
def test_a_turning_car_reads_the_road_about_its_span_chord(speed, yaw):
    """
    Test the focus of a turning car's span: half the turn from its heading, not with the scene.

    A car 1.5 m up (f 500 px) drives a circle, 0.4 m and 0.8 deg a frame (a town turn), or 1 m
    and 0.15 deg (a highway bend), five frames; the road's points are projected exactly. Each
    pair's focus stays at the heading's column (the principal point); the span's chord lies half
    the turn from it, where ``first_focus`` puts it (to 0.05 px), and the road read about it
    matches the flat-road model (median 0.03 px over the span; the pairs' flows are summed at
    the tracks' midpoints). Moved with the scene, as a pitch moves it, the focus is 14 px off
    at the town turn and the road 0.9 px (median).
    """
    f, height, frames = 500.0, 1.5, FRAMES
    turn = frames * yaw
    radius = speed / yaw
    centre = np.array([radius * (1 - np.cos(turn)), 0.0, radius * np.sin(turn)])
    rng = np.random.default_rng(2)
    world = np.column_stack([rng.uniform(-4, 4, 400), np.full(400, height),
                             rng.uniform(8, 40, 400)])
    start, end = _project(world, f), _project((world - centre) @ _yawed(turn), f)
    seen = (start[:, 1] > FOCUS[1] + 3) & (np.abs(end[:, 0] - FOCUS[0]) < 320) & (end[:, 1] < 360)
    start, end = start[seen], end[seen]
    rate = centre[2] / (f * height * frames)  # the chord's depth component: the road's rate
    cameras = [_yaw_camera(yaw, f)] * frames
    assert first_focus(cameras, FOCUS)[0] == pytest.approx(FOCUS[0] + f * np.tan(turn / 2),
                                                           abs=0.05)
    errors = {}
    for name, focus in (('heading', FOCUS), ('with the scene', (
            FOCUS[0] + 2.0 * cameras[0].rotational_flow(np.array([FOCUS]))[0, 0], FOCUS[1]))):
        road = span_lane_vectors(start, end, cameras, focus, rate, FOCUS[0], SPAN_S, frames,
                                 0.1, 360).vectors
        errors[name] = np.median(np.abs(road.radial - road.road)) * SPAN_S
    assert errors['heading'] <= 0.05 and errors['with the scene'] >= 5 * errors['heading']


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
    read the road's motion to within a twentieth and the surface's s at the span's middle,
    2 (1.1 - 1) / (5 (1.1 + 1)) a frame, to within a fortieth, in the median.
    """
    rate = 7.6e-4
    road = tracks(about_focus([[1, 0, 0], [0, 1, 0], [0, -FRAMES * rate, 1]]), rate)
    assert road is not None and len(road.radial) >= 30
    near = road.rows_below > 30  # tracked this far: the road 30 rows below grows by an eighth
    assert near.sum() >= 10
    error = road.radial - road.road
    assert np.median(np.abs(error)) <= 0.05 * np.median(road.road[near])
    upright = tracks(NEARER, rate)
    assert_reads_the_nearer_surface(upright)
    # the noise a track is judged with: at least the field's own, per second of the span
    assert (upright.noise >= 0.1 / SPAN_S - 1e-9).all()
    assert upright.road_rate == pytest.approx(rate * FRAMES / SPAN_S)


def test_the_tracks_level_is_what_those_near_the_focus_move_across_its_lines():
    """
    Test ``across_level`` on tracks that move along the lines through the focus, and across.

    400 tracks starting 5-60 px from the focus, each moving 0.5-20 px outwards plus a normal
    error of 0.25 px across the line through the focus and its start: the level is that error
    (to 10 %); the half starting furthest out erring by 5 px across (the near road's texture
    over a span) leaves it so; without an error it is 0, and so with too few tracks to read
    (a non-finite track is not read). ``span_lane_vectors`` takes it as the tracks' noise where
    it is more than the floor given, not below that floor, and after the pairs' rotation is
    taken out (each pair turning the view by (0.3, -0.2) px, the span by five times that).
    """
    rng = np.random.default_rng(5)
    angle = rng.uniform(0, 2 * np.pi, 400)
    outward = np.column_stack([np.cos(angle), np.sin(angle)])
    across = np.column_stack([-outward[:, 1], outward[:, 0]])
    speed = rng.uniform(0.5, 20.0, 400)
    error = rng.normal(0.0, 0.25, 400)
    moved = outward * speed[:, None] + across * error[:, None]
    distance = rng.uniform(5.0, 60.0, 400)
    start = np.array(FOCUS) + outward * distance[:, None]
    assert across_level(start, moved, FOCUS) == pytest.approx(0.25, rel=0.1)
    wild = np.where(distance > np.median(distance), rng.normal(0.0, 5.0, 400), error)
    assert across_level(start, outward * speed[:, None] + across * wild[:, None],
                        FOCUS) == pytest.approx(0.25, rel=0.1)
    assert across_level(start, outward * speed[:, None], FOCUS) == pytest.approx(0.0, abs=1e-12)
    assert across_level(start[:8], moved[:8], FOCUS) == 0.0  # 4 nearest the focus: too few
    broken = moved.copy()
    broken[0] = np.nan
    assert across_level(start, broken, FOCUS) == pytest.approx(0.25, rel=0.1)
    # as the tracks' noise, over SPAN_S, without a rotation and with one
    read = span_lane_vectors(start, start + moved, [camera()] * FRAMES, FOCUS, 7.6e-4,
                             FOCUS[0], SPAN_S, FRAMES, 0.1, 360).vectors
    assert np.median(read.noise) * SPAN_S == pytest.approx(0.25, rel=0.1)
    floor = span_lane_vectors(start, start + moved, [camera()] * FRAMES, FOCUS, 7.6e-4,
                              FOCUS[0], SPAN_S, FRAMES, 0.5, 360).vectors
    assert np.median(floor.noise) * SPAN_S == pytest.approx(0.5)
    turning = [camera((0.3, -0.2))] * FRAMES
    first = first_focus(turning, FOCUS)
    turned = first + outward * distance[:, None]
    read = span_lane_vectors(turned, turned + moved + FRAMES * np.array([0.3, -0.2]), turning,
                             FOCUS, 7.6e-4, FOCUS[0], SPAN_S, FRAMES, 0.1, 360).vectors
    assert np.median(read.noise) * SPAN_S == pytest.approx(0.25, rel=0.1)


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
    focus in the first frame, where a far lead car is (13 tracks there instead of 44); about
    where the pitch had the focus then, as many are tracked as without the pitch, at the
    surface's rate.
    """
    near = {}
    for pitch in (0.0, 8.0):
        step = (0.0, pitch / FRAMES)
        tracked = tracks(np.array([[1, 0, 0], [0, 1, pitch], [0, 0, 1]]) @ NEARER, 7.6e-4,
                         [camera(step)] * FRAMES, DetectionConfig(lane_corners=1000),
                         (FOCUS[0], FOCUS[1] + (FRAMES - 0.5) * step[1]))  # the last pair's
        near[pitch] = int((tracked.rows_below <= 12).sum())
        assert_reads_the_nearer_surface(tracked)
    assert near[0.0] >= 30 and near[8.0] >= 0.9 * near[0.0]


def test_a_turning_view_keeps_its_tracks_and_the_lane_they_follow():
    """
    Test that a turn's rotation is where corners are sought, and sought from.

    An upright surface 1.1 times nearer at the span's end, the view turned by 60 px over the
    five pairs (12 px a pair, a sharp town turn): Lucas-Kanade follows about 12 px, so each
    corner is sought where the rotation took it (without: a few dozen tracks of 454), within a
    crop grown by the turn (without: an eighth of them lost), and from where the lane was in
    the first frame (without: tracks up to 60 px beyond the lane's reach now): 85 % as many as
    without the turn at least, of the corners where the road can be followed (the turn moves
    which those are); the surface's rate is read as without the turn.
    """
    reach = 0.5 * SLOPE * lane_feet(lane_ladder(360, FOCUS))[-1]  # the widest window's
    tracked = {}
    for turn in (0.0, 60.0):
        # the last pair's focus at the car's heading: the chord half the turn from it
        tracked[turn] = tracks(np.array([[1, 0, -turn], [0, 1, 0], [0, 0, 1]]) @ NEARER, 7.6e-4,
                               [camera((-turn / FRAMES, 0.0))] * FRAMES,
                               DetectionConfig(lane_corners=1000), (FOCUS[0] - 0.5 * turn,
                                                                    FOCUS[1]))
        assert_reads_the_nearer_surface(tracked[turn])
    assert len(tracked[60.0].radial) >= 0.85 * len(tracked[0.0].radial)
    widest = np.abs(tracked[0.0].offset).max()  # the lane's reach, grown by the surface's tenth
    assert widest > reach and np.abs(tracked[60.0].offset).max() <= widest + 10.0


def test_no_tracks_without_a_road_rate_a_span_or_corners_to_track():
    """
    Test the cases that give no tracks.

    No road rate, no span, the option off, a blank frame, a road moving beyond the tracker's
    reach at every corner.
    """
    identity = np.eye(3)
    assert tracks(identity, float('nan')) is None
    assert tracks(identity, 0.0) is None
    assert tracks(identity, 7.6e-4, config=DetectionConfig(lane_corners=0)) is None
    # a road so fast that it moves beyond what Lucas-Kanade follows at every corner
    assert tracks(identity, 10.0) is None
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


@pytest.mark.slow
@pytest.mark.parametrize('fps', [25.0, 50.0])
def test_the_tracks_noise_holds_their_error_on_a_lead_car_at_any_frame_rate(monkeypatch, fps):
    """
    Test the tracks' noise against their error on a lead car, in the rear-end replay.

    The slower lead at 75 km/h, 3.5-2 s before contact, filmed at 25 and 50 fps: the tracks on
    it span 0.32 s either way (8 or 16 pairs) and err alike, while a pair's noise halves at 50
    fps; their radial motion less the lead's own (s r, s = 1 / its time to contact then) spreads
    by 0.4-1.5 of the noise each is judged with, in the median over the frames (1.7 at 50 fps
    with a pair's noise as theirs; under 0.4, they would be judged with far more than they err).
    """
    import syba_ros.core.monitor as monitor_module
    from syba_ros.bench.monitor import run_pairs
    from syba_ros.core.camera_motion import robust_spread
    from syba_ros.sim.rear_end import rear_end

    tracked = []

    def spy(*args, **kwargs):
        tracked.append(tracked_lane_vectors(*args, **kwargs))
        return tracked[-1]

    monkeypatch.setattr(monitor_module, 'tracked_lane_vectors', spy)
    replay = rear_end('slower', 75.0, fps=fps)
    spreads = []
    for frame, _, _ in run_pairs(replay.scene()):
        ttc = replay.ttc_s[frame.index]
        if ttc < 2.0:
            break
        lane = tracked[-1] if tracked else None
        tracked.clear()
        if ttc > 3.5 or lane is None or not frame.truth:
            continue
        x, y, w, h = (frame.truth[0].x, frame.truth[0].y, frame.truth[0].width,
                      frame.truth[0].height)
        end = lane.end
        on = ((end[:, 0] > x + 1) & (end[:, 0] < x + w - 1)
              & (end[:, 1] > y + 1) & (end[:, 1] < y + h - 1))
        if on.sum() >= 5:
            vectors = lane.vectors
            own = vectors.radius[on] / ttc  # the spread is about the median: no bias counts
            spreads.append(robust_spread((vectors.radial[on] - own) / vectors.noise[on]))
    assert len(spreads) >= 20 * fps / 25.0
    assert 0.4 <= np.median(spreads) <= 1.5
