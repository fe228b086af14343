import dataclasses

from conftest import KITTI, kitti_frames, shifted
import numpy as np
import pytest
from syba_ros.core.field_estimator import FieldConfig, MotionFieldEstimator
from syba_ros.core.images import Gray8

# Measured on seqB_right_turn pairs 0-4 with the defaults: 97-99% within 1 px (Sampson).
# The floor leaves room for platform differences in OpenCV's corner detector.
KITTI_CORRECT_FLOOR = 0.90


@pytest.mark.parametrize('dx,dy,orientation', [(-7, 0, -90), (7, 0, 90), (0, -5, 0), (0, 5, 180)])
def test_known_shift_gives_equal_vectors(scene, dx, dy, orientation):
    estimator = MotionFieldEstimator()
    assert estimator.push(scene) is None
    motion = estimator.push(shifted(scene, dx, dy))
    assert len(motion) > 100
    # Points near the border see reflected content, not the shift: judge the interior.
    inside = ((motion.prev_points[:, 0] > 20) & (motion.prev_points[:, 0] < 300)
              & (motion.prev_points[:, 1] > 20) & (motion.prev_points[:, 1] < 220))
    motion = motion.select(inside)
    error = np.abs(motion.displacement - np.float32([dx, dy]))
    assert np.mean(error.max(axis=1) < 0.1) > 0.98
    assert np.median(motion.orientation_deg) == pytest.approx(orientation, abs=0.5)


def test_a_caller_may_refill_one_frame_buffer(scene):
    """
    A caller may refill one frame buffer.

    The estimator keeps its own copy of the frame the next pair polishes against: a
    capture loop refilling one array gives the same field as fresh arrays (it once polished
    the new frame against itself and vetoed nearly every vector).
    """
    moved = shifted(scene, 6, -2)
    fresh = MotionFieldEstimator()
    fresh.push(scene.copy())
    expected = fresh.push(moved.copy())
    reused = MotionFieldEstimator()
    buffer = scene.copy()
    reused.push(buffer)
    buffer[:] = moved
    motion = reused.push(buffer)
    assert len(expected) > 100
    assert np.array_equal(motion.prev_points, expected.prev_points)
    assert np.array_equal(motion.cur_points, expected.cur_points)


def test_brute_force_and_radius_agree_on_small_motion(scene):
    moved = shifted(scene, 4, -3)
    fields = []
    for radius in (0.0, 80.0):
        estimator = MotionFieldEstimator(FieldConfig(search_radius=radius, refine=False))
        estimator.push(scene)
        fields.append(estimator.push(moved))
    correct = [np.mean(np.abs(f.displacement - np.float32([4, -3])).max(axis=1) < 1)
               for f in fields]
    assert min(correct) > 0.9


def sampson(F, p0, p1):
    x0 = np.c_[p0, np.ones(len(p0))]
    x1 = np.c_[p1, np.ones(len(p1))]
    Fx0, Ftx1 = x0 @ F.T, x1 @ F
    norm = np.sqrt(Fx0[:, 0] ** 2 + Fx0[:, 1] ** 2 + Ftx1[:, 0] ** 2 + Ftx1[:, 1] ** 2)
    return np.abs(np.sum(x1 * Fx0, 1)) / norm


def fundamental(clip, a, b):
    K = np.loadtxt(KITTI / clip / 'calib.txt')[0].reshape(3, 4)[:, :3]
    poses = np.loadtxt(KITTI / clip / 'poses.txt').reshape(-1, 3, 4)
    T = [np.vstack([p, [0, 0, 0, 1]]) for p in poses]
    rel = np.linalg.inv(T[b]) @ T[a]
    t = rel[:3, 3]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    Ki = np.linalg.inv(K)
    return Ki.T @ tx @ rel[:3, :3] @ Ki


def test_real_kitti_pairs_are_mostly_correct():
    frames = kitti_frames('seqB_right_turn', 0, 5)
    estimator = MotionFieldEstimator()
    estimator.push(frames[0])
    for k in range(1, len(frames)):
        motion = estimator.push(frames[k])
        d = sampson(fundamental('seqB_right_turn', k - 1, k), motion.prev_points,
                    motion.cur_points)
        assert len(motion) >= 300
        assert np.mean(d < 1.0) > KITTI_CORRECT_FLOOR


def test_reset_and_size_change_start_over(scene):
    estimator = MotionFieldEstimator()
    estimator.push(scene)
    assert estimator.push(scene[:200, :300].copy()) is None  # new size: no bogus field
    assert estimator.push(scene[:200, :300].copy()) is not None
    estimator.reset()
    assert estimator.push(scene) is None


def test_a_frame_that_fails_is_not_kept(scene, monkeypatch):
    """
    A frame that fails is not kept.

    After a frame that raises (unreadable, or its pair failed), the next frame pairs with
    the one before it: the feature matcher publishes that frame's stamp as the field's start.
    """
    estimator = MotionFieldEstimator()
    estimator.push(scene)
    with pytest.raises(ValueError):
        estimator.push(np.zeros((4, 4, 2), np.uint8))  # not an image
    field = estimator.push(shifted(scene, 4, 0))
    np.testing.assert_allclose(np.median(field.displacement, axis=0), (4, 0), atol=0.1)

    def fails(previous, current):
        raise RuntimeError('pair failed')
    with monkeypatch.context() as patch:
        patch.setattr(estimator, 'field_between', fails)
        with pytest.raises(RuntimeError):
            estimator.push(shifted(scene, 8, 0))
    field = estimator.push(shifted(scene, 12, 0))  # from the 4 px frame: 8 px on
    np.testing.assert_allclose(np.median(field.displacement, axis=0), (8, 0), atol=0.1)


def test_colour_and_16bit_frames_are_accepted(scene):
    import cv2
    estimator = MotionFieldEstimator()
    estimator.push(cv2.cvtColor(scene, cv2.COLOR_GRAY2BGR))
    assert len(estimator.push(cv2.cvtColor(shifted(scene, 3, 0), cv2.COLOR_GRAY2BGR))) > 100
    wide = MotionFieldEstimator()
    wide.push(scene.astype(np.uint16) * 257)
    assert len(wide.push(shifted(scene, 3, 0).astype(np.uint16) * 257)) > 100


def test_a_16_bit_stream_keeps_one_scale_across_frames(scene):
    """
    A 16 bit stream keeps one scale across frames.

    12-bit data in 16-bit frames is shifted by one stream-wide amount, not stretched per
    frame: its field equals the 8-bit field, also when a bright pixel in the second frame
    widens the scale (the first frame is then brought onto it for the polish).
    """
    first, second = scene // 2, shifted(scene, 3, 0) // 2
    second[0, 0] = 255
    narrow, wide = MotionFieldEstimator(), MotionFieldEstimator()
    narrow.push(first)
    wide.push(first.astype(np.uint16) * 16)  # at most 2032: 11 bits
    expected = narrow.push(second)
    found = wide.push((second.astype(np.uint16) * 16) | np.uint16(15) * (second == 255))  # 12 bits
    assert len(expected) > 100
    np.testing.assert_array_equal(found.prev_points, expected.prev_points)
    np.testing.assert_array_equal(found.cur_points, expected.cur_points)
    gray8 = Gray8()
    gray8.observe(np.array([[4095]], np.uint16))
    assert gray8.bits == 12
    assert gray8.convert(np.array([[4095, 16]], np.uint16)).tolist() == [[255, 1]]


def test_an_8_bit_frame_then_a_16_bit_frame_still_pair_up(scene):
    """
    An 8 bit frame then a 16 bit frame still pair up.

    A stream that switches from mono8 to mono16 (same light, 257 x the values): the 8-bit
    frame is full range on any scale and must not be shifted onto the 16-bit one (it would
    turn black and the pair would lose its field).
    """
    eight = MotionFieldEstimator()
    eight.push(scene)
    expected = eight.push(shifted(scene, 3, 0))
    mixed = MotionFieldEstimator()
    mixed.push(scene)
    found = mixed.push(shifted(scene, 3, 0).astype(np.uint16) * 257)
    assert len(expected) > 100
    np.testing.assert_array_equal(found.prev_points, expected.prev_points)
    np.testing.assert_array_equal(found.cur_points, expected.cur_points)


@pytest.mark.parametrize('change', [{'detector': 'surf'}, {'max_keypoints': 0},
                                    {'refine_window': 8}, {'search_radius': -5.0}])
def test_invalid_config_rejected_with_reason(change):
    with pytest.raises(ValueError, match=list(change)[0]):
        dataclasses.replace(FieldConfig(), **change).validate()


def test_stats_count_each_frames_keypoints(scene):
    """keypoints_prev and keypoints_cur count the previous and the current frame's keypoints."""
    estimator = MotionFieldEstimator()
    flat_right = scene.copy()
    flat_right[:, 160:] = 128  # the current frame loses its right half's corners
    previous, current = estimator.describe_frame(scene), estimator.describe_frame(flat_right)
    assert len(previous.features) > len(current.features) > 0
    stats = estimator.field_between(previous, current).stats
    assert stats['keypoints_prev'] == len(previous.features)
    assert stats['keypoints_cur'] == len(current.features)


def test_a_polished_point_that_does_not_track_back_is_dropped(scene):
    """
    A polished point that does not track back is dropped.

    A blurred current frame: many polished points track back (Lucas-Kanade, one level, 20
    iterations, 0.01 px, 9 px window, from the previous point) off their previous point;
    exactly those missing it by more than refine_max_backtrack are dropped.
    """
    import cv2
    moved = cv2.GaussianBlur(shifted(scene, 3, 0), (0, 0), 1.5)
    fields = {}
    for limit in (0.3, 10.0):
        estimator = MotionFieldEstimator(FieldConfig(refine_max_backtrack=limit))
        estimator.push(scene)
        fields[limit] = estimator.push(moved)
    loose = fields[10.0]
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.01)
    back, ok, _ = cv2.calcOpticalFlowPyrLK(
        moved, scene, loose.cur_points.reshape(-1, 1, 2),
        loose.prev_points.reshape(-1, 1, 2).copy(),
        winSize=(9, 9), maxLevel=0, criteria=criteria, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    miss = np.hypot(*(back.reshape(-1, 2) - loose.prev_points).T)
    assert ((miss > 0.3) & (miss <= 3.0)).sum() > 20  # the veto has work to do here
    tracked = loose.select((ok.ravel() == 1) & (miss <= 0.3))
    assert len(tracked) > 100
    np.testing.assert_array_equal(fields[0.3].prev_points, tracked.prev_points)
    np.testing.assert_array_equal(fields[0.3].cur_points, tracked.cur_points)


# --- repeated frames (skip_repeated, RepeatDetector) -------------------------------------------

def jpeg_round_trip(image, quality=90):
    import cv2
    ok, data = cv2.imencode('.jpg', image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return cv2.imdecode(data, cv2.IMREAD_UNCHANGED)


def panning(scene, steps, step_px=3):
    """Frames of a camera panning step_px per frame: frame k shows the scene at steps[k]."""
    return [shifted(scene, step_px * step, 0) for step in steps]


@pytest.mark.parametrize('encode', [False, True], ids=['identical', 'jpeg_reencoded'])
def test_a_repeated_frame_is_skipped_and_the_next_field_spans_both_frames(scene, encode):
    """
    A repeated frame is skipped and the next field spans both frames.

    Frame 4 stuck on frame 3's image (the same pixels, or that image JPEG-encoded once more
    as a transcoder would): no field for it; the next field starts from frame 3, so its
    vectors are two frames long (6 px), the others one (3 px).
    """
    images = panning(scene, [0, 1, 2, 3, 3, 5, 6])
    if encode:
        images = [jpeg_round_trip(image) for image in images]
        images[4] = jpeg_round_trip(images[3])
        assert np.abs(images[4].astype(int) - images[3]).max() > 0  # not the same pixels
    estimator = MotionFieldEstimator()
    fields, repeated = [], []
    for image in images:
        fields.append(estimator.push(image))
        repeated.append(estimator.repeated)
    assert repeated == [False] * 4 + [True] + [False] * 2
    assert fields[0] is None and fields[4] is None
    shifts = [np.median(f.displacement, axis=0) for f in fields if f is not None]
    np.testing.assert_allclose(shifts, [(3, 0)] * 3 + [(6, 0), (3, 0)], atol=0.1)


@pytest.mark.parametrize('noise', [2.0, 0.0])
def test_a_still_camera_s_frames_are_not_skipped_one_after_another(scene, noise):
    """
    A still camera's frames are not skipped one after another.

    A still scene under sensor noise (or none: a synthetic still): every frame differs from
    the last by noise alone, so none stands out from the stream's own differences and every
    frame gets its field.
    """
    rng = np.random.default_rng(7)
    estimator = MotionFieldEstimator()
    outcomes = []
    for _ in range(15):
        noisy = np.clip(scene + rng.normal(0, noise, scene.shape), 0, 255).astype(np.uint8)
        field = estimator.push(noisy)
        outcomes.append((estimator.repeated, field is None))
    assert outcomes == [(False, True)] + [(False, False)] * 14


def test_with_skip_repeated_off_every_frame_is_paired(scene):
    """
    With skip repeated off every frame is paired.

    skip_repeated=False: the repeated frame gets its own field, of no motion, and the next
    one moves two frames' worth from it.
    """
    estimator = MotionFieldEstimator(FieldConfig(skip_repeated=False))
    fields = [estimator.push(image) for image in panning(scene, [0, 1, 2, 3, 3, 5])]
    assert fields[0] is None and all(f is not None for f in fields[1:])
    assert not estimator.repeated
    shifts = [np.median(f.displacement, axis=0) for f in fields[1:]]
    np.testing.assert_allclose(shifts, [(3, 0)] * 3 + [(0, 0), (6, 0)], atol=0.1)


def test_no_frame_is_judged_a_repeat_before_the_stream_has_a_typical_difference(scene):
    """
    No frame is judged a repeat before the stream has a typical difference.

    The first frames have no recent differences to stand out from: a repeat of frame 1 as
    frame 2 is paired (RepeatDetector.MIN_RECENT differences are needed); the same repeat
    later, once three differences are known, is skipped.
    """
    from syba_ros.core.field_estimator import RepeatDetector

    assert RepeatDetector.MIN_RECENT == 3
    estimator = MotionFieldEstimator()
    repeated = []
    for image in panning(scene, [0, 1, 1, 2, 3, 3]):
        estimator.push(image)
        repeated.append(estimator.repeated)
    assert repeated == [False] * 5 + [True]


def test_a_reset_forgets_the_stream_s_differences(scene):
    """
    A reset forgets the stream's differences.

    After reset() (a stream restart) the detector starts over: a repeat right after it is
    paired, as at a stream's start, where without the reset it is skipped.
    """
    images = panning(scene, [0, 1, 2, 3])
    for reset, expected in ((False, True), (True, False)):
        estimator = MotionFieldEstimator()
        for image in images:
            estimator.push(image)
        if reset:
            estimator.reset()
            estimator.push(images[3])
        field = estimator.push(images[3])
        assert estimator.repeated is expected and (field is None) is expected


def test_each_runner_up_lies_on_a_keypoint_of_the_current_frame(scene):
    """Test that runner-ups point at detected keypoints, from the polished ends."""
    estimator = MotionFieldEstimator()
    previous = estimator.describe_frame(scene)
    current = estimator.describe_frame(shifted(scene, 3, 2))
    motion = estimator.field_between(previous, current)
    known = np.isfinite(motion.runner_up).all(axis=1)
    assert known.mean() > 0.5
    ends = (motion.cur_points + motion.runner_up)[known]
    keypoints = current.features.points
    nearest = np.abs(ends[:, None, :] - keypoints[None]).max(axis=2).min(axis=1)
    assert nearest.max() < 1e-3
    assert not (np.abs(motion.runner_up[known]) < 1e-6).all(axis=1).any()  # never the match
