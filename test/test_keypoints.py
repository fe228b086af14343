import subprocess
import sys

from conftest import REPO
import cv2
import numpy as np
import pytest
from syba_ros.core.keypoints import bucket, detect, KeypointConfig, local_maxima


def textured(height, width, seed=0):
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (height // 4 + 1, width // 4 + 1), dtype=np.uint8)
    return cv2.resize(small, (width, height), interpolation=cv2.INTER_LINEAR)


@pytest.mark.parametrize('height', [40, 65, 130, 376])
@pytest.mark.parametrize('harris', [True, False])
@pytest.mark.parametrize('side', [3, 7])
def test_banded_maxima_are_the_whole_image_maxima(height, harris, side):
    """
    Banded maxima are the whole image maxima.

    Bands of rows with context give the maxima of OpenCV's whole-image response (the
    responses up to float rounding).
    """
    image = textured(height, 300, seed=height)
    whole = cv2.cornerHarris(image, 3, 3, 0.04) if harris else cv2.cornerMinEigenVal(image, 3, 3)
    square_max = cv2.dilate(whole, np.ones((side, side), np.uint8))
    expected = np.argwhere((whole >= square_max) & (whole > 0))[:, ::-1]
    points, responses = local_maxima(image, harris, side)
    assert len(expected) > 20
    assert np.array_equal(points, expected.astype(np.float32))
    np.testing.assert_allclose(responses, whole[expected[:, 1], expected[:, 0]], rtol=1e-5)


@pytest.mark.parametrize('detector', ['harris', 'gftt'])
def test_a_wanted_window_changes_no_response(detector):
    """
    A wanted window changes no response.

    OpenCV's response depends in its last bit on where its band starts, so the bands keep
    their grid whatever the window: the window's maxima are exactly the whole run's there
    (ties included; this image has many).
    """
    rng = np.random.default_rng(72)
    image = (rng.integers(0, 2, (289, 341)) * 255).astype(np.uint8)
    harris = detector == 'harris'
    wanted = (5, 13, 334, 280)
    points, responses = local_maxima(image, harris, 5)
    inside = ((points[:, 0] >= wanted[0]) & (points[:, 1] >= wanted[1])
              & (points[:, 0] < wanted[2]) & (points[:, 1] < wanted[3]))
    window_points, window_responses = local_maxima(image, harris, 5, wanted=wanted)
    assert inside.sum() > 1000
    assert np.array_equal(window_points, points[inside])
    assert np.array_equal(window_responses, responses[inside])


@pytest.mark.parametrize('detector', ['akaze', 'sift'])
def test_scale_space_detectors_skip_images_no_region_fits(detector):
    """
    Scale space detectors skip images no region fits.

    OpenCV's AKAZE corrupts the heap on a one-row image (the process aborts), so images
    smaller than the 30x30 region give no points; run apart, so a crash fails only this test.
    """
    code = ('import numpy as np\n'
            'from syba_ros.core.keypoints import KeypointConfig, detect\n'
            'for shape in [(1, 758), (1, 40), (29, 400), (400, 29)]:\n'
            '    image = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)\n'
            f'    points, _ = detect(image, KeypointConfig(detector={detector!r}))\n'
            '    assert points.shape == (0, 2), shape\n'
            'image = np.random.default_rng(0).integers(0, 256, (120, 160), dtype=np.uint8)\n'
            f'assert len(detect(image, KeypointConfig(detector={detector!r}))[0]) > 0\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60, cwd=REPO)
    assert result.returncode == 0, result.stderr


def whole_image_corners(image, side=3, quality=0.001):
    """
    Find the corners by the definition, over the whole image at once.

    The definition: local maxima of the whole image's Harris response over a side x side
    square, positive and above quality x the strongest of them, in row-major order.
    """
    whole = cv2.cornerHarris(image, 3, 3, 0.04)
    maxima = np.argwhere((whole >= cv2.dilate(whole, np.ones((side, side), np.uint8)))
                         & (whole > 0))[:, ::-1]
    strength = whole[maxima[:, 1], maxima[:, 0]]
    keep = strength > quality * strength.max() if len(strength) else np.zeros(0, bool)
    return maxima[keep].astype(np.float32), strength[keep]


def reference_bucket(points, responses, image_shape, rows, cols, max_count):
    """
    Bucket as the docstring of bucket says, one cell at a time.

    Bucketing as its docstring says, one cell at a time: each cell keeps its strongest
    max_count // cells (at least 1), the strongest points left anywhere fill the rest.
    """
    if len(points) <= max_count:
        return list(range(len(points)))
    height, width = image_shape[:2]
    quota = max(1, max_count // (rows * cols))
    cells = {}
    for i, (x, y) in enumerate(points):
        cell = (min(int(y * rows / height), rows - 1), min(int(x * cols / width), cols - 1))
        cells.setdefault(cell, []).append(i)

    def strongest_first(indices):
        return sorted(indices, key=lambda i: (-responses[i], i))

    kept = [i for members in cells.values() for i in strongest_first(members)[:quota]]
    kept = strongest_first(kept)[:max_count]  # more cells than max_count: their best winners
    rest = strongest_first(set(range(len(points))) - set(kept))
    return sorted(kept + rest[:max_count - len(kept)])


@pytest.mark.parametrize('rows, cols, max_count', [(4, 8, 150), (4, 8, 10), (64, 64, 1000),
                                                   (16, 16, 255)])
def test_bucketing_keeps_the_strongest_of_each_cell_and_covers_the_image(rows, cols, max_count):
    """
    Bucketing keeps the strongest of each cell and covers the image.

    Also with more cells than max_count: then the strongest cell winners, one per cell,
    over the whole image (cutting the winners in cell order once kept only the top rows).
    """
    rng = np.random.default_rng(rows * cols + max_count)
    points = rng.uniform(0, [1000, 400], (5000, 2)).astype(np.float32)
    responses = rng.uniform(0, 1, 5000).astype(np.float32)
    keep = bucket(points, responses, (400, 1000), rows, cols, max_count)
    assert keep.tolist() == reference_bucket(points, responses, (400, 1000), rows, cols,
                                             max_count)
    assert len(keep) == max_count
    assert points[keep, 1].min() < 0.2 * 400 and points[keep, 1].max() > 0.8 * 400


def test_corners_are_local_maxima_above_the_floor_and_capped():
    """The capped corners are exactly the whole image's corners above the floor, bucketed."""
    image = textured(200, 320, seed=3)
    config = KeypointConfig(max_keypoints=150)
    corners, strength = whole_image_corners(image)
    assert len(corners) > 400
    keep = reference_bucket(corners, strength, image.shape, 4, 8, 150)
    points, responses = detect(image, config)
    assert len(points) == 150
    assert np.array_equal(points, corners[keep])
    np.testing.assert_allclose(responses, strength[keep], rtol=1e-5)


def test_a_corner_exactly_at_the_floor_is_dropped():
    """
    A corner exactly at the floor is dropped.

    The floor is strict: a block of half the contrast has corners of exactly 1/16 the
    Harris response (gradients halve, the response is their fourth power), so quality 1/16
    keeps only the brighter block's corners.
    """
    image = np.zeros((64, 96), np.uint8)
    image[10:22, 10:22] = 64
    image[34:46, 60:72] = 128
    response = cv2.cornerHarris(image, 3, 3, 0.04)
    assert np.array_equal(response[8:24, 8:24] * 16, response[32:48, 58:74])  # exactly
    bright = [[60, 34], [71, 34], [60, 45], [71, 45]]
    points, _ = detect(image, KeypointConfig(quality=1 / 16))
    assert points.tolist() == bright
    points, _ = detect(image, KeypointConfig(quality=0.06))
    assert points.tolist() == [[10, 10], [21, 10], [10, 21], [21, 21]] + bright


def test_an_even_min_distance_rounds_up_to_the_next_odd_square():
    """min_distance 1-3 all mean a 3x3 square, 4 means 5x5 and 6 means 7x7."""
    image = textured(200, 320, seed=4)
    found = {d: detect(image, KeypointConfig(min_distance=d, max_keypoints=20000))[0]
             for d in range(1, 8)}
    for side in (3, 5, 7):
        assert np.array_equal(found[side], whole_image_corners(image, side)[0])
    for even, odd in ((1, 3), (2, 3), (4, 5), (6, 7)):
        assert np.array_equal(found[even], found[odd])


# (x, y, response) in a 200 x 100 image on a 2 x 2 grid: cells split at x = 100 and y = 50
def hand_made(cells):
    points = np.float32([(x, y) for x, y, _ in cells])
    responses = np.float32([r for _, _, r in cells])
    order = np.random.default_rng(0).permutation(len(points))  # no help from the input order
    return points[order], responses[order]


def kept_responses(points, responses, max_count):
    keep = bucket(points, responses, (100, 200), 2, 2, max_count)
    return sorted(responses[keep].tolist(), reverse=True)


def test_each_cell_keeps_its_strongest_points_up_to_its_quota():
    """
    Each cell keeps its strongest points up to its quota.

    8 points on 4 cells: a quota of 2 per cell, each cell's 2 strongest, however strong
    the other cells' points are (points near the cell edges land in their own cell).
    """
    points, responses = hand_made(
        [(10, 10, 100), (40, 20, 99), (20, 40, 98), (90, 45, 97), (95, 5, 96),  # top left
         (105, 10, 10), (110, 40, 9), (115, 20, 8),                            # top right
         (10, 55, 7), (40, 90, 6), (95, 60, 5),                                 # bottom left
         (105, 55, 4), (190, 95, 3), (150, 70, 2)])                             # bottom right
    assert kept_responses(points, responses, 8) == [100, 99, 10, 9, 7, 6, 4, 3]


def test_quota_a_sparse_cell_leaves_goes_to_the_strongest_points_left():
    """
    Quota a sparse cell leaves goes to the strongest points left.

    Quota 2 per cell, but one cell has a single point and one none: the 3 unused places
    go to the strongest points beyond their cells' quotas.
    """
    points, responses = hand_made(
        [(10, 10, 100), (40, 20, 99), (20, 40, 98), (90, 45, 97), (95, 5, 96), (60, 30, 95),
         (105, 10, 10), (110, 40, 9), (115, 20, 8),
         (10, 55, 7)])
    assert kept_responses(points, responses, 8) == [100, 99, 98, 97, 96, 10, 9, 7]


@pytest.mark.parametrize('detector, min_distance', [('harris', 3), ('gftt', 3), ('harris', 7)])
@pytest.mark.parametrize('quality', [1e-6, 0.05])
def test_a_border_skips_the_edges_but_finds_the_same_corners_inside(detector, min_distance,
                                                                    quality):
    """
    A border skips the edges but finds the same corners inside.

    With a border the response is computed only inside (plus its context): the corners are
    the whole image's maxima there, and the floor follows the strongest corner inside, so a
    bright corner in the border (here the top-left block) does not raise it.
    """
    image = textured(150, 260, seed=5)
    image[:14, :14] = 255  # its corner lies in the computed context, outside the wanted area
    config = KeypointConfig(detector=detector, min_distance=min_distance, quality=quality,
                            max_keypoints=20000)
    border = 15
    side = max(3, min_distance | 1)
    whole = (cv2.cornerHarris(image, 3, 3, 0.04) if detector == 'harris'
             else cv2.cornerMinEigenVal(image, 3, 3))
    maxima = np.argwhere((whole >= cv2.dilate(whole, np.ones((side, side), np.uint8)))
                         & (whole > 0))[:, ::-1]
    wanted = maxima[((maxima >= border) & (maxima <= np.array([260, 150]) - border)).all(axis=1)]
    strength = whole[wanted[:, 1], wanted[:, 0]]
    expected = wanted[strength > quality * strength.max()]
    inside, inside_strength = detect(image, config, border=border)
    assert len(inside) > 20
    assert np.array_equal(inside, expected.astype(np.float32))
    np.testing.assert_allclose(inside_strength, whole[expected[:, 1], expected[:, 0]], rtol=1e-5)
    assert detect(image[:20, :20], config, border=border)[0].shape == (0, 2)


@pytest.mark.parametrize('shape', [(65, 1), (1, 1), (129, 2), (5, 300), (30, 30)])
def test_tiny_and_thin_images_give_corners_or_none_without_error(shape):
    """Tiny and thin images give exactly their whole-image corners (often none), no error."""
    image = np.ascontiguousarray(textured(max(shape[0], 4), max(shape[1], 4), seed=9)
                                 [:shape[0], :shape[1]])
    corners, strength = whole_image_corners(image)
    points, responses = detect(image, KeypointConfig())
    assert points.shape == (len(responses), 2)
    assert np.array_equal(points, corners)
    np.testing.assert_allclose(responses, strength, rtol=1e-5)
