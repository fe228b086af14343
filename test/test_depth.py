"""
Rough depth: classes by vector length, unknown cells, time to contact, colours.

Rough depth: classes ordered by vector length (after the camera model's rotation is taken
out), unknown cells, time to contact from the model's expansion, colours.
"""
import dataclasses

from conftest import KITTI, kitti_frames
from helpers import INTRINSICS, pair, points_at, SIZE as WIDE, stream
import numpy as np
import pytest
from syba_ros.core.camera_motion import CameraMotionEstimator, estimate_camera_motion, Intrinsics
from syba_ros.core.depth import DepthConfig, estimate_depth
from syba_ros.core.drawing import colorize_depth, depth_palette, overlay_depth
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.core.motion_field import MotionField

SIZE = (320, 160)


def cell_field(lengths, cell=32, per_cell=3):
    """Vectors pointing right, `per_cell` in each cell of the top row, of the given lengths."""
    points, uv = [], []
    for column, length in enumerate(lengths):
        for k in range(per_cell):
            points.append((column * cell + 8 + 6 * k, 10 + 5 * k))
            uv.append((length, 0.0))
    points, uv = np.float32(points), np.float32(uv)
    return MotionField.from_displacements(points, uv, image_size=SIZE)


def test_classes_increase_with_vector_length():
    """Without a camera motion the raw median length per cell gives its class by thresholds."""
    lengths = [0.5, 3.0, 7.0, 15.0, 40.0, 1.0, 12.0]
    result = estimate_depth(cell_field(lengths))
    assert result.n_classes == 5
    top_row = result.cell_classes[0, :len(lengths)]
    assert top_row.tolist() == [0, 1, 2, 3, 4, 0, 3]
    order = np.argsort(lengths, kind='stable')
    assert np.all(np.diff(top_row[order].astype(int)) >= 0)
    assert result.cell_magnitude[0, 4] == pytest.approx(40.0)


def test_classes_at_full_resolution_and_unknown_elsewhere():
    """Every pixel of a cell gets its class; cells without vectors are class 0 with nan length."""
    result = estimate_depth(cell_field([30.0]))
    assert result.classes.shape == (SIZE[1], SIZE[0]) and result.classes.dtype == np.uint8
    assert np.all(result.classes[:32, :32] == 4)
    assert np.all(result.classes[32:, :] == 0) and np.all(result.classes[:, 32:] == 0)
    assert np.isnan(result.cell_magnitude[1:, :]).all()


def test_a_cell_needs_enough_vectors():
    """A cell with fewer than min_vectors_per_cell vectors is unknown (class 0)."""
    sparse = estimate_depth(cell_field([30.0], per_cell=1))
    assert sparse.cell_classes[0, 0] == 0
    lenient = estimate_depth(cell_field([30.0], per_cell=1), DepthConfig(min_vectors_per_cell=1))
    assert lenient.cell_classes[0, 0] == 4


def test_a_length_equal_to_a_threshold_takes_the_nearer_class():
    """A median exactly at 2, 5, 10 or 20 px is class 1, 2, 3 or 4 (t_k <= median)."""
    result = estimate_depth(cell_field([2.0, 5.0, 10.0, 20.0]))
    assert result.cell_classes[0, :4].tolist() == [1, 2, 3, 4]


def test_the_median_of_an_even_count_is_the_mean_of_the_middle_two():
    """A cell of 3 and 12 px, or of 1, 3, 12 and 40 px, has the median 7.5 px (class 2)."""
    points = np.float32([[8, 10], [14, 15], [40, 10], [46, 15], [52, 20], [58, 25]])
    lengths = np.float32([3.0, 12.0, 1.0, 3.0, 12.0, 40.0])
    uv = np.stack([lengths, np.zeros_like(lengths)], axis=1)
    result = estimate_depth(MotionField.from_displacements(points, uv, image_size=SIZE))
    assert result.cell_magnitude[0, :2].tolist() == [7.5, 7.5]
    assert result.cell_classes[0, :2].tolist() == [2, 2]


def test_a_vector_counts_in_the_cell_of_its_current_point():
    """Vectors moving from one cell row into another give their length to the row they end in."""
    prev = np.float32([[8, 10], [14, 15], [20, 20], [72, 40], [78, 45]])
    uv = np.float32([[0, 40]] * 3 + [[0, -30]] * 2)  # the last two move up into row 0
    field = MotionField.from_displacements(prev + uv, uv, image_size=SIZE)
    result = estimate_depth(field)
    assert result.cell_magnitude[1, 0] == pytest.approx(40.0)  # current points y 50-60
    assert np.isnan(result.cell_magnitude[0, 0])  # where they came from
    assert result.cell_magnitude[0, 2] == pytest.approx(30.0)  # current y 10-15, from y 40-45
    assert np.isnan(result.cell_magnitude[1, 2])
    assert result.cell_classes[1, 0] == 4 and result.cell_classes[0, 2] == 4


def test_vectors_off_the_image_or_not_finite_paint_no_cell():
    """A vector ending outside the image (or NaN) is dropped, not clipped onto a border cell."""
    far = np.float32([[5000.0, 5000.0], [5001.0, 5000.0]])
    field = MotionField(far - 30.0, far, np.zeros(2, np.int32), np.zeros(2, np.int32), (320, 240))
    assert (estimate_depth(field).cell_classes == 0).all()
    nan = MotionField(np.float32([[np.nan, 10.0]]), np.float32([[20.0, 10.0]]),
                      np.zeros(1, np.int32), np.zeros(1, np.int32), (320, 240))
    assert (estimate_depth(nan).cell_classes == 0).all()


def test_colours_dark_blue_unknown_red_nearest():
    """The palette runs from dark blue (unknown/far) to red (nearest) in distinct colours."""
    palette = depth_palette(5)
    blue, green, red = palette[0].astype(int)
    assert blue >= 100 and green == 0 and red == 0
    blue, green, red = palette[-1].astype(int)
    assert red >= 200 and blue <= 40 and green <= 40
    assert len({tuple(c) for c in palette.tolist()}) == 5
    classes = np.array([[0, 4], [2, 1]], np.uint8)
    picture = colorize_depth(classes, 5)
    assert picture.shape == (2, 2, 3) and picture.dtype == np.uint8
    assert (picture[0, 1] == palette[4]).all()
    with pytest.raises(ValueError):
        colorize_depth(classes, 3)
    with pytest.raises(ValueError):
        depth_palette(0)


def test_overlay_matches_the_frame():
    """The overlay blends the classes over a frame of the map's size, and refuses another size."""
    result = estimate_depth(cell_field([30.0]))
    gray = np.full((SIZE[1], SIZE[0]), 128, np.uint8)
    overlay = overlay_depth(gray, result)
    assert overlay.shape == (SIZE[1], SIZE[0], 3)
    assert overlay[5, 5, 2] > overlay[5, 5, 0]  # red-tinted where near
    with pytest.raises(ValueError):
        overlay_depth(np.zeros((10, 10), np.uint8), result)


def test_config_validation():
    """Bad thresholds, cell sizes or types raise ValueError; so do a field without a size."""
    for bad in ({'thresholds_px': (5.0, 2.0)}, {'thresholds_px': ()}, {'cell_px': 2},
                {'min_vectors_per_cell': 0}, {'ttc_min_radius_px': -1.0},
                {'remove_rotation': 1}, {'thresholds_px': (2.0, 2.0)}):
        with pytest.raises(ValueError):
            dataclasses.replace(DepthConfig(), **bad).validate()
    for f in dataclasses.fields(DepthConfig):
        assert f.metadata['description']
    with pytest.raises(ValueError):
        estimate_depth(MotionField.empty())


def test_a_motion_of_another_field_is_refused():
    """A camera motion fitted on a field with another number of vectors raises ValueError."""
    field, _ = pair((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.1, seed=0)
    motion = estimate_camera_motion(field, intrinsics=INTRINSICS)
    with pytest.raises(ValueError, match='camera motion of'):
        estimate_depth(field.select(np.arange(len(field) - 1)), motion=motion)


# --- with the camera-motion model: rotation removed, time to contact ----------------------------

def parallax_scene():
    """Points on a grid: a near block (8 m) on the left, a far one (80 m) on the right."""
    xs, ys = np.meshgrid(np.arange(80.0, 400.0, 10.0), np.arange(40.0, 340.0, 10.0))
    near = np.stack([xs.ravel(), ys.ravel()], axis=1)
    far = near + [760.0, 0.0]  # x 840-1150
    return points_at(np.vstack([near, far]), np.r_[np.full(len(near), 8.0),
                                                   np.full(len(far), 80.0)])


def test_removing_the_rotation_makes_the_classes_follow_parallax():
    """Turning 3 deg while driving 1 m: raw lengths are all nearest; derotated, near > far."""
    # The turn moves every point by about fx * 3 deg = 37 px; the translation moves the near
    # block's points (TTC 7.5 pairs, 220-540 px from the FOE) by 29-72 px and the far block's
    # (TTC 79.5) by 3-7 px.
    field, truth = pair(np.radians([0.0, 3.0, 0.0]), (0.0, 0.0, 1.0), 0.1, seed=1,
                        points=parallax_scene())
    motion = estimate_camera_motion(field, intrinsics=INTRINSICS)
    derotated = estimate_depth(field, motion=motion)
    raw = estimate_depth(field, DepthConfig(remove_rotation=False), motion=motion)
    without = estimate_depth(field)
    # cells by current point: the turn moved both blocks about 37 px left
    near, far = np.s_[1:11, 1:9], np.s_[1:11, 26:34]  # x 32-288 and 832-1088, y 32-352
    assert (derotated.cell_classes[near] == 4).all()
    assert derotated.cell_classes[far].max() <= 2
    assert (raw.cell_classes[near] == 4).all() and (raw.cell_classes[far] == 4).all()
    np.testing.assert_array_equal(raw.cell_classes, without.cell_classes)


def test_forward_motion_past_one_sided_scenery_keeps_its_depth_order():
    """Driving past near buildings on one side only: removing the rotation keeps near > far."""
    # 1 m forward past buildings on the right (8 m) and far scenery (40 m), with only a little
    # far scenery on the left (6 % of the vectors): the median vector is a long expansion to the
    # right, which a shared-motion rule would have taken for a turn.
    rng = np.random.default_rng(3)
    foe = np.float32([320.0, 180.0])
    near = rng.uniform((480, 20), (560, 340), (400, 2))
    far = np.vstack([rng.uniform((360, 20), (460, 340), (200, 2)),
                     rng.uniform((80, 20), (200, 340), (40, 2))])
    prev = np.float32(np.vstack([near, far]))
    depth = np.r_[np.full(len(near), 8.0), np.full(len(far), 40.0)].astype(np.float32)
    cur = foe + (prev - foe) * (depth / (depth - 1.0))[:, None]
    field = MotionField(prev, cur, np.zeros(len(prev), np.int32), np.zeros(len(prev), np.int32),
                        (640, 360))
    assert np.median(field.displacement[:, 0]) > 10.0
    motion = estimate_camera_motion(field)
    assert np.degrees(np.abs(motion.rotation)).max() < 0.05
    classes = estimate_depth(field, motion=motion).cell_classes
    near_cells = classes[5:9, 16:17].ravel()  # x 512-544, inside the near block
    far_cells = classes[5:9, 12:14].ravel()  # x 384-448
    assert near_cells.min() == 4 and far_cells.max() <= 1


def panel_stream(pairs=8, noise=0.1):
    """Fronto-parallel panels 128 px wide at different depths, driving ahead with a slight turn."""
    depths = np.array([10.0, 25.0, 15.0, 40.0, 12.0, 30.0, 20.0, 50.0, 18.0, 35.0])
    xs, ys = np.meshgrid(np.arange(4.0, WIDE[0], 8.0), np.arange(4.0, WIDE[1], 8.0))
    pixels = np.stack([xs.ravel(), ys.ravel()], axis=1)
    points = points_at(pixels, depths[(pixels[:, 0] // 128).astype(int)])
    motion = (np.radians([0.1, 0.5, 0.05]), (0.05, 0.0, 1.0))
    return stream([motion] * pairs, noise, 2, points=points)


def test_time_to_contact_per_cell_matches_the_truth():
    """Each cell's time to contact is its points' depth / forward speed, within the noise."""
    noise = 0.1
    pairs = panel_stream(noise=noise)
    estimator = CameraMotionEstimator(intrinsics=INTRINSICS)
    for field, _ in pairs:
        motion = estimator.update(field)
    field, truth = pairs[-1]  # the model converged over the stream (its prior)
    config = DepthConfig()
    result = estimate_depth(field, config, period_s=0.1, motion=motion)
    rows, cols = result.ttc_frames.shape
    cell = ((field.cur_points[:, 1] // config.cell_px).astype(int) * cols
            + (field.cur_points[:, 0] // config.cell_px).astype(int))
    middle = 0.5 * (field.prev_points + field.cur_points)
    radial_px = truth.expansion * np.hypot(*(middle - np.float32(truth.foe)).T)
    errors, limits = [], []
    for index in range(rows * cols):
        mine = (cell == index) & truth.static
        # the truth's depths are from the mid-pair camera, the TTC from the current frame
        ttc, estimate = truth.ttc_pairs[mine] - 0.5, result.ttc_frames.flat[index]
        # one panel per cell (the truths alike), and known
        if mine.sum() < 4 or np.ptp(ttc) > 0.01 * np.median(ttc) or np.isnan(estimate):
            continue
        # a point's relative error is noise / its radial motion; a median of n has 1.25 / sqrt(n)
        # of that; 4 standard errors, and 1 % for the model's own error
        limits.append(4 * 1.2533 * noise / np.median(radial_px[mine]) / np.sqrt(mine.sum())
                      + 0.01)
        errors.append(estimate / np.median(ttc) - 1.0)
    assert len(errors) > 100
    assert (np.abs(errors) < limits).all()
    assert np.median(np.abs(errors)) < 0.01
    assert result.min_ttc_frames == pytest.approx(np.nanmin(result.ttc_frames))
    assert result.focus_of_expansion == motion.foe


def test_ttc_seconds_are_ttc_frames_times_the_period():
    """ttc_s is ttc_frames times period_s, nan where unknown; without a period it is None."""
    pairs = panel_stream(pairs=2)
    field, _ = pairs[-1]
    motion = estimate_camera_motion(field, intrinsics=INTRINSICS)
    timed = estimate_depth(field, period_s=0.25, motion=motion)
    known = ~np.isnan(timed.ttc_frames)
    assert known.sum() > 100
    np.testing.assert_allclose(timed.ttc_s[known], 0.25 * timed.ttc_frames[known], rtol=1e-6)
    assert np.isnan(timed.ttc_s[~known]).all()
    assert estimate_depth(field, motion=motion).ttc_s is None


def radial_field(foe, ttc, size=(640, 360), step=24):
    """Return an exact expansion about foe: each current point is ttc frames from contact."""
    xs, ys = np.meshgrid(np.arange(8, size[0], step), np.arange(8, size[1], step))
    cur = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float32)
    prev = np.float32(foe) + (cur - np.float32(foe)) / np.float32(1 + 1 / ttc)
    n = len(cur)
    return MotionField(prev, cur, np.zeros(n, np.int32), np.zeros(n, np.int32), size)


CENTRE = (319.5, 179.5)  # of a 640 x 360 image


def test_time_to_contact_of_an_exact_expansion():
    """
    Time to contact of an exact expansion.

    An exact expansion of TTC 12 frames from its current points gives 12 frames (the model
    measures a vector's expansion about its midpoint, d / x_mid = 2 / (2 ttc + 1), and the
    depth stage turns that back into frames from the current one).
    """
    # The FOE is the principal point: a rotation's flow is a shift plus a radial flow about it,
    # so an equal-depth expansion about another point is, to the model, a rotation plus an
    # expansion about the principal point with depths that vary (an exact ambiguity).
    field = radial_field(CENTRE, ttc=12.0)
    motion = estimate_camera_motion(field)
    result = estimate_depth(field, period_s=0.1, motion=motion)
    assert result.focus_of_expansion == pytest.approx(CENTRE, abs=0.5)
    known = ~np.isnan(result.ttc_frames)
    assert known.sum() > 100
    np.testing.assert_allclose(result.ttc_frames[known], 12.0, rtol=0.01)
    np.testing.assert_allclose(result.ttc_s[known], 1.2, rtol=0.01)
    assert result.min_ttc_frames == pytest.approx(12.0, rel=0.01)
    # cells near the FOE have short vectors and no time to contact
    assert np.isnan(result.ttc_frames[170 // 32, 300 // 32])


def test_time_to_contact_ignores_vectors_near_the_focus():
    """Vectors within ttc_min_radius_px of the FOE give no time to contact; with 0 px they do."""
    # With 50 px the cell beside the FOE (all its vectors within 45 px of it) has none.
    field = radial_field(CENTRE, ttc=12.0, step=8)
    motion = estimate_camera_motion(field)
    cell = 170 // 32, 300 // 32  # x 288-320, y 160-192
    near = estimate_depth(field, DepthConfig(ttc_min_radius_px=0.0), motion=motion)
    assert near.ttc_frames[cell] == pytest.approx(12.0, rel=0.05)
    far_only = estimate_depth(field, DepthConfig(ttc_min_radius_px=50.0), motion=motion)
    assert np.isnan(far_only.ttc_frames[cell])
    assert far_only.ttc_frames[0, 0] == pytest.approx(12.0, rel=0.01)  # 300 px out: kept


def test_no_motion_or_no_focus_gives_no_time_to_contact():
    """Without a motion, with a pure turn (FOE None) or a contraction, every TTC is nan."""
    expansion = radial_field(CENTRE, ttc=12.0)
    turn, _ = pair(np.radians([0.0, 1.0, 0.0]), (0.0, 0.0, 0.0), 0.1, seed=3)
    turn_motion = estimate_camera_motion(turn, intrinsics=INTRINSICS)
    assert turn_motion.ok and turn_motion.foe is None
    contraction = expansion.reversed()
    cases = [(expansion, None), (turn, turn_motion),
             (contraction, estimate_camera_motion(contraction))]
    for field, motion in cases:
        result = estimate_depth(field, period_s=0.1, motion=motion)
        assert np.isnan(result.ttc_frames).all() and np.isnan(result.ttc_s).all()
        assert np.isnan(result.min_ttc_frames)
    assert estimate_depth(expansion).focus_of_expansion is None
    assert estimate_depth(turn, motion=turn_motion).focus_of_expansion is None


def test_real_kitti_forward_pair_expands_about_the_middle():
    """A KITTI forward pair: the model's FOE near the middle, a plausible TTC, near classes."""
    estimator = MotionFieldEstimator()
    previous, current = kitti_frames('seqA_straight', 5, 2)
    estimator.push(previous)
    field = estimator.push(current)
    calib = KITTI / 'seqA_straight' / 'calib.txt'
    p0 = np.array(calib.read_text().split()[:12], np.float64).reshape(3, 4)
    motion = estimate_camera_motion(field, intrinsics=Intrinsics.from_matrix(p0[:, :3]))
    result = estimate_depth(field, period_s=0.1, motion=motion)
    x, y = result.focus_of_expansion
    width, height = field.image_size
    assert 0.35 * width < x < 0.65 * width and 0.2 * height < y < 0.8 * height
    assert 1.0 < result.min_ttc_frames < 100.0  # ~12 m/s past parked cars a few metres away
    assert result.classes.max() >= 3  # the nearby cars and trees are near classes
