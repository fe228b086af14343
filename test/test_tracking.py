"""Tracking: ids kept through missed frames, velocity and scale, clean ends."""
import numpy as np
import pytest

from syba_ros.core.tracking import Tracker, TrackerConfig, iou_matrix


def moving_box(frame, x0=50.0, y0=60.0, vx=4.0, vy=-1.0, grow=0.0):
    size = 40.0 * (1 + grow) ** frame
    return (x0 + vx * frame, y0 + vy * frame, size, size)


def test_iou_matrix():
    a = np.array([[0, 0, 10, 10], [100, 100, 5, 5]], float)
    b = np.array([[5, 0, 10, 10]], float)
    np.testing.assert_allclose(iou_matrix(a, b), [[50 / 150], [0.0]])
    assert iou_matrix(a, np.zeros((0, 4))).shape == (2, 0)


def test_keeps_id_through_missed_frames():
    tracker = Tracker(TrackerConfig(max_missed=2))
    ids = []
    for frame in range(10):
        boxes = [] if frame in (4, 5) else [moving_box(frame)]
        tracker.update(boxes)
        ids.extend(t.track_id for t in tracker.confirmed())
    assert set(ids) == {1}
    (track,) = tracker.tracks
    assert track.age == 9 and track.hits == 8
    assert track.vx == pytest.approx(4.0, abs=0.05) and track.vy == pytest.approx(-1.0, abs=0.05)


def test_track_ends_after_max_missed():
    tracker = Tracker(TrackerConfig(max_missed=1))
    tracker.update([moving_box(0)])
    tracker.update([moving_box(1)])
    assert tracker.update([]) == []
    ended = tracker.update([])
    assert [t.track_id for t in ended] == [1] and tracker.tracks == []


def test_scale_rate_of_a_growing_box():
    tracker = Tracker()
    for frame in range(6):
        tracker.update([moving_box(frame, vx=0, vy=0, grow=0.05)])
    assert tracker.tracks[0].scale_rate == pytest.approx(0.05, abs=1e-3)


def test_two_vehicles_keep_their_own_ids():
    tracker = Tracker()
    for frame in range(8):
        tracker.update([moving_box(frame, x0=20, vx=3), moving_box(frame, x0=200, vx=-3)])
    by_x = sorted(tracker.tracks, key=lambda t: t.first_frame * 0 + t.box[0])
    assert [t.track_id for t in by_x] == [1, 2] and all(t.hits == 8 for t in by_x)


def test_fast_small_box_continues_by_centroid():
    tracker = Tracker()
    for frame in range(5):
        tracker.update([(10.0 + 15 * frame, 50.0, 12.0, 12.0)])
    assert [t.track_id for t in tracker.tracks] == [1]


def test_unconfirmed_tracks_are_not_reported():
    tracker = Tracker(TrackerConfig(min_hits=3))
    tracker.update([moving_box(0)])
    tracker.update([moving_box(1)])
    assert tracker.confirmed() == []
    tracker.update([moving_box(2)])
    assert len(tracker.confirmed()) == 1
