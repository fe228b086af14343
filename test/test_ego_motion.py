"""
Ego-motion classification by the camera-motion model (the default method).

Ego-motion classification by the camera-motion model (the default method): classes from
synthetic scenes with exact ground truth (helpers.py), streams (held frames, baselines,
overlays, abrupt motion), configuration, and real KITTI pairs against their poses.
"""
import dataclasses
import math

from conftest import KITTI, kitti_frames
import cv2
from helpers import (Blob, driving, FRAME_NS, frozen, INTRINSICS, pair, route, scene_points, SIZE,
                     stamped, stream)
import numpy as np
import pytest
from syba_ros.core import ego_motion
from syba_ros.core.camera_motion import Intrinsics
from syba_ros.core.ego_motion import classify, EgoMotionClassifier, EgoMotionConfig, MOTIONS
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.core.motion_field import MotionField

STILL = (0.0, 0.0, 0.0)
AHEAD, BACK = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)  # m per pair
RIGHT, LEFT = np.radians([0.0, 1.5, 0.0]), np.radians([0.0, -1.5, 0.0])  # rad per pair
BLOBS = (Blob((300, 200), 40, 60, (8.0, 1.0)), Blob((900, 250), 50, 80, (-6.0, 0.0)))
MIRRORED = {'approaching': 'approaching', 'receding': 'receding', 'pan_right': 'pan_left',
            'pan_left': 'pan_right', 'stationary': 'stationary'}
REVERSED = {'approaching': 'receding', 'receding': 'approaching', 'pan_right': 'pan_left',
            'pan_left': 'pan_right', 'stationary': 'stationary'}
SCENES = [('approaching', STILL, AHEAD), ('receding', STILL, BACK),
          ('pan_right', RIGHT, STILL), ('pan_left', LEFT, STILL),
          ('pan_right', np.radians([0.1, 1.5, 0.1]), (0.02, 0.0, 1.0)),  # a turn while driving
          ('stationary', STILL, STILL)]


@pytest.mark.parametrize('motion, rotation, translation', SCENES)
@pytest.mark.parametrize('intrinsics', [None, INTRINSICS])
@pytest.mark.parametrize('noise', [0.1, 0.5])
def test_synthetic_scenes_get_their_class(motion, rotation, translation, intrinsics, noise):
    """Each synthetic camera motion (moving blobs included) is classified as its class."""
    field, _ = pair(rotation, translation, noise, seed=1, blobs=BLOBS)
    result = classify(field, intrinsics=intrinsics)
    assert result.motion == motion and result.method == 'model'
    assert 0.0 < result.confidence <= 1.0


@pytest.mark.parametrize('motion, rotation, translation', SCENES)
def test_mirrored_and_reversed_scenes_get_the_variants_class(motion, rotation, translation):
    """Mirrored swaps pans, reversed swaps approaching/receding and pans, both compose."""
    field, _ = pair(rotation, translation, 0.2, seed=2)
    assert classify(field.mirrored()).motion == MIRRORED[motion]
    assert classify(field.reversed()).motion == REVERSED[motion]
    assert classify(field.reversed().mirrored()).motion == MIRRORED[REVERSED[motion]]


@pytest.mark.parametrize('seed', [0, 1])
def test_driving_towards_far_scenery_is_approaching(seed):
    """Scenery 1.5-5 km ahead (every vector under 0.5 px, all radial) is approaching."""
    points = scene_points(800, seed, depth_m=(1500.0, 5000.0))
    field, _ = pair(STILL, AHEAD, 0.05, seed, points=points)
    assert field.magnitude.max() < 0.5
    assert classify(field).motion == 'approaching'
    assert classify(field, intrinsics=INTRINSICS).motion == 'approaching'


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_still_camera_among_moving_blobs_is_stationary(seed):
    """Noise only, with two moving blobs (other road users): stationary, small z_expansion."""
    field, _ = pair(STILL, STILL, 0.1, seed, blobs=BLOBS)
    result = classify(field, intrinsics=INTRINSICS)
    assert result.motion == 'stationary'
    assert abs(result.z_expansion) < 3.0
    assert abs(result.yaw_deg_s) < 0.5


def overlay_stream(yaw_deg, n=36, overlay=300, seed=3):
    """Return a drive with static overlay points in the bottom row, and the same without them."""
    pairs = route(driving(n, yaw_deg=yaw_deg, seed=seed), 0.2, seed, overlay=overlay)
    with_overlay = [field for field, _ in pairs]
    without = [field.select(~truth.overlay) for field, truth in pairs]
    return with_overlay, without


@pytest.mark.parametrize('yaw_deg, motion', [(0.0, 'approaching'), (1.5, 'pan_right')])
def test_a_static_overlay_does_not_change_the_class_over_a_stream(yaw_deg, motion):
    """A bonnet of still vectors leaves every pair's class as without it, learnt or not."""
    with_overlay, without = overlay_stream(yaw_deg)
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    classes = [r.motion for r in stamped(classifier, with_overlay)]
    reference = [r.motion for r in stamped(EgoMotionClassifier(intrinsics=INTRINSICS), without)]
    assert classes == reference == [motion] * len(with_overlay)
    assert classifier.camera.overlay.any()  # learnt on the way (after overlay_s of pairs)


def moving_then(fields_before, repeats, first=0):
    """Results of a classifier fed moving fields, then ``repeats`` frozen repeats of the last."""
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    before = stamped(classifier, fields_before, first)
    still = frozen(fields_before[-1])
    after = stamped(classifier, [still] * repeats, first + len(fields_before))
    return classifier, before, after


@pytest.mark.parametrize('yaw_deg, motion', [(0.0, 'approaching'), (1.5, 'pan_right')])
def test_a_repeated_frame_holds_the_previous_class(yaw_deg, motion):
    """Up to max_held_pairs frozen pairs after moving ones hold the last class, marked repeated."""
    fields = [field for field, _ in route(driving(6, yaw_deg=yaw_deg), 0.2)]
    held_pairs = EgoMotionConfig().max_held_pairs
    _, before, after = moving_then(fields, held_pairs)
    assert before[-1].motion == motion and not before[-1].repeated_frame
    for result in after:
        assert result.repeated_frame and not result.abrupt and result.abrupt_reason == ''
        assert result.motion == motion and result.confidence == before[-1].confidence
        assert result.yaw_px == before[-1].yaw_px  # the held values, not the frozen pair's
        assert result.camera.frozen and result.n_vectors == len(fields[-1])


@pytest.mark.parametrize('yaw_deg', [0.0, 1.5])
def test_more_frozen_pairs_than_max_held_pairs_become_stationary(yaw_deg):
    """
    The frozen pair after max_held_pairs held ones is stationary (the camera stopped).

    It is decided on its own, not pooled with the moving pairs before it (which would keep
    the class moving, hold the next frozen pairs again and, after a pan, warn of a yaw rate).
    """
    fields = [field for field, _ in route(driving(6, yaw_deg=yaw_deg), 0.2)]
    held_pairs = EgoMotionConfig().max_held_pairs
    _, _, after = moving_then(fields, held_pairs + 3)
    assert all(r.repeated_frame for r in after[:held_pairs])
    for result in after[held_pairs:]:
        assert result.motion == 'stationary' and not result.repeated_frame
        assert not result.abrupt


def same_fields(a, b) -> bool:
    """
    Return whether two dataclasses hold the same values, arrays compared by value.

    Python 3.13's generated ``__eq__`` compares field by field, where an array's ``==`` is an
    array (and nan is not nan), so it cannot compare these results.
    """
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if x is y:
            continue
        if dataclasses.is_dataclass(x):
            same = dataclasses.is_dataclass(y) and same_fields(x, y)
        else:
            same = np.array_equal(np.asarray(x), np.asarray(y), equal_nan=np.issubdtype(
                np.asarray(x).dtype, np.floating))
        if not same:
            return False
    return True


def test_held_returns_the_last_result_marked_repeated():
    """held() is None before any pair, then the last result marked repeated, never abrupt."""
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    assert classifier.held() is None
    fields = [field for field, _ in route(driving(4), 0.2)]
    last = stamped(classifier, fields)[-1]
    held = classifier.held()
    assert same_fields(held, dataclasses.replace(last, repeated_frame=True, abrupt=False,
                                                 abrupt_reason=''))
    assert not same_fields(held, last)  # it is marked repeated
    assert held.motion == 'approaching' and held.repeated_frame
    classifier.reset()
    assert classifier.held() is None


def test_a_still_camera_from_the_start_is_never_held():
    """Frozen pairs with nothing moving before them are stationary, not held (no class yet)."""
    field, _ = pair(STILL, STILL, 0.0, seed=4)
    classifier = EgoMotionClassifier()
    results = [classifier.update(frozen(field)) for _ in range(4)]
    assert [r.motion for r in results] == ['stationary'] * 4
    assert not any(r.repeated_frame for r in results)


def test_a_pair_spanning_two_frames_has_baseline_two_and_halved_rates():
    """A pair two frame periods apart says baseline_frames 2; its per-frame rates are halved."""
    steady = driving(8, yaw_deg=0.5, seed=5)
    double = (np.radians([0.0, 1.0, 0.0]), (0.0, 0.0, 2.0))  # two frames of 0.5 deg and 1 m
    pairs = route(steady + [double], 0.2, seed=5)
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    stamped(classifier, [field for field, _ in pairs[:-1]])
    result = classifier.update(pairs[-1][0], 10 * FRAME_NS, 8 * FRAME_NS)  # frame 9 skipped
    assert result.baseline_frames == 2
    camera = result.camera
    assert result.yaw_px == pytest.approx(camera.yaw_px / 2.0, rel=1e-12)
    assert result.pitch_px == pytest.approx(camera.pitch_px / 2.0, rel=1e-12)
    assert result.expansion_rate == pytest.approx(camera.expansion_rate / 2.0, rel=1e-12)
    # per second: the period is still 0.1 s per frame, so 1 deg over 0.2 s is 5 deg/s
    assert result.yaw_deg_s == pytest.approx(math.degrees(camera.rotation[1]) / 0.2, rel=1e-9)
    assert result.yaw_deg_s == pytest.approx(5.0, abs=0.2)
    assert result.time_to_contact_s == pytest.approx(0.1 / result.expansion_rate, rel=1e-9)


def test_a_pair_two_frames_apart_that_moved_one_frame_spans_one_frame_of_motion():
    """
    A pair after a skipped repeat (frame-rate conversion) keeps the per-frame rates.

    Its stamps are two frame periods apart, but it moved as far as the pair before it: the
    scene moved one step in the two frames (the repeat showed no motion), so baseline_frames is
    1 and its rates are the pair's own.
    """
    pairs = route(driving(9, yaw_deg=0.5, seed=5), 0.2, seed=5)
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    stamped(classifier, [field for field, _ in pairs[:-1]])
    result = classifier.update(pairs[-1][0], 10 * FRAME_NS, 8 * FRAME_NS)  # frame 9 a repeat
    assert result.baseline_frames == 1
    assert result.yaw_px == pytest.approx(result.camera.yaw_px, rel=1e-12)
    assert result.yaw_deg_s == pytest.approx(5.0, abs=0.5)  # 0.5 deg in one 0.1 s frame
    assert not result.abrupt


def test_a_frame_dropped_while_braking_spans_two_frames_of_motion():
    """
    A pair two frames apart that moved two of the last pair's steps spans two frames.

    The car slowed from 1 to 0.6 m a frame before the drop: against the recent pairs' motion
    the pair moved about one step, against the last pair's two; as they disagree, the stamps
    say (a repeat would be one step against both).
    """
    motions = driving(6, seed=6) + driving(3, speed_m=0.6, seed=7)
    motions.append((np.zeros(3), (0.0, 0.0, 1.2)))  # two frames of 0.6 m, one dropped
    pairs = route(motions, 0.2, seed=6)
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    stamped(classifier, [field for field, _ in pairs[:-1]])
    result = classifier.update(pairs[-1][0], 11 * FRAME_NS, 9 * FRAME_NS)
    assert result.baseline_frames == 2 and not result.abrupt


def test_a_frame_dropped_after_a_jolt_spans_two_frames_of_motion():
    """One pair that moved 1.3 times as far does not make the drop after it read as a repeat."""
    motions = driving(6, seed=6) + [(np.zeros(3), (0.0, 0.0, 1.3))]
    motions.append((np.zeros(3), (0.0, 0.0, 2.0)))  # two frames of 1 m, one dropped
    pairs = route(motions, 0.2, seed=6)
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    stamped(classifier, [field for field, _ in pairs[:-1]])
    result = classifier.update(pairs[-1][0], 9 * FRAME_NS, 7 * FRAME_NS)
    assert result.baseline_frames == 2


def test_keyframe_pairs_span_the_frames_of_motion_their_stamps_say():
    """
    Fields that all start from one kept frame (slow motion, keyframe_frames) span 1, 2, 3 frames.

    Each moves one more step than the one before it, from the same frame, after the car slowed
    to half its speed (the keyframes begin when the motion falls): the last pair's step counts
    them as the stamps do, the recent pairs' would count fewer, and the stamps say.
    """
    def steps(k, speed_m):
        return np.radians([0.0, 0.05 * k * speed_m, 0.0]), (0.0, 0.0, k * speed_m)

    motions = [steps(1, 0.4)] * 4 + [steps(1, 0.2)] * 2 + [steps(2, 0.2), steps(3, 0.2)]
    pairs = route(motions, 0.05, seed=8)
    classifier = EgoMotionClassifier(intrinsics=INTRINSICS)
    stamped(classifier, [field for field, _ in pairs[:6]])
    results = [classifier.update(pairs[5 + k][0], (7 + k) * FRAME_NS, 6 * FRAME_NS)
               for k in (1, 2)]
    assert [r.baseline_frames for r in results] == [2, 3]
    sigmas = EgoMotionConfig().inlier_sigmas  # the motion is well above the guard's
    assert all(sigmas * r.camera.noise_px < 0.5 * ego_motion.step_px(field, r.camera) / frames
               for r, (field, _), frames in zip(results, pairs[6:], (2, 3)))


def test_a_gap_after_motion_within_the_noise_spans_its_stamps():
    """
    While the last pair's motion is within inlier_sigmas noise levels of none, stamps decide.

    Far scenery ahead (every vector under 0.5 px) is approaching, but a step of a few tenths of
    a pixel cannot count a pair's frames: the same motion over a gap of two is read as two.
    """
    points = scene_points(800, 0, depth_m=(1500.0, 5000.0))
    pairs = stream([(STILL, AHEAD)] * 4, 0.05, 0, points=points)
    classifier = EgoMotionClassifier()
    results = stamped(classifier, [field for field, _ in pairs[:3]])
    assert results[-1].motion == 'approaching'
    noise = results[-1].noise_px
    assert ego_motion.step_px(pairs[2][0], results[-1].camera) < (
        EgoMotionConfig().inlier_sigmas * noise)
    assert classifier.update(pairs[3][0], 5 * FRAME_NS, 3 * FRAME_NS).baseline_frames == 2


def test_after_still_pairs_a_gap_spans_its_stamps():
    """After the camera stopped, nothing tells a repeat from a drop: the stamps' span holds."""
    pairs = route(driving(6, seed=5), 0.2, seed=5)
    held_pairs = EgoMotionConfig().max_held_pairs
    classifier, _, after = moving_then([field for field, _ in pairs[:5]], held_pairs + 2)
    assert after[-1].motion == 'stationary'
    stamps = 5 + held_pairs + 2
    result = classifier.update(pairs[5][0], (stamps + 2) * FRAME_NS, stamps * FRAME_NS)
    assert result.baseline_frames == 2


def test_intrinsics_give_rates_in_degrees_per_second():
    """With intrinsics, stamps at 10 Hz give yaw_deg_s of the true rate; without, it is nan."""
    rotation_deg = (0.2, 1.0, 0.1)
    pairs = route([(np.radians(rotation_deg), (0.0, 0.0, 1.0))] * 5, 0.1, seed=6)
    fields = [field for field, _ in pairs]
    calibrated = stamped(EgoMotionClassifier(intrinsics=INTRINSICS), fields)[-1]
    assert calibrated.calibrated
    # 10 frames per second; the converged model's rotation within 0.01 deg per pair
    assert calibrated.yaw_deg_s == pytest.approx(10.0 * rotation_deg[1], abs=0.1)
    assert calibrated.pitch_deg_s == pytest.approx(10.0 * rotation_deg[0], abs=0.1)
    assert calibrated.roll_deg_s == pytest.approx(10.0 * rotation_deg[2], abs=0.1)
    assumed = stamped(EgoMotionClassifier(), fields)[-1]
    assert not assumed.calibrated
    assert math.isnan(assumed.yaw_deg_s) and math.isnan(assumed.pitch_deg_s)
    assert math.isnan(assumed.roll_deg_s)
    assert assumed.yaw_px == pytest.approx(calibrated.yaw_px, rel=0.03)  # the field's own px


def test_the_intrinsics_setter_starts_the_model_over():
    """New intrinsics forget the learnt overlay and calibrate the rates; the same keep it."""
    config = EgoMotionConfig(overlay_s=0.5)  # 5 pairs at 10 Hz
    classifier = EgoMotionClassifier(config)
    fields = [field for field, _ in route(driving(8), 0.2, overlay=300)]
    stamped(classifier, fields)
    assert classifier.camera.overlay.any()
    classifier.intrinsics = None  # unchanged
    assert classifier.camera.overlay.any()
    classifier.intrinsics = INTRINSICS
    assert classifier.intrinsics == INTRINSICS and not classifier.camera.overlay.any()
    assert classifier.update(fields[-1]).calibrated


@pytest.mark.parametrize('frame_ns, learnt_after', [(FRAME_NS, 5), (FRAME_NS // 2, 10)])
def test_the_classifier_learns_an_overlay_after_as_long_at_any_frame_rate(frame_ns, learnt_after):
    """
    The classifier learns an overlay after as long at any frame rate.

    With overlay_s 0.5 a bonnet of still vectors is learnt after 5 moving pairs stamped at
    10 Hz, and after 10 (not 5) at 20 Hz: the pairs' spans come from their stamps.
    """
    classifier = EgoMotionClassifier(EgoMotionConfig(overlay_s=0.5))
    fields = [field for field, _ in route(driving(learnt_after), 0.2, overlay=300)]
    learnt = []
    for k, field in enumerate(fields):
        assert classifier.update(field, (k + 1) * frame_ns, k * frame_ns).motion == 'approaching'
        learnt.append(bool(classifier.camera.overlay.any()))
    assert learnt == [False] * (learnt_after - 1) + [True]


def test_a_turn_on_the_spot_with_an_assumed_focal_length_keeps_one_class_and_rate():
    """
    A turn on the spot with an assumed focal length keeps one class and one rate.

    A 60 deg camera yawing 1 deg a pair on the spot, classified with the assumed 80 deg: its
    pairs are fitted at its own focal length where a rotation alone explains them
    (``camera_motion``), yet every pair is ``pan_right`` with no abrupt warning, its yaw at the
    principal point the same from pair to pair (the rates are read over the assumed focal
    length, which does not change).
    """
    focal = 0.5 * SIZE[0] / math.tan(math.radians(30.0))
    camera = Intrinsics(focal, focal, INTRINSICS.cx, INTRINSICS.cy)
    fields = [field for field, _ in stream([((0.0, math.radians(1.0), 0.0), (0.0, 0.0, 0.0))]
                                           * 12, intrinsics=camera)]
    results = stamped(EgoMotionClassifier(), fields)
    assert any(r.camera.nominal_intrinsics != r.camera.intrinsics for r in results)
    assert [r.motion for r in results] == ['pan_right'] * len(results)
    assert not any(r.abrupt for r in results)
    assert max(r.yaw_px for r in results) - min(r.yaw_px for r in results) < 0.02 * focal * (
        math.radians(1.0))
    refit = results[-1].camera
    assumed = Intrinsics.assumed(SIZE, EgoMotionConfig().assumed_hfov_deg)
    sample = ego_motion._sample(refit, 1, FRAME_NS * 1e-9, EgoMotionConfig())
    assert sample.yaw_deg_s == pytest.approx(
        math.degrees(refit.yaw_px / assumed.fx) / (FRAME_NS * 1e-9))  # not the pair's own fx


def steady_then(step, seed=7, n=12):
    """Results of a steady drive of n pairs followed by three pairs of ``step``'s motion."""
    steady = driving(n, seed=seed)
    changed = driving(3, seed=seed + 100, **step)
    pairs = route(steady + changed, 0.2, seed)
    return stamped(EgoMotionClassifier(intrinsics=INTRINSICS), [field for field, _ in pairs])


@pytest.mark.parametrize('seed', [0, 1])
def test_a_steady_stream_raises_no_abrupt_warning(seed):
    """Thirty pairs of driving with small random variation: approaching, no warning."""
    pairs = route(driving(30, seed=seed), 0.2, seed, n_points=4000)
    results = stamped(EgoMotionClassifier(intrinsics=INTRINSICS), [f for f, _ in pairs])
    assert [r.motion for r in results] == ['approaching'] * 30
    assert not any(r.abrupt for r in results)


@pytest.mark.parametrize('seed', [7, 8])
def test_a_step_in_yaw_rate_is_flagged_within_two_pairs(seed):
    """Yaw from 0 to 1.5 deg per pair (15 deg/s at 10 Hz) is flagged as a yaw-rate change."""
    results = steady_then({'yaw_deg': 1.5}, seed)
    assert not any(r.abrupt for r in results[:12])
    flagged = [r for r in results[12:14] if r.abrupt]
    assert flagged and 'yaw rate' in flagged[0].abrupt_reason


@pytest.mark.parametrize('seed', [7, 8])
def test_a_step_in_speed_is_flagged_within_two_pairs(seed):
    """The speed doubled (the same points expand twice as fast) is flagged as a speed change."""
    results = steady_then({'speed_m': 2.0}, seed)
    assert not any(r.abrupt for r in results[:12])
    flagged = [r for r in results[12:14] if r.abrupt]
    assert flagged and 'speed x' in flagged[0].abrupt_reason
    assert all(r.motion == 'approaching' for r in results)


def test_no_abrupt_warning_before_min_history_or_from_classify():
    """A yaw step with fewer than min_history pairs of history, or classify, is never abrupt."""
    config = EgoMotionConfig()
    fields = [f for f, _ in route(driving(config.min_history - 1) + driving(
        2, yaw_deg=3.0, seed=9), 0.2)]
    results = stamped(EgoMotionClassifier(intrinsics=INTRINSICS), fields)
    assert not any(r.abrupt for r in results)
    assert not classify(fields[-1], intrinsics=INTRINSICS).abrupt


def test_too_few_vectors_or_an_empty_field_are_uncertain():
    """Under min_inliers vectors, or under MIN_CELLS (4) cells of them, or none: uncertain."""
    field, _ = pair(STILL, AHEAD, 0.1, seed=10)
    few = field.select(np.arange(EgoMotionConfig().min_inliers - 1))
    assert classify(few).motion == 'uncertain' and classify(few).confidence == 0.0
    assert ego_motion.MIN_CELLS == 4
    for columns, motion in ((3, 'uncertain'), (4, 'approaching')):
        # the top row of the 8 x 6 grid (cells 155 x 63.3 px), its first columns
        row = field.select(np.flatnonzero((field.cur_points[:, 0] < columns * 155 - 5)
                                          & (field.prev_points[:, 0] < columns * 155 - 5)
                                          & (field.cur_points[:, 1] < 60)
                                          & (field.prev_points[:, 1] < 60)))
        assert len(row) > 30
        assert classify(row).motion == motion
    empty = classify(MotionField.empty(SIZE))
    assert empty.motion == 'uncertain' and empty.n_vectors == 0
    assert math.isnan(empty.yaw_px) and empty.foe is None
    assert classify(MotionField.empty()).motion == 'uncertain'
    with pytest.raises(ValueError, match='no image size'):
        classify(MotionField(field.prev_points, field.cur_points, field.distance, field.gap,
                             (0, 0)))


def test_the_result_carries_the_model_and_the_table_1_view():
    """A model result has its class in MOTIONS, the camera motion and the Table-1 histograms."""
    field, truth = pair(STILL, AHEAD, 0.1, seed=11)
    result = classify(field, intrinsics=INTRINSICS)
    assert result.motion in MOTIONS and result.method == 'model'
    assert result.camera is not None and result.inliers == int(result.camera.inliers.sum())
    assert result.foe == pytest.approx(truth.foe, abs=2.0)
    assert result.noise_px == result.camera.noise_px and result.calibrated
    assert result.n_vectors == len(field) and result.baseline_frames == 1
    assert result.left_histogram.shape == (36,) and not result.repeated_frame
    # no stamps: the assumed frame rate gives the seconds
    rate = EgoMotionConfig().assumed_frame_rate
    assert result.time_to_contact_s == pytest.approx(1.0 / (result.expansion_rate * rate))


def test_config_validation():
    """Bad model settings raise ValueError, naming the field; every field has a description."""
    for bad in ({'method': 'histogram'}, {'evidence_pairs': 0}, {'min_z': 0.5},
                {'foe_margin': -0.1}, {'min_turn_rate_deg_s': -1.0}, {'max_held_pairs': -1},
                {'assumed_frame_rate': 0.0}, {'min_history': 6, 'history_pairs': 5},
                {'abrupt_sigmas': math.nan}, {'min_abrupt_expansion': -0.1},
                {'evidence_rows': 0}, {'min_inliers': 2}, {'bin_width_deg': 7.0},
                {'evidence_pairs': 2.0}, {'turn_dominance': '1'}):
        with pytest.raises(ValueError):
            dataclasses.replace(EgoMotionConfig(), **bad).validate()
        with pytest.raises(ValueError):
            EgoMotionClassifier(EgoMotionConfig(**bad))
    for f in dataclasses.fields(EgoMotionConfig):
        assert f.metadata['description']


def kitti_field(clip, first):
    estimator = MotionFieldEstimator()
    previous, current = kitti_frames(clip, first, 2)
    estimator.push(previous)
    return estimator.push(current)


@pytest.mark.parametrize('clip, first, motion', [('seqA_straight', 12, 'approaching'),
                                                 ('seqB_right_turn', 12, 'pan_right')])
def test_real_kitti_pairs(clip, first, motion):
    """Real KITTI pairs: forward is approaching, the right turn pan_right; reversed, swapped."""
    field = kitti_field(clip, first)
    result = classify(field)
    assert result.motion == motion
    assert result.confidence > 0.5
    assert classify(field.reversed()).motion == REVERSED[motion]


def kitti_calibration(clip):
    """(Intrinsics of P0, camera-to-world 4x4 poses) of a KITTI clip, or skip without data."""
    folder = KITTI / clip
    if not (folder / 'calib.txt').is_file() or not (folder / 'poses.txt').is_file():
        pytest.skip(f'{folder} not available')
    with open(folder / 'calib.txt') as handle:
        p0 = np.array(handle.readline().split()[:12], np.float64).reshape(3, 4)
    poses = np.loadtxt(folder / 'poses.txt').reshape(-1, 3, 4)
    full = np.tile(np.eye(4), (len(poses), 1, 1))
    full[:, :3, :] = poses
    return Intrinsics.from_matrix(p0[:, :3]), full


def test_kitti_rotation_matches_the_ground_truth_poses():
    """The calibrated model's rotation of KITTI pairs is the poses' within 0.1 deg per axis."""
    clip, first, count = 'seqB_right_turn', 10, 5
    intrinsics, poses = kitti_calibration(clip)
    frames = kitti_frames(clip, first, count)
    estimator = MotionFieldEstimator()
    estimator.push(frames[0])
    classifier = EgoMotionClassifier(intrinsics=intrinsics)
    for k in range(1, count):
        field = estimator.push(frames[k])
        result = classifier.update(field, (first + k) * FRAME_NS, (first + k - 1) * FRAME_NS)
        relative = np.linalg.inv(poses[first + k - 1]) @ poses[first + k]
        truth = cv2.Rodrigues(relative[:3, :3])[0].ravel()
        assert truth[1] > math.radians(2.0)  # a right turn of over 2 deg per frame
        np.testing.assert_allclose(np.degrees(result.camera.rotation), np.degrees(truth),
                                   atol=0.1)
        assert result.motion == 'pan_right' and result.calibrated
        assert result.yaw_deg_s == pytest.approx(10.0 * math.degrees(truth[1]), abs=1.0)
