"""
Test the surround monitor's moving-camera cues and the persistence before a warning.

The cues are judged against the camera-motion model on synthetic road scenes with exact
geometry (sim.scene).
"""
import numpy as np
import pytest

from syba_ros.bench.monitor import _xywh, matched_pairs, read_labels, run_pairs, same_vehicle
from syba_ros.core.monitor import MonitorConfig
from syba_ros.core.tracking import iou_matrix
from syba_ros.sim.rear_end import CASES, rear_end
from syba_ros.sim.scene import LANE_WIDTH, Scene, Trajectory

FRAMES = 40


def tracked_share(x, z, config=None, frames=FRAMES):
    """
    Return the share of frames where a reported box matches the vehicle, and boxes off it.

    The vehicle drives at x, z relative to the moving camera; a match is IoU >= 0.5 in the
    frames that show it, a box off it IoU < 0.1.
    """
    trajectory = Trajectory('moving_vehicle', np.asarray(x, float), np.asarray(z, float))
    scene = Scene('passing', frames=frames, trajectory=trajectory)
    shown = hit = false = 0
    for frame, result, _ in run_pairs(scene, config or MonitorConfig(warn_after_s=0.0)):
        truth, reported = _xywh(frame.truth), _xywh(result.warnings)
        pairs = matched_pairs(truth, reported)
        overlap = iou_matrix(truth, reported)
        false += int(np.sum(overlap.max(axis=0, initial=0.0) < 0.1)) if len(reported) else 0
        if len(truth):
            shown += 1
            hit += bool(len(pairs))
    return hit / shown, false


@pytest.mark.slow
def test_a_car_alongside_at_the_ego_speed_is_found():
    """
    A car alongside at the ego speed is found.

    A car in the left lane keeping the ego speed does not move in the image, where the road
    beside it expands: slower than the road under it, so found in most frames (the paper's
    assumption 3 would call it background).
    """
    for z_rear in (4.0, 10.0):
        share, false = tracked_share(np.full(FRAMES, -LANE_WIDTH), np.full(FRAMES, z_rear))
        assert share >= 0.6 and false <= 2, (z_rear, share, false)


@pytest.mark.slow
def test_a_car_crossing_ahead_is_found_by_its_epipolar_residual():
    """
    A car crossing ahead is found by its epipolar residual.

    A car crossing the road 15 m ahead moves across the lines through the focus of
    expansion: found in nearly every frame.
    """
    share, false = tracked_share(np.linspace(-8.0, 8.0, FRAMES), np.full(FRAMES, 15.0))
    assert share >= 0.9 and false <= 2


@pytest.mark.slow
def test_the_empty_road_under_forward_motion_flags_nothing():
    """The lane dashes and the road texture under forward motion: no reported box at all."""
    scene = Scene('empty', frames=FRAMES)
    reported = sum(len(r.warnings) for _, r, _ in run_pairs(scene, MonitorConfig(
        warn_after_s=0.0)))
    assert reported == 0


@pytest.mark.slow
@pytest.mark.parametrize('seed', [0, 1])
def test_lamp_poles_beside_the_road_under_forward_motion_flag_nothing(seed):
    """
    Test that tall thin static structures are parallax, not vehicles.

    Lamp poles stand on both verges every 25 m, 7 m tall, from the road to above the horizon:
    no candidate box at all, not only no warning.
    """
    scene = Scene('empty', frames=FRAMES, props=('poles',), seed=seed)
    assert sum(len(r.detections) for _, r, _ in run_pairs(scene, MonitorConfig(
        warn_after_s=0.0))) == 0


@pytest.mark.slow
@pytest.mark.parametrize('seed', [0, 1])
def test_a_guard_rail_under_forward_motion_flags_nothing(seed):
    """
    Test that a guard rail with posts every 2 m beside the road is never a vehicle.

    About a third of its vectors match the neighbouring post, off by one period along a line
    through the FOE: only decisive matches count as evidence, and none of those is flagged.
    """
    scene = Scene('empty', frames=FRAMES, props=('rail',), seed=seed)
    assert sum(len(r.detections) for _, r, _ in run_pairs(scene, MonitorConfig(
        warn_after_s=0.0))) == 0


@pytest.mark.slow
def test_counting_every_match_boxes_the_guard_rail():
    """Test that the rail is boxed when ambiguous matches count (the rule above can fail)."""
    scene = Scene('empty', frames=FRAMES, props=('rail',))
    config = MonitorConfig(warn_after_s=0.0, decisive_ratio=0.0)
    assert sum(len(r.detections) for _, r, _ in run_pairs(scene, config)) > FRAMES // 2


@pytest.mark.slow
def test_a_car_passing_beside_the_poles_is_found_as_without_them():
    """Test that the poles behind a passing car cost it no frames."""
    def found(props):
        scene = Scene('passing', frames=FRAMES, props=props)
        return sum(any(t.vehicle_id == 0 for t in frame.truth) and bool(result.warnings)
                   for frame, result, _ in run_pairs(scene, MonitorConfig(warn_after_s=0.0)))

    assert found(('poles',)) >= found(()) > FRAMES // 2


@pytest.mark.slow
@pytest.mark.parametrize('wait_s', [0.0, 0.2, 0.6])
def test_warn_after_s_delays_the_first_warning_by_that_time_and_no_more(wait_s):
    """
    The ``warn_after_s`` setting delays the first warning by that time and no more.

    At 25 Hz, a track seen continuously warns first once it has been seen wait_s: on the
    first frame whose age (frames since its birth) times 40 ms reaches it.
    """
    period_s = 1 / 25.0
    first_age = {}
    for _, result, _ in run_pairs(Scene('passing', frames=FRAMES),
                                  MonitorConfig(warn_after_s=wait_s)):
        for warning in result.warnings:
            first_age.setdefault(warning.track_id, warning.age)
    assert first_age, 'no warning at all'
    for age in first_age.values():
        assert age * period_s >= wait_s - 1e-9
        assert (age - 1) * period_s < wait_s or age == 1  # min_hits: a track needs 2 boxes


def test_rear_end_replays_have_the_protocols_geometry():
    """
    Rear end replays have the protocols geometry.

    The lead starts start_ttc_s from contact (stationary, slower), 40 m ahead braking after
    1 s, or 30 m ahead at the ego speed (never closing); all end at the bonnet gap.
    """
    stationary = rear_end('stationary', 72.0, fps=25.0)
    assert stationary.trajectory.z_rear[0] == pytest.approx(20.0 * 5.0)
    np.testing.assert_allclose(np.diff(stationary.trajectory.z_rear), -20.0 / 25.0)
    assert stationary.ttc_s[0] == pytest.approx(5.0)
    slower = rear_end('slower', 56.0)
    assert slower.ttc_s[0] == pytest.approx(5.0)
    braking = rear_end('braking', 50.0)
    assert braking.trajectory.z_rear[0] == 40.0 and np.isinf(braking.ttc_s[0])
    assert braking.trajectory.z_rear[-1] > 4.0 > braking.trajectory.z_rear[-1] - 1.0
    control = rear_end('same_speed', 100.0)
    assert np.all(control.trajectory.z_rear == 30.0) and np.all(np.isinf(control.ttc_s))
    assert set(CASES) == {'stationary', 'slower', 'braking', 'same_speed'}
    with pytest.raises(ValueError, match='unknown rear-end case'):
        rear_end('overtaking', 50.0)


@pytest.mark.parametrize('name', ['solidWhiteRight', 'la_freeway_passing_cars',
                                  'india_city_traffic'])
def test_the_hand_labels_parse_with_their_never_regions(name):
    """
    The hand labels parse with their never regions.

    Every labelled frame is a multiple of 10 with whole boxes inside the picture; the
    never-a-vehicle rectangles hold no labelled box centre.
    """
    labels, never = read_labels(name)
    assert labels and never
    for frame, boxes in labels.items():
        assert frame % 10 == 0
        for x, y, w, h, _, _ in boxes:
            assert w > 0 and h > 0 and x >= 0 and y >= 0
            centre = (x + w / 2, y + h / 2)
            assert not any(x0 <= centre[0] <= x1 and y0 <= centre[1] <= y1
                           for x0, y0, x1, y1, _ in never), (name, frame, centre)


def test_same_vehicle_takes_a_rough_box_but_not_one_spanning_two_cars():
    label = (100, 100, 40, 30)
    assert same_vehicle((95, 98, 55, 40), label)  # rough, 1.8x the area
    assert not same_vehicle((60, 90, 200, 50), label)  # spans it and its neighbour
    assert not same_vehicle((150, 100, 40, 30), label)
