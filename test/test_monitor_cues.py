"""
Test the surround monitor's moving-camera cues and the persistence before a warning.

The cues are judged against the camera-motion model on synthetic road scenes with exact
geometry (sim.scene).
"""
import dataclasses
from pathlib import Path
from types import SimpleNamespace

from helpers import INTRINSICS, pair
import numpy as np
import pytest
from syba_ros.bench.monitor import (_xywh, LabelScore, matched_pairs, read_labels, rear_end_replay,
                                    run_pairs, same_vehicle, STATIONARY_CLIPS)
from syba_ros.core import motion_cues
from syba_ros.core.boxes import points_box
from syba_ros.core.camera_motion import estimate_camera_motion
from syba_ros.core.detection import lane_candidate
from syba_ros.core.detection_config import DetectionConfig
from syba_ros.core.field_estimator import FieldConfig, MotionFieldEstimator
from syba_ros.core.monitor import MonitorConfig, SurroundMonitor
from syba_ros.core.motion_cues import (box_contact_times, expansion_contact_times, lane_vectors,
                                       LaneVectors, model_departures, moving_evidence, path_bend,
                                       path_yaw_px, radial_terms, RadialChains, road_profile,
                                       road_rate, standing_in_lane, straight_from)
from syba_ros.core.motion_field import MotionField
from syba_ros.core.tracking import iou_matrix
from syba_ros.sim.rear_end import CASES, rear_end
from syba_ros.sim.scene import BONNET_GRAY, LANE_WIDTH, Scene, Trajectory

FRAMES = 40


def tracked_share(x, z, config=None, frames=FRAMES, ego_speed=1.0):
    """
    Return the share of frames where a reported box matches the vehicle, and boxes off it.

    The vehicle drives at x, z relative to the camera, which moves ``ego_speed`` m a frame; a
    match is IoU >= 0.5 in the frames that show it, a box off it IoU < 0.1.
    """
    trajectory = Trajectory('moving_vehicle', np.asarray(x, float), np.asarray(z, float))
    scene = Scene('passing', frames=frames, trajectory=trajectory, ego_speed=ego_speed)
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


def test_the_scene_bonnet_rides_with_the_camera_and_hides_what_is_below_its_edge():
    """
    The scene's bonnet rides with the camera and hides what is below its edge.

    Its pixels are the same in every frame while the road above moves; it covers 12 % of the
    height at the sides and 15.6 % in the middle (43 and 56 of 360 rows); a car's truth box
    beside it on the left ends where the bonnet's edge is lowest over the box's columns, row
    317 (exclusive); a car wholly behind it has none; a bonnet of half the image or more is
    refused.
    """
    trajectory = Trajectory('moving_vehicle', np.full(4, -LANE_WIDTH), np.full(4, 4.0))
    scene = Scene('passing', frames=4, trajectory=trajectory, bonnet=0.12)
    (first, _), (second, boxes) = scene.render(1), scene.render(2)
    assert np.array_equal(first[-40:], second[-40:]) and not np.array_equal(first[-60:-50],
                                                                            second[-60:-50])
    gray = second[:, :, 0]
    assert gray[360 - 56, 320] == BONNET_GRAY and gray[360 - 57, 320] != BONNET_GRAY
    assert gray[360 - 43, 0] == BONNET_GRAY and gray[360 - 44, 0] != BONNET_GRAY
    _, plain_boxes = Scene('passing', frames=4, trajectory=trajectory).render(2)
    assert plain_boxes[0][2][3] > 317 and boxes[0][2][3] == 317
    hidden = Trajectory('moving_vehicle', np.zeros(4), np.full(4, 1.0))  # under the bonnet
    assert Scene('passing', frames=4, trajectory=hidden).render(2)[1]
    assert Scene('passing', frames=4, trajectory=hidden, bonnet=0.45).render(2)[1] == []
    with pytest.raises(ValueError, match='bonnet'):
        Scene('empty', bonnet=0.5)


@pytest.mark.slow
def test_chained_radial_motion_finds_a_car_keeping_pace_in_slow_traffic():
    """
    Radial motion summed along chains finds a car keeping pace in slow traffic.

    At 9 km/h (0.1 m a frame at 25 fps) the road beside a car keeping pace 10 m ahead in the
    left lane moves about a pixel a pair: too little for the pair alone to find the car in
    most frames. Summed over 0.2 s (``radial_span_s``, five pairs) it is found in nearly all,
    with no box off it; the empty road with poles and a rail at that speed stays empty.
    """
    def share(span):
        return tracked_share(np.full(FRAMES, -LANE_WIDTH), np.full(FRAMES, 10.0),
                             MonitorConfig(warn_after_s=0.0, radial_span_s=span),
                             ego_speed=0.1)

    (alone, alone_false), (chained, chained_false) = share(0.0), share(0.2)
    assert alone <= 0.5 and chained >= 0.9 and alone_false == chained_false == 0
    empty = Scene('empty', frames=FRAMES, props=('poles', 'rail'), ego_speed=0.1)
    assert not any(result.detections for _, result, _ in
                   run_pairs(empty, MonitorConfig(radial_span_s=0.2)))


@pytest.mark.slow
def test_a_bonnet_riding_with_the_camera_raises_nothing_on_the_empty_road():
    """
    A bonnet riding with the camera raises nothing on the empty road.

    A light bonnet fixed in the image's bottom 8-16 % (its edge bowed up in the middle): under
    the road's homography its edge lands off its place, and the road's corners along it keep
    still where the road races, yet the moving camera is never taken as still and nothing is
    reported.
    """
    for bonnet in (0.08, 0.16):
        results = [result for _, result, _ in run_pairs(Scene('empty', frames=FRAMES,
                                                              bonnet=bonnet))]
        assert not any(result.camera_still for result in results), bonnet
        assert sum(len(result.warnings) for result in results) == 0, bonnet


@pytest.mark.slow
@pytest.mark.parametrize('rise', [0.06, -0.06])
def test_a_sag_or_a_crest_ahead_raises_no_warning(rise):
    """
    The empty road rising or falling at 6 % from 45 m ahead (90 km/h) raises no warning.

    A highway's design grades stay within 6 %. Beyond a sag the road moves faster than the flat
    road would at its rows (a point g (Z - J) m higher at depth Z), and up to twice as fast
    (``road_share``) within 12.5 m of the join; further on it is evidence against the road,
    but the lane pooling's one upright surface must also close in faster than 1 / ``lane_ttc_s``
    by ``moving_sigmas`` standard errors on the vectors that fit it.
    """
    results = [result for _, result, _ in run_pairs(Scene('empty', frames=FRAMES,
                                                          grade=(45.0, rise)))]
    assert len(results) == FRAMES - 1
    assert sum(len(result.warnings) for result in results) == 0


@pytest.mark.slow
def test_a_car_slowing_ahead_is_boxed_whole_from_the_first_pairs():
    """
    The synthetic car slowing ahead (24 m, closing at 0.38 m a frame) is boxed whole early.

    It closes more slowly than static structure where it stands, so a static thing closing at
    its s would stand 14 rows below the focus, where the lane is narrower than the car: the
    windows that hold all of it stand only as low as their own evidence reaches (its foot
    about 33 rows below). A candidate at IoU >= 0.5 with it by the 4th pair (the 3rd
    measured), in at least 8 of the pairs 3-11, and at most one that overlaps it less in the
    drive (before: whole from the 12th pair, a partial box of its upper middle in the 7th).
    """
    whole, partial = {}, 0
    for frame, result, _ in run_pairs(Scene('slowing_ahead', moving_camera=True, seed=0)):
        truth, found = _xywh(frame.truth), _xywh(result.detections)
        overlap = iou_matrix(truth, found)[0] if len(truth) and len(found) else np.zeros(0)
        partial += int(((overlap > 0) & (overlap < 0.5)).sum())
        whole[frame.index] = bool((overlap >= 0.5).any())
    assert min(index for index, hit in whole.items() if hit) <= 4
    assert sum(whole.get(index, False) for index in range(3, 12)) >= 8
    assert partial <= 1


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason='known limit: a road rising at 15 % beyond 45 m is nearly '
                   'a wall to the camera (its s varies by about a half over its rows), and the '
                   "lane pooling's one upright fit reads it as something closing in the lane")
def test_a_steep_sag_ahead_raises_no_warning():
    """The empty road rising at 15 % from 45 m ahead (90 km/h) raises no warning."""
    results = [result for _, result, _ in run_pairs(Scene('empty', frames=FRAMES,
                                                          grade=(45.0, 0.15)))]
    assert sum(len(result.warnings) for result in results) == 0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason='known limit: the bonnet and a car keeping pace beside '
                   'it keep still together, with the far backdrop most of the cells: the camera '
                   "model's expansion, a median over the cells, is under min_z in some pairs, "
                   'the ego class says stationary, and the monitor takes the camera as still '
                   'until the bonnet is learnt as overlay (about 50 pairs)')
def test_a_bonnet_and_a_car_keeping_pace_beside_it_leave_the_camera_moving():
    """A bonnet and a car keeping pace 4 m ahead in the left lane leave the camera moving."""
    trajectory = Trajectory('moving_vehicle', np.full(FRAMES, -LANE_WIDTH), np.full(FRAMES, 4.0))
    scene = Scene('passing', frames=FRAMES, trajectory=trajectory, bonnet=0.12)
    assert not any(result.camera_still for _, result, _ in run_pairs(scene))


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
@pytest.mark.parametrize('speed_m, yaw_deg, boxed', [(0.4, 0.8, 0.0), (0.4, -0.8, 0.0),
                                                     (1.0, 0.15, 0.1)])
def test_a_static_scene_in_a_turn_flags_nothing(speed_m, yaw_deg, boxed):
    """
    Test that poles, a guard rail and lane dashes seen from a turning car never warn.

    A car turning at 20 deg/s at 36 km/h (a 29 m radius), and at 3.75 deg/s at 90 km/h (a
    highway bend), at 25 fps: the rail's line no longer runs through the focus of expansion,
    so its repeats' errors have a part across the lines through it. No warning at all. The
    road is straight while the car turns, so late in the turn it heads for the rail and the
    poles: the lane pool reads the straight lane only where it holds the car's path
    (``path_bend``), and the town turns box nothing (4 and 6 candidates with the straight
    lane); the highway bend's path leaves the lane too far ahead for that, and boxes in under
    a tenth of the pairs.
    """
    scene = Scene('empty', frames=FRAMES, props=('poles', 'rail'), ego_speed=speed_m,
                  yaw_rate=np.radians(yaw_deg))
    results = [result for _, result, _ in run_pairs(scene, MonitorConfig())]
    assert sum(len(r.warnings) for r in results) == 0
    assert sum(len(r.detections) for r in results) <= boxed * len(results)


@pytest.mark.slow
def test_a_camera_turning_on_the_spot_flags_nothing():
    """
    Test that a static scene seen by a camera that only turns (0.8 deg a frame) flags nothing.

    The monitor assumes an 80 deg field of view, this camera has 65: the rotational flow the
    model misplaces towards the edges would read as an expansion (and the road under it as
    moving) if the cues did not allow for what the pair shows of it (``misplaced_quantile`` 0
    warns).
    """
    scene = Scene('empty', frames=FRAMES, ego_speed=0.0, yaw_rate=np.radians(0.8))
    results = [r for _, r, _ in run_pairs(scene, MonitorConfig())]
    assert sum(len(r.detections) for r in results) == 0
    unguarded = run_pairs(scene, MonitorConfig(misplaced_quantile=0.0))
    assert sum(len(r.warnings) for _, r, _ in unguarded) > 0


@pytest.mark.slow
@pytest.mark.parametrize('max_pixels, worked_on', [(0, (720, 1280)), (518400, (540, 960))])
def test_a_camera_turning_on_the_spot_filmed_at_720p_flags_nothing(max_pixels, worked_on):
    """
    Test that the same turn on the spot filmed at 1280x720 beside poles and a rail flags nothing.

    Worked on at that size (``max_pixels`` 0) or shrunk (the default). At its own size, twice
    the px a degree: the flow the assumed focal length misplaces is twice as many px against
    the same noise, and the model read it as an expansion significant enough to give the road
    a rate (0.4 warnings a frame over the road just ahead). A rotation alone explains the
    field at the camera's own focal length, so the pair is refitted there and has no
    translation, and no road rate is kept for a camera that does not translate.
    """
    scene = Scene('empty', size=(1280, 720), frames=FRAMES, props=('poles', 'rail'),
                  ego_speed=0.0, yaw_rate=np.radians(0.8))
    results = [r for _, r, _ in run_pairs(scene, MonitorConfig(),
                                          FieldConfig(max_pixels=max_pixels))]
    assert results[0].difference_mask.shape == worked_on
    assert sum(len(r.warnings) for r in results) == 0
    assert sum(len(r.detections) for r in results) <= 0.1 * len(results)


def rail_candidates(config, runner_ups=True, yaw_deg=0.0):
    """Return the candidate boxes on an empty road beside a guard rail, over FRAMES frames."""
    scene = Scene('empty', frames=FRAMES, props=('rail',), yaw_rate=np.radians(yaw_deg))
    estimator, monitor = MotionFieldEstimator(FieldConfig()), SurroundMonitor(config)
    previous, count = None, 0
    for frame in scene:
        field = estimator.push(frame.image)
        if field is not None:
            if not runner_ups:  # as a producer that does not send them
                field = dataclasses.replace(field, runner_up=None)
            count += len(monitor.update(previous, frame.image, field, frame.stamp_ns).detections)
        previous = frame.image
    return count


@pytest.mark.slow
def test_counting_every_match_boxes_the_guard_rail():
    """Test that the rail is boxed when ambiguous matches count (the rules above can fail)."""
    config = MonitorConfig(warn_after_s=0.0, decisive_ratio=0.0)
    assert rail_candidates(config, runner_ups=False) > FRAMES // 2


@pytest.mark.slow
def test_in_a_turn_the_runner_ups_keep_the_guard_rail_from_being_boxed():
    """
    Test that, turning, decisive matches alone still box the rail, and runner-ups do not.

    Without the allowance for the rotational flow the model misplaces (``misplaced_quantile``
    0), which also hides some of them.
    """
    config = MonitorConfig(warn_after_s=0.0, misplaced_quantile=0.0)
    without = rail_candidates(config, runner_ups=False, yaw_deg=0.8)
    with_runner_ups = rail_candidates(config, yaw_deg=0.8)
    assert with_runner_ups <= without // 3 and without >= 6
    assert rail_candidates(MonitorConfig(warn_after_s=0.0), yaw_deg=0.8) <= with_runner_ups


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


@pytest.mark.parametrize('name, step', [('solidWhiteRight', 10), ('la_freeway_passing_cars', 10),
                                        ('india_city_traffic', 10)]
                         + [(Path(path).stem, step) for _, path, step in STATIONARY_CLIPS
                            if step])
def test_the_hand_labels_parse_with_their_never_regions(name, step):
    """
    The hand labels parse with their never regions.

    Every labelled frame is a multiple of the clip's step (10; a still clip's 5) with whole
    boxes inside the picture; the never-a-vehicle rectangles hold no labelled box centre.
    """
    labels, never = read_labels(name)
    assert labels and never
    for frame, boxes in labels.items():
        assert frame % step == 0
        for x, y, w, h, _, _ in boxes:
            assert w > 0 and h > 0 and x >= 0 and y >= 0
            centre = (x + w / 2, y + h / 2)
            assert not any(x0 <= centre[0] <= x1 and y0 <= centre[1] <= y1
                           for x0, y0, x1, y1, _ in never), (name, frame, centre)


def test_a_still_clips_label_score_counts_whole_vehicles_and_passes_over_partial_ones():
    """
    A still clip's label score counts whole vehicles and passes over partial ones.

    Two whole cars and a partial one at the top edge: a box on the first car (IoU 0.8) is a
    hit, one over the partial car's centre counts for nothing, one on the road is false, and
    the second car is missed: recall 1/2, precision 1/2.
    """
    labels = [(100, 100, 50, 80, True, 'a'), (300, 100, 50, 80, True, 'b'),
              (500, 0, 60, 6, False, 'c')]
    found = np.array([[100, 100, 50, 64], [490, 0, 80, 30], [200, 300, 40, 40]], float)
    score = LabelScore()
    score.add(labels, found)
    assert (score.hit, score.relevant, score.true, score.found) == (1, 2, 1, 2)
    score.add([], np.zeros((0, 4)))
    assert score.recall == 0.5 and score.precision == 0.5


def test_same_vehicle_takes_a_rough_box_but_not_one_spanning_two_cars():
    label = (100, 100, 40, 30)
    assert same_vehicle((95, 98, 55, 40), label)  # rough, 1.8x the area
    assert not same_vehicle((60, 90, 200, 50), label)  # spans it and its neighbour
    assert not same_vehicle((150, 100, 40, 30), label)


def repeat_field(runner_up_at):
    """
    Return (field, camera model, repeats) of a turning pair with ten repeat mismatches.

    A static scene turning right at 1 deg per pair while driving 1 m ahead; ten of its vectors
    end 12 px across their line through the focus of expansion, as a match to the neighbouring
    repeat of a texture does; each of their runner-ups lies ``runner_up_at`` px from the true
    end (None: the field has no runner-ups).
    """
    field, truth = pair(np.radians((0.0, 1.0, 0.0)), (0.0, 0.0, 1.0), 0.1, seed=3)
    camera = estimate_camera_motion(field, intrinsics=INTRINSICS)
    mid = 0.5 * (field.prev_points + field.cur_points)
    radial = mid - np.asarray(camera.fitted_foe)
    across = np.stack([-radial[:, 1], radial[:, 0]], axis=1) / np.hypot(*radial.T)[:, None]
    repeats = np.arange(0, 200, 20)
    cur = field.cur_points.copy()
    cur[repeats] += 12.0 * across[repeats]
    runner_up = None
    if runner_up_at is not None:
        runner_up = np.full((len(field), 2), np.nan, np.float32)
        true_end = field.cur_points[repeats] + runner_up_at * across[repeats]
        runner_up[repeats] = true_end - cur[repeats]
    repeated = MotionField(field.prev_points, cur, np.full(len(field), 100, np.int32),
                           np.full(len(field), 300, np.int32), field.image_size,
                           runner_up=runner_up)
    return repeated, estimate_camera_motion(repeated, intrinsics=INTRINSICS), repeats


def test_a_runner_up_is_judged_on_the_same_chain():
    """
    A runner-up is judged on the same chain as its match.

    Ten vectors of a straight drive move 3 px towards the focus instead of away from it,
    their runner-ups at the static ends: from this pair alone the runner-ups are static
    scene, so the departures do not count. Where each chain ran 2 px towards the focus
    beyond its runner-up's motion over three earlier pairs, the runner-ups' chains depart as
    well, and the departures count.
    """
    field, _ = pair((0.0, 0.0, 0.0), (0.0, 0.0, 0.2), 0.1, seed=3)
    camera = estimate_camera_motion(field, intrinsics=INTRINSICS)
    towards = np.asarray(camera.fitted_foe) - field.prev_points
    towards /= np.hypot(*towards.T)[:, None]
    static = np.nan_to_num(camera.radial_px)
    chosen = np.flatnonzero(static > 3.0)[:10]
    cur = field.cur_points.copy()
    cur[chosen] = field.prev_points[chosen] + 3.0 * towards[chosen]
    runner_up = np.full((len(field), 2), np.nan, np.float32)
    runner_up[chosen] = field.cur_points[chosen] - cur[chosen]
    moved = MotionField(field.prev_points, cur, np.full(len(field), 100, np.int32),
                        np.full(len(field), 300, np.int32), field.image_size,
                        runner_up=runner_up)
    camera = estimate_camera_motion(moved, intrinsics=INTRINSICS)
    config = DetectionConfig()
    alone = moving_evidence(moved, camera, camera.fitted_foe, float('nan'), None, config)
    earlier = np.zeros((len(moved), 7))
    earlier[chosen, 0] = -static[chosen] - 2.0
    earlier[chosen, 1] = 3 * camera.noise_px ** 2
    chained = moving_evidence(moved, camera, camera.fitted_foe, float('nan'), None, config,
                              earlier)
    assert len(chosen) == 10 and not alone[1, chosen].any() and chained[1, chosen].all()


@pytest.mark.parametrize('runner_up_at, evidence', [
    (0.0, False),  # the runner-up is the true match: a repeat, no evidence
    (-12.0, True),  # the runner-up departs as much the other way: still evidence
    (None, True),  # a producer that sends no runner-ups: judged as before
])
def test_a_departure_counts_only_when_its_runner_up_departs_too(runner_up_at, evidence):
    """Test that a vector whose second-best candidate is static scene is no evidence."""
    field, camera, repeats = repeat_field(runner_up_at)
    config = DetectionConfig()
    departs = model_departures(field, camera, camera.fitted_foe, float('nan'), None, config)
    assert departs[0, repeats].all()  # across the lines through the FOE
    counted = moving_evidence(field, camera, camera.fitted_foe, float('nan'), None, config)
    assert counted[0, repeats].all() == evidence and counted[0, repeats].any() == evidence
    others = np.setdiff1d(np.arange(len(field)), repeats)
    assert counted[:, others].sum() <= 2  # the static scene stays static


LANE_FOCUS, LANE_RATE = (320.0, 180.0), 7.6e-4  # lane_field's focus, px, and road rate


def lane_field(car_rate=None, noise=0.1, seed=5):
    """
    Return (field, camera stand-in, car vectors) of a road in the ego lane and maybe a car.

    Focus (320, 180) of a 640x360 frame, road rate c = 7.6e-4 (50 km/h at 25 fps, 1.5 m,
    f 499 px): a road vector at r px from the focus, rows below it, moves radially c rows r.
    The car stands on row 30 below the focus, 36 px wide and up to the focus, and expands at
    ``car_rate`` per pair (None: no car; c * 30: stopped; 0: at the ego speed).
    """
    rng = np.random.default_rng(seed)
    road = np.column_stack([rng.uniform(160, 480, 150), rng.uniform(185, 360, 150)])
    road = road[np.abs(road[:, 0] - 320) <= 0.5 * 0.7 * 640 * (road[:, 1] - 180) / 180]
    car = np.column_stack([rng.uniform(302, 338, 30), rng.uniform(182, 210, 30)])
    road = road[~((np.abs(road[:, 0] - 320) <= 20) & (road[:, 1] <= 212))]  # hidden by it
    field, radial, is_car = expanding_field(road, car, car_rate, noise, rng)
    return field, camera_stand_in(radial, noise), is_car, (LANE_FOCUS, LANE_RATE)


def expanding_field(road, car, car_rate, noise, rng, gain=1.0):
    """
    Return (field, radial motion, car vectors) of ``lane_field``'s road and maybe a car.

    The static points (M, 2) move radially ``gain`` (scalar or (M,)) times c rows r, as the flat
    road there would (c = 7.6e-4 about the focus (320, 180)); the car's (K, 2) at ``car_rate`` r
    (None: no car); each with Gaussian noise of ``noise`` px drawn from ``rng``.
    """
    focus, rate = np.array(LANE_FOCUS), LANE_RATE
    points = road if car_rate is None else np.vstack([road, car])
    offset = points - focus
    radius = np.hypot(*offset.T)
    radial = rate * (points[:, 1] - focus[1]) * radius
    radial[:len(road)] *= gain
    is_car = np.arange(len(points)) >= len(road)
    if car_rate is not None:
        radial[is_car] = car_rate * radius[is_car]
    radial = radial + rng.normal(0, noise, len(points))
    cur = points + offset / radius[:, None] * radial[:, None]
    n = len(points)
    field = MotionField(points.astype(np.float32), cur.astype(np.float32),
                        np.zeros(n, np.int32), np.zeros(n, np.int32), (640, 360))
    return field, radial, is_car


def camera_stand_in(radial, noise):
    """Return a camera model of a straight drive: its vectors' radial motion, no rotation."""
    return SimpleNamespace(radial_px=radial, usable=np.ones(len(radial), bool), noise_px=noise,
                           yaw_px=0.0, z_yaw=0.0,
                           misplaced_share=0.0, focal_flow_px=lambda points: np.zeros(len(points)))


def chain_field(starts, ends):
    """Return a 640x360 field of the vectors from ``starts`` to ``ends``."""
    n = len(starts)
    return MotionField(np.asarray(starts, np.float32), np.asarray(ends, np.float32),
                       np.zeros(n, np.int32), np.zeros(n, np.int32), (640, 360))


def test_radial_chains_sum_the_earlier_pairs_of_a_chain_and_restart_at_an_ambiguous_match():
    """
    Radial chains sum the earlier pairs of each vector's chain, no further back than asked.

    A vector continues the one that ended within a pixel of its start; one that continues none
    has zero sums, and so does the next pair's continuation of an ambiguous match. Asked for
    more pairs than before, a chain gives what it kept; asked for fewer, its newest.
    """
    chains = RadialChains(span=4)
    terms = np.arange(14, dtype=float).reshape(2, 7)
    reliable = np.ones(2, bool)
    first = chain_field([[100, 100], [300, 200]], [[101, 100], [300, 201]])
    assert not chains.update(first, terms, 2, reliable).any()
    second = chain_field([[101.4, 100], [500, 300]], [[102, 100], [501, 300]])
    earlier = chains.update(second, terms + 100, 4, np.array([True, False]))
    np.testing.assert_array_equal(earlier, [terms[0], np.zeros(7)])
    third = chain_field([[102, 100], [501, 300]], [[103, 100], [502, 300]])
    np.testing.assert_array_equal(chains.update(third, terms + 1000, 4, reliable),
                                  [2 * terms[0] + 100, np.zeros(7)])
    fourth = chain_field([[103, 100]], [[104, 100]])
    np.testing.assert_array_equal(chains.update(fourth, terms[:1], 2, reliable[:1]),
                                  terms[:1] + 1000)
    with pytest.raises(ValueError, match='at least one pair'):
        chains.update(fourth, terms[:1], 0, reliable[:1])


@pytest.mark.parametrize('misplaced_share, departs', [(0.0, True), (0.05, False)])
def test_a_steady_pull_under_one_pairs_noise_departs_along_its_chain(misplaced_share, departs):
    """
    A steady pull towards the focus under one pair's noise departs along its chain.

    -0.3 px a pair at 0.1 px of noise is under 4 noise levels (moving_sigmas) in one pair; over
    four, -1.2 px against 4 x 0.2 px of noise independent from pair to pair, it departs. The
    flow the model misplaces (here 0.1 px a pair) is alike from pair to pair: it adds up in
    full, and four pairs of it (0.4 px) keep the same pull within the static scene.
    """
    field = chain_field([[420.0, 180.0]], [[419.7, 180.0]])
    camera = SimpleNamespace(radial_px=np.array([-0.3]), epipolar_px=np.zeros(1),
                             usable=np.ones(1, bool), noise_px=0.1,
                             misplaced_share=misplaced_share,
                             focal_flow_px=lambda points: np.full(len(points), 2.0))
    focus, config = (320.0, 180.0), DetectionConfig()
    one_pair = radial_terms(field, camera, focus, float('nan'))
    alone = model_departures(field, camera, focus, float('nan'), None, config)
    chained = model_departures(field, camera, focus, float('nan'), None, config, 3 * one_pair)
    assert not alone[1, 0] and chained[1, 0] == departs


@pytest.mark.parametrize('car_rate', [7.6e-4 * 30, 0.0])
def test_the_vectors_in_a_box_bound_its_time_to_contact(car_rate):
    """
    The vectors in a box bound its time to contact.

    The car of ``lane_field`` stopped ahead (expanding 2.3 % a pair at 25 fps: contact in
    1.75 s) allows contact a little sooner than that (its rate plus ``expansion_k`` standard
    errors) and reaches it a little later (its rate less as many); keeping the ego speed, it
    allows no contact within any time. A box much wider than the vectors that follow the
    expansion does not close in by them. A box with fewer vectors than ``expansion_vectors``
    cannot say, nor one whose vectors have no finite start, nor a pair whose span is not known
    yet.
    """
    field, camera, is_car, (focus, _) = lane_field(car_rate)
    camera.rotational_flow = lambda points: np.zeros_like(points)
    config, pair_s = DetectionConfig(), 0.04

    def bounds(field=field, box=(302, 182, 36, 28), pair_s=pair_s, config=config):
        return box_contact_times(field, camera, focus, box, pair_s, config)

    contact = bounds()
    if car_rate:
        assert 0.8 * pair_s / car_rate < contact.soonest < pair_s / car_rate < contact.latest
        assert contact.latest < 1.25 * pair_s / car_rate
        # a box five times as wide, of which the car's vectors span a fifth: they allow the
        # contact but do not confirm that the box closes in
        wide = bounds(box=(230, 182, 180, 28))
        assert wide.soonest < pair_s / car_rate and wide.latest == float('inf')
    else:
        assert contact.soonest > 10.0 and contact.latest == float('inf')
    lost = MotionField(np.where(is_car[:, None], np.nan, field.prev_points).astype(np.float32),
                       field.cur_points, field.distance, field.gap, field.image_size)
    for unknown in (bounds(box=(302, 182, 2, 2)), bounds(config=DetectionConfig(expansion_k=0.0)),
                    bounds(pair_s=float('nan')),  # the period not yet known
                    bounds(field=lost)):  # no finite vector in the box
        assert np.isnan(unknown.soonest) and np.isnan(unknown.latest)


def test_the_points_that_confirm_a_box_closes_in_span_half_of_it():
    """
    Test that an expansion confirms a box closes in only where the points following it span it.

    40 points over a box 100 x 60 px expand by 2 % about the focus over a span of 0.04 s
    (contact 2 s after it); 20 more move at random. Over the box they span, the expansion
    allows and confirms contact in 2 s; in a box twice as tall (they span under half its
    height) it allows it but does not confirm it; nor where the points that follow it are a
    cluster 30 px wide and the random ones span the box.
    """
    rng = np.random.default_rng(4)
    focus, config, span_s = np.array([320.0, 180.0]), DetectionConfig(), 0.04
    grid = np.column_stack([rng.uniform(270, 370, 40), rng.uniform(200, 260, 40)])
    noise = np.column_stack([rng.uniform(270, 370, 20), rng.uniform(200, 260, 20)])

    def times(points, box):
        moved = np.vstack([0.02 * (points - focus), rng.normal(0, 3.0, (20, 2))])
        return expansion_contact_times(np.vstack([points, noise]), moved, focus, span_s, config,
                                       box)

    own = times(grid, (270, 200, 100, 60))
    assert own.soonest == pytest.approx(2.0) and own.latest == pytest.approx(2.0)
    tall = times(grid, (270, 140, 100, 121))
    assert tall.soonest == pytest.approx(2.0) and tall.latest == float('inf')
    cluster = np.column_stack([rng.uniform(305, 335, 40), rng.uniform(200, 260, 40)])
    narrow = times(cluster, (270, 200, 100, 60))
    assert narrow.soonest == pytest.approx(2.0) and narrow.latest == float('inf')


LANE_SLOPE = 0.5 * 0.7 * 640 / 180  # the lane of lane_field: 0.7 of the width at the bottom


def pooled_lane(pairs, config, pair_s=0.04, extent=False):
    """
    Return standing_in_lane's vectors over (field, camera, focus, rate) pairs, the latest last.

    With ``extent``: (those vectors, the extent of the evidence).
    """
    members, box = standing_in_lane([lane_vectors(field, camera, focus, rate, 320.0, pair_s,
                                                  config)
                                     for field, camera, focus, rate in pairs], LANE_SLOPE, config)
    return (members, box) if extent else members


@pytest.mark.parametrize('car_rate, found', [(7.6e-4 * 30, True), (None, False), (0.0, False)])
def test_what_stands_in_the_lane_and_closes_in_is_found_pooled(car_rate, found):
    """
    Test the pooled test of the ego lane: a car stopped ahead, not the road alone.

    A car stopped 25 m ahead, seen at 50 km/h, moves 0.1-0.4 px a pair, each vector under its
    own limit; pooled, the upright surface closing in is found, and what it returns is the car
    (its upper half at least: near its foot the car and the road move alike). The road alone,
    or a car at the ego speed (closing at 0), gives nothing.
    """
    field, camera, is_car, (focus, rate) = lane_field(car_rate)
    members, extent = pooled_lane([(field, camera, focus, rate)],
                                  DetectionConfig(lane_ttc_s=60.0), extent=True)
    if not found:
        assert not members.any() and extent is None
        return
    assert members[is_car].mean() >= 0.5 and is_car[members].mean() >= 0.9
    # the evidence's extent: within the car's columns (302-338 about 320), below the focus,
    # down to the lowest row of its evidence, above the row it stands on (30 below the focus)
    left, top, right, foot = extent
    assert -18 - 1e-6 <= left < right <= 18 + 1e-6 and 0 < top < 15 and top < foot <= 30


def test_what_stands_in_the_lane_is_boxed_where_its_evidence_is_now():
    """
    Test the box of what stands in the lane: the evidence where it is now, tracked or not.

    The stopped car of ``lane_field`` spans columns 302-338. This pair matched vectors on its
    left half only; the lane's corners tracked across the pool hold all of it. Boxed, it
    reaches from the left half's vectors well into the right half (as far as the window that
    explains it best reaches: 332), a candidate of its own; without the tracked corners (an
    earlier pair of the pool instead), this pair's vectors alone: its left half, which only
    joins the candidates it touches. So does a pool whose tracked corners are off the car,
    leaving too little of the evidence where it is now (two of this pair's vectors): no box of
    a vector or two stands alone. Nor does a pool without tracked corners whose latest pair
    has all the evidence an extent needs: its box is that pair's vectors'. This pair alone
    (the left half) is too little evidence.
    """
    config = DetectionConfig(lane_ttc_s=60.0)

    def pair_vectors(seed, keep=None, current=False):
        field, camera, is_car, (focus, rate) = lane_field(7.6e-4 * 30, seed=seed)
        if keep is not None:
            kept = ~is_car | keep(field.prev_points)
            field, camera = field.select(kept), camera_stand_in(camera.radial_px[kept], 0.1)
        vectors = lane_vectors(field, camera, focus, rate, 320.0, 0.04, config)
        return field, focus, dataclasses.replace(vectors, current=current)

    _, _, earlier = pair_vectors(7)
    _, _, tracked = pair_vectors(8, current=True)
    field, focus, latest = pair_vectors(5, keep=lambda points: points[:, 0] < 320)
    for pool, right in (([earlier, tracked, latest], (328, 338)),
                        ([tracked, latest], (328, 338)), ([earlier, latest], (310, 321))):
        standing, box, own = lane_candidate(field, (pool, LANE_SLOPE, 320.0, 0.0), focus,
                                            (360, 640), config)
        assert standing.any() and own == (tracked in pool)
        x0, y0, x1, y1 = box
        assert 302 <= x0 < 320 and right[0] <= x1 <= right[1] and 180 < y0 < y1 <= 212
    assert lane_candidate(field, ([latest], LANE_SLOPE, 320.0, 0.0), focus, (360, 640),
                          config)[1] is None
    assert lane_candidate(field, None, focus, (360, 640), config)[1] is None
    off_car = dataclasses.replace(tracked, offset=tracked.offset[:2] + 200.0, **{
        name: getattr(tracked, name)[:2] for name in ('rows_below', 'radius', 'radial', 'road',
                                                      'noise')})
    field, focus, few = pair_vectors(5, keep=lambda points: points[:, 0] < 306)
    standing, box, own = lane_candidate(field, ([earlier, pair_vectors(9)[2], off_car, few],
                                                LANE_SLOPE, 320.0, 0.0), focus, (360, 640),
                                        config)
    assert 0 < standing.sum() < config.expansion_vectors and box is not None and not own
    # untracked, with all the evidence the extent needs in this pair: still this pair's vectors
    field, focus, whole = pair_vectors(5)
    pool = [earlier, whole]
    assert standing_in_lane(pool, LANE_SLOPE, config)[1] is not None
    standing, box, own = lane_candidate(field, (pool, LANE_SLOPE, 320.0, 0.0), focus,
                                        (360, 640), config)
    assert not own and box == points_box(field.cur_points[standing])


def test_the_path_of_a_turning_car_is_where_its_circle_runs():
    """
    Test ``path_bend`` against the circle a car at a constant yaw rate drives.

    At 50 km/h and 25 fps (0.556 m a frame), 1.5 m up, f 500 px, turning 0.01 rad a frame: the
    circle's radius is 55.6 m; 10-30 m ahead it runs 0.9-8.8 m to the side of the heading. The
    image of that at those depths, bend / b px at the rows b the flat road has there, is within
    a tenth (the parabola Z^2 / 2R of the circle, 15 % short at 40 m, 180 px off the lane's
    centre by then); no yaw, or no road rate, is the straight lane.
    """
    f, height, speed, yaw = 500.0, 1.5, 50 / 3.6 / 25, 0.01
    radius = speed / yaw
    depth = np.array([10.0, 20.0, 30.0])
    side = radius - np.sqrt(radius ** 2 - depth ** 2)
    rows = f * height / depth
    np.testing.assert_allclose(path_bend(f * yaw, speed / (f * height)) / rows,
                               f * side / depth, rtol=0.1)
    assert path_bend(0.0, 7.6e-4) == 0.0 and path_bend(5.0, float('nan')) == 0.0


@pytest.mark.parametrize('yaw, z_yaw, found', [(4.0, 100.0, False), (1.2, 100.0, False),
                                               (0.5, 100.0, True), (4.0, 2.0, True)])
def test_the_lane_is_read_where_it_holds_a_turning_cars_path(yaw, z_yaw, found):
    """
    Test that a turn leaves the lane unread where its path has left it, and only a real turn.

    At the road rate of ``lane_field`` the stopped car stands 30 rows below the focus. Turning
    at 4 px a pair (100 standard errors) the path is 88 px right of the straight lane at that
    depth, and the straight lane holds it only from 65 rows down: nothing there stands. At
    0.5 px a pair it is 11 px off (held from 23 rows down): the car is found. 4 px at 2 standard
    errors is a straight drive's noise (``path_yaw_px`` 0): found.
    """
    field, camera, is_car, (focus, rate) = lane_field(7.6e-4 * 30)
    config = DetectionConfig(lane_ttc_s=60.0)
    camera = SimpleNamespace(**{**vars(camera), 'yaw_px': yaw, 'z_yaw': z_yaw})
    bend = path_bend(path_yaw_px(camera, config), rate)
    assert straight_from(bend, LANE_SLOPE) == pytest.approx(
        {4.0: 65.0, 1.2: 35.6, 0.5: 23.0}[yaw] if z_yaw > 4 else 0.0, abs=0.5)
    members, extent = standing_in_lane([lane_vectors(field, camera, focus, rate, 320.0, 0.04,
                                                     config)], LANE_SLOPE, config, bend)
    if not found:
        assert not members.any() and extent is None
        return
    assert members[is_car].mean() >= 0.5 and is_car[members].mean() >= 0.9


@pytest.mark.parametrize('car_rate', [7.6e-4 * 30, None, 0.0])
def test_pooling_pairs_finds_what_one_pair_alone_misses_and_nothing_else(car_rate):
    """
    Test that five pairs pooled find the stopped car where the latest pair alone rarely does.

    Ten drives of five pairs each (independent noise): the latest pair alone finds the car in
    3 of them, the five pooled in 8; the road alone, or a car at the ego speed, in none.
    """
    config = DetectionConfig()
    alone = pooled = 0
    for drive in range(10):
        pairs = [lane_field(car_rate, seed=100 * drive + k) for k in range(5)]
        is_car = pairs[-1][2]
        pairs = [(field, camera, focus, rate) for field, camera, _, (focus, rate) in pairs]
        latest, together = pooled_lane(pairs[-1:], config), pooled_lane(pairs, config)
        if car_rate is None or car_rate == 0.0:
            assert not latest.any() and not together.any()
            continue
        assert not together.any() or is_car[together].mean() >= 0.9
        alone += latest[is_car].mean() >= 0.5
        pooled += together[is_car].mean() >= 0.5
    if car_rate:
        assert alone <= 5 and pooled >= 8


def graded_road(rise=1.0, car_rate=None, noise=0.1, seed=3, road_vectors=600, verge=0):
    """
    Return (field, camera stand-in, car vectors, focus, rate) of a road across the whole width.

    As ``lane_field``'s road (c = 7.6e-4), ``road_vectors`` over a 640x360 frame below the focus,
    its rows nearer the focus than 40 below it moving ``rise`` times as fast (a sag ahead whose
    far road is that much nearer than the flat road's at its rows); ``verge`` static points
    standing beside the road there (columns 0-130 and 510-640, rows 4-40 below the focus,
    three times as near as the road at their rows); and maybe ``lane_field``'s car standing in
    the lane (``car_rate``), 60 vectors of it.
    """
    rng = np.random.default_rng(seed)
    road = np.column_stack([rng.uniform(0, 640, road_vectors),
                            rng.uniform(186, 360, road_vectors)])
    side = np.where(rng.random(verge) < 0.5, rng.uniform(0, 130, verge),
                    rng.uniform(510, 640, verge))
    static = np.vstack([road, np.column_stack([side, rng.uniform(184, 220, verge)])])
    gain = np.concatenate([np.where(road[:, 1] - LANE_FOCUS[1] < 40, rise, 1.0),
                           np.full(verge, 3.0)])
    car = np.column_stack([rng.uniform(302, 338, 60), rng.uniform(182, 210, 60)])
    field, radial, is_car = expanding_field(static, car, car_rate, noise, rng, gain)
    camera = camera_stand_in(radial, noise)
    camera.inliers, camera.z_expansion = np.ones(len(field), bool), 100.0
    return field, camera, is_car, LANE_FOCUS, LANE_RATE


def profile_of(field, camera, focus, config=DetectionConfig()):
    """Return ``road_profile`` of a pair read beside ``lane_field``'s lane."""
    return road_profile(field, camera, focus, road_rate(field, camera, focus, config), 320.0,
                        LANE_SLOPE, config)


def test_the_road_profile_reads_a_sag_and_not_what_stands_in_the_lane_or_beside_the_road(
        monkeypatch):
    """
    Test the road's profile: 1 on a flat road, faster where a sag's far road is nearer.

    Of 2400 road vectors, its bands above the row 40 below the focus read the sag's 1.6;
    those below it, and every band of the flat road, 1 (within a tenth). Neither a stopped car
    in the lane (its 60 vectors within 30 rows of the focus, expanding faster than the road at
    their rows, up to 15 times, among 600 of the road's; read in the lane too, they raise its
    band at row 20 to 1.4) nor static things on the verge beyond the lanes either side at
    those rows (600, three times as near as the road there) raise it: it is read on the lanes
    beside the ego lane (read out to the frame's edges, the verge raises it). Without a road
    rate it says nothing.
    """
    field, camera, _, focus, _ = graded_road(road_vectors=2400)
    rows, shares = profile_of(field, camera, focus)
    assert len(rows) >= 8 and np.all(np.abs(shares - 1.0) <= 0.1)
    field, camera, _, focus, _ = graded_road(rise=1.6, road_vectors=2400)
    rows, shares = profile_of(field, camera, focus)
    assert np.all(np.abs(shares[rows < 36] - 1.6) <= 0.16) and (rows < 36).sum() >= 2
    assert np.all(np.abs(shares[rows > 44] - 1.0) <= 0.1)
    for crowded in ({'car_rate': rate_at_foot(30.0), 'road_vectors': 600},
                    {'verge': 600, 'road_vectors': 1200}):
        field, camera, _, focus, _ = graded_road(**crowded)
        np.testing.assert_allclose(profile_of(field, camera, focus)[1], 1.0, atol=0.1)
    monkeypatch.setattr(motion_cues, 'ADJACENT_LANES', np.inf)
    rows, shares = profile_of(field, camera, focus)
    assert shares[rows < 30].max() > 1.2
    assert road_profile(field, camera, focus, float('nan'), 320.0, LANE_SLOPE,
                        DetectionConfig()) is None


def rate_at_foot(foot_rows, share=1.0):
    """
    Return the expansion per pair of something standing on row ``foot_rows`` below the focus.

    Closing at ``share`` of the ego speed, on ``graded_road``'s and ``lane_field``'s road.
    """
    return share * LANE_RATE * foot_rows


def test_a_sag_ahead_stands_in_the_lane_only_against_the_flat_road():
    """
    Test that the lane pooling judges the lane's vectors against the road's profile.

    The far road of a steep sag (rows within 40 of the focus 2.5 times as fast as the flat
    road's; 4000 road vectors a pair), pooled over five pairs, stands in the lane as something
    closing in when judged against the flat road with the profile's band (``lane_road_share``)
    in 8 or more of ten drives (all ten as measured), and in none against each pair's profile
    read beside the lane (which reads it as twice the flat road, the most ``road_share``
    allows).
    """
    config = DetectionConfig(lane_ttc_s=60.0)
    flat = (np.zeros(1), np.ones(1))  # a profile that reads the flat road
    stands = {'flat': 0, 'read': 0}
    for drive in range(10):
        pools = {'flat': [], 'read': []}
        for taken in range(5):
            field, camera, _, focus, rate = graded_road(rise=2.5, seed=100 * drive + taken,
                                                        road_vectors=4000)
            for name, profile in (('flat', flat), ('read', profile_of(field, camera, focus))):
                pools[name].append(lane_vectors(field, camera, focus, rate, 320.0, 0.04, config,
                                                profile))
        for name, pool in pools.items():
            stands[name] += standing_in_lane(pool, LANE_SLOPE, config)[1] is not None
    assert stands['flat'] >= 8 and stands['read'] == 0


def test_a_lead_closing_at_a_third_of_the_ego_speed_stands_out_of_the_lane_road_band():
    """
    Test the lane's road band: a lead closing at 0.3 of the ego speed is told from the road.

    Standing 30 rows below the focus (``graded_road``, read on its profile), its vectors move
    as the road does at 0.3 of that row, so the band of 0.5 about the road (0.5-2 times it)
    holds those of its rows 0.15-0.6 of the way down to its foot: pooled over five pairs it is
    told from the road in none of ten drives, as measured. The band of 0.6 (0.6-1.67 times)
    holds 0.18-0.5 of the way: in 7 of them at least, 5 more than with 0.5, and what is found
    is the car.
    """
    found = {}
    for share in (0.5, 0.6):
        config = DetectionConfig(lane_ttc_s=60.0, lane_road_share=share)
        found[share] = 0
        for drive in range(10):
            pool = []
            for taken in range(5):
                field, camera, is_car, focus, rate = graded_road(
                    car_rate=rate_at_foot(30.0, 0.3), seed=40 + 10 * drive + taken,
                    road_vectors=400)
                pool.append(lane_vectors(field, camera, focus, rate, 320.0, 0.04, config,
                                         profile_of(field, camera, focus, config)))
            members = standing_in_lane(pool, LANE_SLOPE, config)[0]
            found[share] += members[is_car].mean() >= 0.5
            assert not members.any() or is_car[members].mean() >= 0.9
    assert found[0.6] >= 7 and found[0.6] - found[0.5] >= 5


def test_the_lane_pool_holds_the_pairs_of_lane_pool_s_and_restarts_without_a_road():
    """Test the monitor's pool: the pairs that ended within lane_pool_s, none after a gap."""
    monitor = SurroundMonitor(MonitorConfig(lane_pool_s=0.1))
    pooled = [monitor._pool_lane(k, k * 40_000_000) for k in range(4)]
    assert pooled == [[0], [0, 1], [0, 1, 2], [1, 2, 3]]
    assert monitor._pool_lane(None, 160_000_000) is None
    assert monitor._pool_lane(5, 200_000_000) == [5]
    alone = SurroundMonitor(MonitorConfig(lane_pool_s=0.0))
    assert [alone._pool_lane(k, k * 40_000_000) for k in range(2)] == [[0], [1]]
    # at 25 fps 0.2 s is 5 pairs, however the stamps jitter by half a millisecond
    jittery, held = SurroundMonitor(), []
    stamps = 40_000_000 * np.arange(40) + np.random.default_rng(1).integers(-500_000, 500_000, 40)
    for stamp in stamps.tolist():
        jittery._clock.tick(stamp)
        held.append(len(jittery._pool_lane(0, stamp)))
    assert set(held[10:]) == {5}


def test_the_frames_kept_hold_the_tracks_span_up_to_60_fps():
    """
    Test that a moving camera keeps the frames ``lane_track_s`` reaches back over, to 60 fps.

    0.32 s is 8 pairs at 25 fps, 10 at 30, 16 at 50 and 19 at 60 fps: all kept, though the
    difference's and the radial cues' spans stop at ``MAX_SPAN_PAIRS`` (10).
    """
    from syba_ros.core.monitor import MAX_SPAN_PAIRS, MAX_TRACK_PAIRS

    monitor = SurroundMonitor()
    wanted = [monitor._span_pairs(monitor.config.lane_track_s, 1 / fps, MAX_TRACK_PAIRS)
              for fps in (25, 30, 50, 60)]
    assert wanted == [8, 10, 16, 19] and monitor._past.maxlen >= max(wanted)
    assert monitor._span_pairs(1.0, 1 / 60) == MAX_SPAN_PAIRS


@pytest.mark.slow
def test_the_monitor_pools_a_moving_cameras_lane_and_not_a_still_ones_or_across_a_gap(
        monkeypatch):
    """
    Test the pool in the monitor: the last 0.2 s of a drive, nothing for a still camera.

    At 25 fps the pool holds the pairs of the last 0.2 s (5), and the lane's corners are
    tracked across ``lane_track_s``, 0.32 s back (8 pairs), read at the pool's centre, 5/16 of
    the span before its end; with ``lane_track_s`` 0, across the pool's pairs, read at their
    middle. A pair without a camera model among the frames kept starts the span after it. A
    pair whose previous frame is not the last one seen (a skipped pair) restarts both; a still
    camera pools and tracks nothing. A pair with no lane to pool (no road rate) restarts the
    pool and reads no tracks: the last pair's are not this one's.
    """
    import syba_ros.core.monitor as monitor_module
    read_at, track = [], monitor_module.tracked_lane_vectors

    def tracked(*args, **kwargs):
        read_at.append(args[-1])
        return track(*args, **kwargs)

    monkeypatch.setattr(monitor_module, 'tracked_lane_vectors', tracked)
    for moving_camera, track_s, held, span_s, middle in (
            (True, 0.32, 5, 0.32, 1 - 5 / 16), (True, 0.0, 5, 0.2, 0.5),
            (False, 0.32, 0, None, None)):
        frames = list(Scene('empty', moving_camera=moving_camera, frames=17))
        estimator = MotionFieldEstimator(FieldConfig())
        monitor = SurroundMonitor(MonitorConfig(lane_track_s=track_s))
        estimator.push(frames[0].image)
        for k in range(1, 17):
            if k == 16 and moving_camera and track_s:
                assert monitor._lane_tracks.span_s == pytest.approx(span_s)
                assert read_at[-1] == pytest.approx(middle)
                # a pair without a camera model 7 back, 8 after this one: 7 pairs tracked
                *kept, _, frames_of = monitor._past[-7]
                monitor._past[-7] = (*kept, None, frames_of)
                span_s, middle = 0.28, 1 - 5 / 14
            monitor.update(frames[k - 1].image, frames[k].image,
                           estimator.push(frames[k].image), frames[k].stamp_ns,
                           frames[k - 1].stamp_ns)
        assert len(monitor._lane_pool) == held
        tracks = monitor._lane_tracks
        assert (tracks.span_s == pytest.approx(span_s)) if moving_camera else tracks is None
        if moving_camera:
            assert read_at[-1] == pytest.approx(middle)
    frames = list(Scene('empty', frames=16))
    estimator, monitor = MotionFieldEstimator(FieldConfig()), SurroundMonitor()
    estimator.push(frames[0].image)
    for k in range(1, 12):
        field = estimator.push(frames[k].image)
        skipped = frames[k - 1].stamp_ns - (1 if k == 10 else 0)  # pair 10 follows a gap
        monitor.update(frames[k - 1].image, frames[k].image, field, frames[k].stamp_ns, skipped)
    assert len(monitor._lane_pool) == 2
    assert monitor._lane_tracks.span_s == pytest.approx(0.08)
    monkeypatch.setattr('syba_ros.core.monitor.lane_vectors', lambda *args: None)
    field = estimator.push(frames[12].image)
    monitor.update(frames[11].image, frames[12].image, field, frames[12].stamp_ns,
                   frames[11].stamp_ns)
    assert not monitor._lane_pool and monitor._lane_tracks is None


@pytest.mark.slow
def test_lane_pooling_warns_of_a_stopped_car_before_contact_and_never_of_one_keeping_pace():
    """
    Test the rear-end replays with the lane pooled: warned, and never the control.

    At 50 km/h towards a stopped car the first slowing_ahead warning comes over a second
    before contact, earlier than with the pair alone (lane_pool_s 0; without pooling,
    lane_ttc_s 0: over a second later, if at all); the lead at the ego speed never warns.
    """
    first, _, flagged, _ = rear_end_replay('stationary', 50.0)
    assert first >= 1.0 and flagged >= 10
    assert first > rear_end_replay('stationary', 50.0, MonitorConfig(lane_pool_s=0.0))[0]
    unpooled = rear_end_replay('stationary', 50.0, MonitorConfig(lane_ttc_s=0.0))[0]
    assert np.isnan(unpooled) or unpooled < first - 1.0
    assert rear_end_replay('same_speed', 50.0)[2] == 0


@pytest.mark.slow
def test_a_lead_braking_ahead_is_warned_of_as_slowing_from_its_first_warning():
    """
    Test the rear-end replay of a lead braking at 4 m/s^2 40 m ahead of the ego car at 75 km/h.

    Where its texture is mostly at its roof, and some at its bumper, the windows that hold all
    of it are in the lane (``test_a_lead_stands_as_low_as_a_few_of_its_vectors_reach``): it is
    boxed whole from its first pairs, and its first warning is ``slowing_ahead``, 2.6 s or more
    before contact (docs/monitoring.md, "Pooling the ego lane").
    """
    first_slowing, first_any, flagged, _ = rear_end_replay('braking', 75.0)
    assert first_slowing >= 2.6 and first_any == first_slowing and flagged >= 10


@pytest.mark.slow
def test_a_stopped_car_ahead_becomes_an_error_its_vectors_confirm_before_contact():
    """
    Test that the monitor raises an ERROR on a stopped lead car, and only once it is close.

    At 50 km/h towards a stopped car, the box's growth and the vectors in it agree on contact
    within ``ttc_error_s`` (2 s) before the true time to contact is 1.5 s; no ERROR comes
    while contact is further off than 2.5 s. With the vectors not read (``expansion_k`` 0) the
    box alone decides: it still warns in time, but the lane's tracks box the lead from about
    3 s before contact, 24 px wide, and that box's growth alone raises an ERROR that early,
    which the vectors' check holds back.
    """
    def errors(config):
        replay = rear_end('stationary', 50.0)
        return [float(replay.ttc_s[frame.index]) for frame, result, _ in
                run_pairs(replay.scene(), config)
                for warning in result.warnings if warning.level == 'ERROR']

    checked, unchecked = errors(MonitorConfig()), errors(MonitorConfig(expansion_k=0.0))
    assert checked and 1.5 < max(checked) <= 2.5
    assert unchecked and max(unchecked) >= max(checked)  # the check only holds back


@pytest.mark.slow
def test_slowing_warn_after_s_holds_a_forward_collision_warning_that_long_and_no_more():
    """
    The ``slowing_warn_after_s`` setting holds a slowing_ahead warning that long and no more.

    Towards a stopped car at 50 km/h (25 fps) every slowing_ahead warning comes from a track
    seen at least that long, and the first comes as much earlier before contact as the wait
    is shorter; a car passing keeps ``warn_after_s``, and a longer slowing wait than
    ``warn_after_s`` delays nothing. Where no vectors can confirm the closing in (a still
    camera has no camera model to judge them by) a car slowing ahead waits ``warn_after_s``.
    How much earlier is measured with the lane's corners not tracked (``lane_corners`` 0):
    tracked, the lead is found from 3 s before contact, 20 px wide, with gaps of a few frames
    that end its first tracks, so a longer wait restarts on a later track (0.76 s later for
    0.3 s more wait).
    """
    period_s = 1 / 25.0
    for corners in (100, 0):
        first = {}
        for wait_s in (0.2, 0.5, 0.8):
            config = MonitorConfig(slowing_warn_after_s=wait_s, warn_after_s=0.5,
                                   lane_corners=corners)
            ages = [w.age for _, result, _ in run_pairs(rear_end('stationary', 50.0).scene(),
                                                        config)
                    for w in result.warnings if w.event == 'slowing_ahead']
            assert ages and min(ages) * period_s >= min(wait_s, 0.5) - 1e-9
            first[wait_s] = rear_end_replay('stationary', 50.0, config)[0]
        assert first[0.8] == first[0.5] and first[0.2] > first[0.5]
    assert first[0.2] - first[0.5] == pytest.approx(0.3, abs=0.05)
    passing = [w.age for _, result, _ in run_pairs(Scene('passing', frames=FRAMES),
                                                   MonitorConfig(slowing_warn_after_s=0.0))
               for w in result.warnings]
    assert passing and min(passing) * period_s >= 0.5 - 1e-9
    unconfirmed = [w.age for _, result, _ in run_pairs(
        Scene('slowing_ahead', moving_camera=False, frames=FRAMES),
        MonitorConfig(slowing_warn_after_s=0.0)) for w in result.warnings
        if w.event == 'slowing_ahead']
    assert unconfirmed and min(unconfirmed) * period_s >= 0.5 - 1e-9


def test_far_structure_beside_the_road_is_not_standing_in_the_lane():
    """
    Test that the bases of far poles beside the road, near the focus, are not in the lane.

    Poles 6.9 m beside the lane centre, 60-80 m ahead, stand on rows 9-12 below the focus,
    at 4.6 times that from the lane centre; their points from the base up expand as the road
    at the base does (static, upright). A window reaching down to the road 30 rows below
    holds them within a quarter lane of its centre (the far road being plain), but at the
    row where they stand they are beyond the lane.
    """
    field, camera, _, (focus, rate) = lane_field(None)
    near = field.prev_points[:, 1] > focus[1] + 90  # the far road is plain: no vectors
    field = field.select(near)
    camera = SimpleNamespace(radial_px=camera.radial_px[near])
    rng = np.random.default_rng(9)
    base = np.repeat(rng.uniform(9, 12, 12), 4)  # 12 poles, 4 points each from the base up
    rows = base * np.tile([1.0, 0.6, 0.35, 0.2], 12)
    side = np.repeat(np.where(np.arange(12) % 2, 1.0, -1.0), 4)
    poles = np.column_stack([focus[0] + side * 4.6 * base, focus[1] + rows])
    offset = poles - np.asarray(focus)
    radius = np.hypot(*offset.T)
    radial = rate * base * radius + rng.normal(0, 0.1, 48)  # static: the road's rate at the base
    prev = np.vstack([field.prev_points, poles]).astype(np.float32)
    cur = np.vstack([field.cur_points, poles + offset / radius[:, None] * radial[:, None]])
    n = len(prev)
    both = MotionField(prev, cur.astype(np.float32), np.zeros(n, np.int32),
                       np.zeros(n, np.int32), (640, 360))
    camera = camera_stand_in(np.concatenate([camera.radial_px, radial]), 0.1)
    assert not pooled_lane([(both, camera, focus, rate)], DetectionConfig(lane_ttc_s=60.0)).any()


def lead_in_lane(roof, bumper, seed=3):
    """
    Return a pool of one pair: a lead in the lane closing in more slowly than static things.

    The road's rate c is 0.0185 per s and px below the focus (50 km/h, f 500 px, 1.5 m up). The
    lead stands 30 rows below the focus and closes at 12 c, as static structure standing on row
    12 would (it drives away at 60 % of the ego speed). Its texture is ``roof`` vectors 2-5 rows
    below the focus and ``bumper`` vectors 27-30 rows below, spread over 16 px either side of the
    lane's centre; its plain middle matches none. The road beyond it is the road's alone.
    """
    rng = np.random.default_rng(seed)
    rate, car = 0.0185, roof + bumper
    rows = np.concatenate([rng.uniform(2, 5, roof), rng.uniform(27, 30, bumper),
                           rng.uniform(32, 100, 80)])
    offset = np.concatenate([rng.permutation(np.linspace(-16, 16, car)),
                             rng.uniform(-0.2, 0.2, 80) * LANE_SLOPE * rows[car:]])
    radius = np.hypot(rows, offset)
    road = rate * rows * radius
    radial = np.where(np.arange(len(rows)) < car, 12 * rate * radius, road)
    return [LaneVectors(len(rows), np.arange(len(rows)), rows, offset, radius, radial, road,
                        np.full(len(rows), 0.05), rate, (5.0, 150.0))]


@pytest.mark.parametrize('roof, bumper, whole', [(40, 6, True), (12, 12, True), (40, 2, False),
                                                 (40, 0, False)])
def test_a_lead_stands_as_low_as_a_few_of_its_vectors_reach(roof, bumper, whole):
    """
    Test where a lead in the lane stands: as low as the third lowest row of its own evidence.

    A lead closing at 12 c (c: the road's rate) stands on row 30, lower than static structure
    closing as fast (row 12), where the lane (1.24 px a row either side) is narrower than the
    lead (16 px either side). Its texture is at its roof and its bumper. With 6 vectors at its
    bumper and 40 at its roof its evidence reaches its foot, and all of it stands in the lane:
    how much more of it is at its roof does not matter. Two vectors at its bumper do not decide
    where it stands, and with none only its roof's middle, which fits in the lane at row 12,
    stands.
    """
    members, extent = standing_in_lane(lead_in_lane(roof, bumper), LANE_SLOPE,
                                       DetectionConfig(lane_ttc_s=60.0))
    left, top, right, foot = extent
    assert top < 3
    if whole:
        assert left < -15 and right > 15 and 27 < foot <= 30 and members.sum() == roof + bumper
    else:
        assert -15 < left < right < 15 and foot < 5 and members.sum() < roof


def test_what_moves_towards_the_focus_above_the_horizon_is_boxed_by_its_vectors():
    """
    What moves towards the focus above the horizon is boxed by its vectors.

    The upper body of a lorry passing close rises above the horizon, where no difference is
    taken; its vectors move towards the focus of expansion, which nothing static does there
    either. They are boxed whole, and the static scene around them is not.
    """
    from helpers import Blob, pair
    from syba_ros.core.alignment import Alignment, OK
    from syba_ros.core.detection import detect

    foe = np.array([INTRINSICS.cx, INTRINSICS.cy])  # driving straight ahead
    centre = np.array([250.0, 110.0])  # left of the focus, above the horizon
    towards = 2.0 * (foe - centre) / np.hypot(*(foe - centre))
    field, truth = pair(translation=(0.0, 0.0, 1.0), noise_px=0.1, seed=3,
                        blobs=(Blob(tuple(centre), 30.0, 40, tuple(towards)),))
    camera = estimate_camera_motion(field, intrinsics=INTRINSICS)
    height, width = field.image_size[1], field.image_size[0]
    nothing = np.zeros((height, width), np.uint8)  # no difference anywhere
    # the scene is not a plane: any homography serves, as the difference shows nothing
    alignment = Alignment(OK, np.eye(3), np.ones(len(field), bool), len(field), 1.0)
    found = detect(nothing, nothing, np.full_like(nothing, 255), field, alignment,
                   DetectionConfig(), focus=camera.foe, still=False, camera=camera)
    assert len(found.boxes) == 1
    box = found.boxes[0]
    lorry = field.cur_points[truth.blob]
    inside = ((lorry[:, 0] >= box.x) & (lorry[:, 0] <= box.x + box.width)
              & (lorry[:, 1] >= box.y) & (lorry[:, 1] <= box.y + box.height))
    assert inside.mean() >= 0.9
    assert box.width <= 80 and box.height <= 80  # the lorry's vectors, not the scene's


@pytest.mark.parametrize('scenario, max_range_m, warned', [
    ('passing', 40.0, True),  # 6-16 m away: reported
    ('passing', 3.0, False),  # tracked, but farther than 3 m: not reported
    ('slowing_ahead', 3.0, True),  # the forward-collision event: at any range
])
def test_vehicles_beyond_max_range_are_not_reported_but_one_closing_in_ahead_is(
        scenario, max_range_m, warned):
    """
    Vehicles beyond max_range_m are not reported, but one closing in ahead is.

    The range is read from the row of the box's bottom below the horizon, the camera model's
    focal length and camera_height_m.
    """
    results = [r for _, r, _ in run_pairs(Scene(scenario, frames=FRAMES), MonitorConfig(
        warn_after_s=0.0, max_range_m=max_range_m))]
    assert any(r.detections for r in results)  # the vehicle is found either way
    assert any(r.warnings for r in results) == warned


def test_distance_on_road_is_the_cameras_height_over_the_rows_below_the_horizon():
    from syba_ros.core.events import distance_on_road

    assert distance_on_road(250.0, 200.0, 500.0, 1.5) == pytest.approx(15.0)
    assert distance_on_road(200.0, 200.0, 500.0, 1.5) == float('inf')
    assert distance_on_road(150.0, 200.0, 500.0, 1.5) == float('inf')
