"""Tracking: ids kept through missed frames, velocity and scale, clean ends."""
import numpy as np
import pytest
from syba_ros.core.tracking import iou_matrix, Tracker, TrackerConfig


def moving_box(frame, x0=50.0, y0=60.0, vx=4.0, vy=-1.0, grow=0.0):
    size = 40.0 * (1 + grow) ** frame
    return (x0 + vx * frame, y0 + vy * frame, size, size)


def test_iou_matrix():
    a = np.array([[0, 0, 10, 10], [100, 100, 5, 5]], float)
    b = np.array([[5, 0, 10, 10]], float)
    np.testing.assert_allclose(iou_matrix(a, b), [[50 / 150], [0.0]])
    assert iou_matrix(a, np.zeros((0, 4))).shape == (2, 0)


def test_keeps_id_through_missed_frames():
    tracker = Tracker(TrackerConfig(max_missed_s=0.08))
    ids = []
    for frame in range(10):
        boxes = [] if frame in (4, 5) else [moving_box(frame)]
        tracker.update(boxes, period_s=0.04)
        ids.extend(t.track_id for t in tracker.confirmed())
    assert set(ids) == {1}
    (track,) = tracker.tracks
    assert track.age == 9 and track.hits == 8
    assert track.vx == pytest.approx(4.0, abs=0.05) and track.vy == pytest.approx(-1.0, abs=0.05)


def test_track_ends_after_max_missed_s():
    tracker = Tracker(TrackerConfig(max_missed_s=0.04))
    tracker.update([moving_box(0)], period_s=0.04)
    tracker.update([moving_box(1)], period_s=0.04)
    assert tracker.update([], period_s=0.04) == []
    ended = tracker.update([], period_s=0.04)
    assert [t.track_id for t in ended] == [1] and tracker.tracks == []


@pytest.mark.parametrize('fps, survives', [(10.0, 1), (12.5, 1), (24.0, 1), (25.0, 2),
                                           (30.0, 2), (50.0, 4), (60.0, 4)])
def test_a_track_coasts_as_long_in_seconds_at_any_frame_rate(fps, survives):
    """
    A track coasts as long in seconds at any frame rate, and at least one frame.

    With max_missed_s 0.08 a track survives the missed frames that fit in 0.08 s (1 at
    12.5 and 24 fps, 2 at 25 and 30, 4 at 50 and 60), and one at 10 fps, and ends on the next.
    """
    tracker = Tracker(TrackerConfig(max_missed_s=0.08))
    for frame in range(3):
        tracker.update([moving_box(frame)], period_s=1.0 / fps)
    for _ in range(survives):
        assert tracker.update([], period_s=1.0 / fps) == []
    assert [t.track_id for t in tracker.update([], period_s=1.0 / fps)] == [1]


def test_a_track_coasts_whole_frames_of_max_missed_s_whatever_the_rounding():
    """
    A track coasts whole frames of max_missed_s, whatever the rounding.

    0.3 s at 10 fps is 2.9999999999999996 frames in floating point: the track survives three
    missed frames and ends on the fourth.
    """
    tracker = Tracker(TrackerConfig(max_missed_s=0.3))
    for frame in range(3):
        tracker.update([moving_box(frame)], period_s=0.1)
    for _ in range(3):
        assert tracker.update([], period_s=0.1) == []
    assert [t.track_id for t in tracker.update([], period_s=0.1)] == [1]


@pytest.mark.parametrize('jitter', [0.0, 0.03, -0.03])
def test_stamp_jitter_ends_no_track_sooner(jitter):
    """
    Two missed frames of a 25 fps stream whose stamps jitter by 3 % are two missed frames.

    Read from the stamps, they span 2.06 (or 1.94) frames: the track survives them as it does
    steady ones (``max_missed_s`` 0.08 s: two frames), and ends on the third.
    """
    tracker = Tracker(TrackerConfig(max_missed_s=0.08))
    for frame in range(3):
        tracker.update([moving_box(frame)], period_s=0.04)
    for _ in range(2):
        assert tracker.update([], frames=1.0 + jitter, period_s=0.04) == []
    assert [t.track_id for t in tracker.update([], frames=1.0 + jitter, period_s=0.04)] == [1]


@pytest.mark.parametrize('max_missed_s, period_s, gap, survives', [
    (0.08, 0.04, 2.5, False),  # 0.1 s against 0.08 s: not two frames jittered
    (0.12, 0.04, 3.5, False),
    (0.15, 0.08, 1.5, True),  # 0.12 s within 0.15 s (1.875 frames)
    (0.08, 1 / 30, 2.45, False),  # beyond 2.4 frames, and not two frames jittered
    (0.08, 1 / 30, 2.2, True),  # two frames jittered
    (0.08, 1 / 24, 2.0, False),  # 83 ms against 80 ms
    (0.08, 1 / 24, 1.1, True),
    (0.0, 0.04, 0.5, False),  # 0: any missed update ends a track
    (0.0, 0.04, 0.1, False),
])
def test_a_gap_ends_a_track_only_beyond_max_missed_s_or_its_jittered_whole_frames(
        max_missed_s, period_s, gap, survives):
    """A gap within a quarter frame of whole frames is them; any other is as long as it reads."""
    tracker = Tracker(TrackerConfig(max_missed_s=max_missed_s))
    for frame in range(3):
        tracker.update([moving_box(frame)], period_s=period_s)
    assert (tracker.update([], frames=gap, period_s=period_s) == []) == survives


def test_an_update_needs_the_frame_period():
    """An update must say the stream's frame period (None when unknown)."""
    with pytest.raises(TypeError, match='period_s'):
        Tracker().update([moving_box(0)])


@pytest.mark.parametrize('period_s', [None, float('nan')])
def test_a_track_survives_one_missed_frame_while_the_frame_period_is_unknown(period_s):
    """A track survives one missed frame while the frame period is unknown, not two."""
    tracker = Tracker()
    tracker.update([moving_box(0)], period_s=period_s)
    tracker.update([moving_box(1)], period_s=period_s)
    assert tracker.update([], period_s=period_s) == []
    assert [t.track_id for t in tracker.update([], period_s=period_s)] == [1]


def test_max_missed_s_0_ends_a_missed_track_at_once():
    """With max_missed_s 0 a track ends on its first missed frame, at any frame rate."""
    tracker = Tracker(TrackerConfig(max_missed_s=0.0))
    tracker.update([moving_box(0)], period_s=0.1)
    assert [t.track_id for t in tracker.update([], period_s=0.1)] == [1]


def test_scale_rate_of_a_growing_box():
    tracker = Tracker()
    for frame in range(6):
        tracker.update([moving_box(frame, vx=0, vy=0, grow=0.05)], period_s=0.04)
    assert tracker.tracks[0].scale_rate == pytest.approx(0.05, abs=1e-3)


def test_two_vehicles_keep_their_own_ids():
    tracker = Tracker()
    for frame in range(8):
        tracker.update([moving_box(frame, x0=20, vx=3), moving_box(frame, x0=200, vx=-3)],
                       period_s=0.04)
    by_x = sorted(tracker.tracks, key=lambda t: t.box[0])
    assert [t.track_id for t in by_x] == [1, 2] and all(t.hits == 8 for t in by_x)


def test_fast_small_box_continues_by_centroid():
    tracker = Tracker()
    for frame in range(5):
        tracker.update([(10.0 + 15 * frame, 50.0, 12.0, 12.0)], period_s=0.04)
    assert [t.track_id for t in tracker.tracks] == [1]


def test_unconfirmed_tracks_are_not_reported():
    tracker = Tracker(TrackerConfig(min_hits=3))
    tracker.update([moving_box(0)], period_s=0.04)
    tracker.update([moving_box(1)], period_s=0.04)
    assert tracker.confirmed() == []
    tracker.update([moving_box(2)], period_s=0.04)
    assert len(tracker.confirmed()) == 1


def test_crossing_vehicles_keep_their_own_ids():
    """Two cars crossing in one row: each box goes to the track whose predicted box it is."""
    tracker = Tracker()
    for frame in range(6):
        tracker.update([(15.0 * frame, 0.0, 40.0, 40.0), (70.0 - 15.0 * frame, 0.0, 40.0, 40.0)],
                       period_s=0.04)
    by_id = {t.track_id: t for t in tracker.tracks}
    assert sorted(by_id) == [1, 2] and all(t.hits == 6 for t in by_id.values())
    assert by_id[1].box[0] == 75.0 and by_id[1].vx == pytest.approx(15.0)
    assert by_id[2].box[0] == -5.0 and by_id[2].vx == pytest.approx(-15.0)


def test_a_box_at_the_predicted_position_wins_over_one_at_the_old_position():
    """A moving track continues with the box where its velocity puts it, not where it was."""
    tracker = Tracker()
    tracker.update([(0.0, 0.0, 40.0, 40.0)], period_s=0.04)
    tracker.update([(20.0, 0.0, 40.0, 40.0)], period_s=0.04)
    tracker.update([(20.0, 0.0, 40.0, 40.0), (40.0, 0.0, 40.0, 40.0)], period_s=0.04)
    by_id = {t.track_id: t.box for t in tracker.tracks}
    assert by_id == {1: (40.0, 0.0, 40.0, 40.0), 2: (20.0, 0.0, 40.0, 40.0)}


@pytest.mark.parametrize('shift, ids', [(30.0, [1]), (34.0, [2])])
def test_iou_gate_is_min_iou(shift, ids):
    """Without the centroid fallback a box continues a track iff its IoU is >= min_iou (0.1)."""
    tracker = Tracker(TrackerConfig(centroid_gate=0.0))
    tracker.update([(0.0, 0.0, 40.0, 40.0)], period_s=0.04)
    tracker.update([(shift, 0.0, 40.0, 40.0)], period_s=0.04)  # IoU 10/70 = 0.14, 6/74 = 0.08
    assert [t.track_id for t in tracker.tracks if t.missed == 0] == ids


def test_centroid_fallback_takes_the_nearest_box():
    """Of two boxes without overlap, both within the centroid gate, the nearer one continues."""
    tracker = Tracker()
    tracker.update([(0.0, 0.0, 10.0, 10.0)], period_s=0.04)
    tracker.update([(0.0, 14.0, 10.0, 10.0), (12.0, 0.0, 10.0, 10.0)],  # 14 px, 12 px away
                   period_s=0.04)
    by_id = {t.track_id: t.box for t in tracker.tracks}
    assert by_id == {1: (12.0, 0.0, 10.0, 10.0), 2: (0.0, 14.0, 10.0, 10.0)}


def test_a_track_missed_this_frame_is_not_reported():
    """confirmed() reports only tracks detected this frame, even while they survive a miss."""
    tracker = Tracker()
    tracker.update([moving_box(0)], period_s=0.04)
    tracker.update([moving_box(1)], period_s=0.04)
    assert [t.track_id for t in tracker.confirmed()] == [1]
    tracker.update([], period_s=0.04)
    assert tracker.confirmed() == [] and [t.track_id for t in tracker.tracks] == [1]


def test_scale_rate_is_spread_over_missed_frames():
    """A box growing 10 % a frame keeps a scale rate of 0.1 per frame across a missed frame."""
    tracker = Tracker()
    for frame in (0, 1, None, 3):
        tracker.update([] if frame is None else [moving_box(frame, vx=0, vy=0, grow=0.1)],
                       period_s=0.04)
    (track,) = tracker.tracks
    assert track.hits == 3 and track.scale_rate == pytest.approx(0.1)


def test_smoothing_weighs_the_newest_frame():
    """With smoothing 0.2 the newest frame's velocity and growth weigh 0.2, the old rate 0.8."""
    tracker = Tracker(TrackerConfig(smoothing=0.2))
    for cx, size in ((20.0, 40.0), (30.0, 44.0), (50.0, 52.8)):  # +10 px, +10 %; +20 px, +20 %
        tracker.update([(cx - size / 2, 50.0 - size / 2, size, size)], period_s=0.04)
    (track,) = tracker.tracks
    assert track.vx == pytest.approx(0.2 * 20 + 0.8 * 10) and track.vy == pytest.approx(0.0)
    assert track.scale_rate == pytest.approx(0.2 * 0.2 + 0.8 * 0.1)


@pytest.mark.parametrize('box', [(10, 10, 0, 20), (10, 10, 20, -1), (np.nan, 10, 20, 20),
                                 (10, 10, np.inf, 20)])
def test_a_box_without_a_size_or_place_is_refused(box):
    """A zero-width box made the next scale rate about 1e10, an instant ERROR."""
    tracker = Tracker()
    with pytest.raises(ValueError, match='positive width'):
        tracker.update([box], period_s=0.04)
    assert tracker.frame == -1 and not tracker.tracks


def test_missed_frames_count_those_lost_in_the_stream():
    """
    Missed frames count those lost in the stream.

    A track found again on the first update after a 10-frame gap lives on; one missed on
    that update has not been seen for 10 frames, more than max_missed_s (0.08 s, 2 frames at
    25 fps), and ends rather
    than be guessed 10 frames along its velocity (a jittering parked car's track then took a
    car entering 66 px away).
    """
    box = (100.0, 100.0, 40.0, 30.0)
    found_again, missed = Tracker(), Tracker()
    for tracker in (found_again, missed):
        for _ in range(3):
            tracker.update([box], period_s=0.04)
    (track,) = found_again.tracks
    assert not found_again.update([box], frames=10, period_s=0.04)
    assert found_again.tracks == [track]
    (track,) = missed.tracks
    assert missed.update([], frames=10, period_s=0.04) == [track] and not missed.tracks


def test_a_box_taken_by_iou_does_not_also_continue_a_second_track():
    """
    A box taken by iou does not also continue a second track.

    Each detection continues at most one track: a box matched by IoU is not also taken by
    another track's centroid fallback.
    """
    tracker = Tracker()
    first, second = (100.0, 100.0, 20.0, 20.0), (125.0, 100.0, 20.0, 20.0)  # 25 px apart
    tracker.update([first, second], period_s=0.04)
    tracker.update([first, second], period_s=0.04)  # both tracks stand still
    # Overlaps the first track (IoU 17/23); 22 px from the second's centre, inside its
    # 1.5 x 20 px centroid gate, but already taken.
    tracker.update([(103.0, 100.0, 20.0, 20.0)], period_s=0.04)
    by_id = {t.track_id: t for t in tracker.tracks}
    assert sorted(by_id) == [1, 2]
    assert by_id[1].box == (103.0, 100.0, 20.0, 20.0) and by_id[1].missed == 0
    assert by_id[2].box == second and by_id[2].missed == 1 and by_id[2].hits == 2


@pytest.mark.parametrize('frames', [1.0, 3.0])
def test_a_missed_track_is_predicted_over_all_the_frames_elapsed(frames):
    """
    A missed track is predicted over all the frames elapsed.

    A fast 12 px box moving 15 px a frame, unseen for 2 frames (missed updates, or one
    update spanning 3 frames), is looked for 3 x 15 px on: it reappears 45 px on, 30 px from
    its last box and beyond the 18 px centroid gate there, and keeps its id and velocity.
    """
    tracker = Tracker(TrackerConfig(max_missed_s=0.08))
    for frame in range(3):
        tracker.update([(10.0 + 15 * frame, 50.0, 12.0, 12.0)], period_s=0.04)
    if frames == 1.0:
        tracker.update([], period_s=0.04)
        tracker.update([], period_s=0.04)
    tracker.update([(10.0 + 15 * 5, 50.0, 12.0, 12.0)], frames=frames, period_s=0.04)
    (track,) = tracker.tracks
    assert track.track_id == 1 and track.hits == 4 and track.missed == 0
    assert track.vx == pytest.approx(15.0) and track.vy == pytest.approx(0.0)


@pytest.mark.parametrize('size', [(20.0, 24.2), (24.2, 20.0), (22.0, 22.0)])
def test_scale_rate_is_the_growth_of_the_square_root_of_the_area(size):
    """
    Scale rate is the growth of the square root of the area.

    scale_rate is the relative growth of sqrt(w * h): a box growing only in height, only
    in width, or in both, from 20 x 20 to an area of 484 px (sqrt 22) grows 0.1 a frame.
    """
    tracker = Tracker()
    tracker.update([(100.0, 100.0, 20.0, 20.0)], period_s=0.04)
    tracker.update([(100.0, 100.0, *size)], period_s=0.04)
    (track,) = tracker.tracks
    assert track.scale_rate == pytest.approx(0.1)


@pytest.mark.parametrize('size, jump', [((10.0, 40.0), (30.0, 0.0)), ((40.0, 10.0), (0.0, 30.0))])
def test_centroid_gate_is_in_units_of_the_larger_box_side(size, jump):
    """
    Centroid gate is in units of the larger box side.

    The centroid gate is centroid_gate x max(w, h): a thin box (10 x 40 or 40 x 10) that
    jumps 30 px across its thin side, without overlap, is within 1.5 x 40 px and continues.
    """
    tracker = Tracker()
    tracker.update([(100.0, 100.0, *size)], period_s=0.04)
    tracker.update([(100.0 + jump[0], 100.0 + jump[1], *size)], period_s=0.04)
    (track,) = tracker.tracks
    assert track.track_id == 1 and track.hits == 2


def test_centroid_gate_bounds_the_jump():
    """Beyond centroid_gate x max(w, h) (1.5 x 40 = 60 px) a thin box starts a new track."""
    tracker = Tracker()
    tracker.update([(100.0, 100.0, 10.0, 40.0)], period_s=0.04)
    tracker.update([(161.0, 100.0, 10.0, 40.0)], period_s=0.04)  # the first coasts on
    assert sorted(t.track_id for t in tracker.tracks) == [1, 2]
