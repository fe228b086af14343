"""Detection: difference cue, outlier-vector cue, their combination."""
import math
import warnings

import cv2
import numpy as np
import pytest

from syba_ros.bench.monitor import run_pairs
from syba_ros.core.alignment import Alignment, DEGENERATE, OK
from syba_ros.core.background import BackgroundModel, still_foreground
from syba_ros.core.boxes import components
from syba_ros.core.detection import detect
from syba_ros.core.detection_config import DetectionConfig
from syba_ros.core.difference import difference_mask
from syba_ros.core.motion_cues import receding_boxes
from syba_ros.core.motion_field import MotionField
from syba_ros.core.tracking import iou_matrix
from syba_ros.sim.scene import Scene


PATTERN = np.kron(np.random.default_rng(5).integers(120, 255, (6, 8)), np.ones((5, 5)))


def gray_with_box(x, y, size=(320, 240)):
    """Return a flat background with a 40x30 textured box (a vehicle's panels) at x, y."""
    image = np.full(size[::-1], 90, np.uint8)
    image[y:y + 30, x:x + 40] = PATTERN
    return image


def identity_alignment(n):
    return Alignment(OK, np.eye(3), np.ones(n, bool), n, 1.0)


def still_field(n=40, moving=(), size=(320, 240)):
    """
    Return a still camera's field of a frame of ``size``, with the moving vectors given.

    The points spread in proportion to the size; ``moving`` holds (dx, dy, x, y).
    """
    rng = np.random.default_rng(0)
    prev = (rng.uniform(0, 300, (n, 2)) * np.divide(size, (320, 240))).astype(np.float32)
    cur = prev.copy()
    for index, (dx, dy, x, y) in enumerate(moving):
        prev[index] = (x - dx, y - dy)
        cur[index] = (x, y)
    return MotionField(prev, cur, np.zeros(n, np.int32), np.zeros(n, np.int32), size)


def test_moving_box_is_detected_with_its_box():
    previous, current = gray_with_box(100, 80), gray_with_box(106, 80)
    valid = np.full(current.shape, 255, np.uint8)
    field = still_field()
    found = detect(current, previous, valid, field, identity_alignment(len(field)))
    assert found.camera_still and len(found.boxes) == 1
    box = found.boxes[0]
    iou = iou_matrix(np.array([[box.x, box.y, box.width, box.height]], float),
                     np.array([[100, 80, 46, 30]], float))[0, 0]
    assert iou > 0.7


def test_static_scene_gives_nothing():
    image = gray_with_box(100, 80)
    field = still_field()
    found = detect(image, image, np.full(image.shape, 255, np.uint8), field,
                   identity_alignment(len(field)))
    assert found.boxes == [] and not found.difference_mask.any()


def test_pixels_without_source_are_not_change():
    previous, current = gray_with_box(100, 80), gray_with_box(106, 80)
    valid = np.full(current.shape, 255, np.uint8)
    valid[:, 90:160] = 0
    mask, _ = difference_mask(current, previous, valid, DetectionConfig())
    assert not mask[:, 90:160].any()


def test_moving_camera_needs_outlier_vectors():
    """
    Moving camera needs outlier vectors.

    A difference blob without outlier vectors (parallax, noise) is dropped when the camera
    moves; with two outliers ending inside it, it is kept.
    """
    previous, current = gray_with_box(100, 80), gray_with_box(106, 80)
    valid = np.full(current.shape, 255, np.uint8)
    moving_background = still_field()
    shifted = MotionField(moving_background.prev_points, moving_background.cur_points + 3,
                          moving_background.distance, moving_background.gap, (320, 240))
    homography = np.array([[1, 0, 3.0], [0, 1, 3.0], [0, 0, 1]])
    alignment = Alignment(OK, homography, np.ones(len(shifted), bool), len(shifted), 1.0)
    assert detect(current, previous, valid, shifted, alignment).boxes == []
    cur = shifted.cur_points.copy()
    cur[:2] = [[120, 90], [130, 100]]
    with_outliers = MotionField(shifted.prev_points, cur, shifted.distance, shifted.gap,
                                (320, 240))
    found = detect(current, previous, valid, with_outliers, alignment)
    assert len(found.boxes) == 1 and found.boxes[0].outliers == 2


def test_adaptive_threshold_follows_noise():
    rng = np.random.default_rng(0)
    base = rng.integers(60, 120, (240, 320)).astype(np.uint8)
    noisy = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
    valid = np.full(base.shape, 255, np.uint8)
    _, quiet = difference_mask(base, base, valid, DetectionConfig(adaptive=True, blur_size=1))
    _, loud = difference_mask(noisy, base, valid, DetectionConfig(adaptive=True, blur_size=1))
    assert quiet == DetectionConfig().adaptive_floor and loud > 30


def test_fragments_group_into_one_tight_box():
    mask = np.zeros((100, 100), np.uint8)
    mask[10:20, 10:20] = 255
    mask[10:20, 28:38] = 255
    assert components(mask, 50, group_size=1).shape[0] == 2
    (row,) = components(mask, 50, group_size=15).tolist()
    assert row == [10, 10, 28, 10, 200]


def test_difference_below_the_first_row_with_a_source_is_that_of_whole_frames():
    """Rows above the first with a source are skipped, and the mask is the same as without."""
    rng = np.random.default_rng(5)
    previous = cv2.GaussianBlur(rng.integers(0, 255, (240, 320)).astype(np.uint8), (0, 0), 2)
    current = np.roll(previous, 2, axis=1)
    current[150:170, 40:90] = 250  # a change below the sky
    previous[:100] = rng.integers(0, 255, (100, 320))  # the sky changes too
    # and a change up to the first row with a source, which the blur carries into that row
    current[120:140, 200:260], previous[120:140, 200:260] = 255, 0
    valid = np.full(current.shape, 255, np.uint8)
    valid[:140] = 0
    config = DetectionConfig(blur_size=9, open_size=1)  # a band, however thin, stays
    mask, _ = difference_mask(current, previous, valid, config)
    assert mask[150:170, 40:90].all() and not mask[:140].any() and mask[140, 200:260].all()
    # Whole frames are differenced when the top row has a source too: two pixels that depart
    # as far up as down, so that the median departure stays.
    current[:20, :20], previous[:20, :20] = 255, 0
    current[:20, -20:], previous[:20, -20:] = 0, 255
    valid[10, 10] = valid[10, -10] = 255
    whole, _ = difference_mask(current, previous, valid, config)
    np.testing.assert_array_equal(mask[100:], whole[100:])


def test_components_are_listed_top_to_bottom_in_image_rows():
    """
    Boxes are in image rows (below an empty sky too) and listed top to bottom, then left.

    OpenCV labels 2x2 blocks of rows at a time: it may meet the left object, one row lower,
    first.
    """
    mask = np.zeros((300, 200), np.uint8)
    mask[250:270, 150:180] = 255
    mask[200:230, 100:120] = 255
    mask[201:215, 10:30] = 255
    rows = components(mask, 50, group_size=2).tolist()
    assert rows == [[100, 200, 20, 30, 600], [10, 201, 20, 14, 280], [150, 250, 30, 20, 600]]
    assert components(mask, 50, group_size=1).tolist() == rows
    assert components(mask, 50, group_size=5).tolist() == rows


@pytest.mark.slow
@pytest.mark.parametrize('moving_camera', [True, False])
def test_empty_synthetic_road_gives_no_detections(moving_camera):
    scene = Scene('empty', moving_camera=moving_camera, frames=12)
    assert all(not result.detections for _, result, _ in run_pairs(scene))


def test_blur_size_must_be_odd():
    with pytest.raises(ValueError, match='blur_size'):
        DetectionConfig(blur_size=4).validate()
    flat = np.full((60, 80), 90, np.uint8)
    with pytest.raises(ValueError, match='blur_size'):  # detect checks its config too
        detect(flat, flat, flat, still_field(), Alignment(OK, np.eye(3), np.ones(40, bool),
                                                          40, 1.0), DetectionConfig(blur_size=4))


def test_monitor_facade_reports_vehicle_warnings():
    from syba_ros.core.field_estimator import MotionFieldEstimator
    from syba_ros.core.drawing import draw_monitor
    from syba_ros.core.monitor import MonitorConfig, SurroundMonitor

    frames = list(Scene('passing', moving_camera=False, frames=8))
    estimator, monitor = MotionFieldEstimator(), SurroundMonitor(MonitorConfig(warn_after_s=0.0))
    estimator.push(frames[0].image)
    for previous, frame in zip(frames, frames[1:]):
        result = monitor.update(previous.image, frame.image, estimator.push(frame.image),
                                frame.stamp_ns)
    assert result.status == 'ok' and result.homography.shape == (3, 3)
    assert result.difference_mask.dtype == np.uint8
    assert result.difference_mask.shape == frames[0].image.shape[:2]
    (warning,) = result.warnings
    assert warning.event == 'passing' and warning.level in ('WARN', 'ERROR')
    assert warning.age >= 1 and np.isfinite(warning.vx)
    assert draw_monitor(frame.image, result).shape == frame.image.shape
    monitor.reset()
    small = [np.ascontiguousarray(f.image[::2, ::2]) for f in frames[:3]]
    estimator.reset()
    estimator.push(small[0])
    for previous, image in zip(small, small[1:]):
        result = monitor.update(previous, image, estimator.push(image), 0)
    assert result.difference_mask.shape == small[0].shape[:2]


def test_warnings_report_motion_per_second_at_any_frame_rate():
    """The same drive at 25 and 50 fps: the passing car's velocity and growth per second agree."""
    from syba_ros.bench.monitor import filmed_at, run_pairs
    from syba_ros.core.monitor import MonitorConfig

    def rates(fps):
        warnings = [w for _, result, _ in run_pairs(filmed_at('passing', fps),
                                                    MonitorConfig(warn_after_s=0.0))
                    for w in result.warnings if w.event == 'passing']
        assert len(warnings) >= fps  # reported most of the drive's 1.6 s
        return np.median([[w.vx, w.vy, w.scale_rate] for w in warnings], axis=0)

    own, twice = rates(25.0), rates(50.0)
    # it moves right and up in the image, shrinking, as it pulls ahead on the left
    assert own[0] > 20 and own[1] < -5 and own[2] < -0.2
    np.testing.assert_allclose(twice, own, rtol=0.15)  # per frame they would differ by 2


def test_a_16_bit_stream_is_differenced_on_one_scale():
    """
    A 16 bit stream is differenced on one scale.

    Two 16-bit frames that differ by a hot 3x3 spot differ there only: both frames are on
    the stream's scale (stretching each to its own range made the whole frame change).
    """
    from syba_ros.core.monitor import SurroundMonitor

    rng = np.random.default_rng(1)
    base = cv2.GaussianBlur(rng.integers(10000, 20000, (240, 320)).astype(np.uint16), (0, 0), 3)
    hot = base.copy()
    hot[5:8, 5:8] = 65535
    result = SurroundMonitor().update(base, hot, still_field(), 1_000_000_000)
    assert result.status == 'ok'
    assert 0 < np.count_nonzero(result.difference_mask) < 100
    assert not result.detections


def test_a_field_of_other_frames_is_refused_and_one_of_unknown_size_is_taken():
    from syba_ros.core.monitor import SurroundMonitor

    frame = np.zeros((240, 320), np.uint8)
    with pytest.raises(ValueError, match='640x480 frames for 320x240 images'):
        SurroundMonitor().update(frame, frame, still_field(size=(640, 480)), 1_000_000_000)
    unknown = still_field()
    unknown = MotionField(unknown.prev_points, unknown.cur_points, unknown.distance,
                          unknown.gap, (0, 0))
    assert SurroundMonitor().update(frame, frame, unknown, 1_000_000_000).status == 'ok'


def test_a_new_resolution_starts_the_monitor_over():
    """Tracks, frames and votes of the old resolution do not carry over to the new one."""
    from syba_ros.core.monitor import SurroundMonitor

    def frame(k, scale):
        image = np.full((240, 320), 100, np.uint8)
        image[4:44, 4 + 3 * k:44 + 3 * k] = 230
        return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)

    monitor = SurroundMonitor()
    for k in range(1, 5):
        monitor.update(frame(k - 1, 1), frame(k, 1), still_field(), k * 40_000_000)
    assert monitor.tracker.tracks
    with pytest.raises(ValueError, match='frame size changed'):
        monitor.update(frame(4, 1), frame(5, 2), still_field(size=(640, 480)), 200_000_000)
    assert not monitor.tracker.tracks
    monitor.update(frame(4, 1), frame(5, 1), still_field(), 240_000_000)
    monitor.update(frame(5, 2), frame(6, 2), still_field(size=(640, 480)), 280_000_000)
    assert all(track.first_frame == monitor.tracker.frame for track in monitor.tracker.tracks)


def test_a_skipped_pair_breaks_the_chain_of_earlier_frames():
    """
    A still camera differences against the frame difference_span pairs back.

    When pair 3 -> 4 never reached the monitor, frame 1 is not three pairs before frame 5 any more:
    the pair 4 -> 5 must be differenced as if it came first, not through a chain with a hole.
    """
    from syba_ros.core.monitor import SurroundMonitor

    frames = [gray_with_box(20 + 6 * k, 100) for k in range(6)]
    stamp = [k * 40_000_000 for k in range(6)]

    def last_mask(pairs, say_previous=True):
        monitor = SurroundMonitor()
        for k in pairs:
            result = monitor.update(frames[k - 1], frames[k], still_field(), stamp[k],
                                    stamp[k - 1] if say_previous else None)
        return result.difference_mask

    alone = last_mask([5])
    assert np.count_nonzero(alone)
    np.testing.assert_array_equal(last_mask([1, 2, 3, 5]), alone)
    assert not np.array_equal(last_mask([1, 2, 3, 5], say_previous=False), alone)
    # a continuous stream is one chain whether or not the previous stamps are given
    chained = last_mask([1, 2, 3, 4, 5])
    np.testing.assert_array_equal(last_mask([1, 2, 3, 4, 5], say_previous=False), chained)
    assert not np.array_equal(chained, alone)


def test_time_to_contact_counts_the_time_between_updates_not_the_fields_span():
    """
    Time to contact counts the time between updates not the fields span.

    A track's scale rate is growth per update: with every other pair lost (fields 40 ms
    long, updates 80 ms apart) the period that turns it into seconds is 80 ms.
    """
    from syba_ros.core.monitor import SurroundMonitor

    frames = [gray_with_box(20 + 6 * k, 100) for k in range(9)]
    monitor = SurroundMonitor()
    for k in (2, 4, 6, 8):
        monitor.update(frames[k - 1], frames[k], still_field(), k * 40_000_000,
                       (k - 1) * 40_000_000)
    assert monitor._clock.period_s == pytest.approx(0.08)


def test_the_frame_clock_counts_lost_frames_and_keeps_its_period():
    """
    The frame clock counts lost frames and keeps its period.

    Updates 40 ms apart, then one 400 ms later (9 frames lost): 10 frames, and the frame
    stays 40 ms; so it does when every other frame is lost (40, 80, 40, 80 ms: a median of
    the intervals flipped between 40 and 80 and doubled the time to contact on every other
    update) or two in three (three in four is beyond it: a third must come on time); under
    stamp jitter (33 +- 6 ms) it is their median; a near-duplicate stamp 1 ms after the last
    (which made the frame 1 ms and every later update 40 frames) counts half a frame and
    changes nothing. A 25 Hz camera thinned to 10 Hz (80, 120 ms) counts 1 and 1.5 frames. A
    stream that goes to 80 ms for good is followed once two thirds of the last 9 intervals
    are 80 ms.
    """
    from syba_ros.core.monitor import FrameClock

    def ticks(intervals_ms):
        clock, stamp, frames = FrameClock(), 0, []
        for interval in [0, *intervals_ms]:
            stamp += interval
            frames.append(clock.tick(stamp * 1_000_000))
        return clock, frames

    for intervals, expected, period in [
            ([40, 40, 40, 400, 40], [1, 1, 1, 1, 10, 1], 0.04),
            ([40, 80] * 10, [1] + [1, 2] * 10, 0.04),
            ([40, 80, 80] * 6, [1] + [1, 2, 2] * 6, 0.04),
            ([40] * 9 + [1, 39] + [40] * 4, [1] * 10 + [0.5, 0.975] + [1] * 4, 0.04),
            ([80, 120] * 6, [1, 1, 1.5] + [1, 1.5] * 5, 0.08)]:
        clock, frames = ticks(intervals)
        assert frames == pytest.approx(expected), intervals
        assert clock.period_s == pytest.approx(period), intervals
    jittered = [33 + (-6, 4, 6, -5, 5, -2, 6, -6, 3)[k % 9] for k in range(27)]
    clock, frames = ticks(jittered)
    assert clock.period_s == pytest.approx(0.036)
    assert frames[-9:] == pytest.approx([i / 36 for i in jittered[-9:]])
    clock, frames = ticks([40] * 9 + [80] * 9)
    assert frames[10] == pytest.approx(2.0) and frames[-1] == pytest.approx(1.0)
    assert clock.period_s == pytest.approx(0.08)
    assert math.isnan(FrameClock().period_s)


def test_the_recent_median_holds_the_last_span_and_outvotes_one_wild_value():
    """
    The recent median holds the last span and outvotes one wild value.

    The range gate's horizon: one pair's focus row 40 rows off moves the median of the last
    0.5 s not at all; after 0.5 s without it the median is the new rows'.
    """
    from syba_ros.core.timing import RecentMedian

    median = RecentMedian(0.5)
    rows = [median.update(k * 40_000_000, 170.0 + (40.0 if k == 5 else 0.0)) for k in range(12)]
    assert rows == [170.0] * 12
    later = [median.update(k * 40_000_000, 150.0) for k in range(12, 26)]
    assert later[0] == 170.0 and later[-1] == 150.0  # 0.5 s later only the new rows count


def test_a_span_of_whole_frames_holds_as_many_updates_however_the_stamps_jitter():
    """
    A span of whole frames holds as many updates however the stamps jitter.

    0.5 s at 30 fps is 15 frames: with stamps jittering by half a millisecond, the updates of
    the last 0.5 s are 15 every time (the update 15 frames back ended the span), and their
    median (the recent horizon, the ego path's yaw) is the middle one's value. At 12.5 fps
    0.5 s is 6.25 frames: 7 updates (0 to 6 frames old) every time, as with exact stamps. A
    frame period estimated a little short (0.2 s reads 5.01 frames) still holds 5 at 25 fps.
    Before the frame's period is known, the span is ``span_s`` exactly.
    """
    from syba_ros.core.timing import RecentMedian, RecentValues

    jitter_ns = (500_000, -500_000, 0, 250_000)
    recent, median = RecentValues(0.5), RecentMedian(0.5)
    counts, medians = [], []
    for k in range(60):
        stamp = round(k * 1e9 / 30) + jitter_ns[k % 4]
        counts.append(len(recent.update(stamp, k, 1 / 30)))
        medians.append(median.update(stamp, k, 1 / 30))
    assert counts[15:] == [15] * 45
    assert medians[15:] == [k - 7.0 for k in range(15, 60)]
    for jitter in (True, False):
        slow = RecentValues(0.5)
        held = [len(slow.update(k * 80_000_000 + (jitter_ns[k % 4] if jitter else 0), k, 0.08))
                for k in range(30)]
        assert held[7:] == [7] * 23, jitter
    # a period estimated from jittered intervals, 0.25 % short: 0.2 s at 25 fps is 5 frames
    estimated = RecentValues(0.2)
    held = [len(estimated.update(k * 40_000_000 + jitter_ns[k % 4], k, 0.0399))
            for k in range(20)]
    assert held[5:] == [5] * 15
    exact = RecentValues(0.5)
    assert [len(exact.update(k * 100_000_000, k)) for k in range(8)] == [1, 2, 3, 4, 5, 5, 5, 5]
    exact.clear()
    assert exact.update(900_000_000, 9) == [9]


def test_time_to_contact_is_exact_when_intervals_are_no_whole_frames():
    """
    Time to contact is exact when intervals are no whole frames.

    A car closing at constant speed seen by a 25 Hz camera thinned to 10 Hz (80, 120 ms):
    counted in whole frames the 120 ms updates read 19-34 % too late; in fractions of the
    frame the time to contact is the truth within the smoothing's lag.
    """
    from syba_ros.core.events import time_to_contact
    from syba_ros.core.monitor import FrameClock
    from syba_ros.core.tracking import Tracker

    tracker, clock, stamp = Tracker(), FrameClock(), 0
    errors = []
    for k in range(30):
        stamp += (80, 120)[k % 2] if k else 0
        distance = 20.0 - 5.0 * stamp / 1000.0
        side = 2000.0 / distance
        tracker.update([(300.0 - side / 2, 200.0 - side / 2, side, side)],
                       clock.tick(stamp * 1_000_000), period_s=clock.period_s)
        if k >= 10:
            (track,) = tracker.confirmed()
            errors.append(time_to_contact(track, clock.period_s) / (distance / 5.0) - 1.0)
    assert max(abs(e) for e in errors) < 0.1, errors


def test_time_to_contact_holds_across_lost_frames():
    """
    Time to contact holds across lost frames.

    A car 20 m ahead closing at 5 m/s, filmed at 25 Hz, its box size falling as 1 / distance;
    frames 40-50 never arrive. The pair across the gap measures the gap's mean growth, so its
    time to contact lies between the truth and the last one before the gap (it read half the
    truth); from two pairs on it is within 10 % of the truth again (it read 2.4-2.7 s for a true
    1.6-1.8 s, and missed the ERROR for seven frames).
    """
    from syba_ros.core.events import time_to_contact
    from syba_ros.core.monitor import FrameClock
    from syba_ros.core.tracking import Tracker

    tracker, clock = Tracker(), FrameClock()
    measured, truth = {}, {}
    for frame in [*range(40), *range(51, 70)]:
        distance = 20.0 - 5.0 * frame / 25.0
        side = 2000.0 / distance
        ended = tracker.update([(300.0 - side / 2, 200.0 - side / 2, side, side)],
                               clock.tick(frame * 40_000_000), period_s=clock.period_s)
        assert not ended
        if frame:  # confirmed from its second box on
            (track,) = tracker.confirmed()
            measured[frame], truth[frame] = time_to_contact(track, clock.period_s), distance / 5
    assert truth[51] < measured[51] < measured[39]
    for frame in range(53, 70):
        assert measured[frame] == pytest.approx(truth[frame], rel=0.1), frame


def test_monitor_config_cross_field_rules():
    from syba_ros.core.monitor import MonitorConfig

    with pytest.raises(ValueError, match='outlier_threshold'):
        MonitorConfig(outlier_threshold=0.5, ransac_threshold=1.0).validate()


def test_residual_chains_add_up_a_steady_departure():
    """
    Residual chains add up a steady departure.

    A point that drifts 0.6 px a pair against a still background is an outlier only once its
    residual is summed over the span; a point on the background stays near zero. Asked for
    fewer pairs than the span (a span set in time, at a lower frame rate), it sums those.
    """
    from syba_ros.core.motion_cues import ResidualChains

    chains, fewer = ResidualChains(span=4), ResidualChains(span=4)
    drifting, static = np.array([100.0, 80.0]), np.array([200.0, 150.0])
    for _ in range(6):
        prev = np.array([drifting, static], np.float32)
        drifting = drifting + [0.6, 0.0]
        field = MotionField(prev, np.array([drifting, static], np.float32),
                            np.zeros(2, np.int32), np.zeros(2, np.int32), (320, 240))
        summed, two = chains.update(field, np.eye(3)), fewer.update(field, np.eye(3), pairs=2)
    np.testing.assert_allclose(summed, [[2.4, 0.0], [0.0, 0.0]], atol=1e-4)
    np.testing.assert_allclose(two, [[1.2, 0.0], [0.0, 0.0]], atol=1e-4)
    chains.reset()
    np.testing.assert_allclose(chains.update(field, np.eye(3)), [[0.6, 0.0], [0.0, 0.0]],
                               atol=1e-4)


def test_residual_chains_carry_earlier_residuals_through_the_homography():
    """Under a 2x zoom between the pairs, an earlier 1 px residual counts as 2 px now."""
    from syba_ros.core.motion_cues import ResidualChains

    chains = ResidualChains(span=2)
    first = MotionField(np.array([[50.0, 50.0]], np.float32), np.array([[51.0, 50.0]],
                        np.float32), np.zeros(1, np.int32), np.zeros(1, np.int32), (320, 240))
    chains.update(first, np.eye(3))
    zoom = np.diag([2.0, 2.0, 1.0])
    second = MotionField(np.array([[51.0, 50.0]], np.float32), np.array([[102.0, 100.0]],
                         np.float32), np.zeros(1, np.int32), np.zeros(1, np.int32), (320, 240))
    np.testing.assert_allclose(chains.update(second, zoom), [[2.0, 0.0]], atol=1e-4)


@pytest.mark.slow
def test_moving_span_lengthens_the_baseline_for_a_car_closing_in_slowly_ahead():
    """
    Moving span lengthens the baseline for a car closing in slowly ahead.

    moving_span_s 0.2 (5 pairs at the scene's 25 fps) differences the road below the horizon
    against frames further back, so
    the slow car ahead of a moving camera changes more between them: without the expansion
    test (and without the lane pooling) it is found in more frames than with consecutive
    frames (the camera model judges its vectors per pair, so the expansion test, the default,
    is what finds it whole).
    """
    from syba_ros.bench.monitor import synthetic
    from syba_ros.core.monitor import MonitorConfig

    long_baseline, *_ = synthetic('slowing_ahead', True, MonitorConfig(
        moving_span_s=0.2, expansion_k=0, road_share=0.95, lane_ttc_s=0.0))
    consecutive, *_ = synthetic('slowing_ahead', True, MonitorConfig(
        moving_span_s=0.04, expansion_k=0, road_share=0.95, lane_ttc_s=0.0))
    assert long_baseline.recall > consecutive.recall + 0.1


@pytest.mark.slow
def test_expansion_test_finds_the_car_closing_in_slowly_ahead():
    """
    Expansion test finds the car closing in slowly ahead.

    By default (consecutive frames; no persistence wait) the slow car ahead is found with
    its whole box and labelled slowing_ahead, through its time to contact: without the
    expansion test the lane pooling still finds it in most frames, without both hardly ever.
    """
    from syba_ros.bench.monitor import synthetic
    from syba_ros.core.monitor import MonitorConfig

    found, tracked, _, right, owned, events = synthetic('slowing_ahead', True,
                                                        MonitorConfig(warn_after_s=0.0))
    pooled, *_ = synthetic('slowing_ahead', True, MonitorConfig(expansion_k=0))
    without, *_ = synthetic('slowing_ahead', True, MonitorConfig(expansion_k=0, lane_ttc_s=0.0))
    assert found.recall >= 0.9 and tracked.recall >= 0.9
    assert pooled.recall >= 0.5 and without.recall < 0.2
    assert right == owned == 1 and events.most_common(1)[0][0] == 'slowing_ahead'


def expanding_field(rate, focus=(160.0, 120.0), seed=1):
    """
    Return road vectors expanding by 5 % about the focus, and an upright surface.

    The 60x40 surface stands above the row 200 (its foot) and expands at ``rate`` about the
    focus.
    """
    rng = np.random.default_rng(seed)
    focus = np.array(focus)
    road = np.column_stack([rng.uniform(0, 320, 60), rng.uniform(125, 240, 60)])
    surface = np.column_stack([rng.uniform(130, 190, 30), rng.uniform(160, 200, 30)])
    road = road[~((road[:, 0] > 125) & (road[:, 0] < 195) & (road[:, 1] < 205))]
    prev = np.vstack([road, surface])
    rates = np.r_[np.full(len(road), 0.05), np.full(len(surface), rate)]
    cur = prev + rates[:, None] * (prev - focus) + rng.normal(0, 0.05, prev.shape)
    n = len(prev)
    field = MotionField(prev.astype(np.float32), cur.astype(np.float32),
                        np.zeros(n, np.int32), np.zeros(n, np.int32), (320, 240))
    homography = np.array([[1.05, 0, -0.05 * focus[0]], [0, 1.05, -0.05 * focus[1]], [0, 0, 1]])
    return field, homography, focus


@pytest.mark.parametrize('rate, vehicle', [(0.02, True), (0.05, False), (0.08, False)])
def test_expansion_support_tells_a_vehicle_ahead_from_static_structure(rate, vehicle):
    """
    Expansion support tells a vehicle ahead from static structure.

    A candidate at the surface's foot (its lower part, as a slow car's difference is) is a
    vehicle when the surface expands slower than the road at its foot (0.05); static
    structure expands as fast (standing there) or faster (its real foot lower).
    """
    from syba_ros.core.motion_cues import expansion_support

    field, homography, focus = expanding_field(rate)
    rows = np.array([[130, 190, 60, 12, 500]])
    keep, grown = expansion_support(rows, field, homography, focus, DetectionConfig())
    assert keep[0] == vehicle
    if vehicle:  # the box grows up to the surface's vectors
        x, y, w, h, _ = grown[0]
        assert y <= 162 and y + h >= 200 and x <= 131 and x + w >= 189


def test_static_parallax_directions():
    """
    Static parallax directions.

    Residuals along the line through the focus are parallax: outwards anywhere, inwards
    only above the horizon (beyond the road's plane); a sideways residual is motion.
    """
    from syba_ros.core.motion_cues import static_parallax

    focus = (320.0, 180.0)
    points = np.array([[420.0, 280.0], [420.0, 280.0], [420.0, 80.0], [420.0, 80.0],
                       [420.0, 280.0]])
    residual = np.array([[3.0, 3.0], [-3.0, -3.0], [3.0, -3.0], [-3.0, 3.0], [3.0, -3.0]])
    np.testing.assert_array_equal(static_parallax(points, residual, focus, 40.0),
                                  [True, False, True, True, False])
    assert not static_parallax(points, residual, focus, 0.0).any()


def test_points_that_stay_put_on_a_moving_camera_give_no_support():
    """
    Points that stay put on a moving camera give no support.

    Vectors that do not move while the background does (the ego car's bonnet) are outliers
    of the homography but no evidence of traffic.
    """
    previous, current = gray_with_box(100, 80), gray_with_box(106, 80)
    valid = np.full(current.shape, 255, np.uint8)
    background = still_field()
    prev, cur = background.prev_points.copy(), background.cur_points + 3
    prev[:2] = cur[:2] = [[120, 90], [130, 100]]
    field = MotionField(prev, cur, background.distance, background.gap, (320, 240))
    homography = np.array([[1, 0, 3.0], [0, 1, 3.0], [0, 0, 1]])
    alignment = Alignment(OK, homography, np.ones(len(field), bool), len(field), 1.0)
    found = detect(current, previous, valid, field, alignment)
    assert found.boxes == [] and not found.outlier_mask[:2].any()


def forward_field(car_motion, seed=2):
    """
    Return a camera moving forward (focus (160, 120), rotation 1 px right).

    Distant structure moving by the rotation, road expanding by 5 % a frame about the focus, and 20
    vectors of a car at x 30-90, y 140-180 moving by the rotation plus ``car_motion``.
    """
    rng = np.random.default_rng(seed)
    focus, rotation = np.array([160.0, 120.0]), np.array([1.0, 0.0])
    distant = np.column_stack([rng.uniform(0, 320, 40), rng.uniform(20, 125, 40)])
    road = np.column_stack([rng.uniform(100, 320, 30), rng.uniform(150, 235, 30)])
    car = np.column_stack([rng.uniform(30, 90, 20), rng.uniform(140, 180, 20)])
    prev = np.vstack([distant, road, car])
    cur = prev + rotation + rng.normal(0, 0.1, prev.shape)
    cur[40:70] += 0.05 * (road - focus)
    cur[70:] += car_motion
    n = len(prev)
    field = MotionField(prev.astype(np.float32), cur.astype(np.float32), np.zeros(n, np.int32),
                        np.zeros(n, np.int32), (320, 240))
    # The homography of the plane at infinity, as fitted to the distant structure; the car
    # leaves no difference (the frames are flat), as on a car the homography has aligned.
    homography = np.array([[1, 0, rotation[0]], [0, 1, rotation[1]], [0, 0, 1.0]])
    return field, Alignment(OK, homography, np.ones(n, bool), n, 1.0), tuple(focus)


@pytest.mark.parametrize('car_motion, receding', [((3.0, -0.6), True), ((-3.0, 0.6), False),
                                                  ((0.0, 3.0), False), ((0.5, 0.0), False)])
def test_receding_vectors_are_what_no_static_point_does(car_motion, receding):
    """
    Towards the focus beyond the rotation by more than outlier_threshold: receding.

    Away from it (anything static and near), sideways (a lateral move, for the outlier cue) or
    under the threshold: not; nor is any of the static vectors.
    """
    from syba_ros.core.motion_cues import receding_mask

    field, alignment, focus = forward_field(car_motion)
    mask = receding_mask(field, alignment.homography, focus, DetectionConfig())
    assert not mask[:70].any()
    assert mask[70:].all() if receding else not mask[70:].any()


def test_receding_vectors_box_a_car_without_a_difference():
    """
    Receding vectors box a car without a difference.

    A car pulling ahead that the homography aligned out of the difference is boxed by its
    receding vectors; without the cue (receding_vectors 0) nothing is found.
    """
    field, alignment, focus = forward_field((3.0, -0.6))
    flat = np.full((240, 320), 90, np.uint8)
    valid = np.full(flat.shape, 255, np.uint8)
    found = detect(flat, flat, valid, field, alignment, DetectionConfig(), focus)
    assert not found.difference_mask.any() and len(found.boxes) == 1
    box, car = found.boxes[0], field.cur_points[70:]
    assert box.x <= car[:, 0].min() and box.x + box.width >= car[:, 0].max()
    assert box.y <= car[:, 1].min() and box.y + box.height >= car[:, 1].max()
    assert box.width < 80 and box.height < 50
    off = detect(flat, flat, valid, field, alignment, DetectionConfig(receding_vectors=0), focus)
    assert off.boxes == []


def test_receding_groups_outside_the_image_give_no_box():
    """
    Receding groups outside the image give no box.

    Vectors beyond the border (a field from a larger frame, a bad message) box nothing,
    instead of a box of negative width; a group straddling the border is clipped to it.
    """
    mask = np.zeros((240, 320), np.uint8)
    outside = np.array([[330.0 + i, 200.0 + i] for i in range(8)])
    assert receding_boxes(outside, DetectionConfig(), mask).shape == (0, 5)
    straddling = np.array([[310.0 + 3 * i, 200.0 + i] for i in range(8)])
    (box,) = receding_boxes(straddling, DetectionConfig(), mask)
    assert box[0] == 310 and box[0] + box[2] == 320 and box[2] > 0 and box[3] > 0


@pytest.mark.slow
def test_turning_camera_with_parallax_flags_only_the_car_ahead():
    """
    Turning camera with parallax flags only the car ahead.

    KITTI right turn: trees far, road near, one car driving ahead of the ego car into the
    curve (seen from pair 2 on, its roof at the horizon, row ~170), the others parked or far
    away. Everything static moves under the turn by up to 60 px a pair; none of it may warn:
    the warnings are one track, the car's, and its box stays on the road where the car
    drives, its top within rows 160-190, not on the kerb, the marks or the posts nearer, and
    at most 1.2 candidate boxes a pair (29 in 25 pairs, 30 with the lane pooling). It warns in
    every pair after the 0.5 s wait but one (19 of 25; all 20 without the allowance for the
    rotational flow the model misplaces, ``misplaced_quantile`` 0, which this sharp turn
    reads a little of).
    """
    from conftest import kitti_frames
    from syba_ros.core.field_estimator import MotionFieldEstimator
    from syba_ros.core.monitor import SurroundMonitor

    frames = kitti_frames('seqB_right_turn', 0, 26)
    estimator, monitor = MotionFieldEstimator(), SurroundMonitor()
    estimator.push(frames[0])
    warnings, candidates = [], 0
    for k in range(1, len(frames)):
        result = monitor.update(frames[k - 1], frames[k], estimator.push(frames[k]),
                                k * 100_000_000)
        warnings += result.warnings
        candidates += len(result.detections)
    assert len({w.track_id for w in warnings}) == 1
    assert all(160 <= w.y <= 190 for w in warnings), [(w.x, w.y) for w in warnings]
    assert len(warnings) >= 0.76 * (len(frames) - 1)
    assert candidates / (len(frames) - 1) <= 1.2


def plain_box_frames(count, step=2, size=(320, 240)):
    """Return a uniform dark 60x40 box crossing a textured road slowly, one frame per step px."""
    road = np.kron(np.random.default_rng(3).integers(150, 230, (size[1] // 4, size[0] // 4)),
                   np.ones((4, 4))).astype(np.uint8)
    frames = []
    for index in range(count):
        image = road.copy()
        x = 20 + step * index
        image[100:140, x:x + 60] = 40
        frames.append((image, (x, 100, 60, 40)))
    return frames


def still_camera_boxes(frames, config, pair_s=float('nan'), colours=None):
    """
    Candidate boxes of each pair, differencing against the frame difference_span back.

    ``pair_s``: the frames' period, s (nan: unknown, so ghosts learn at the model's rate).
    ``colours``: the frames in colour, for the shadow test (None: gray only).
    """
    background = (BackgroundModel(config.background_frames, config.background_warmup,
                                  config.background_ghost_s)
                  if config.background_frames else None)
    valid = np.full(frames[0][0].shape, 255, np.uint8)
    field = still_field()
    found = []
    for index in range(3, len(frames)):
        result = detect(frames[index][0], frames[index - 3][0], valid, field,
                        identity_alignment(len(field)), config, still=True,
                        background=background, pair_s=pair_s,
                        colour=None if colours is None else colours[index])
        found.append(result.boxes)
    return found


def test_background_model_finds_a_plain_slow_cars_whole_silhouette():
    frames = plain_box_frames(80)
    config = DetectionConfig(background_warmup=20)
    last = still_camera_boxes(frames, config)[-1]
    truth = np.array([frames[-1][1]], float)
    assert len(last) == 1
    box = np.array([[last[0].x, last[0].y, last[0].width, last[0].height]], float)
    assert iou_matrix(box, truth)[0, 0] > 0.85
    # Differencing alone sees the front and rear edges only: two fragments, grouped by
    # group_fraction into a box that also spans the trail.
    alone = still_camera_boxes(frames, DetectionConfig(background_frames=0))[-1]
    boxes = np.array([[b.x, b.y, b.width, b.height] for b in alone], float).reshape(-1, 4)
    assert not len(boxes) or iou_matrix(boxes, truth).max() < iou_matrix(box, truth)[0, 0]


def test_background_model_takes_out_a_change_of_exposure():
    """
    Background model takes out a change of exposure.

    From frame 60 every pixel is 30 grey levels darker (the camera's exposure): against the
    model's mean the whole frame departs alike, which is no object, so the car alone is
    boxed, its silhouette as before the step.
    """
    frames = [(np.clip(image.astype(np.int16) - (30 if index >= 60 else 0), 0, 255)
               .astype(np.uint8), box) for index, (image, box) in enumerate(plain_box_frames(80))]
    found = still_camera_boxes(frames, DetectionConfig(background_warmup=20))
    for index in range(60, 80):
        boxes = found[index - 3]
        truth = np.array([frames[index][1]], float)
        assert len(boxes) == 1
        box = np.array([[boxes[0].x, boxes[0].y, boxes[0].width, boxes[0].height]], float)
        assert iou_matrix(box, truth)[0, 0] > 0.85


def test_background_model_waits_for_its_warmup_and_never_reports_the_first_frames_ghost():
    """
    Background model waits for its warmup and never reports the first frames ghost.

    The model starts on frame 3, car and all: that ghost has no frame difference of its
    own, so once the car has left it, it is never confirmed; while the two touch, the
    car's box holds it (a limitation, see BackgroundModel).
    """
    frames = plain_box_frames(80)
    config = DetectionConfig(background_warmup=20)
    found = still_camera_boxes(frames, config)
    ghost = np.array([frames[3][1]], float)  # still_camera_boxes starts the model on frame 3
    late = [b for boxes in found[40:] for b in boxes]
    assert late and all(iou_matrix(np.array([[b.x, b.y, b.width, b.height]], float),
                                   ghost)[0, 0] == 0 for b in late)
    # During the warmup the boxes are those of frame differencing alone; after it, not.
    alone = still_camera_boxes(frames, DetectionConfig(background_frames=0))
    assert found[:16] == alone[:16] and found[19:] != alone[19:]


def test_a_ghost_is_learnt_away_before_the_next_car_passes_through_it():
    """
    A ghost is learnt away before the next car passes through it.

    A car stands where the model starts (frames 0-40) and then is gone: its ghost has no
    frame difference once the change has passed, so ``background_ghost_s`` (0.1 s at 25 fps)
    learns it away within a few frames, and the next car, reaching that place 20 frames later,
    is boxed alone. Learnt at the model's rate only, the ghost stands there and joins it.
    """
    ghost = (200, 100, 60, 40)
    frames = []
    for index, (image, box) in enumerate(plain_box_frames(80)):
        if index <= 40:
            image = image.copy()
            image[100:140, 200:260] = 40
        frames.append((image, box))

    def fit(ghost_s):
        found = still_camera_boxes(frames, DetectionConfig(background_warmup=20,
                                                           background_ghost_s=ghost_s), 0.04)
        scores = []
        for index in range(65, 80):  # the moving car overlaps the ghost's place
            boxes = np.array([[b.x, b.y, b.width, b.height] for b in found[index - 3]],
                             float).reshape(-1, 4)
            truth = np.array([frames[index][1]], float)
            scores.append(iou_matrix(boxes, truth).max(initial=0.0))
        return min(scores)

    assert fit(0.1) > 0.85
    assert fit(0.0) < 0.7  # the ghost joins the car's box
    assert iou_matrix(np.array([ghost], float), np.array([frames[70][1]], float))[0, 0] > 0


def test_background_model_learns_ghosts_with_their_time_constant():
    """
    Background model learns ghosts with their time constant.

    Where a pixel is a ghost, the mean moves 1 - exp(-pair_s / ghost_s) of the way to the
    frame (0.5 with pair_s = ghost_s ln 2), unless the model's own rate is faster; with the
    frame period unknown it moves at the model's rate.
    """
    model = BackgroundModel(100, 1, ghost_s=0.1)
    background, not_quiet = np.ones((4, 4), bool), np.zeros((4, 4), bool)
    ghosts = np.zeros((4, 4), bool)
    ghosts[:2] = True

    def mean_is(value, rows):
        departs = model.foreground(np.full((4, 4), value, np.float32), 0.01, 4.0,
                                   np.zeros((4, 4), np.uint8))
        return not departs[rows].any()

    model.start(np.full((4, 4), 100.0, np.float32))
    model.learn(np.full((4, 4), 200.0, np.float32), background, not_quiet)  # rate 1/2
    model.learn(np.full((4, 4), 150.0, np.float32), background, not_quiet)  # rate 1/3
    assert mean_is(150.0, slice(None))
    model.learn(np.full((4, 4), 250.0, np.float32), background, not_quiet, ghosts,
                0.1 * np.log(2))  # ghosts at 1/2, the rest at the model's 1/4
    assert mean_is(200.0, slice(0, 2)) and mean_is(175.0, slice(2, 4))
    model.learn(np.full((4, 4), 0.0, np.float32), background, not_quiet, ghosts,
                float('nan'))  # rate 1/5 everywhere
    assert mean_is(160.0, slice(0, 2)) and mean_is(140.0, slice(2, 4))


def brownish_road_model(rng):
    """
    Return (model, road colour, frame shape) of 60 noisy frames of a plain brownish road.

    8x40 px, colour (120, 100, 80) with 2 levels of noise drawn from ``rng``, learnt everywhere.
    """
    road = np.array([120.0, 100.0, 80.0], np.float32)
    model = BackgroundModel(100, 1)
    everywhere, shape = np.ones((8, 40), bool), (8, 40, 3)
    model.start(np.full(shape[:2], 100.0, np.float32), np.full(shape, road, np.float32))
    for _ in range(60):
        noisy = road + rng.normal(0.0, 2.0, shape).astype(np.float32)
        model.learn(noisy.mean(axis=2), everywhere, everywhere, colour=noisy)
    return model, road, shape


def test_background_model_tells_a_shadow_from_a_vehicle_by_its_colour():
    """
    Background model tells a shadow from a vehicle by its colour.

    On a brownish road (noise 2 levels), the road dimmed to 75 % is a shadow; dimmed to 40 %
    (darker than ``darkest`` 0.7), brightened, or a grey car as dark as the shadow is not.
    """
    rng = np.random.default_rng(5)
    model, road, shape = brownish_road_model(rng)
    frame = np.tile(road, (8, 40, 1))
    frame[:, :10] *= 0.75  # a shadow
    frame[:, 10:20] *= 0.4  # too dark for one
    frame[:, 20:30] *= 1.2  # brighter
    frame[:, 30:] = 75.0  # a grey car, as dark as the shadow but of another colour
    frame += rng.normal(0.0, 2.0, shape).astype(np.float32)
    shadows = model.shadows(frame, np.full(shape[:2], 255, np.uint8), 0.7, 4.0)
    assert shadows[:, :10].mean() > 0.9
    assert not shadows[:, 10:].any()
    assert not model.shadows(frame, np.zeros(shape[:2], np.uint8), 0.7, 4.0).any()
    assert not model.shadows(frame, np.full(shape[:2], 255, np.uint8), 1.0, 4.0).any()


def shadowed_car_frames(count=60):
    """
    Return (BGR frame, the car's box) of a red car with its shadow crossing a still view.

    The road is textured and brownish with 2 levels of noise; the shadow is the road dimmed
    to 75 %, 20 px deep below the car's 60x40 px.
    """
    rng = np.random.default_rng(7)
    levels = rng.integers(130, 200, (60, 80)).astype(np.float32)
    road = np.kron(levels, np.ones((4, 4)))[..., None] * np.array([1.0, 0.85, 0.7])
    frames = []
    for index in range(count):
        x = 20 + 2 * index
        image = road.copy()
        image[140:160, x:x + 60] *= 0.75  # the shadow, below the car
        image[100:140, x:x + 60] = (40.0, 40.0, 200.0)  # BGR: red
        image = np.clip(image + rng.normal(0.0, 2.0, image.shape), 0, 255).astype(np.uint8)
        frames.append((image, (x, 100, 60, 40)))
    return frames


def test_a_still_cameras_boxes_leave_out_the_vehicles_shadow_in_colour_frames():
    """
    A still camera's boxes leave out the vehicle's shadow in colour frames.

    In colour the red car's box fits it; in gray its shadow is foreground as much as the car,
    and the box holds both.
    """
    colour_frames = shadowed_car_frames()
    colours = [image for image, _ in colour_frames]
    frames = [(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), box) for image, box in colour_frames]
    config = DetectionConfig(background_warmup=20)

    def worst_fit(colour_frames):
        found = still_camera_boxes(frames, config, 0.04, colour_frames)
        scores = []
        for index in range(40, 60):
            boxes = np.array([[b.x, b.y, b.width, b.height] for b in found[index - 3]],
                             float).reshape(-1, 4)
            scores.append(iou_matrix(boxes, np.array([frames[index][1]], float)).max(initial=0))
        return min(scores)

    assert worst_fit(colours) > 0.85
    assert worst_fit(None) < 0.75  # 60x60 of car and shadow against the car's 60x40


def test_a_light_grey_cars_ghost_is_learnt_away_though_the_road_it_left_reads_as_its_shadow():
    """
    A light grey car's ghost is learnt away though the road it left reads as its shadow.

    A light grey car stands on a grey road where the model starts (frames 0-20) and is then
    gone: against the car-coloured mean the road it left reads as that car dimmed, a shadow
    with nothing moving in it, so it is a ghost as any other silhouette, learnt away within
    ``background_ghost_s`` in both means (gray and colour): a second later no silhouette is
    left there, and the road dimmed there to 75 % (a later car's shadow) reads as a shadow of
    the road, not as the car dimmed to 51 %.
    """
    rng = np.random.default_rng(9)
    shape = (120, 160, 3)
    frames, colours = [], []
    for index in range(60):
        image = np.full(shape, (120.0, 122.0, 118.0))
        if index <= 20:
            image[40:80, 50:110] = (175.0, 178.0, 172.0)
        image = np.clip(image + rng.normal(0.0, 2.0, shape), 0, 255).astype(np.uint8)
        colours.append(image)
        frames.append((cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), (50, 40, 60, 40)))
    background = BackgroundModel(500, 5, ghost_s=0.1)
    config = DetectionConfig(background_warmup=5)
    valid = np.full(shape[:2], 255, np.uint8)
    for index in range(3, len(frames)):
        difference = difference_mask(frames[index][0], frames[index - 3][0], valid, config)[0]
        silhouettes = still_foreground(frames[index][0], valid, difference, 20.0, background,
                                       config, 0.04, colours[index])
    assert silhouettes is not None and not silhouettes.any()
    shaded = colours[-1].astype(np.float32)
    shaded[40:80, 50:110] *= 0.75
    shaded = cv2.GaussianBlur(shaded, (config.blur_size,) * 2, 0)
    departs = background.foreground(cv2.cvtColor(shaded, cv2.COLOR_BGR2GRAY), 8.0,
                                    config.background_k, valid)
    shadows = background.shadows(shaded, departs, config.shadow_darkest, config.background_k)
    assert shadows[45:75, 55:105].mean() > 0.9


def test_a_shadow_is_told_under_a_change_of_exposure():
    """
    A shadow is told under a change of exposure.

    The whole frame darkened by 20 levels (the model takes that out as the frame's median
    departure) with a patch of it dimmed to 75 % of the road: against the mean under the
    exposure the patch is a shadow; against the mean as learnt it would read as 60 %, beyond
    ``darkest`` 0.7.
    """
    rng = np.random.default_rng(5)
    model, road, shape = brownish_road_model(rng)
    frame = np.tile(road - 20.0, (8, 40, 1))
    frame[:, :10] *= 0.75
    frame += rng.normal(0.0, 2.0, shape).astype(np.float32)
    gray = frame.mean(axis=2)
    silhouettes = model.foreground(gray, 8.0, 4.0, np.full(shape[:2], 255, np.uint8))
    assert silhouettes[:, :10].all() and not silhouettes[:, 12:].any()
    shadows = model.shadows(frame, silhouettes, 0.7, 4.0)
    assert shadows[:, :10].mean() > 0.9


def test_the_monitor_gives_a_still_cameras_model_its_colour_frames():
    """
    The monitor gives a still camera's model its colour frames.

    The shadowed car's candidates, fed to SurroundMonitor as BGR frames, fit the car, and
    with ``shadow_darkest`` 1 (no shadow test) or as gray frames they hold its shadow too.
    """
    from syba_ros.core.monitor import MonitorConfig
    from syba_ros.io.frames import Frame

    colour_frames = shadowed_car_frames()

    def worst_fit(config, gray):
        frames = (Frame(index, index * 40_000_000,
                        cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if gray else image)
                  for index, (image, _) in enumerate(colour_frames))
        scores = []
        for frame, result, _ in run_pairs(frames, config):
            if frame.index >= 40:
                assert result.camera_still
                truth = np.array([colour_frames[frame.index][1]], float)
                boxes = np.array([[d.x, d.y, d.width, d.height] for d in result.detections],
                                 float).reshape(-1, 4)
                scores.append(iou_matrix(boxes, truth).max(initial=0.0))
        return min(scores)

    config = MonitorConfig(background_warmup=20)
    assert worst_fit(config, gray=False) > 0.85
    assert worst_fit(config, gray=True) < 0.75
    assert worst_fit(MonitorConfig(background_warmup=20, shadow_darkest=1.0), gray=False) < 0.75


def test_background_model_restarts_on_a_new_frame_size():
    background = BackgroundModel(500, 1)
    for size in ((240, 320), (240, 320), (120, 160), (120, 160)):
        image = np.full(size, 100, np.uint8)
        result = detect(image, image, np.full(size, 255, np.uint8), still_field(),
                        identity_alignment(len(still_field())), DetectionConfig(), still=True,
                        background=background)
        assert result.difference_mask.shape == size
    assert background.fits((120, 160)) and not background.fits((240, 320))


def test_receding_boxes_group_nearby_vectors_only():
    """
    Receding boxes group nearby vectors only.

    Two tight clusters of 10 receding vectors far apart are two vehicles; 10 scattered
    ones (stray mismatches, as in a sharp turn) are none.
    """
    rng = np.random.default_rng(3)
    clusters = np.vstack([rng.uniform((20, 150), (60, 180), (10, 2)),
                          rng.uniform((220, 150), (260, 180), (10, 2))])
    mask = np.zeros((240, 320), np.uint8)
    boxes = receding_boxes(clusters, DetectionConfig(), mask)
    assert len(boxes) == 2 and sorted(boxes[:, 0] < 160) == [False, True]
    scattered = np.column_stack([np.linspace(5, 315, 10), np.full(10, 200.0)])
    assert len(receding_boxes(scattered, DetectionConfig(), mask)) == 0


def reference_merge(rows, min_overlap=0.5):
    """Merge as plainly as possible: the first overlapping pair merges, then start over."""
    rows = [list(r) for r in rows.tolist()]
    while True:
        pairs = [(i, j) for i in range(len(rows)) for j in range(i + 1, len(rows))]
        for i, j in pairs:
            a, b = rows[i], rows[j]
            w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
            h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
            if w > 0 and h > 0 and w * h >= min_overlap * min(a[2] * a[3], b[2] * b[3]):
                x0, y0 = min(a[0], b[0]), min(a[1], b[1])
                x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
                rows[i] = [x0, y0, x1 - x0, y1 - y0, a[4] + b[4]]
                del rows[j]
                break
        else:
            return np.array(rows, np.int64).reshape(-1, 5)


def test_merging_follows_the_pairwise_rule_and_leaves_specks_alone():
    from syba_ros.core.boxes import merge_overlapping

    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(0, 20))
        rows = np.hstack([rng.integers(0, 60, (n, 2)), rng.integers(1, 30, (n, 2)),
                          rng.integers(1, 100, (n, 1))])
        np.testing.assert_array_equal(merge_overlapping(rows), reference_merge(rows))
    specks = np.zeros((480, 640), np.uint8)
    specks[::7, ::7] = 255  # 6 300 one-pixel objects: none overlaps another
    assert len(components(specks, 1, 1)) == specks[::7, ::7].size


def road_plane(focus=(160.0, 120.0)):
    """
    Return a forward-moving camera's road homography.

    A point's expansion about the focus grows with its row, 5 % a frame at row 200; and that
    expansion rate as a function of the row.
    """
    c = 0.05 / 1.05 / (200 - focus[1])
    shift = np.array([[1, 0, focus[0]], [0, 1, focus[1]], [0, 0, 1]])
    homography = shift @ np.array([[1, 0, 0], [0, 1, 0], [0, -c, 1]]) @ np.linalg.inv(shift)
    return homography, lambda row: 1 / (1 - c * (row - focus[1])) - 1


def road_plane_field(surface_rate, focus=(160.0, 120.0), seed=1):
    """
    Return road vectors following ``road_plane`` left and right, and an upright surface.

    The 60x40 surface stands above the row 190 and expands at ``surface_rate`` about the focus.
    """
    return plane_and_surface_field(road_plane(focus)[0], surface_rate, focus, seed=seed)


def test_expansion_support_needs_slower_than_the_road_under_the_vectors_too():
    """
    Expansion support needs slower than the road under the vectors too.

    A static surface whose foot (row 190) is above the candidate's bottom (row 230)
    expands slower than the road at the bottom, but as fast as the road at its own foot, so
    faster than the road plane under its vectors: no vehicle. It must be slower than both.
    """
    from syba_ros.core.motion_cues import expansion_support

    homography, road_rate = road_plane()
    focus, rows = (160.0, 120.0), np.array([[130, 180, 60, 50, 500]])
    static = road_plane_field(road_rate(190))
    assert road_rate(190) < road_rate(230) - 0.02
    assert not expansion_support(rows, static, homography, focus, DetectionConfig())[0][0]
    slow = road_plane_field(0.02)  # slower than anything static there: a vehicle
    assert expansion_support(rows, slow, homography, focus, DetectionConfig())[0][0]


def test_background_model_is_a_plain_average_then_forgets_exponentially():
    """
    Background model is a plain average then forgets exponentially.

    The learning rate is 1 / min(frames seen, frames): with frames = 4, the mean of the
    first four frames (100, 110, 120, 130) is their average, 115, and a fifth (140) moves it
    a quarter of the way, to 121.25 (not to the average 120).
    """
    model = BackgroundModel(4, 1)
    background, not_quiet = np.ones((4, 4), bool), np.zeros((4, 4), bool)  # variance stays 0

    def mean_is(value):  # no valid pixel, so no exposure taken out
        return not model.foreground(np.full((4, 4), value, np.float32), 0.01, 4.0,
                                    np.zeros((4, 4), np.uint8)).any()

    model.start(np.full((4, 4), 100.0, np.float32))
    model.learn(np.full((4, 4), 110.0, np.float32), background, not_quiet)
    assert mean_is(105.0)
    for value in (120.0, 130.0):
        model.learn(np.full((4, 4), value, np.float32), background, not_quiet)
    assert mean_is(115.0)
    model.learn(np.full((4, 4), 140.0, np.float32), background, not_quiet)
    assert mean_is(121.25) and not mean_is(120.0)


def test_the_frame_clock_leaves_near_duplicate_stamps_out_of_the_period():
    """
    The frame clock leaves near duplicate stamps out of the period.

    Intervals under half their median are near-duplicates and do not count towards the
    frame: stamps 0, 40, 41, 80, 120 ms give a 40 ms frame, not 1 ms.
    """
    from syba_ros.core.monitor import FrameClock

    clock = FrameClock()
    frames = [clock.tick(ms * 1_000_000) for ms in (0, 40, 41, 80, 120)]
    assert clock.period_s == pytest.approx(0.04)
    # at 80 ms the frame is the median of 40 and 39 ms (the 1 ms interval left out)
    assert frames == pytest.approx([1, 1, 0.5, 39 / 39.5, 1])


def test_a_moving_camera_resets_the_still_cameras_background_model():
    """
    A moving camera resets the still cameras background model.

    The background model holds only while the camera stands still: one pair with the
    camera moving (every vector 3 px) drops it, and it starts over when the camera stops.
    """
    from syba_ros.core.monitor import SurroundMonitor

    frames = [gray_with_box(20 + 6 * k, 100) for k in range(5)]
    monitor = SurroundMonitor()
    for k in (1, 2, 3):
        result = monitor.update(frames[k - 1], frames[k], still_field(), k * 40_000_000)
        assert result.status == 'ok' and result.camera_still
    assert monitor._background.fits(frames[0].shape)
    moved = np.roll(frames[3], 3, axis=1)
    field = still_field()
    field = MotionField(field.prev_points, field.prev_points + [3.0, 0.0], field.distance,
                        field.gap, field.image_size)
    result = monitor.update(frames[3], moved, field, 4 * 40_000_000)
    assert result.status == 'ok' and not result.camera_still
    assert not monitor._background.fits(moved.shape) and not monitor._background.ready


def test_a_failed_alignment_breaks_the_chain_of_earlier_frames():
    """
    A failed alignment breaks the chain of earlier frames.

    A pair that cannot be aligned (degenerate: random vectors) breaks the chain of
    homographies: the next still pair is differenced as if it came first, not against a frame
    difference_span pairs back through the failed pair.
    """
    from syba_ros.core.monitor import SurroundMonitor

    frames = [gray_with_box(20 + 6 * k, 100) for k in range(6)]
    rng = np.random.default_rng(2)
    noise = MotionField(np.float32(rng.uniform(0, 300, (40, 2))),
                        np.float32(rng.uniform(0, 230, (40, 2))), np.zeros(40, np.int32),
                        np.zeros(40, np.int32), (320, 240))

    def last_mask(pairs):
        monitor = SurroundMonitor()
        for k, field in pairs:
            result = monitor.update(frames[k - 1], frames[k], field, k * 40_000_000,
                                    (k - 1) * 40_000_000)
        return result

    alone = last_mask([(5, still_field())]).difference_mask
    assert np.count_nonzero(alone)
    broken = last_mask([(1, still_field()), (2, still_field()), (3, still_field()),
                        (4, noise), (5, still_field())])
    assert broken.status == 'ok'
    np.testing.assert_array_equal(broken.difference_mask, alone)


@pytest.mark.parametrize('background_motion, still', [(0.0, True), (3.0, False)])
def test_camera_is_still_judges_the_inlier_vectors_only(background_motion, still):
    """
    Camera is still judges the inlier vectors only.

    camera_is_still is the median length of the *inlier* vectors below still_motion: a
    still background under a majority of fast car vectors (outliers) is still; a moving
    background under a majority of vectors that stay put (outliers: the bonnet) is not.
    """
    from syba_ros.core.background import camera_is_still

    rng = np.random.default_rng(3)
    prev = rng.uniform(0, 300, (50, 2)).astype(np.float32)
    moves = np.zeros((50, 2), np.float32)
    moves[:20] = (background_motion, 0.0)  # 20 background vectors, the inliers
    moves[20:] = (10.0, 0.0) if still else (0.0, 0.0)  # 30 outliers
    field = MotionField(prev, prev + moves, np.zeros(50, np.int32), np.zeros(50, np.int32),
                        (320, 240))
    mask = np.arange(50) < 20
    homography = np.array([[1, 0, background_motion], [0, 1, 0], [0, 0, 1]])
    alignment = Alignment(OK, homography, mask, 20, 0.4)
    assert camera_is_still(field, alignment, 0.5) == still


def test_a_degenerate_fit_says_nothing_of_a_still_camera():
    """A fit that kept no inlier (degenerate: it reports a count, not a mask) is not still."""
    from syba_ros.core.background import camera_is_still

    points = np.random.default_rng(4).uniform(0, 300, (30, 2)).astype(np.float32)
    field = MotionField(points, points, np.zeros(30, np.int32), np.zeros(30, np.int32),
                        (320, 240))
    degenerate = Alignment(DEGENERATE, None, np.zeros(30, bool), 7, 7 / 30)
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # no median of nothing
        assert camera_is_still(field, degenerate, 0.5) is False


@pytest.mark.parametrize('gap, summed', [(0.5, 2.0), (5.0, 1.0)])
def test_residual_chains_link_only_vectors_that_start_where_one_ended(gap, summed):
    """
    Residual chains link only vectors that start where one ended.

    A vector continues a chain only when it starts within LINK_DISTANCE (1 px) of where
    one of the previous pair's vectors ended: 0.5 px away the two 1 px residuals add up, 5 px
    away the second vector starts a chain of its own.
    """
    from syba_ros.core.motion_cues import ResidualChains

    def pair(start):
        return MotionField(np.array([start], np.float32), np.array([start + [1.0, 0.0]],
                           np.float32), np.zeros(1, np.int32), np.zeros(1, np.int32), (320, 240))

    chains = ResidualChains(span=2)
    chains.update(pair(np.array([50.0, 50.0])), np.eye(3))  # ends at (51, 50)
    np.testing.assert_allclose(chains.update(pair(np.array([51.0, 50.0 + gap])), np.eye(3)),
                               [[summed, 0.0]], atol=1e-4)


def expanding_plane(rate, focus=(160.0, 120.0), rotation=(2.0, 0.0)):
    """
    Return a homography that shifts by ``rotation`` and expands about the focus at ``rate``.

    The same stretch on every row, per frame, as a plane fitted to distant structure (rather
    than the road) gives.
    """
    shift = np.array([[1, 0, focus[0]], [0, 1, focus[1]], [0, 0, 1]])
    scale = np.diag([1.0 + rate, 1.0 + rate, 1.0])
    move = np.array([[1, 0, rotation[0]], [0, 1, rotation[1]], [0, 0, 1]])
    return move @ shift @ scale @ np.linalg.inv(shift)


def plane_and_surface_field(homography, surface_rate, focus=(160.0, 120.0),
                            rotation=(0.0, 0.0), seed=1):
    """
    Return background vectors following ``homography`` and a surface moving on its own.

    The background lies left and right; the 60x40 surface above row 190 moves by ``rotation``
    plus an expansion at ``surface_rate`` about the focus.
    """
    focus = np.array(focus)
    rng = np.random.default_rng(seed)
    surface = np.column_stack([rng.uniform(130, 190, 30), rng.uniform(150, 190, 30)])
    road = np.column_stack([rng.uniform(0, 320, 60), rng.uniform(125, 240, 60)])
    road = road[(road[:, 0] < 110) | (road[:, 0] > 210)]
    prev = np.vstack([road, surface])
    cur = np.vstack([cv2.perspectiveTransform(road.reshape(-1, 1, 2), homography).reshape(-1, 2),
                     surface + np.asarray(rotation) + surface_rate * (surface - focus)])
    cur += rng.normal(0, 0.05, prev.shape)
    n = len(prev)
    return MotionField(prev.astype(np.float32), cur.astype(np.float32),
                       np.zeros(n, np.int32), np.zeros(n, np.int32), (320, 240))


def test_expansion_support_is_skipped_where_the_fitted_plane_barely_expands():
    """
    Expansion support is skipped where the fitted plane barely expands.

    The time-to-contact test needs the fitted plane to be the road: where it expands by
    less than expansion_road_rate at the candidate's foot (a plane of distant structure,
    0.3 % a frame everywhere) a surface expanding slower still (contracting 1 % a frame) is
    no vehicle by that test; on a road plane expanding faster than the gate it is one.
    """
    from syba_ros.core.motion_cues import expansion_support

    focus, rows = (160.0, 120.0), np.array([[130, 180, 60, 50, 500]])
    config = DetectionConfig()
    distant = expanding_plane(0.003, focus, rotation=(2.0, 0.0))
    field = plane_and_surface_field(distant, -0.01, focus, rotation=(2.0, 0.0))
    assert not expansion_support(rows, field, distant, focus, config)[0][0]
    # The same surface and the same homography pass once the gate is below the plane's rate:
    # the gate alone decides.
    assert expansion_support(rows, field, distant, focus,
                             DetectionConfig(expansion_road_rate=0.001))[0][0]
    # A plane expanding above the gate at the foot (4 % a frame) lets the test run.
    near = expanding_plane(0.04, focus, rotation=(2.0, 0.0))
    field = plane_and_surface_field(near, -0.01, focus, rotation=(2.0, 0.0))
    assert expansion_support(rows, field, near, focus, config)[0][0]


def still_camera_last(frames, config, last_image=None, valid=None):
    """
    Run detect on the last pair of ``still_camera_boxes``' run (difference_span 3).

    Its current frame is optionally replaced and its validity mask given: the model has learnt
    the rest.
    """
    background = BackgroundModel(config.background_frames, config.background_warmup)
    full = np.full(frames[0][0].shape, 255, np.uint8)
    field = still_field()
    for index in range(3, len(frames)):
        last = index == len(frames) - 1
        image = last_image if last and last_image is not None else frames[index][0]
        result = detect(image, frames[index - 3][0], valid if last and valid is not None
                        else full, field, identity_alignment(len(field)), config, still=True,
                        background=background)
    return result


@pytest.mark.parametrize('brighter, spreads', [(10, False), (18, True)])
def test_background_foreground_needs_the_differencing_threshold_over_sqrt2(brighter, spreads):
    """
    Background foreground needs the differencing threshold over sqrt2.

    A pixel is foreground only when it departs from the background mean by more than
    threshold / sqrt(2) (14.1 at threshold 20), however small its variance: the road's right
    part (x >= 190, two fifths of the frame, the car's front in it) lit up by 10 levels (a
    static texture, variance 0) stays background, the car's silhouette alone; lit up by 18
    it is foreground, joined to the car. (At 4 px a frame the car has left the ghost of
    frame 3, where the model started.)
    """
    frames = plain_box_frames(30, step=4)
    config = DetectionConfig(background_warmup=20)
    image, (x, y, w, h) = frames[-1]
    lit = image.astype(int)
    lit[:, 190:] += brighter
    lit = np.clip(lit, 0, 255).astype(np.uint8)
    result = still_camera_last(frames, config, lit)
    assert frames[-1][0].min() >= 40 and lit.max() < 255  # no level clipped
    assert x < 190 < x + w
    car = np.zeros(image.shape, bool)
    car[y - 4:y + h + 4, x - 10:x + w + 4] = True  # the car and its last steps' trail
    mask = result.difference_mask > 0
    assert mask[y:y + h, x:x + w].mean() > 0.9
    if spreads:
        assert mask[:, 190:][~car[:, 190:]].mean() > 0.9
    else:
        assert not mask[~car].any()


def test_background_silhouettes_exclude_pixels_without_a_source():
    """
    Background silhouettes exclude pixels without a source.

    Pixels the warp has no source for are never change, for the background model's
    silhouettes too: with the right part of the frame (cutting through the car) without a
    source, the car's mask stops at the cut; with a source it reaches the car's front.
    """
    frames = plain_box_frames(30, step=4)
    config = DetectionConfig(background_warmup=20)
    _, (x, y, w, h) = frames[-1]
    cut = x + w // 2
    valid = np.full(frames[0][0].shape, 255, np.uint8)
    valid[:, cut:] = 0
    whole = still_camera_last(frames, config).difference_mask
    assert whole[y:y + h, cut:x + w].mean() > 0.9  # the model sees the car's front
    clipped = still_camera_last(frames, config, valid=valid).difference_mask
    assert not clipped[:, cut:].any()
    assert clipped[y:y + h, x:cut].mean() > 0.9


def test_a_long_baseline_is_used_below_the_horizon_only():
    """
    A long baseline is used below the horizon only.

    With a span of 3 pairs (moving_span_s 0.12 at 25 fps) a moving camera differences each
    pixel below the horizon against the frame furthest back (the background moves 2 px a pair,
    under span_motion) but above it against the previous frame, as one pair does: two textured
    patches creeping 1 px a frame against the background, one above the horizon row and one
    below, give the one pair's mask above it and a wider change than one pair's below it.
    The span is set in time: 0.04 s spans those 3 pairs from a camera at 75 fps.
    """
    from conftest import shifted, textured_scene
    from syba_ros.core.monitor import MonitorConfig, SurroundMonitor

    background = textured_scene()
    rng = np.random.default_rng(4)
    prev = rng.uniform((10, 10), (310, 230), (60, 2)).astype(np.float32)
    field = MotionField(prev, prev + np.float32([2.0, 0.0]), np.zeros(60, np.int32),
                        np.zeros(60, np.int32), (320, 240))

    def frame(k):
        image = shifted(background, 2 * k, 0)  # the camera pans: everything moves 2 px
        for top in (40, 160):  # above and below the horizon row 120
            left = 100 + 3 * k  # 2 px with the background, 1 px of its own
            image[top:top + 30, left:left + 40] = PATTERN
        return image

    def last_mask(span_s, period_ns=40_000_000):
        monitor = SurroundMonitor(MonitorConfig(moving_span_s=span_s))
        for k in (1, 2, 3):
            result = monitor.update(frame(k - 1), frame(k), field, k * period_ns,
                                    (k - 1) * period_ns)
            assert result.status == 'ok' and not result.camera_still
        return result.difference_mask

    consecutive, long_baseline = last_mask(0.04), last_mask(0.12)
    np.testing.assert_array_equal(last_mask(0.04, period_ns=13_333_333), long_baseline)
    horizon = 120
    np.testing.assert_array_equal(long_baseline[:horizon], consecutive[:horizon])
    assert (np.count_nonzero(long_baseline[horizon:])
            > 2 * np.count_nonzero(consecutive[horizon:]) + 100)


def test_only_decisive_matches_are_evidence_and_a_field_without_scores_is_not_judged():
    """Test that a match its second-best candidate nearly equals is no evidence of motion."""
    from syba_ros.core.motion_cues import decisive_matches

    points = np.float32([[10, 10]] * 5)
    distance, gap = np.int32([100, 100, 100, 0, 0]), np.int32([150, 100, 40, 0, 3])
    field = MotionField(points, points + 1, distance, gap, (320, 240))
    assert decisive_matches(field, DetectionConfig()).tolist() == [True, True, False, True, True]
    assert decisive_matches(field, DetectionConfig(decisive_ratio=0.0)).tolist() == [
        True, True, True, True, True]
    assert decisive_matches(field, DetectionConfig(decisive_ratio=2.0)).tolist() == [
        False, False, False, True, True]


def test_absorb_joins_every_fragment_that_touches_the_object():
    """Test that rows touching a known object's box join it, however little, and others stay."""
    from syba_ros.core.boxes import absorb

    rows = np.array([[10, 10, 20, 5, 7], [12, 28, 30, 10, 3], [200, 200, 5, 5, 1]])
    joined = absorb(rows, (15, 12, 40, 30))
    assert sorted(map(tuple, joined.tolist())) == [(10, 10, 32, 28, 10), (200, 200, 5, 5, 1)]
    np.testing.assert_array_equal(absorb(rows, (100, 100, 110, 110)), rows)
    # with the changed pixels, a box that touches no row is a row of its own
    mask = np.zeros((240, 320), np.uint8)
    mask[102:104, 100:103] = 255
    alone = absorb(rows, (100, 100, 110, 110), mask)
    assert sorted(map(tuple, alone.tolist())) == sorted(
        list(map(tuple, rows.tolist())) + [(100, 100, 10, 10, 6)])
    assert sorted(map(tuple, absorb(rows, (15, 12, 40, 30), mask).tolist())) == [
        (10, 10, 32, 28, 10), (200, 200, 5, 5, 1)]  # touching, it joins them as before


def test_a_box_at_the_horizon_grows_up_over_its_vehicles_vectors_and_no_further():
    """
    Test grow_upwards: a box reaching the horizon climbs the evidence chained above it.

    Horizon at row 100, reach 20 px. The van's box (rows 95-140, columns 50-90) climbs the
    points at rows 85, 70 and 52 in its columns, not the one 30 px above the last (a gap), nor
    one beside its columns; a box whose top is well below the horizon, where the difference saw
    all of it, stays; and no box climbs above where the tallest vehicle standing on its bottom
    row reaches (VEHICLE_HEIGHTS: 100 - 2 * 40 = 20 for a bottom at row 140).
    """
    from syba_ros.core.boxes import grow_upwards

    rows = np.array([[50, 95, 40, 45, 300], [200, 130, 30, 20, 100]])
    points = np.array([[60.0, 85.0], [70.0, 70.0], [80.0, 52.0], [75.0, 22.0], [120.0, 80.0],
                       [210.0, 115.0]])
    grown = grow_upwards(rows, points, 100.0, 20.0)
    assert grown.tolist() == [[50, 52, 40, 88, 300], [200, 130, 30, 20, 100]]
    chain = np.array([[60.0, y] for y in range(94, 0, -10)])  # every 10 px up to the top
    assert grow_upwards(rows[:1], chain, 100.0, 20.0)[0, 1] == 24


def crossing_vehicle_field(x, dx=6.0, vehicle_vectors=120, seed=3):
    """
    Return a still camera's field with many vectors on one vehicle.

    48 background vectors keep still; more ride on the box of ``gray_with_box`` at x, 100,
    moving dx px to the right.
    """
    rng = np.random.default_rng(seed + x)
    background = still_field(48)
    on_vehicle = np.float32(np.c_[rng.uniform(x - dx, x - dx + 40, vehicle_vectors),
                                  rng.uniform(100, 130, vehicle_vectors)])
    prev = np.vstack([background.prev_points, on_vehicle])
    cur = np.vstack([background.cur_points, on_vehicle + np.float32([dx, 0])])
    return MotionField(prev, cur, np.zeros(len(prev), np.int32), np.zeros(len(prev), np.int32),
                       (320, 240))


def test_a_still_camera_stays_still_while_a_vehicles_vectors_outnumber_the_background():
    """
    A still camera stays still while a vehicle's vectors outnumber the background's.

    120 of the field's 168 vectors ride on one textured vehicle: a homography fitted on the
    whole field fits nothing (or the vehicle), and the camera model's inliers are the
    vehicle's. The background's grid cells keep still, so the camera is still, its alignment
    the identity, and the vehicle is boxed on every pair.
    """
    from syba_ros.core.monitor import SurroundMonitor

    monitor = SurroundMonitor()
    for k in range(1, 21):
        x = 20 + 6 * k
        result = monitor.update(gray_with_box(x - 6, 100), gray_with_box(x, 100),
                                crossing_vehicle_field(x), k * 40_000_000)
        assert result.status == 'ok' and result.camera_still
        np.testing.assert_allclose(result.homography, np.eye(3), atol=1e-6)
        assert len(result.detections) == 1
        box = result.detections[0]
        assert box.x <= x and box.x + box.width >= x + 40 and box.y <= 100


def test_scene_keeps_still_counts_grid_cells_not_vectors():
    """
    Scene keeps still counts grid cells, not vectors.

    A vehicle's 120 vectors in a few cells leave the background's cells still; a jolt (every
    vector 1 px) moves every cell; vectors marked unusable (a bonnet riding with the camera)
    do not count, so still ones there do not make a jolted camera still.
    """
    from syba_ros.core.background import scene_keeps_still, still_alignment

    crossing = crossing_vehicle_field(100)
    usable = np.ones(len(crossing), bool)
    assert scene_keeps_still(crossing, usable, (6, 8), 0.5, 0.25)
    assert not scene_keeps_still(crossing, usable, (6, 8), 0.5, 0.95)
    jolted = MotionField(crossing.prev_points, crossing.prev_points + np.float32([1.0, 0.0]),
                         crossing.distance, crossing.gap, crossing.image_size)
    assert not scene_keeps_still(jolted, usable, (6, 8), 0.5, 0.25)
    bonnet = np.vstack([jolted.prev_points, np.float32(np.c_[np.linspace(0, 319, 40),
                                                             np.full(40, 235.0)])])
    with_bonnet = MotionField(bonnet, np.vstack([jolted.cur_points, bonnet[len(jolted):]]),
                              np.zeros(len(bonnet), np.int32), np.zeros(len(bonnet), np.int32),
                              (320, 240))
    riding = np.arange(len(bonnet)) >= len(jolted)
    assert scene_keeps_still(with_bonnet, np.ones(len(bonnet), bool), (6, 8), 0.5, 0.1)
    assert not scene_keeps_still(with_bonnet, ~riding, (6, 8), 0.5, 0.1)
    alignment = still_alignment(crossing, 0.5)
    assert alignment.ok and alignment.inliers == 48
    np.testing.assert_array_equal(alignment.inlier_mask, np.arange(len(crossing)) < 48)


@pytest.mark.parametrize('hold_s, still_pairs', [(0.0, 0), (0.5, 12)])
def test_a_class_misled_by_a_vehicle_holds_the_still_camera_for_still_hold_s(hold_s, still_pairs):
    """
    A class misled by a vehicle holds the still camera for still_hold_s.

    A vehicle expanding in the middle of a still view (200 vectors, 4 % a pair) makes the
    ego-motion class say approaching while the background's cells keep still: the camera stays
    still for still_hold_s (12 pairs of 40 ms in 0.5 s) and no longer, and at 0 not at all.
    """
    from syba_ros.core.monitor import MonitorConfig, SurroundMonitor

    rng = np.random.default_rng(3)
    monitor = SurroundMonitor(MonitorConfig(still_hold_s=hold_s))
    frame = gray_with_box(140, 100)
    held = None
    for k in range(1, 40):
        background = still_field(48)
        if k < 10:
            prev = cur = np.float32(np.c_[rng.uniform(140, 180, 40), rng.uniform(100, 130, 40)])
        else:
            prev = np.float32(np.c_[rng.uniform(110, 210, 200), rng.uniform(70, 170, 200)])
            cur = np.float32((prev - [160, 120]) * 1.04 + [160, 120])
        n = len(background) + len(prev)
        field = MotionField(np.vstack([background.prev_points, prev]),
                            np.vstack([background.cur_points, cur]), np.zeros(n, np.int32),
                            np.zeros(n, np.int32), (320, 240))
        result = monitor.update(frame, frame, field, k * 40_000_000)
        if monitor.ego.held() is not None and monitor.ego.held().motion == 'approaching':
            held = (held or []) + [result.camera_still]
        else:
            assert result.camera_still and held is None
    assert held is not None and held == [True] * still_pairs + [False] * (len(held) - still_pairs)


@pytest.mark.parametrize('hold_s, still_pairs', [(0.0, 0), (0.5, 12)])
def test_pairs_without_a_camera_model_hold_the_still_camera_for_still_hold_s(
        hold_s, still_pairs):
    """
    Pairs without a camera model hold the still camera for still_hold_s.

    After 19 pairs of a still view, 20 pairs of 6 vectors (too few for a camera model or a
    homography, as when a car entering a still view takes the features) that keep still: the
    camera stays still for still_hold_s (12 pairs of 40 ms in 0.5 s), its background model
    going on, and no longer; at 0 not at all. The model then starts over.
    """
    from syba_ros.core.monitor import MonitorConfig, SurroundMonitor

    monitor = SurroundMonitor(MonitorConfig(still_hold_s=hold_s))
    frame = gray_with_box(140, 100)
    sparse, seen = [], []
    for k in range(1, 40):
        field = still_field(48) if k < 20 else still_field(6)
        result = monitor.update(frame, frame, field, k * 40_000_000)
        seen.append(monitor._background._seen)
        if k < 20:
            assert result.camera_still
        else:
            sparse.append(result.camera_still)
    assert sparse == [True] * still_pairs + [False] * (20 - still_pairs)
    assert seen[18 + still_pairs] == 19 + still_pairs  # learnt on every still pair so far
    assert seen[19 + still_pairs] == 0  # then dropped


def test_a_pair_that_continues_the_last_reuses_its_frame_as_worked_on():
    """
    A pair whose previous stamp is the last update's reuses that frame's gray, as worked on.

    Filmed at 1280x720 and worked on at 960x540: the previous image is not read again, so a
    blank one in its place changes no mask or box; a pair that does not say which frame it
    starts on reads it.
    """
    from syba_ros.core.field_estimator import FieldConfig, MotionFieldEstimator
    from syba_ros.core.monitor import SurroundMonitor
    from syba_ros.sim.scene import Scene

    frames = list(Scene('passing', size=(1280, 720), frames=6))
    estimator = MotionFieldEstimator(FieldConfig())
    fields = [estimator.push(frame.image) for frame in frames][1:]

    def masks(blank_previous, say_previous):
        monitor, out = SurroundMonitor(), []
        for k, field in enumerate(fields, start=1):
            previous = frames[k - 1].image
            if blank_previous and k > 1:
                previous = np.zeros_like(previous)
            result = monitor.update(previous, frames[k].image, field, frames[k].stamp_ns,
                                    frames[k - 1].stamp_ns if say_previous else None)
            out.append((result.difference_mask, [tuple(vars(b).values())
                                                 for b in result.detections]))
        return out

    read, reused, unsaid = masks(False, True), masks(True, True), masks(True, False)
    assert all(np.array_equal(a[0], b[0]) and a[1] == b[1] for a, b in zip(read, reused))
    assert not all(np.array_equal(a[0], b[0]) for a, b in zip(read, unsaid))


@pytest.mark.parametrize('say_previous', [True, False])
def test_the_kept_frames_are_not_the_callers_buffers(say_previous):
    """
    A caller that refills its frames' buffers leaves the frames the monitor keeps as they were.

    Saying which frame a pair starts on, the next pair's previous frame is the kept one
    (differenced one pair back, ``difference_span`` 1); not saying, the previous frames a
    still camera differences against three pairs back (``difference_span`` 3).
    """
    from syba_ros.core.monitor import MonitorConfig, SurroundMonitor

    rng = np.random.default_rng(2)
    frames = [cv2.GaussianBlur(rng.integers(0, 255, (240, 320)).astype(np.uint8), (0, 0), 2)
              for _ in range(5)]
    frames[-1][100:140, 100:140] = 255  # a bright square appears in the last frame
    span = 1 if say_previous else 3

    def last_mask(refill):
        monitor = SurroundMonitor(MonitorConfig(difference_span=span))
        buffers = [frame.copy() for frame in frames]
        for k in range(1, len(frames)):
            result = monitor.update(buffers[k - 1], buffers[k], still_field(), k * 40_000_000,
                                    (k - 1) * 40_000_000 if say_previous else None)
            if refill:
                buffers[k - 1][...] = 0  # filled again, for a frame to come
                if say_previous:
                    buffers[k][...] = 0
        return result.difference_mask

    assert np.array_equal(last_mask(False), last_mask(True))
