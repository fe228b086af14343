"""
The benchmark's ground-truth checks.

The epipolar distance itself, and a floor on SYBA's KITTI accuracy.
"""
from conftest import KITTI
import numpy as np
import pytest
from syba_ros.bench.field import (evaluate_kitti, fundamental_from_poses, sampson_distance,
                                  SybaMethod)

KITTI_SEQ_B = KITTI / 'seqB_right_turn'
K = np.array([[718.856, 0.0, 607.19], [0.0, 718.856, 185.22], [0.0, 0.0, 1.0]])


def pose(yaw_deg, translation):
    """4x4 camera-to-world pose turned by yaw about the camera's y (down) axis."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    T = np.eye(4)
    T[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    T[:3, 3] = translation
    return T


def project(T_camera_to_world, world_points):
    camera = (np.linalg.inv(T_camera_to_world) @ np.column_stack([world_points,
                                                                  np.ones(len(world_points))]).T)
    pixels = K @ camera[:3]
    return (pixels[:2] / pixels[2]).T


@pytest.fixture
def two_views():
    rng = np.random.default_rng(3)
    world = np.column_stack([rng.uniform(-8, 8, 200), rng.uniform(-2, 2, 200),
                             rng.uniform(5, 40, 200)])
    pose_a, pose_b = pose(0.0, [0.0, 0.0, 0.0]), pose(3.0, [0.4, 0.05, 1.2])
    return (fundamental_from_poses(K, pose_a, pose_b), project(pose_a, world),
            project(pose_b, world))


def test_true_correspondences_lie_on_their_epipolar_lines(two_views):
    F, points_a, points_b = two_views
    assert np.max(sampson_distance(F, points_a, points_b)) < 1e-6


def test_shifted_correspondences_are_rejected(two_views):
    F, points_a, points_b = two_views
    # Move each point 4 px along the normal of its epipolar line: Sampson sees ~4 / sqrt(2) px.
    line = np.column_stack([points_a, np.ones(len(points_a))]) @ F.T
    normal = line[:, :2] / np.hypot(line[:, 0], line[:, 1])[:, None]
    distance = sampson_distance(F, points_a, points_b + 4.0 * normal)
    assert np.min(distance) > 1.0


def test_swapped_frames_do_not_fit(two_views):
    F, points_a, points_b = two_views
    assert np.median(sampson_distance(F, points_b, points_a)) > 1.0


@pytest.mark.skipif(not KITTI_SEQ_B.is_dir(), reason='shared KITTI data not available')
def test_syba_field_agrees_with_kitti_poses():
    [result] = evaluate_kitti(KITTI_SEQ_B, [SybaMethod()], pairs=4)
    assert result['pairs'] == 4
    assert result['vectors_per_pair'] > 100
    assert result['fraction_correct'] > 0.85  # measured 0.968 on these pairs


@pytest.mark.skipif(not KITTI_SEQ_B.is_dir(), reason='shared KITTI data not available')
def test_repeated_passes_pool_times_but_count_vectors_per_pair():
    [once] = evaluate_kitti(KITTI_SEQ_B, [SybaMethod()], pairs=2)
    [twice] = evaluate_kitti(KITTI_SEQ_B, [SybaMethod()], pairs=2, repeat=2)
    assert twice['passes'] == 2 and twice['pairs'] == 2
    for key in ('vectors_per_pair', 'correct_per_pair', 'fraction_correct', 'keypoints_per_frame'):
        assert twice[key] == once[key]


@pytest.mark.parametrize('how', ['option', 'variable'])
def test_a_data_folder_the_user_names_must_exist(how, tmp_path, monkeypatch, capsys):
    """
    A data folder the user names must exist.

    --data or $SYBA_ROS_DATA naming nothing is a one-line error, not a quiet fallback to
    ../shared/data; neither set, ../shared/data is the default.
    """
    from syba_ros.bench._data import REPO, resolve_data_dir
    from syba_ros.cli.main import main

    missing = tmp_path / 'nowhere'
    monkeypatch.delenv('SYBA_ROS_DATA', raising=False)
    if how == 'variable':
        monkeypatch.setenv('SYBA_ROS_DATA', str(missing))
    args = ['bench', 'field'] + (['--data', str(missing)] if how == 'option' else [])
    assert main(args) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert str(missing) in line and ('--data' if how == 'option' else '$SYBA_ROS_DATA') in line
    monkeypatch.delenv('SYBA_ROS_DATA', raising=False)
    if (REPO.parent / 'shared' / 'data').is_dir():
        assert resolve_data_dir() == REPO.parent / 'shared' / 'data'


def ladder_rows(family, points):
    return [{'family': family, 'correct_per_pair': correct, 'median_ms': ms,
             'keypoints_per_frame': budget, 'fraction_correct': fraction}
            for budget, correct, ms, fraction in points]


def test_time_at_equal_correct_is_read_between_budgets():
    from syba_ros.bench.field import at_correct
    orb = ladder_rows('ORB', [(1000, 360.0, 19.0, 0.72), (500, 174.0, 10.0, 0.71)])
    assert at_correct(orb, 'median_ms', 267.0) == pytest.approx(14.5)
    assert at_correct(orb, 'median_ms', 360.0) == pytest.approx(19.0)
    assert at_correct(orb, 'median_ms', 173.9) is None  # below the smallest budget's
    assert at_correct(orb, 'median_ms', 400.0) is None  # no extrapolation past the largest
    assert at_correct([], 'median_ms', 300.0) is None


def test_floor_costs_read_each_family_at_its_own_budgets():
    from syba_ros.bench.field import floor_costs, floor_markdown
    rows = (ladder_rows('SYBA', [(500, 200.0, 8.0, 0.95), (1000, 400.0, 13.0, 0.95)])
            + ladder_rows('SYBA variant', [(1000, 600.0, 1.0, 0.5)])
            + ladder_rows('ORB', [(500, 170.0, 10.0, 0.70), (1000, 350.0, 19.0, 0.72)]))
    costs = floor_costs(rows, floor=300)
    assert costs['SYBA']['keypoints_per_frame'] == pytest.approx(750)
    assert costs['SYBA']['median_ms'] == pytest.approx(10.5)
    assert costs['ORB']['keypoints_per_frame'] == pytest.approx(500 + 500 * 130 / 180)
    line = floor_markdown(costs, floor=300)
    assert 'SYBA about 750 keypoints, 10.5 ms' in line and 'SYBA / ORB time' in line
    costs = floor_costs(rows, floor=380)  # beyond ORB's largest budget
    assert costs['ORB']['median_ms'] is None
    assert 'ORB: not within its budgets' in floor_markdown(costs, floor=380)


@pytest.mark.skipif(not KITTI_SEQ_B.is_dir(), reason='shared KITTI data not available')
def test_the_back_tracking_veto_makes_the_lk_peer_keep_fewer_and_better_vectors():
    from syba_ros.bench.field import HarrisLkMethod
    plain, vetoed = evaluate_kitti(KITTI_SEQ_B, [HarrisLkMethod(1000),
                                                 HarrisLkMethod(1000, max_backtrack=0.3)], pairs=3)
    assert vetoed['vectors_per_pair'] < 0.9 * plain['vectors_per_pair']
    assert vetoed['fraction_correct'] > plain['fraction_correct'] + 0.1  # 0.55 -> 0.92 measured
