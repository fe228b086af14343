"""Rough depth: classes ordered by vector length, unknown cells, time to contact, colours."""
import dataclasses

import numpy as np
import pytest

from conftest import kitti_frames
from syba_ros.core.depth import (DepthConfig, colorize_depth, common_motion, depth_palette,
                                 estimate_depth, focus_of_expansion, overlay_depth)
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.core.motion_field import MotionField

SIZE = (320, 160)
RAW_LENGTHS = DepthConfig(remove_common_motion=False)  # these fields all point one way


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
    lengths = [0.5, 3.0, 7.0, 15.0, 40.0, 1.0, 12.0]
    result = estimate_depth(cell_field(lengths), RAW_LENGTHS)
    assert result.n_classes == 5
    top_row = result.cell_classes[0, :len(lengths)]
    assert top_row.tolist() == [0, 1, 2, 3, 4, 0, 3]
    order = np.argsort(lengths, kind='stable')
    assert np.all(np.diff(top_row[order].astype(int)) >= 0)
    assert result.cell_magnitude[0, 4] == pytest.approx(40.0)


def test_classes_at_full_resolution_and_unknown_elsewhere():
    result = estimate_depth(cell_field([30.0]), RAW_LENGTHS)
    assert result.classes.shape == (SIZE[1], SIZE[0]) and result.classes.dtype == np.uint8
    assert np.all(result.classes[:32, :32] == 4)
    assert np.all(result.classes[32:, :] == 0) and np.all(result.classes[:, 32:] == 0)
    assert np.isnan(result.cell_magnitude[1:, :]).all()


def test_a_cell_needs_enough_vectors():
    sparse = estimate_depth(cell_field([30.0], per_cell=1), RAW_LENGTHS)
    assert sparse.cell_classes[0, 0] == 0
    lenient = estimate_depth(cell_field([30.0], per_cell=1),
                             DepthConfig(min_vectors_per_cell=1, remove_common_motion=False))
    assert lenient.cell_classes[0, 0] == 4


def test_a_turn_shared_flow_is_not_depth():
    # A pan of 30 px everywhere plus parallax: 0.5 px in the first cells, 25 px in the last.
    parallax = [0.5, 0.5, 0.5, 0.5, 0.5, 25.0, 25.0]
    turning = cell_field([30.0 + p for p in parallax])
    classes = estimate_depth(turning).cell_classes[0, :len(parallax)]
    assert classes.tolist() == [0, 0, 0, 0, 0, 4, 4]
    raw = estimate_depth(turning, RAW_LENGTHS).cell_classes[0, :len(parallax)]
    assert raw.tolist() == [4] * len(parallax)  # what the paper's raw lengths would say


def test_forward_motion_past_one_sided_scenery_keeps_its_depth_order():
    """Driving 1 m forward past buildings on the right (near, 8 m) and far scenery (40 m),
    with only a little far scenery on the left (6 % of the vectors): the field's median vector
    is a long expansion to the right, not a rotation. The halves move apart, so nothing horizontal is removed and
    the near cells stay nearest and the far ones far."""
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
    assert common_motion(field)[0] == 0.0
    classes = estimate_depth(field).cell_classes
    near_cells = classes[5:9, 16:17].ravel()  # x 512-544, inside the near block
    far_cells = classes[5:9, 12:14].ravel()  # x 384-448
    assert near_cells.min() == 4 and far_cells.max() <= 1


def test_common_motion_is_what_both_halves_share():
    """Per axis the smaller of the halves' median displacements when they agree in sign, else
    nothing; nothing either when a half holds under a tenth of the vectors."""
    prev = np.float32([[50, 50], [60, 60], [70, 70], [250, 50], [260, 60], [270, 70]])
    uv = np.float32([[-30, 2], [-30, 2], [-30, 2], [-40, -3], [-40, -3], [-40, -3]])
    field = MotionField.from_displacements(prev + uv, uv, image_size=SIZE)
    np.testing.assert_allclose(common_motion(field), [-30.0, 0.0])
    left_only = MotionField.from_displacements(prev[:3] + uv[:3], uv[:3], image_size=SIZE)
    np.testing.assert_array_equal(common_motion(left_only), [0.0, 0.0])
    np.testing.assert_array_equal(common_motion(MotionField.empty(SIZE)), [0.0, 0.0])


def test_a_sparse_half_cannot_vote_for_what_the_halves_share():
    """40 vectors panning left on the left and three on the right that happen to point the
    same way: three of 43 cannot speak for their half, so nothing is removed; with twelve on
    the right (23 %) the halves agree and the shared 30 px go."""
    def field_with(right_count):
        xs, ys = np.meshgrid(np.arange(10.0, 110.0, 10.0), np.arange(10.0, 130.0, 30.0))
        left = np.stack([xs.ravel(), ys.ravel()], axis=1)
        right = np.stack([np.linspace(250, 300, right_count), np.full(right_count, 60.0)], 1)
        cur = np.vstack([left, right]).astype(np.float32)
        uv = np.float32([[-30.0, 0.0]] * len(left) + [[-42.0, 0.0]] * right_count)
        return MotionField.from_displacements(cur, uv, image_size=SIZE)

    np.testing.assert_array_equal(common_motion(field_with(3)), [0.0, 0.0])
    np.testing.assert_allclose(common_motion(field_with(12)), [-30.0, 0.0])


def radial_field(foe, ttc, size=(640, 360), step=24):
    """An expansion about foe where every point's time to contact is ttc frames; the current
    points (where the detector found them) lie on a grid inside the image."""
    xs, ys = np.meshgrid(np.arange(8, size[0], step), np.arange(8, size[1], step))
    cur = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float32)
    prev = np.float32(foe) + (cur - np.float32(foe)) / np.float32(1 + 1 / ttc)
    n = len(cur)
    return MotionField(prev, cur, np.zeros(n, np.int32), np.zeros(n, np.int32), size)


def test_time_to_contact_of_an_exact_expansion():
    field = radial_field((300.0, 170.0), ttc=12.0)
    result = estimate_depth(field, period_s=0.1)
    assert result.focus_of_expansion == pytest.approx((300.0, 170.0), abs=0.5)
    known = ~np.isnan(result.ttc_frames)
    assert known.sum() > 100
    assert np.allclose(result.ttc_frames[known], 12.0, rtol=0.01)
    assert np.allclose(result.ttc_s[known], 1.2, rtol=0.01)
    assert result.min_ttc_frames == pytest.approx(12.0, rel=0.01)
    # cells near the FOE have short vectors and no time to contact
    assert np.isnan(result.ttc_frames[170 // 32, 300 // 32])


def test_no_focus_of_expansion_for_a_pan_or_a_contraction():
    points = radial_field((300, 170), 12.0).cur_points
    pan = MotionField.from_displacements(points, np.tile(np.float32([-8.0, 0.0]), (len(points), 1)),
                                         image_size=(640, 360))
    contraction = radial_field((300.0, 170.0), ttc=12.0).reversed()
    for field in (pan, contraction):
        assert focus_of_expansion(field, DepthConfig()) is None
        result = estimate_depth(field, period_s=0.1)
        assert result.focus_of_expansion is None
        assert np.isnan(result.ttc_frames).all() and np.isnan(result.min_ttc_frames)


def test_without_a_period_there_are_no_seconds():
    assert estimate_depth(radial_field((300.0, 170.0), 12.0)).ttc_s is None


def test_real_kitti_forward_pair_expands_about_the_middle():
    estimator = MotionFieldEstimator()
    previous, current = kitti_frames('seqA_straight', 5, 2)
    estimator.push(previous)
    field = estimator.push(current)
    result = estimate_depth(field, period_s=0.1)
    x, y = result.focus_of_expansion
    width, height = field.image_size
    assert 0.35 * width < x < 0.65 * width and 0.2 * height < y < 0.8 * height
    assert 1.0 < result.min_ttc_frames < 100.0  # ~12 m/s past parked cars a few metres away
    assert result.classes.max() >= 3  # the nearby cars and trees are near classes


def test_colours_dark_blue_unknown_red_nearest():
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


def test_overlay_matches_the_frame():
    result = estimate_depth(cell_field([30.0]), RAW_LENGTHS)
    gray = np.full((SIZE[1], SIZE[0]), 128, np.uint8)
    overlay = overlay_depth(gray, result)
    assert overlay.shape == (SIZE[1], SIZE[0], 3)
    assert overlay[5, 5, 2] > overlay[5, 5, 0]  # red-tinted where near
    with pytest.raises(ValueError):
        overlay_depth(np.zeros((10, 10), np.uint8), result)


def test_config_validation():
    for bad in (dict(thresholds_px=(5.0, 2.0)), dict(thresholds_px=()), dict(cell_px=2),
                dict(foe_min_expanding=0.2)):
        with pytest.raises(ValueError):
            dataclasses.replace(DepthConfig(), **bad).validate()
    for f in dataclasses.fields(DepthConfig):
        assert f.metadata['description']
    with pytest.raises(ValueError):
        estimate_depth(MotionField.empty())


def test_vectors_off_the_image_or_not_finite_paint_no_cell():
    """A vector whose end lies outside the image (or is NaN) is dropped, not clipped onto a
    border cell."""
    far = np.float32([[5000.0, 5000.0], [5001.0, 5000.0]])
    field = MotionField(far - 30.0, far, np.zeros(2, np.int32), np.zeros(2, np.int32), (320, 240))
    assert (estimate_depth(field).cell_classes == 0).all()
    nan = MotionField(np.float32([[np.nan, 10.0]]), np.float32([[20.0, 10.0]]),
                      np.zeros(1, np.int32), np.zeros(1, np.int32), (320, 240))
    assert (estimate_depth(nan).cell_classes == 0).all()


def test_a_length_equal_to_a_threshold_takes_the_nearer_class():
    """Class k holds thresholds_px[k-1] <= median < thresholds_px[k]: a median exactly at
    2, 5, 10 or 20 px is class 1, 2, 3 or 4."""
    result = estimate_depth(cell_field([2.0, 5.0, 10.0, 20.0]), RAW_LENGTHS)
    assert result.cell_classes[0, :4].tolist() == [1, 2, 3, 4]


def test_the_median_of_an_even_count_is_the_mean_of_the_middle_two():
    """A cell's length is the median of its vectors: of 3 and 12 px that is 7.5 (class 2, as
    5 <= 7.5 < 10), of 1, 3, 12 and 40 px also 7.5."""
    points = np.float32([[8, 10], [14, 15], [40, 10], [46, 15], [52, 20], [58, 25]])
    lengths = np.float32([3.0, 12.0, 1.0, 3.0, 12.0, 40.0])
    uv = np.stack([lengths, np.zeros_like(lengths)], axis=1)
    result = estimate_depth(MotionField.from_displacements(points, uv, image_size=SIZE),
                            RAW_LENGTHS)
    assert result.cell_magnitude[0, :2].tolist() == [7.5, 7.5]
    assert result.cell_classes[0, :2].tolist() == [2, 2]


def test_time_to_contact_ignores_vectors_near_the_focus():
    """Vectors closer than ttc_min_radius_px to the FOE give no time to contact: with 50 px
    the cell holding the FOE (all its vectors within 30 px) has none; with 0 px it has one."""
    field = radial_field((300.0, 170.0), ttc=12.0, step=8)
    cell = 170 // 32, 300 // 32
    near = estimate_depth(field, DepthConfig(ttc_min_radius_px=0.0))
    assert near.ttc_frames[cell] == pytest.approx(12.0, rel=0.05)
    far_only = estimate_depth(field, DepthConfig(ttc_min_radius_px=50.0))
    assert np.isnan(far_only.ttc_frames[cell])
    assert far_only.ttc_frames[0, 0] == pytest.approx(12.0, rel=0.01)  # 300 px out: kept


def expansion_with_stray_vectors(share, seed, foe=(300.0, 170.0), size=(640, 360)):
    """radial_field's exact expansion (time to contact 12 frames) plus `share` as many
    mismatches: 3-15 px vectors in random directions at random places."""
    field = radial_field(foe, 12.0, size)
    rng = np.random.default_rng(seed)
    n = int(share * len(field))
    cur = rng.uniform((0, 0), size, (n, 2))
    angle, length = rng.uniform(0, 2 * np.pi, n), rng.uniform(3.0, 15.0, n)
    prev = cur - np.stack([np.cos(angle), np.sin(angle)], axis=1) * length[:, None]
    prev = np.vstack([field.prev_points, prev]).astype(np.float32)
    cur = np.vstack([field.cur_points, cur]).astype(np.float32)
    return MotionField(prev, cur, np.zeros(len(cur), np.int32), np.zeros(len(cur), np.int32),
                       size)


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_stray_vectors_do_not_move_the_focus_of_expansion(seed):
    """The refits drop lines beyond 3x the median line distance: 20 % mismatched vectors
    leave the FOE of an exact expansion where it is (within 0.5 px)."""
    field = expansion_with_stray_vectors(0.2, seed)
    assert focus_of_expansion(field, DepthConfig()) == pytest.approx((300.0, 170.0), abs=0.5)


def test_sub_threshold_vectors_take_no_part_in_the_focus_of_expansion():
    """Only vectors at least thresholds_px[0] long define the FOE: adding twice as many
    1-1.9 px jitter vectors (random directions) leaves the FOE exactly where the expansion
    alone puts it; with a first threshold of 0.5 px they count, and the FOE moves or goes."""
    expansion = radial_field((300.0, 170.0), 12.0)
    keep = expansion.magnitude >= 2.0
    expansion = expansion.select(keep)  # the expansion's own short vectors near the FOE out
    rng = np.random.default_rng(5)
    n = 2 * len(expansion)
    cur = rng.uniform((0, 0), (640, 360), (n, 2))
    angle, length = rng.uniform(0, 2 * np.pi, n), rng.uniform(1.0, 1.9, n)
    prev = cur - np.stack([np.cos(angle), np.sin(angle)], axis=1) * length[:, None]
    field = MotionField(np.vstack([expansion.prev_points, prev]).astype(np.float32),
                        np.vstack([expansion.cur_points, cur]).astype(np.float32),
                        np.zeros(len(expansion) + n, np.int32),
                        np.zeros(len(expansion) + n, np.int32), (640, 360))
    alone = focus_of_expansion(expansion, DepthConfig())
    assert alone == pytest.approx((300.0, 170.0), abs=0.01)
    assert focus_of_expansion(field, DepthConfig()) == pytest.approx(alone, abs=1e-6)
    lower = focus_of_expansion(field, DepthConfig(thresholds_px=(0.5, 5.0, 10.0, 20.0)))
    assert lower is None or lower != pytest.approx(alone, abs=0.5)


@pytest.mark.parametrize('foe, found', [
    ((300.0, 359 + 170.0), True),  # below the image by 0.47 of its height
    ((300.0, 359 + 200.0), False),  # 0.56 of its height (but only 0.31 of its width)
    ((300.0, -170.0), True),
    ((300.0, -200.0), False),
    ((639 + 300.0, 170.0), True),  # beside it by 0.47 of its width
    ((639 + 340.0, 170.0), False),
])
def test_the_focus_may_lie_outside_the_image_by_foe_margin_of_its_size(foe, found):
    """foe_margin (0.5) is a fraction of the image's width horizontally and of its height
    vertically: 640x360 lets the FOE lie up to 320 px beside it and 180 px above or below."""
    field = radial_field(foe, 12.0)
    result = focus_of_expansion(field, DepthConfig())
    if found:
        assert result == pytest.approx(foe, abs=0.5)
    else:
        assert result is None


def test_a_vector_counts_in_the_cell_of_its_current_point():
    """Cells take their vectors by the current point: vectors moving 40 px straight down
    from the top row of cells into the second give the second row its length, not the first."""
    prev = np.float32([[8, 10], [14, 15], [20, 20], [72, 40], [78, 45]])
    uv = np.float32([[0, 40]] * 3 + [[0, -30]] * 2)  # the last two move up into row 0
    field = MotionField.from_displacements(prev + uv, uv, image_size=SIZE)
    result = estimate_depth(field, RAW_LENGTHS)
    assert result.cell_magnitude[1, 0] == pytest.approx(40.0)  # current points y 50-60
    assert np.isnan(result.cell_magnitude[0, 0])  # where they came from
    assert result.cell_magnitude[0, 2] == pytest.approx(30.0)  # current y 10-15, from y 40-45
    assert np.isnan(result.cell_magnitude[1, 2])
    assert result.cell_classes[1, 0] == 4 and result.cell_classes[0, 2] == 4
