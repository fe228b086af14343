"""Test the synthetic road scene's geometry where the monitor's tests rely on it (sim.scene)."""
import cv2
import numpy as np
import pytest

from syba_ros.sim.scene import CAMERA_HEIGHT, intrinsics, ROAD_LEVELS, Scene, SIZE

AT_M = 45.0  # m ahead of the camera, where the grade changes


def _gray(scene, index=0):
    return scene.render(index)[0][:, :, 0].astype(int)


def _row(depth_m: float, rise: float = 0.0) -> float:
    """Return the image row of the road at depth_m when it rises at ``rise`` from AT_M on."""
    K = intrinsics(SIZE)
    focal, cy = K[1, 1], K[1, 2]
    return cy + focal * (CAMERA_HEIGHT + rise * AT_M) / depth_m - focal * rise


def test_the_road_before_a_grade_change_is_the_flat_road():
    """Below the join's row the near road is drawn as without the change, pixel for pixel."""
    flat = _gray(Scene('empty', frames=2))
    join_row = _row(AT_M)
    for rise in (0.06, -0.06):
        graded = _gray(Scene('empty', frames=2, grade=(AT_M, rise)))
        below = int(np.ceil(join_row)) + 2  # the supersampled rows blend at the join
        assert np.array_equal(graded[below:], flat[below:]), rise
        assert not np.array_equal(graded[:below], flat[:below]), rise


def test_a_sag_shows_the_road_above_the_flat_horizon_and_a_crest_hides_what_falls_away():
    """
    A rising road is seen up to its own horizon, above the flat one; a falling one is hidden.

    At 6 % from 45 m, the road beyond rises to about 23 px above the flat horizon at 200 m (the
    farthest road drawn); falling at 6 %, it drops away faster than the line of sight over the
    join (h / 45 m, 3.3 %), so the backdrop shows from the join's row up.
    """
    scene = Scene('empty', frames=2)
    backdrop = cv2.resize(scene._backdrop(0), SIZE, interpolation=cv2.INTER_AREA).astype(int)
    farthest = ROAD_LEVELS[-1][0]
    flat_top, sag_top = _row(farthest), _row(farthest, 0.06)
    assert sag_top < flat_top - 20
    sag = _gray(Scene('empty', frames=2, grade=(AT_M, 0.06)))
    rows = slice(int(np.ceil(sag_top)) + 2, int(np.floor(flat_top)) - 2)
    assert np.abs(sag[rows] - backdrop[rows]).mean() > 10  # road where the flat scene has sky
    crest = _gray(Scene('empty', frames=2, grade=(AT_M, -0.06)))
    rows = slice(int(np.ceil(flat_top)) + 1, int(np.floor(_row(AT_M))) - 1)
    assert np.array_equal(crest[rows], backdrop[rows])


def test_a_rising_road_is_drawn_with_the_detail_of_its_footprint():
    """
    Beyond a sag the road faces the camera more: its rows at 55-90 m are drawn sharper.

    A row of the road rising at 6 % from 45 m spans as much of it as the flat road's does at
    0.6 times its depth, whose detail level it takes; at the flat road's own level for its
    depth its detail across a row would be the flat road's there (about 1.05 times).
    """
    def detail(image, rise):
        rows = slice(int(np.ceil(_row(90.0, rise))), int(np.floor(_row(55.0, rise))) + 1)
        return np.abs(np.diff(image[rows], axis=1)).mean()  # across each row

    flat = detail(_gray(Scene('empty', frames=2)), 0.0)
    sag = detail(_gray(Scene('empty', frames=2, grade=(AT_M, 0.06))), 0.06)
    assert sag > 1.25 * flat


def test_a_level_grade_change_is_the_flat_road():
    """No rise beyond the join, near or past the farthest road drawn (200 m): the flat road."""
    flat = _gray(Scene('empty', frames=2))
    for at in (47.0, 201.0):  # the texture's phase at 47 m is not the dash period's
        assert np.array_equal(_gray(Scene('empty', frames=2, grade=(at, 0.0))), flat), at


def test_a_grade_change_needs_a_straight_drive_that_stays_before_it():
    """The join stays JOIN_CLEARANCE ahead of the camera (its row in the frame), straight on."""
    with pytest.raises(ValueError, match='at least 5.0 m ahead'):
        Scene('empty', frames=40, grade=(44.0, 0.05))  # 39 m driven at 1 m a frame
    last = Scene('empty', frames=40, grade=(44.5, 0.05)).render(39)[0]
    assert last.shape == (SIZE[1], SIZE[0], 3)
    Scene('empty', frames=40, moving_camera=False, grade=(5.5, 0.05)).render(0)  # 0 m driven
    with pytest.raises(ValueError, match='straight drive'):
        Scene('empty', frames=40, grade=(AT_M, 0.05), yaw_rate=0.01)
