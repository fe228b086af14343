import numpy as np
import pytest
from syba_ros.core.motion_field import MotionField, orientation_deg


@pytest.mark.parametrize('u,v,expected', [(0, -1, 0.0), (1, 0, 90.0), (-1, 0, -90.0),
                                          (0, 1, 180.0), (1, -1, 45.0), (-1, 1, -135.0)])
def test_orientation_convention(u, v, expected):
    assert orientation_deg(u, v) == pytest.approx(expected)


def test_a_vector_that_did_not_move_points_up():
    """0 by the convention, whatever the signs of its zeros (arctan2 gives +-180 for them)."""
    assert orientation_deg(np.array([0.0, -0.0, 0.0]), np.array([0.0, 0.0, -0.0])).tolist() == [
        0.0, 0.0, 0.0]


def test_orientation_range_excludes_minus_180():
    angles = orientation_deg(np.array([-0.0, 0.0, -1e-12]), np.array([1.0, 1.0, 1.0]))
    assert (angles > -180).all() and (angles <= 180).all()


def field(prev, cur, size=(100, 50)):
    prev, cur = np.float32(prev), np.float32(cur)
    n = len(prev)
    return MotionField(prev, cur, np.arange(n, dtype=np.int32), np.ones(n, np.int32), size)


def test_magnitude_and_displacement():
    f = field([[10, 10], [20, 20]], [[13, 14], [20, 20]])
    assert f.displacement.tolist() == [[3, 4], [0, 0]]
    assert f.magnitude.tolist() == [5.0, 0.0]


def test_reversed_and_mirrored():
    f = field([[10, 10]], [[20, 10]])  # points right
    assert f.orientation_deg[0] == 90
    assert f.reversed().orientation_deg[0] == -90
    mirrored = f.mirrored()
    assert mirrored.prev_points.tolist() == [[89, 10]] and mirrored.orientation_deg[0] == -90


def test_from_displacements_matches_previous_points():
    f = MotionField.from_displacements([[5, 5]], [[2, -1]], image_size=(10, 10))
    assert f.prev_points.tolist() == [[3, 6]]


def test_inconsistent_arrays_rejected():
    with pytest.raises(ValueError):
        MotionField(np.zeros((2, 2), np.float32), np.zeros((3, 2), np.float32),
                    np.zeros(2, np.int32), np.zeros(2, np.int32))


@pytest.mark.parametrize('shape,dtype', [((20, 30), np.uint8), ((20, 30, 1), np.uint8),
                                         ((20, 30, 3), np.uint8), ((20, 30, 4), np.uint8),
                                         ((20, 30), np.uint16)])
def test_every_accepted_frame_draws_as_bgr(shape, dtype):
    from syba_ros.core.drawing import draw_motion_field
    f = field([[5, 5]], [[9, 8]], size=(30, 20))
    picture = draw_motion_field(np.zeros(shape, dtype), f)
    assert picture.shape == (20, 30, 3) and picture.dtype == np.uint8
    assert picture.any()  # the vector was drawn


@pytest.mark.parametrize('change', [{'image_size': (640.5, 480)}, {'image_size': (np.nan, 480)},
                                    {'image_size': (640,)},
                                    {'distance': np.array(['a'], object)},
                                    {'prev_points': np.array([[1 + 2j, 0]])}])
def test_a_field_of_the_wrong_kind_is_refused_when_built(change):
    """
    A field of the wrong kind is refused when built.

    Fractional or NaN sizes and object, text or complex arrays are a ValueError here, not a
    TypeError from OpenCV or numpy deep inside the depth map or the classifier.
    """
    arrays = {'prev_points': np.zeros((1, 2), np.float32),
              'cur_points': np.ones((1, 2), np.float32), 'distance': np.zeros(1, np.int32),
              'gap': np.zeros(1, np.int32), 'image_size': (640, 480)}
    with pytest.raises(ValueError):
        MotionField(**(arrays | change))


def test_a_whole_float_image_size_is_stored_as_ints():
    """
    A whole float image size is stored as ints.

    (640.0, 480.0) is a size in whole px: kept as ints, so the depth map's grid and image
    can be built from it.
    """
    from syba_ros.core.depth import estimate_depth

    field = MotionField(np.float32([[10, 10], [12, 11]]), np.float32([[14, 10], [16, 11]]),
                        np.zeros(2, np.int32), np.zeros(2, np.int32), (640.0, 480.0))
    assert field.image_size == (640, 480) and all(type(v) is int for v in field.image_size)
    assert estimate_depth(field).classes.shape == (480, 640)


def test_runner_ups_follow_their_vectors():
    """Test that select reorders runner-ups, mirrored flips dx, reversed knows none."""
    f = MotionField(np.float32([[10, 10], [30, 10]]), np.float32([[12, 10], [31, 11]]),
                    np.zeros(2, np.int32), np.zeros(2, np.int32), (100, 50),
                    runner_up=np.float32([[5, -1], [np.nan, np.nan]]))
    assert MotionField.empty().runner_up.shape == (0, 2)
    np.testing.assert_array_equal(f.select(np.array([1, 0])).runner_up,
                                  [[np.nan, np.nan], [5, -1]])
    np.testing.assert_array_equal(f.mirrored().runner_up, [[-5, -1], [np.nan, np.nan]])
    assert np.isnan(f.reversed().runner_up).all()
    assert np.isnan(MotionField.from_displacements([[1, 1]], [[0, 0]]).runner_up).all()
