"""Alignment: the background homography from the field, its failure statuses, the warp mask."""
import cv2
import numpy as np
import pytest
from syba_ros.core.alignment import (AlignmentConfig, DEGENERATE, estimate_alignment, OK,
                                     residuals, source_mask, TOO_FEW_VECTORS,
                                     warp_previous)
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.core.motion_field import MotionField
from syba_ros.sim.scene import Scene


def textured(seed=0, size=(320, 240)):
    rng = np.random.default_rng(seed)
    image = cv2.GaussianBlur(rng.integers(0, 255, size[::-1]).astype(np.uint8), (0, 0), 1.5)
    for _ in range(80):
        x, y = rng.integers(0, size[0] - 20), rng.integers(0, size[1] - 20)
        image[y:y + rng.integers(4, 20), x:x + rng.integers(4, 20)] = rng.integers(0, 255)
    return image


def field_of(a, b):
    estimator = MotionFieldEstimator()
    estimator.push(a)
    return estimator.push(b)


def field_from_points(prev, cur, size=(320, 240)):
    n = len(prev)
    return MotionField(np.float32(prev), np.float32(cur), np.zeros(n, np.int32),
                       np.zeros(n, np.int32), size)


def test_still_camera_gives_identity():
    frames = list(Scene('passing', moving_camera=False, frames=12))
    alignment = estimate_alignment(field_of(frames[10].image, frames[11].image))
    assert alignment.status == OK
    corners = np.float64([[[0, 0]], [[639, 0]], [[639, 359]], [[0, 359]]])
    moved = cv2.perspectiveTransform(corners, alignment.homography) - corners
    assert np.abs(moved).max() < 0.5


def test_recovers_a_known_warp():
    image = textured()
    known = np.array([[1.02, 0.01, -4.0], [-0.008, 1.01, 3.0], [2e-5, -1e-5, 1.0]])
    warped = cv2.warpPerspective(image, known, (320, 240), borderMode=cv2.BORDER_REFLECT)
    alignment = estimate_alignment(field_of(image, warped))
    assert alignment.ok and alignment.inlier_ratio > 0.8
    corners = np.float64([[[0, 0]], [[319, 0]], [[319, 239]], [[0, 239]], [[160, 120]]])
    got = cv2.perspectiveTransform(corners, alignment.homography)
    np.testing.assert_allclose(got, cv2.perspectiveTransform(corners, known), atol=1.0)


def test_outliers_are_excluded_and_have_large_residuals():
    rng = np.random.default_rng(1)
    prev = rng.uniform(0, 300, (60, 2))
    cur = prev + [3.0, -2.0]
    cur[:10] += 25.0  # ten vectors on something moving
    alignment = estimate_alignment(field_from_points(prev, cur))
    assert alignment.ok and alignment.inliers == 50
    assert not alignment.inlier_mask[:10].any()
    assert np.all(residuals(field_from_points(prev, cur), alignment.homography)[:10] > 20)


def test_too_few_vectors_is_a_status():
    alignment = estimate_alignment(field_from_points(np.zeros((5, 2)), np.ones((5, 2))))
    assert alignment.status == TOO_FEW_VECTORS and alignment.homography is None


def test_random_vectors_are_degenerate():
    rng = np.random.default_rng(2)
    alignment = estimate_alignment(field_from_points(rng.uniform(0, 300, (40, 2)),
                                                     rng.uniform(0, 300, (40, 2))))
    assert alignment.status == DEGENERATE and alignment.homography is None
    assert not alignment.inlier_mask.any()


def test_mirroring_warp_is_degenerate():
    rng = np.random.default_rng(3)
    prev = rng.uniform(0, 300, (40, 2))
    cur = prev * [-1, 1] + [300, 0]
    assert estimate_alignment(field_from_points(prev, cur)).status == DEGENERATE


def test_border_without_source_is_masked():
    image = textured()
    shift = np.array([[1, 0, 10.0], [0, 1, -6.0], [0, 0, 1]])
    warped, valid = warp_previous(image, shift, margin=2)
    assert valid.dtype == np.uint8 and valid.shape == image.shape
    assert not valid[:, :12].any() and not valid[-8:, :].any()
    assert valid[20:200, 20:300].all()
    np.testing.assert_array_equal(warped[50:100, 50:100], image[56:106, 40:90])


def test_warp_below_a_first_row_is_the_whole_warp_there():
    """Rows from first_row down are the whole frame's warp; the rows above have no source."""
    image = textured()
    homography = np.array([[1.02, 0.01, -4.0], [0.005, 1.01, 3.0], [1e-5, 2e-5, 1]])
    whole, whole_valid = warp_previous(image, homography, margin=2)
    warped, valid = warp_previous(image, homography, margin=2, first_row=100)
    assert not valid[:102].any() and not warped[:100].any()
    np.testing.assert_array_equal(valid[102:], whole_valid[102:])
    # linear interpolation's fixed-point weights may round a level apart
    assert np.abs(warped[100:].astype(int) - whole[100:]).max() <= 1


def warped_ones(shape, homography):
    return cv2.warpPerspective(np.full(shape, 255, np.uint8), homography, shape[::-1],
                               flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                               borderValue=0)


@pytest.mark.parametrize('seed', range(6))
def test_source_mask_is_the_warped_frame_to_a_pixel_along_its_edges(seed):
    """The filled quadrilateral and a warped frame of 255s differ only in a few edge pixels."""
    shape = (540, 960)
    rng = np.random.default_rng(seed)
    spread = np.array([[0.03, 0.01, 20], [0.01, 0.03, 15], [2e-5, 3e-5, 0]])
    homography = np.eye(3) + rng.normal(size=(3, 3)) * spread
    expected, found = warped_ones(shape, homography), source_mask(shape, homography)
    # the edges of the warped frame, and the image's own: a pixel on either may differ
    edge = cv2.morphologyEx(expected, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8),
                            borderType=cv2.BORDER_CONSTANT, borderValue=0)
    differing = expected != found
    assert (expected == 0).sum() > 1000  # the warp does leave pixels without a source
    assert not (differing & (edge == 0)).any()
    assert differing.sum() < 0.05 * (edge > 0).sum()


def test_source_mask_of_a_frame_sent_beyond_the_horizon_is_warped():
    """A corner mapped behind the camera leaves no quadrilateral: the frame of 255s is warped."""
    shape = (240, 320)
    homography = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, -0.006, 1.0]])  # rows > 166 flip over
    np.testing.assert_array_equal(source_mask(shape, homography),
                                  warped_ones(shape, homography))


def test_config_rejects_out_of_range():
    with pytest.raises(ValueError, match='homography_min_vectors'):
        AlignmentConfig(homography_min_vectors=2).validate()


def test_field_without_image_size_still_balances():
    """A field rebuilt from a topic may not carry the image size: all vectors still count."""
    rng = np.random.default_rng(4)
    prev = rng.uniform(0, 300, (80, 2))
    field = MotionField.from_displacements(prev + [2.0, 1.0], np.tile([2.0, 1.0], (80, 1)))
    alignment = estimate_alignment(field)
    assert alignment.ok and alignment.inliers == 80


def test_background_motion_of_a_warp():
    from syba_ros.core.alignment import background_motion

    assert not background_motion(np.eye(3), (20, 30)).any()
    shift = np.array([[1, 0, 3.0], [0, 1, 4.0], [0, 0, 1]])
    np.testing.assert_allclose(background_motion(shift, (20, 30)), 5.0, atol=1e-4)
    zoom = np.diag([2.0, 2.0, 1.0])
    motion = background_motion(zoom, (20, 30))
    assert motion[0, 0] == 0 and motion[10, 20] == pytest.approx(np.hypot(10, 5))


def test_an_invalid_config_is_refused_with_its_reason():
    field = field_from_points(np.float32([[10, 10], [50, 10], [10, 50], [50, 50]] * 5),
                              np.float32([[10, 10], [50, 10], [10, 50], [50, 50]] * 5))
    with pytest.raises(ValueError, match='ransac_threshold'):
        estimate_alignment(field, AlignmentConfig(ransac_threshold=-5.0))


def test_balanced_sample_keeps_the_best_matched_vectors_of_each_cell():
    """At most balance_per_cell vectors per cell go into RANSAC, the lowest-distance ones."""
    from syba_ros.core.alignment import balanced_sample

    rng = np.random.default_rng(5)
    prev = np.vstack([rng.uniform(5, 35, (10, 2)),  # ten vectors in the top-left cell
                      [[300.0, 220.0], [310.0, 230.0]]])  # two in the bottom-right one
    distance = np.r_[[7, 3, 9, 0, 5, 8, 1, 6, 2, 4], 30, 20].astype(np.int32)
    field = MotionField(np.float32(prev), np.float32(prev + 1), distance,
                        np.zeros(len(prev), np.int32), (320, 240))
    sample = balanced_sample(field, rows=6, cols=8, per_cell=4)
    assert sorted(distance[sample].tolist()) == [0, 1, 2, 3, 20, 30]


@pytest.mark.parametrize('background, status', [(30, OK), (29, DEGENERATE)])
def test_an_inlier_ratio_below_min_inlier_ratio_is_degenerate(background, status):
    """
    An inlier ratio below min inlier ratio is degenerate.

    Below min_inlier_ratio (0.3) of the vectors on the background the fit is degenerate:
    30 of 100 is enough, 29 of 100 is not.
    """
    rng = np.random.default_rng(6)
    prev = rng.uniform(0, 300, (100, 2))
    cur = rng.uniform(0, 300, (100, 2))  # random matches
    cur[:background] = prev[:background] + [3.0, -2.0]
    alignment = estimate_alignment(field_from_points(prev, cur))
    assert alignment.status == status
    assert (alignment.homography is None) == (status == DEGENERATE)


@pytest.mark.parametrize('background, status', [(12, OK), (11, DEGENERATE)])
def test_fewer_than_min_inliers_are_degenerate(background, status):
    """
    Fewer than min inliers are degenerate.

    A small field needs homography_min_inliers (12) inliers whatever its ratio: 12 of 20 on the
    background is enough, 11 of 20 (55 %) is not.
    """
    rng = np.random.default_rng(8)
    prev = rng.uniform(0, 300, (20, 2))
    cur = rng.uniform(0, 300, (20, 2))
    cur[:background] = prev[:background] + [3.0, -2.0]
    assert estimate_alignment(field_from_points(prev, cur)).status == status


@pytest.mark.parametrize('n', [12, 16, 20, 30])
@pytest.mark.slow
def test_a_small_field_of_noise_is_never_aligned(n):
    """
    A small field of noise is never aligned.

    Any 4 vectors fit a homography exactly: on a small field of random vectors RANSAC
    always finds a consensus of 4 or more, which must not pass for the background's motion.
    """
    rng = np.random.default_rng(n)
    for _ in range(50):
        prev = rng.uniform((0, 0), (640, 480), (n, 2))
        alignment = estimate_alignment(field_from_points(prev, prev + rng.uniform(-40, 40, (n, 2)),
                                                         size=(640, 480)))
        assert alignment.status == DEGENERATE and alignment.homography is None


def test_a_textured_near_vehicle_does_not_outvote_the_road():
    """
    A textured near vehicle does not outvote the road.

    120 vectors on a vehicle inside one cell of the balancing grid against 80 on the
    background spread over the image: RANSAC's consensus is the background's motion, the
    vehicle's vectors are its outliers.
    """
    rng = np.random.default_rng(7)
    vehicle = rng.uniform((202, 122), (238, 158), (120, 2))  # one 40x40 cell: col 5, row 3
    background = rng.uniform((0, 0), (320, 240), (400, 2))
    in_cell = (background[:, 0] >= 200) & (background[:, 0] < 240) & \
        (background[:, 1] >= 120) & (background[:, 1] < 160)
    background = background[~in_cell][:80]
    prev = np.vstack([vehicle, background])
    cur = np.vstack([vehicle + [12.0, 0.0], background + [3.0, -2.0]])
    alignment = estimate_alignment(field_from_points(prev, cur))
    assert alignment.ok
    assert alignment.inlier_mask[120:].all() and not alignment.inlier_mask[:120].any()
    np.testing.assert_allclose(alignment.homography, [[1, 0, 3], [0, 1, -2], [0, 0, 1]],
                               atol=1e-3)


def noisy_known_warp(n=2000, outliers=300, seed=11):
    """
    Make a known homography's noisy field with outliers, and the truth.

    A known homography's field: n vectors with +-0.3 px uniform noise, the last
    ``outliers`` of them moved 5-30 px off it per axis (things moving), and the truth.
    """
    from syba_ros.core.alignment import transform_points

    rng = np.random.default_rng(seed)
    known = np.array([[1.02, 0.01, -4.0], [-0.008, 1.01, 3.0], [2e-5, -1e-5, 1.0]])
    prev = rng.uniform((0, 0), (320, 240), (n, 2))
    cur = transform_points(prev, known) + rng.uniform(-0.3, 0.3, (n, 2))
    cur[n - outliers:] += rng.uniform(5, 30, (outliers, 2)) * rng.choice([-1, 1], (outliers, 2))
    inlier = np.arange(n) < n - outliers
    return field_from_points(prev, cur), known, inlier


def test_the_fit_is_refitted_by_least_squares_on_all_its_inliers():
    """
    The fit is refitted by least squares on all its inliers.

    With far more vectors than the balanced RANSAC sample holds (at most 4 x 48), the
    homography is the least-squares fit on all the vectors it explains, not the sample's.
    """
    from syba_ros.core.alignment import transform_points

    field, known, inlier = noisy_known_warp()
    alignment = estimate_alignment(field)
    assert alignment.ok
    np.testing.assert_array_equal(alignment.inlier_mask, inlier)  # noise <= 0.43 px < 1 px
    prev, cur = field.prev_points.astype(np.float64), field.cur_points.astype(np.float64)
    least_squares, _ = cv2.findHomography(prev[inlier], cur[inlier], 0)
    grid = np.stack(np.meshgrid(np.linspace(0, 319, 9), np.linspace(0, 239, 7)), -1)
    grid = grid.reshape(-1, 2)
    got = transform_points(grid, alignment.homography)
    np.testing.assert_allclose(got, transform_points(grid, least_squares), atol=5e-3)
    # 1700 vectors of 0.17 px noise: the fit is far better than any one vector
    assert np.abs(got - transform_points(grid, known)).max() < 0.1


def test_inlier_ratio_is_inliers_over_all_the_fields_vectors():
    """inlier_ratio = inliers / len(field) (1700 of 2000 here), not over the RANSAC sample."""
    field, _, inlier = noisy_known_warp()
    alignment = estimate_alignment(field)
    assert alignment.inliers == inlier.sum() == 1700
    assert alignment.inlier_ratio == pytest.approx(1700 / 2000)


def test_a_warp_that_folds_the_background_behind_the_camera_is_degenerate():
    """
    A warp that folds the background behind the camera is degenerate.

    A homography whose w changes sign among the inliers (the line at infinity crosses the
    background) folds part of it behind the camera: degenerate, even though it fits every
    vector exactly and keeps the area at the inliers' centre (a camera cannot do that).
    """
    from syba_ros.core.alignment import transform_points

    rng = np.random.default_rng(12)
    a = -1 / 250.0  # w = 1 - x / 250: negative right of x = 250
    prev = np.vstack([rng.uniform((0, 0), (200, 240), (50, 2)),  # w 1 .. 0.2
                      rng.uniform((290, 0), (300, 240), (10, 2))])  # w -0.16 .. -0.2
    centre_w = 1 + a * prev[:, 0].mean()
    s = np.sqrt(centre_w ** 3)  # det(H) / centre_w^3 = 1: no area change at the centre
    fold = np.array([[s, 0, 0], [0, s, 0], [a, 0, 1]])
    w = 1 + a * prev[:, 0]
    assert (w < 0).sum() == 10 and (w > 0).sum() == 50
    alignment = estimate_alignment(field_from_points(prev, transform_points(prev, fold)))
    assert alignment.status == DEGENERATE and alignment.homography is None
