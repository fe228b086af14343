"""Frames of more px than the field estimator's max_pixels: worked on shrunk, reported unshrunk."""
from dataclasses import replace

import cv2
import numpy as np
import pytest
from syba_ros.bench.monitor import matched_pairs
from syba_ros.core.camera_motion import Intrinsics
from syba_ros.core.depth import estimate_depth
from syba_ros.core.drawing import draw_motion_field, overlay_depth
from syba_ros.core.field_estimator import FieldConfig, MotionFieldEstimator
from syba_ros.core.images import narrowed, shrink, shrink_factors, shrunk_size
from syba_ros.core.monitor import SurroundMonitor
from syba_ros.core.motion_field import MotionField
from syba_ros.sim.scene import Scene


def textured(size=(1920, 1080), seed=0):
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (size[1] // 8, size[0] // 8)).astype(np.uint8)
    return cv2.resize(small, size, interpolation=cv2.INTER_CUBIC)


def test_shrunk_size_keeps_the_aspect_and_leaves_smaller_frames():
    assert shrunk_size(1920, 1080, 1280 * 720) == (1280, 720)
    assert shrunk_size(1280, 720, 960 * 540) == (960, 540)
    assert shrunk_size(1241, 376, 960 * 540) == (1241, 376)  # wider, but fewer pixels
    assert shrunk_size(960, 540, 960 * 540) == (960, 540)
    assert shrunk_size(1920, 1080, 0) == (1920, 1080)
    assert shrink_factors((1080, 1920), (1280, 720)) == (1280 / 1920, 720 / 1080)
    assert shrink_factors((1080, 1920), (1920, 1080)) == (1.0, 1.0)
    assert shrink_factors((1080, 1920), (1280, 700)) is None  # not these frames, shrunk
    assert shrink_factors((1080, 1920), (2560, 1440)) is None  # nor grown


@pytest.mark.parametrize('size', [(1280, 960), (1600, 900), (1920, 1200), (2048, 1024),
                                  (1000, 999), (4000, 300)])
@pytest.mark.parametrize('max_pixels', [230400, 518400, 1000003])
def test_shrunk_size_is_the_widest_narrowing_within_the_pixel_count(size, max_pixels):
    width, height = shrunk_size(*size, max_pixels)
    assert width * height <= max_pixels
    assert shrink_factors((size[1], size[0]), (width, height)) is not None  # aspect kept
    wider = narrowed(*size, width + 1)
    assert wider[0] * wider[1] > max_pixels


def test_narrowed_rounds_the_height_and_odd_sizes_shrink_to_the_widest_fit():
    assert narrowed(1241, 376, 960) == (960, 291)  # 290.9
    assert shrunk_size(1281, 721, 960 * 540) == (960, 540)  # exactly the count
    assert shrunk_size(720, 1280, 960 * 540) == (540, 960)  # portrait
    assert shrunk_size(1, 10000, 100) == (1, 10000)  # not even 1 px wide fits: kept
    assert shrink_factors((720, 1280), (0, 1)) is None
    assert shrink_factors((720, 1280), (-3, 1)) is None


def test_a_field_is_made_on_its_frames_and_on_them_shrunk_only():
    field = MotionField.empty((1280, 720))
    assert field.made_on((720, 1280)) and field.made_on((1080, 1920, 3))
    assert not field.made_on((1080, 1900)) and not field.made_on((360, 640))
    assert MotionField.empty().made_on((100, 200))  # a size not known fits any frames


def test_wide_frames_give_a_field_in_the_shrunk_frames_px():
    """A 1920x1080 frame pair shifted 6 px right: a 960x540 field moving 3 px."""
    first = textured()
    second = np.roll(first, 6, axis=1)
    estimator = MotionFieldEstimator(FieldConfig())
    assert estimator.push(first) is None
    field = estimator.push(second)
    assert field.image_size == (960, 540) and len(field) > 50
    inner = (field.cur_points[:, 0] > 20) & (field.cur_points[:, 0] < 940)
    np.testing.assert_allclose(np.median(field.cur_points[inner] - field.prev_points[inner],
                                         axis=0), [3.0, 0.0], atol=0.05)
    whole = MotionFieldEstimator(FieldConfig(max_pixels=0))
    whole.push(first)
    assert whole.push(second).image_size == (1920, 1080)


def test_calibration_follows_the_frames_shrunk():
    camera = Intrinsics(1000.0, 1000.0, 959.5, 539.5)
    assert camera.for_frames((1920, 1080), (1920, 1080)) is camera
    shrunk = camera.for_frames((1920, 1080), (1280, 720))
    # the image centre stays the centre, the focal length scales
    assert (shrunk.fx, shrunk.fy, shrunk.cx, shrunk.cy) == pytest.approx(
        (1000 * 2 / 3, 1000 * 2 / 3, 639.5, 359.5))
    assert camera.for_frames((1920, 1080), (640, 480)) is None


def monitored(frames, field_size, max_pixels):
    """Warnings per pair of a monitor fed the frames, with fields of max_pixels."""
    estimator = MotionFieldEstimator(FieldConfig(max_pixels=max_pixels))
    monitor = SurroundMonitor()
    results, previous = [], None
    for frame in frames:
        field = estimator.push(frame.image)
        if field is not None:
            assert field.image_size == field_size
            results.append((frame, monitor.update(previous, frame.image, field,
                                                  frame.stamp_ns)))
        previous = frame.image
    return results


def test_a_scene_of_four_times_max_pixels_is_monitored_as_at_its_own_size():
    """
    The passing scene at 1280x720, shrunk to 640x360: the results of the 640x360 scene, in px.

    Boxes and velocities scale by 2, the homography is the same warp in the wide frames' px.
    """
    frames = list(Scene('passing', frames=20))
    wide = [replace(f, image=cv2.resize(f.image, (1280, 720), interpolation=cv2.INTER_LINEAR))
            for f in frames]
    native = monitored(frames, (640, 360), 640 * 360)
    shrunk = monitored(wide, (640, 360), 640 * 360)
    assert sum(len(r.warnings) for _, r in native) > 5
    for (frame, own), (_, big) in zip(native, shrunk):
        # the frames shrunk back are close to, not exactly, the scene's own
        assert len(big.warnings) == len(own.warnings)
        for a, b in zip(own.warnings, big.warnings):
            assert (b.x, b.y, b.width, b.height) == pytest.approx(
                (2 * a.x, 2 * a.y, 2 * a.width, 2 * a.height), abs=8)
        truth = np.array([[2 * t.x, 2 * t.y, 2 * t.width, 2 * t.height] for t in frame.truth],
                         float).reshape(-1, 4)
        found = np.array([[w.x, w.y, w.width, w.height] for w in big.warnings],
                         float).reshape(-1, 4)
        assert len(matched_pairs(truth, found)) == len(found)
        if own.homography is not None:
            point = np.array([300.0, 250.0, 1.0])
            own_end = own.homography @ point
            big_end = big.homography @ np.array([2 * 300.0 + 0.5, 2 * 250.0 + 0.5, 1.0])
            np.testing.assert_allclose(big_end[:2] / big_end[2],
                                       2 * own_end[:2] / own_end[2] + 0.5, atol=1.0)


def test_monitor_results_are_those_of_the_frames_shrunk_in_their_px():
    """Fed wide frames and a shrunk field, the monitor reports what it finds shrunk, scaled."""
    frames = list(Scene('passing', frames=20))
    wide = [cv2.resize(f.image, (1280, 720), interpolation=cv2.INTER_LINEAR) for f in frames]
    estimator = MotionFieldEstimator(FieldConfig(max_pixels=640 * 360))
    on_wide, on_shrunk = SurroundMonitor(), SurroundMonitor()
    previous, compared = None, 0
    for frame, image in zip(frames, wide):
        field = estimator.push(image)
        if field is not None:
            big = on_wide.update(previous, image, field, frame.stamp_ns)
            own = on_shrunk.update(shrink(previous, (640, 360)), shrink(image, (640, 360)),
                                   field, frame.stamp_ns)
            assert big.difference_mask.shape == (360, 640)
            np.testing.assert_array_equal(big.difference_mask, own.difference_mask)
            assert [(b.x, b.y) for b in big.detections] == [
                (round(2 * b.x), round(2 * b.y)) for b in own.detections]
            assert [(w.track_id, w.x, w.width, w.vx) for w in big.warnings] == [
                (w.track_id, 2 * w.x, 2 * w.width, 2 * w.vx) for w in own.warnings]
            compared += len(own.warnings)
        previous = image
    assert compared > 0


def test_pictures_of_a_shrunk_field_are_drawn_on_the_frame_shrunk():
    first = textured()
    estimator = MotionFieldEstimator(FieldConfig())
    estimator.push(first)
    field = estimator.push(np.roll(first, 6, axis=1))
    assert draw_motion_field(first, field).shape == (540, 960, 3)
    depth = estimate_depth(field)
    assert overlay_depth(first, depth).shape == (540, 960, 3)
