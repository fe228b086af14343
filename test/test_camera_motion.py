"""
The camera-motion model against synthetic fields with exact ground truth.

The camera-motion model against synthetic fields with exact ground truth (helpers.py):
rotation, focus of expansion, expansion, inliers, noise, overlay cells and speed changes.
"""
import dataclasses
import math

from helpers import (Blob, degrees, driving, frozen, INTRINSICS, pair, points_at, route,
                     scene_points, SIZE, stream)
import numpy as np
import pytest
from syba_ros.core import camera_motion
from syba_ros.core.camera_motion import (CameraMotionConfig, CameraMotionEstimator,
                                         estimate_camera_motion, expansion_change, Intrinsics, OK,
                                         TOO_FEW_VECTORS)
from syba_ros.core.motion_field import MotionField

TURN = np.radians([0.3, 1.5, 0.2])  # pitch up, yaw right, roll: rad per pair
AHEAD = (0.05, -0.02, 1.0)  # m per pair: mostly forward, the FOE right of and above the centre
BLOBS = (Blob((300, 200), 40, 60, (8.0, 1.0)),  # left of the FOE moving right: towards it
         Blob((900, 250), 50, 80, (-6.0, 0.0)))

# The noise-limited standard error of a rotation component is about sigma / (f sqrt(N)):
# 0.1 px / (700 px * sqrt(1000)) = 4.5e-6 rad = 0.0003 deg, a few times that for the yaw,
# which trades off against the FOE's x. The instantaneous model's own error is third order in
# the motion (vectors are taken at their midpoints) and stays under 0.03 px on these scenes.
# So 0.01 deg per 0.1 px of noise leaves more than ten standard errors; the FOE (standard
# error about 0.1 px at 0.1 px of noise) gets 1 px per 0.1 px.
ROTATION_DEG_PER_NOISE_PX = 0.1
FOE_PX_PER_NOISE_PX = 10.0
# What the classification needs of one pair: the slowest turn (min_turn_rate_deg_s 3 deg/s)
# at 30 frames per second is 0.1 deg per pair; and the FOE within a degree of heading.
COARSE_ROTATION_DEG = 0.1
COARSE_FOE_PX = INTRINSICS.fx * math.tan(math.radians(1.0))


def fit(field, **kwargs):
    return estimate_camera_motion(field, intrinsics=INTRINSICS, **kwargs)


def expansion_rank(motion, truth):
    """
    Give the share of static points whose true expansion is below the model's.

    The share of the static points whose true expansion is below the model's median one
    (the scene's depths spread the expansions over a factor of 16, so a median off by a few
    percent of its value is still within a few percent of the ranks).
    """
    return float(np.mean(truth.expansion[truth.static] < motion.expansion_rate))


@pytest.mark.parametrize('noise', [0.1, 0.5])
def test_a_stream_recovers_rotation_foe_and_expansion_within_the_noise(noise):
    """Over a stream the model recovers rotation, FOE and expansion within the noise's limits."""
    # Each pair's fit starts from the previous one (test_one_noise_free_pair_is_fitted_exactly:
    # one pair's fit alone stops short), so the last pairs are at the noise's limit. No vector
    # of the moving blobs is an inlier.
    pairs = route([(TURN, AHEAD)] * 8, noise, blobs=BLOBS)
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    motions = [estimator.update(field) for field, _ in pairs]
    for motion, (field, truth) in list(zip(motions, pairs))[-2:]:
        assert motion.ok and motion.calibrated
        np.testing.assert_allclose(degrees(motion.rotation), degrees(truth.rotation),
                                   atol=ROTATION_DEG_PER_NOISE_PX * noise)
        assert motion.foe == pytest.approx(truth.foe, abs=FOE_PX_PER_NOISE_PX * noise)
        assert 0.45 < expansion_rank(motion, truth) < 0.55
        assert not motion.inliers[truth.blob].any()
        assert motion.inliers[truth.static].mean() > 0.95
        assert motion.noise_px == pytest.approx(noise, rel=0.2)


@pytest.mark.parametrize('noise, seed', [(0.1, 0), (0.1, 1), (0.5, 2), (1.0, 3)])
def test_one_pair_recovers_the_motion_well_enough_to_classify(noise, seed):
    """One pair alone: rotation within 0.1 deg, FOE within 1 deg of heading, blobs outliers."""
    # And each static point's expansion within a few percent of its truth.
    field, truth = pair(TURN, AHEAD, noise, seed, blobs=BLOBS)
    motion = fit(field)
    np.testing.assert_allclose(degrees(motion.rotation), degrees(truth.rotation),
                               atol=COARSE_ROTATION_DEG)
    assert math.dist(motion.foe, truth.foe) < COARSE_FOE_PX
    assert 0.45 < expansion_rank(motion, truth) < 0.55
    measured = ~np.isnan(motion.point_expansion)
    assert not measured[~truth.static].any()  # only inliers are measured
    assert measured[truth.static].mean() > 0.9
    relative = motion.point_expansion[measured] / truth.expansion[measured] - 1.0
    assert np.median(np.abs(relative)) < 0.05
    # Derotated, the right blob moves away from the FOE like a near static point; only its
    # 2 px across the line tells it apart, which at 1 px of noise a few vectors hide in.
    assert motion.inliers[truth.blob].mean() <= (0.05 if noise >= 1.0 else 0.0)
    assert motion.inliers[truth.static].mean() > 0.95
    assert motion.z_expansion > 50.0 and motion.z_yaw > 50.0  # approaching, turning right


def epipolar_residual_px(motion, field, foe):
    """(N,) each vector's derotated motion across the line from ``foe`` through it, px."""
    derotated = motion.derotated(field)
    offset = 0.5 * (field.prev_points + field.cur_points) - np.asarray(foe)
    unit = offset / np.hypot(*offset.T)[:, None]
    return derotated[:, 0] * unit[:, 1] - derotated[:, 1] * unit[:, 0]


@pytest.mark.parametrize('rotation_deg, translation', [
    ((0.3, 1.5, 0.2), AHEAD), ((0.0, -3.0, 0.0), (0.0, 0.0, 1.5)), ((1.0, 0.5, -0.5), AHEAD)])
def test_the_instantaneous_model_explains_an_exact_projection(rotation_deg, translation):
    """The true motion explains an exactly projected pair to within min_noise_px (0.1 px)."""
    # Every vector (depths 5-80 m, up to 3 deg and 1.5 m per pair) derotates onto its line
    # through the FOE: the instantaneous model's approximation is below any real noise.
    field, truth = pair(np.radians(rotation_deg), translation, 0.0)
    model = dataclasses.replace(fit(field), rotation=truth.rotation, foe=truth.foe)
    residual = epipolar_residual_px(model, field, truth.foe)
    assert np.abs(residual).max() < CameraMotionConfig().min_noise_px
    assert np.median(np.abs(residual)) < 0.005


@pytest.mark.xfail(reason='refine() stops as soon as the inlier set repeats, and after at most '
                          'REFINE_ROUNDS (4) alternations of rotation and FOE, before they have '
                          'converged: a noise-free exact pair is fitted with 0.03 deg of yaw '
                          'error, 4 px of FOE error and a noise of 0.16 px (the truth leaves '
                          'residuals under 0.03 px; without the early stop, 30 rounds reach '
                          '0.002 deg and 0.3 px). A joint Gauss-Newton or damped LM step was '
                          'tried and wandered on poorly determined FOEs (far scenery)',
                   strict=True)
def test_one_noise_free_pair_is_fitted_exactly():
    """A noise-free pair is fitted exactly: rotation 0.005 deg, FOE 0.5 px, noise the floor."""
    # The truth explains it to 0.03 px (test_the_instantaneous_model_explains_...).
    field, truth = pair(TURN, AHEAD, 0.0)
    motion = fit(field)
    np.testing.assert_allclose(degrees(motion.rotation), degrees(truth.rotation), atol=0.005)
    assert motion.foe == pytest.approx(truth.foe, abs=0.5)
    assert motion.noise_px == pytest.approx(CameraMotionConfig().min_noise_px)


@pytest.mark.parametrize('noise', [0.5, 1.0])
def test_noise_px_estimates_the_injected_noise(noise):
    """noise_px is the injected noise of one displacement component, within 20 %."""
    field, _ = pair(TURN, AHEAD, noise, seed=4)
    assert fit(field).noise_px == pytest.approx(noise, rel=0.2)


def test_noise_px_never_falls_below_the_floor():
    """A field without noise reports min_noise_px, the precision matches can have."""
    field, _ = pair(TURN, (0.0, 0.0, 0.0), 0.0)
    config = CameraMotionConfig(min_noise_px=0.05)
    assert fit(field, config=config).noise_px == pytest.approx(0.05)


@pytest.mark.parametrize('seed', [0, 1])
def test_far_scenery_expands_significantly(seed):
    """Scenery 1.5-5 km ahead (all vectors < 0.5 px, radial) has a z_expansion above 5."""
    # The standard error is sigma over the root of the cells; the FOE is the centre.
    points = scene_points(800, seed, depth_m=(1500.0, 5000.0))
    field, truth = pair((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.05, seed, points=points)
    assert field.magnitude.max() < 0.5
    motion = estimate_camera_motion(field)
    assert motion.ok and not motion.frozen
    assert motion.z_expansion > 5.0
    assert motion.expansion_rate > 0
    assert math.dist(motion.foe, (619.5, 189.5)) < 10.0
    assert np.abs(degrees(motion.rotation)).max() < 0.005


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_still_camera_with_moving_blobs_shows_no_expansion_and_no_turn(seed):
    """A still camera among two moving blobs: no significant expansion or yaw, no FOE."""
    field, truth = pair(noise_px=0.1, seed=seed, blobs=BLOBS)
    motion = fit(field)
    assert motion.ok
    assert abs(motion.z_expansion) < 3.0 and abs(motion.z_yaw) < 3.0
    assert np.abs(degrees(motion.rotation)).max() < 0.005
    assert motion.foe is None
    assert motion.inliers[truth.static].mean() > 0.95


@pytest.mark.parametrize('rotation_deg', [(0.2, -1.0, 0.1), (-0.5, 2.0, 0.0), (0.0, 0.0, 1.0)])
def test_a_pure_rotation_gives_the_rotation_and_no_expansion(rotation_deg):
    """Turning on the spot gives the rotation, no significant expansion and no FOE."""
    field, truth = pair(np.radians(rotation_deg), noise_px=0.1, seed=5)
    motion = fit(field)
    np.testing.assert_allclose(degrees(motion.rotation), rotation_deg,
                               atol=ROTATION_DEG_PER_NOISE_PX * 0.1)
    assert abs(motion.z_expansion) < 3.0
    assert motion.foe is None
    assert np.median(np.hypot(*motion.derotated(field).T)) < 3 * 0.1


def test_a_reversed_field_flips_rotation_and_expansion():
    """A reversed pair has rotation and expansion negated exactly, and the same FOE."""
    # The same midpoints with every vector negated.
    field, _ = pair(TURN, AHEAD, 0.2, seed=6, blobs=BLOBS)
    forward, backward = fit(field), fit(field.reversed())
    np.testing.assert_allclose(backward.rotation, -forward.rotation, rtol=1e-6, atol=1e-12)
    assert backward.expansion_rate == pytest.approx(-forward.expansion_rate, rel=1e-6)
    assert backward.z_expansion == pytest.approx(-forward.z_expansion, rel=1e-6)
    assert backward.foe == pytest.approx(forward.foe, abs=1e-6)
    np.testing.assert_array_equal(backward.inliers, forward.inliers)


def test_a_mirrored_field_flips_yaw_and_roll_and_keeps_pitch():
    """A mirrored pair has yaw and roll negated, pitch and expansion kept, the FOE mirrored."""
    # x -> width - 1 - x with the principal point on the centre column.
    field, _ = pair(TURN, AHEAD, 0.2, seed=7)
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    for _ in range(3):  # converged fits, so only the mirroring differs
        original = estimator.update(field)
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    for _ in range(3):
        mirrored = estimator.update(field.mirrored())
    np.testing.assert_allclose(degrees(mirrored.rotation),
                               degrees(original.rotation) * [1, -1, -1], atol=0.002)
    assert mirrored.expansion_rate == pytest.approx(original.expansion_rate, rel=0.01)
    assert mirrored.foe == pytest.approx((SIZE[0] - 1 - original.foe[0], original.foe[1]),
                                         abs=0.2)


def test_non_finite_vectors_are_no_inliers_and_the_arrays_keep_the_fields_length():
    """Non-finite vectors are no inliers with nan residuals; the arrays keep the field's length."""
    # The rest fit exactly as without them.
    field, _ = pair(TURN, AHEAD, 0.2, seed=8)
    bad_prev = np.float32([[np.nan, 5.0], [100.0, 100.0], [3e38, 5.0]])
    bad_cur = np.float32([[10.0, 5.0], [np.inf, 100.0], [-3e38, 5.0]])
    n = len(field) + 3
    broken = MotionField(np.vstack([bad_prev[:1], field.prev_points, bad_prev[1:]]),
                         np.vstack([bad_cur[:1], field.cur_points, bad_cur[1:]]),
                         np.zeros(n, np.int32), np.zeros(n, np.int32), SIZE)
    clean = fit(field)
    with np.errstate(over='ignore', invalid='ignore'):
        motion = fit(broken)
    for values in (motion.inliers, motion.radial_px, motion.epipolar_px, motion.point_expansion):
        assert values.shape == (n,)
    bad = np.r_[True, np.zeros(len(field), bool), True, True]
    assert not motion.inliers[bad].any()
    assert np.isnan(motion.radial_px[bad]).all() and np.isnan(motion.epipolar_px[bad]).all()
    assert np.isnan(motion.point_expansion[bad]).all()
    np.testing.assert_array_equal(motion.rotation, clean.rotation)
    np.testing.assert_array_equal(motion.inliers[~bad], clean.inliers)
    np.testing.assert_array_equal(motion.radial_px[~bad], clean.radial_px)


def test_too_few_vectors_give_no_model_with_arrays_of_the_fields_length():
    """Under min_inliers usable vectors (9 finite of 12) give TOO_FEW_VECTORS, arrays of 12."""
    field, _ = pair(TURN, AHEAD, 0.2, seed=9)
    small = field.select(np.arange(12))
    prev = small.prev_points.copy()
    prev[:3] = np.nan
    motion = fit(MotionField(prev, small.cur_points, small.distance, small.gap, SIZE))
    assert motion.status == TOO_FEW_VECTORS and not motion.ok
    assert motion.foe is None and motion.inliers.shape == (12,) and not motion.inliers.any()
    assert fit(field.select(np.arange(10))).status == OK
    with pytest.raises(ValueError, match='image size'):
        estimate_camera_motion(MotionField(field.prev_points, field.cur_points, field.distance,
                                           field.gap, (0, 0)))


def test_calibrated_and_assumed_intrinsics():
    """Without intrinsics the assumed_hfov_deg camera is used; yaw_px is the field's either way."""
    # The rotation in rad is then that camera's; with the field of view that makes the assumed
    # camera the true one, the assumed fit equals the calibrated one.
    rotation_deg = (0.3, 1.0, 0.0)
    field, _ = pair(np.radians(rotation_deg), noise_px=0.1, seed=10)
    calibrated = fit(field)
    assert calibrated.calibrated and calibrated.intrinsics == INTRINSICS
    np.testing.assert_allclose(degrees(calibrated.rotation), rotation_deg, atol=0.01)
    assumed = estimate_camera_motion(field)
    focal = 0.5 * SIZE[0] / math.tan(math.radians(40.0))
    assert not assumed.calibrated
    assert assumed.intrinsics == Intrinsics.assumed(SIZE, 80.0)
    assert assumed.intrinsics.fx == pytest.approx(focal)
    assert (assumed.intrinsics.cx, assumed.intrinsics.cy) == (619.5, 189.5)
    assert assumed.yaw_px == pytest.approx(calibrated.yaw_px, rel=0.02)
    assert assumed.pitch_px == pytest.approx(calibrated.pitch_px, rel=0.02)
    assert assumed.rotation[1] == pytest.approx(calibrated.rotation[1] * 700.0 / focal, rel=0.02)
    true_hfov = 2.0 * math.degrees(math.atan(620.0 / 700.0))
    exact = estimate_camera_motion(field, CameraMotionConfig(assumed_hfov_deg=true_hfov))
    np.testing.assert_allclose(exact.rotation, calibrated.rotation, atol=1e-9)


def test_intrinsics_from_a_matrix_and_their_checks():
    """from_matrix reads K (3x3 or 9 values); non-finite or non-positive focals are refused."""
    k = [[718.856, 0.0, 607.1928], [0.0, 718.856, 185.2157], [0.0, 0.0, 1.0]]
    expected = Intrinsics(718.856, 718.856, 607.1928, 185.2157)
    assert Intrinsics.from_matrix(k) == Intrinsics.from_matrix(np.ravel(k)) == expected
    for bad in ((0.0, 700.0, 1.0, 1.0), (700.0, -1.0, 1.0, 1.0), (math.nan, 700.0, 1.0, 1.0),
                (700.0, 700.0, math.inf, 1.0)):
        with pytest.raises(ValueError):
            Intrinsics(*bad)


def test_rotational_flow_and_the_per_pair_properties():
    """Rotational flow at the principal point, yaw_px, pitch_px and foe_inside's margins."""
    # The flow there is (-yaw, pitch) times the focal lengths; turning right, nose up > 0.
    motion = fit(pair(TURN, AHEAD, 0.1)[0])
    w = motion.rotation
    np.testing.assert_allclose(motion.rotational_flow([[INTRINSICS.cx, INTRINSICS.cy]]),
                               [[-w[1] * INTRINSICS.fx, w[0] * INTRINSICS.fy]])
    assert motion.yaw_px == pytest.approx(w[1] * INTRINSICS.fx) and motion.yaw_px > 0
    assert motion.pitch_px == pytest.approx(w[0] * INTRINSICS.fy) and motion.pitch_px > 0
    width, height = SIZE
    for foe, margin, inside in [((-0.1 * width, 10.0), 0.1, True), ((-0.1 * width - 1, 10.0),
                                0.1, False), ((width - 1 + 0.5 * width, height / 2), 0.5, True),
                                ((100.0, height - 1 + 0.21 * height), 0.2, False)]:
        assert dataclasses.replace(motion, foe=foe).foe_inside(margin) == inside
    assert not dataclasses.replace(motion, foe=None).foe_inside(10.0)


@pytest.mark.parametrize('focal_error', [0.1, -0.1])
def test_a_wrong_focal_length_misplaces_the_focal_flow_by_twice_its_error(focal_error):
    """
    Test ``focal_flow_px`` and ``misplaced_share``: what a wrong focal length leaves of a turn.

    Fitted with a focal length 1 + e times too short, an exact turn on the spot leaves each
    vector a residual of 1 - (1 + e)^-2 (about 2 e) times its focal flow (the fit holds the
    flow at the principal point), and the pair reads that share; with the right focal length,
    or driving (each static point's depth takes the misplacement up), it reads next to none.
    """
    turn = np.radians([0.5, 1.5, 0.1])
    field, _ = pair(turn, noise_px=0.0, seed=5)
    shrink = 1.0 + focal_error
    model = Intrinsics(INTRINSICS.fx / shrink, INTRINSICS.fy / shrink, INTRINSICS.cx,
                       INTRINSICS.cy)
    motion = estimate_camera_motion(field, intrinsics=model)
    flow = motion.focal_flow_px(0.5 * (field.prev_points + field.cur_points))
    residual = np.hypot(motion.epipolar_px, motion.radial_px)
    measured = flow > 1.0
    assert measured.mean() > 0.5
    share = abs(1.0 - shrink ** -2.0)
    np.testing.assert_allclose(residual[measured] / flow[measured], share, rtol=0.05)
    noisy = pair(turn, noise_px=0.1, seed=5)[0]
    assert estimate_camera_motion(noisy, intrinsics=model).misplaced_share == pytest.approx(
        share, rel=0.05)
    assert fit(noisy).misplaced_share < 0.1 * share
    driving = pair(turn, AHEAD, noise_px=0.1, seed=5)[0]
    assert estimate_camera_motion(driving, intrinsics=model).misplaced_share < 0.1 * share


def linked_speed_step(speeds, seed=11):
    """
    Measure expansion_change over two linked pairs driving straight ahead.

    Two pairs of the same points driving straight ahead, then (log ratio, its standard
    error, points) of expansion_change, and the truth's median log ratio.
    """
    points = scene_points(1500, seed, depth_m=(30.0, 80.0))
    (first, truth_a), (second, truth_b) = stream(
        [((0.0, 0.0, 0.0), (0.0, 0.0, speeds[0])), ((0.0, 0.0, 0.0), (0.0, 0.0, speeds[1]))],
        0.1, seed, points=points)
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    before, after = estimator.update(first), estimator.update(second)
    change = expansion_change(first.cur_points, before.point_expansion, second, after)
    common = np.intersect1d(truth_a.point_index, truth_b.point_index)
    by_point_a = dict(zip(truth_a.point_index, truth_a.expansion))
    by_point_b = dict(zip(truth_b.point_index, truth_b.expansion))
    truth = float(np.median([math.log(by_point_b[k] / by_point_a[k]) for k in common]))
    return change, truth


def test_expansion_change_of_a_speed_step_is_log_two():
    """The same points at double speed: expansion_change is the truth's log ratio (~log 2)."""
    # The ratio is 2 times the ratio of their depths (30-80 m, each 1.5 m nearer: within 0.05
    # of log 2); the median log ratio of the linked points is the truth's within 0.02.
    (change, standard_error, linked), truth = linked_speed_step((1.0, 2.0))
    assert abs(truth - math.log(2.0)) < 0.05
    assert change == pytest.approx(truth, abs=0.02)
    assert change == pytest.approx(math.log(2.0), abs=0.07)
    assert linked > 100 and standard_error < 0.01
    (steady, _, _), steady_truth = linked_speed_step((1.0, 1.0))
    assert steady == pytest.approx(steady_truth, abs=0.02) and abs(steady) < 0.05


def test_expansion_change_without_linked_points_says_nothing():
    """Unlinked vectors, or no measured expansion before, give no change, infinite error."""
    field, _ = pair((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.1, seed=12)
    motion = fit(field)
    far_ends = field.cur_points + np.float32([2000.0, 0.0])  # beyond the image
    change, standard_error, linked = expansion_change(far_ends, motion.point_expansion, field,
                                                      motion)
    assert (change, standard_error, linked) == (0.0, math.inf, 0)
    nothing = np.full(len(field), np.nan)
    assert expansion_change(field.prev_points, nothing, field, motion)[1] == math.inf


def overlay_drive(n, overlay, seed=13):
    return [field for field, _ in route(driving(n, seed=seed), 0.2, seed, overlay=overlay)]


def test_the_estimator_learns_an_overlay_and_then_ignores_it():
    """A still bottom row while driving is learnt after overlay_s of pairs, then ignored."""
    # learn_overlay is called for every pair, as the classifier does for moving pairs. Still
    # vectors pass as scenery at infinity, so most are inliers until the row's cells away from
    # the FOE (a quarter of the larger side from it: all but the middle four) are learnt: once
    # the decayed time of n pairs of span p, p (1 - d^n) / (1 - d) with d = exp(-p / overlay_s),
    # reaches overlay_s (1 - 1 / e). Then none of their vectors is an inlier.
    config = CameraMotionConfig()
    estimator = CameraMotionEstimator(config, INTRINSICS)
    pair_s = 0.04
    decay = math.exp(-pair_s / config.overlay_s)
    pairs = math.ceil(math.log(1.0 - config.overlay_s * (1.0 - math.exp(-1.0)) * (1.0 - decay)
                               / pair_s) / math.log(decay))
    assert pairs == 30  # overlay_s 1.2 s at 25 fps
    fields = overlay_drive(pairs + 5, overlay=300)
    motions = []
    for field in fields:
        motions.append(estimator.update(field))
        estimator.learn_overlay(motions[-1], pair_s)
    learnt = estimator.overlay.reshape(config.evidence_rows, config.evidence_cols)
    assert not learnt[:-1].any()
    assert learnt[-1].tolist() == [True, True, False, False, False, False, True, True]
    assert [m.overlay_cells for m in motions] == [0] * pairs + [4] * (len(fields) - pairs)

    def ignored(field):
        overlay = np.arange(len(field)) >= len(field) - 300
        middle = 0.5 * (field.prev_points[:, 0] + field.cur_points[:, 0])
        column = (middle * config.evidence_cols / SIZE[0]).astype(int)
        return overlay & np.isin(column, [0, 1, 6, 7])

    before, after = pairs - 1, len(fields) - 1
    assert motions[before].inliers[ignored(fields[before])].mean() > 0.5
    assert ignored(fields[after]).sum() > 100
    assert not motions[after].inliers[ignored(fields[after])].any()


def test_a_learnt_overlay_cell_that_starts_moving_is_taken_back():
    """Once the overlay goes and the scene moves in its cells, a few pairs take them back."""
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    for field in overlay_drive(40, overlay=300):
        estimator.learn_overlay(estimator.update(field), 0.04)
    assert estimator.overlay.any()
    for field in overlay_drive(5, overlay=0, seed=14):
        estimator.learn_overlay(estimator.update(field), 0.04)
    assert not estimator.overlay.any()


@pytest.mark.parametrize('fps', [12.5, 50.0])
def test_an_overlay_is_learnt_after_as_long_at_any_frame_rate(fps):
    """
    An overlay is learnt after as long at any frame rate.

    The same still bottom row is learnt after 30 pairs at 25 fps: at 50 fps after 60 pairs and
    not one sooner, at 12.5 fps after 15.
    """
    pairs = int(round(30 * fps / 25.0))
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    learnt = []
    for field in overlay_drive(pairs, overlay=300):
        estimator.learn_overlay(estimator.update(field), 1.0 / fps)
        learnt.append(bool(estimator.overlay.any()))
    assert learnt == [False] * (pairs - 1) + [True]


def test_a_pair_of_no_known_span_teaches_no_overlay():
    """A pair whose span is unknown (None, nan) or not positive teaches nothing."""
    estimator = CameraMotionEstimator(CameraMotionConfig(overlay_s=0.2), INTRINSICS)
    for field in overlay_drive(12, overlay=300):
        motion = estimator.update(field)
        for pair_s in (None, float('nan'), 0.0, -0.04):
            estimator.learn_overlay(motion, pair_s)
    assert not estimator.overlay.any()


def test_frozen_pairs_teach_no_overlay_and_a_new_size_resets():
    """Frozen pairs teach no overlay; a field of another image size forgets the learnt cells."""
    estimator = CameraMotionEstimator(CameraMotionConfig(overlay_s=0.2), INTRINSICS)
    fields = overlay_drive(3, overlay=300)
    still = frozen(fields[-1])
    for _ in range(20):
        motion = estimator.update(still)
        assert motion.frozen
        estimator.learn_overlay(motion, 0.04)
    assert not estimator.overlay.any()
    for field in overlay_drive(12, overlay=300):
        estimator.learn_overlay(estimator.update(field), 0.04)
    assert estimator.overlay.any()
    small = MotionField.from_displacements(np.float32([[10, 10]] * 20), np.zeros((20, 2)),
                                           image_size=(640, 480))
    estimator.update(small)
    assert not estimator.overlay.any()


def test_config_validation():
    """Out-of-range camera-model settings raise ValueError; every field has a description."""
    for bad in ({'evidence_rows': 0}, {'cell_vectors': 0.5}, {'min_noise_px': 0.0},
                {'inlier_sigmas': 11.0}, {'assumed_hfov_deg': 180.0}, {'min_inliers': 4},
                {'frozen_share': 1.5}, {'overlay_s': -1.0}, {'overlay_share': 0.4},
                {'evidence_cols': 2.5}):
        with pytest.raises(ValueError):
            dataclasses.replace(CameraMotionConfig(), **bad).validate()
        with pytest.raises(ValueError):
            estimate_camera_motion(pair(TURN, AHEAD)[0], CameraMotionConfig(**bad))
    for f in dataclasses.fields(CameraMotionConfig):
        assert f.metadata['description']


def test_points_at_back_projects_exactly():
    """The helper's scene: points_at puts a point where the first camera sees it."""
    pixels = np.array([[0.0, 0.0], [619.5, 189.5], [1239.0, 379.0]])
    points = points_at(pixels, [5.0, 10.0, 80.0])
    projected = points[:, :2] / points[:, 2:] * [INTRINSICS.fx, INTRINSICS.fy] + [
        INTRINSICS.cx, INTRINSICS.cy]
    np.testing.assert_allclose(projected, pixels, atol=1e-9)


@pytest.mark.parametrize('hfov_deg', [60.0, 110.0])
def test_a_turn_on_the_spot_with_an_assumed_focal_length_is_no_translation(hfov_deg):
    """
    A turn on the spot with an assumed focal length is no translation.

    A camera of a 60 or 110 deg field of view yawing 1 deg a pair without moving, estimated
    with the assumed 80 deg: the assumed focal length misplaces the turn's rotational flow,
    which the free depths take up as an expansion (z well over 5 in the fit); a rotation alone
    explains the field at the camera's own focal length, so the pair is fitted again there and
    has no translation (no FOE, z 0), and its yaw at the principal point is the camera's. The
    same camera driving 1 m a pair as it turns keeps its translation.
    """
    focal = 0.5 * SIZE[0] / math.tan(math.radians(0.5 * hfov_deg))
    camera = Intrinsics(focal, focal, INTRINSICS.cx, INTRINSICS.cy)
    yaw = math.radians(1.0)
    (field, _), = stream([((0.0, yaw, 0.0), (0.0, 0.0, 0.0))], intrinsics=camera)
    assumed = Intrinsics.assumed(SIZE, CameraMotionConfig().assumed_hfov_deg)
    problem = camera_motion._Problem(field, assumed, CameraMotionConfig().validate(), None)
    fitted = camera_motion._fit(field, problem, False, None)
    assert fitted.z_expansion > 5.0  # what the rotation's explanation undoes
    motion = estimate_camera_motion(field)
    assert motion.foe is None and motion.z_expansion == 0.0 and motion.translational_px == 0.0
    assert motion.intrinsics.fx == pytest.approx(focal, rel=0.03)  # fitted again at its own
    assert motion.nominal_intrinsics == assumed
    assert motion.yaw_px == pytest.approx(yaw * focal, rel=0.03)
    (driving_field, _), = stream([((0.0, yaw, 0.0), (0.0, 0.0, 1.0))], intrinsics=camera)
    driving = estimate_camera_motion(driving_field)
    assert driving.foe is not None and driving.z_expansion > 5.0
