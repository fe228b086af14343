import cv2
import numpy as np
import pytest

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
    points, responses, strongest = local_maxima(image, harris, side)
    assert len(expected) > 20
    assert np.array_equal(points, expected.astype(np.float32))
    np.testing.assert_allclose(responses, whole[expected[:, 1], expected[:, 0]], rtol=1e-5)
    assert strongest == pytest.approx(float(whole.max()), rel=1e-5)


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
def test_a_border_skips_the_edges_but_finds_the_same_corners_inside(detector, min_distance):
    """With a border the response is computed only inside (plus its context): the corners
    found are those the whole image gives in that area, with the same strengths."""
    image = textured(150, 260, seed=5)
    config = KeypointConfig(detector=detector, min_distance=min_distance, quality=1e-6,
                            max_keypoints=20000)
    border = 15
    whole, whole_strength = detect(image, config)
    wanted = ((whole >= border) & (whole <= np.float32([260, 150]) - border)).all(axis=1)
    inside, inside_strength = detect(image, config, border=border)
    assert len(inside) > 100
    assert np.array_equal(inside, whole[wanted])
    np.testing.assert_allclose(inside_strength, whole_strength[wanted], rtol=1e-5)
    assert detect(image[:20, :20], config, border=border)[0].shape == (0, 2)
