import subprocess
import sys

import cv2
import numpy as np
import pytest

from conftest import REPO
from syba_ros.core.keypoints import KeypointConfig, detect, local_maxima


def textured(height, width, seed=0):
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (height // 4 + 1, width // 4 + 1), dtype=np.uint8)
    return cv2.resize(small, (width, height), interpolation=cv2.INTER_LINEAR)


@pytest.mark.parametrize('height', [40, 65, 130, 376])
@pytest.mark.parametrize('harris', [True, False])
@pytest.mark.parametrize('side', [3, 7])
def test_banded_maxima_are_the_whole_image_maxima(height, harris, side):
    """Bands of rows with context give the maxima of OpenCV's whole-image response (the
    responses up to float rounding)."""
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
    """OpenCV's response depends in its last bit on where its band starts, so the bands keep
    their grid whatever the window: the window's maxima are exactly the whole run's there
    (ties included; this image has many)."""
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
    """OpenCV's AKAZE corrupts the heap on a one-row image (the process aborts), so images
    smaller than the 30x30 region give no points; run apart, so a crash fails only this test."""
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


def test_corners_are_local_maxima_above_the_floor_and_capped():
    image = textured(200, 320, seed=3)
    config = KeypointConfig(max_keypoints=150)
    points, responses = detect(image, config)
    assert len(points) == 150
    response = cv2.cornerHarris(image, 3, 3, 0.04)
    x, y = points[:, 0].astype(int), points[:, 1].astype(int)
    neighbourhood_max = cv2.dilate(response, np.ones((3, 3), np.uint8))
    assert np.allclose(responses, response[y, x], rtol=1e-5)
    assert (response[y, x] >= neighbourhood_max[y, x] * (1 - 1e-5)).all()
    assert (responses > config.quality * response.max()).all()


@pytest.mark.parametrize('detector, min_distance', [('harris', 3), ('gftt', 3), ('harris', 7)])
@pytest.mark.parametrize('quality', [1e-6, 0.05])
def test_a_border_skips_the_edges_but_finds_the_same_corners_inside(detector, min_distance,
                                                                     quality):
    """With a border the response is computed only inside (plus its context): the corners are
    the whole image's maxima there, and the floor follows the strongest corner inside, so a
    bright corner in the border (here the top-left block) does not raise it."""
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
    image = textured(max(shape[0], 4), max(shape[1], 4), seed=9)[:shape[0], :shape[1]]
    points, responses = detect(np.ascontiguousarray(image), KeypointConfig())
    assert points.shape == (len(responses), 2)
