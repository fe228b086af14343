"""
The paper's Table 1 (method table1) on closed-form fields and real KITTI pairs.

The paper's Table 1 (method table1): the halves' orientation histograms on closed-form
fields, stationary/uncertain, its abrupt-motion rules, and real KITTI pairs.
"""
import dataclasses
import math

from conftest import kitti_frames
import numpy as np
import pytest
from syba_ros.core.ego_motion import classify, EgoMotionClassifier, EgoMotionConfig, MOTIONS
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.core.motion_field import MotionField, orientation_deg
from syba_ros.core.table1 import (circular_mean_deg, decide, half_histograms, histogram_peak_deg,
                                  pooled, sector_share, Table1Config, wrap_deg)

SIZE = (1240, 380)  # a driving camera's wide frame, as KITTI's
T1 = EgoMotionConfig(method='table1')


def grid_points(step=20):
    xs, ys = np.meshgrid(np.arange(10, SIZE[0], step), np.arange(10, SIZE[1], step))
    return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float32)


def field_of(displacement, points=None, noise=0.3, seed=0):
    """Return a field with the given (N, 2) displacements (or one for all) plus Gaussian noise."""
    points = grid_points() if points is None else points
    rng = np.random.default_rng(seed)
    uv = np.broadcast_to(np.asarray(displacement, np.float32), points.shape)
    uv = uv + rng.normal(0.0, noise, points.shape).astype(np.float32)
    return MotionField.from_displacements(points + uv, uv, image_size=SIZE)


def expansion(rate, centre=(620, 190)):
    """Vectors leaving `centre` (rate > 0: approaching) or converging on it (rate < 0)."""
    points = grid_points()
    return field_of(rate * (points - np.float32(centre)), points)


@pytest.mark.parametrize('displacement, motion', [
    ((-6.0, 0.0), 'pan_right'),  # right turn: everything moves left
    ((6.0, 0.0), 'pan_left'),
    ((-6.0, 2.0), 'pan_right'),  # a turn on a slope: still both peaks near -90
])
def test_table_1_pans(displacement, motion):
    """Uniform pans give their Table-1 row with both peaks at the vectors' orientation."""
    result = classify(field_of(displacement), T1)
    assert result.motion == motion
    assert result.confidence > 0.9
    expected = math.degrees(math.atan2(displacement[0], -displacement[1]))
    assert result.left_peak_deg == pytest.approx(expected, abs=5)
    assert result.right_peak_deg == pytest.approx(expected, abs=5)


def test_table_1_approaching_and_receding():
    """An expansion about the centre is approaching (peaks -90, +90), a contraction receding."""
    approaching = classify(expansion(0.05), T1)
    assert approaching.motion == 'approaching'
    assert abs(approaching.left_peak_deg + 90) < 45 and abs(approaching.right_peak_deg - 90) < 45
    receding = classify(expansion(-0.05), T1)
    assert receding.motion == 'receding'
    assert abs(receding.left_peak_deg - 90) < 45 and abs(receding.right_peak_deg + 90) < 45
    assert approaching.confidence > 0.6 and receding.confidence > 0.6


@pytest.mark.parametrize('rate, cx, cy', [(0.01, 620.0, 190.0), (0.2, 500.0, 110.0),
                                          (0.05, 740.0, 270.0), (0.12, 560.0, 250.0)])
def test_exact_variants_of_an_expansion(rate, cx, cy):
    """Mirroring keeps approaching; reversing the pair order makes it receding."""
    field = expansion(rate, (cx, cy))
    assert classify(field, T1).motion == 'approaching'
    assert classify(field.mirrored(), T1).motion == 'approaching'
    assert classify(field.reversed(), T1).motion == 'receding'
    assert classify(field.reversed().mirrored(), T1).motion == 'receding'


def test_mirrored_and_reversed_pans_swap():
    """Mirroring or reversing a pan right makes it a pan left."""
    field = field_of((-5.0, 0.5))
    assert classify(field, T1).motion == 'pan_right'
    assert classify(field.mirrored(), T1).motion == 'pan_left'
    assert classify(field.reversed(), T1).motion == 'pan_left'


@pytest.mark.parametrize('u, v, expected', [(0, -1, 0.0), (1, 0, 90.0), (0, 1, 180.0),
                                            (-1, 0, -90.0)])
def test_orientation_convention_at_the_compass_points(u, v, expected):
    """Orientation is 0 up, clockwise positive, and the peaks follow the same convention."""
    assert float(orientation_deg(u, v)) == pytest.approx(expected)
    result = classify(field_of((4.0 * u, 4.0 * v), noise=0.2), T1)
    assert abs((result.left_peak_deg - expected + 180) % 360 - 180) < 3
    assert abs((result.right_peak_deg - expected + 180) % 360 - 180) < 3


def test_vertical_fields_match_no_row():
    """Fields moving straight up or down match no Table-1 row: uncertain, confidence 0."""
    for displacement in ((0.0, -5.0), (0.0, 5.0)):
        result = classify(field_of(displacement), T1)
        assert result.motion == 'uncertain' and result.confidence == 0.0


def test_stationary_camera_with_a_few_moving_cars():
    """A still field where 10 % of the vectors (cars) move is stationary, counting the movers."""
    points = grid_points()
    uv = np.zeros_like(points)
    cars = np.arange(len(points)) % 10 == 0  # 10 % of the vectors move
    uv[cars] = (0.0, 4.0)
    result = classify(field_of(uv, points, noise=0.1), T1)
    assert result.motion == 'stationary'
    assert 0.0 < result.confidence <= 1.0
    assert result.n_moving == pytest.approx(cars.sum(), abs=3)


def test_ambiguous_fields_are_uncertain():
    """Random directions, or halves whose peaks match no row, are uncertain."""
    rng = np.random.default_rng(3)
    points = grid_points()
    random_directions = rng.normal(0, 5, points.shape)
    assert classify(field_of(random_directions, points), T1).motion == 'uncertain'
    # left half pans right, right half pans left at equal strength: contradicts the weaker half
    half_and_half = np.where(points[:, :1] < 620, (-5.0, 0.0), (0.0, -5.0))
    assert classify(field_of(half_and_half, points), T1).motion == 'uncertain'


def test_too_few_vectors_is_uncertain_not_stationary():
    """Fewer than min_vectors vectors (or none) are uncertain, not stationary."""
    points = grid_points()[:5]
    assert classify(field_of((0.0, 0.0), points), T1).motion == 'uncertain'
    assert classify(MotionField.empty(SIZE), T1).motion == 'uncertain'


def test_weak_support_is_uncertain():
    """40 % of the left half up gives the right-turn row 60 % support: below 0.7 uncertain."""
    points = grid_points()
    uv = np.tile(np.float32([-5.0, 0.0]), (len(points), 1))
    left_up = (points[:, 0] < 620) & (np.arange(len(points)) % 5 < 2)
    uv[left_up] = (0.0, -5.0)
    assert classify(field_of(uv, points), T1).motion == 'pan_right'
    strict = EgoMotionConfig(method='table1', min_support=0.7)
    assert classify(field_of(uv, points), strict).motion == 'uncertain'


def test_result_shapes_and_ranges():
    """The result's histograms, bin edges and counts have the documented shapes and sums."""
    result = classify(expansion(0.05), T1)
    assert result.motion in MOTIONS and result.method == 'table1'
    assert len(result.bin_edges_deg) == 360 / T1.bin_width_deg + 1
    assert result.left_histogram.shape == result.right_histogram.shape == (36,)
    assert result.n_left + result.n_right == result.n_moving <= result.n_vectors
    assert not result.abrupt and result.abrupt_reason == ''


def test_plain_histogram_peak_is_the_fullest_bin():
    """A one-bin window gives the fullest bin's centre; a wide one prefers broad support."""
    edges = np.linspace(-180, 180, 37)
    histogram = np.zeros(36)
    histogram[[3, 27]] = (5, 9)
    assert histogram_peak_deg(histogram, edges, 10.0) == pytest.approx(95.0)
    # a wide window prefers broad support over one narrow spike
    histogram[[7, 8, 9, 10, 11]] = 4
    assert histogram_peak_deg(histogram, edges, 60.0) == pytest.approx(-85.0, abs=5)


def test_config_validation():
    """Out-of-range Table-1 settings and min_history > history_pairs raise ValueError."""
    for bad in ({'bin_width_deg': 7.0}, {'min_history': 6, 'history_pairs': 5},
                {'weighting': 'area'}, {'split_x': 0.95}, {'peak_window_deg': 5.0}):
        with pytest.raises(ValueError):
            dataclasses.replace(T1, **bad).validate()
    for f in dataclasses.fields(EgoMotionConfig):
        assert f.metadata['description']


def steady_stream(n, seed=0, rate=0.05):
    """Approaching pairs whose speed varies by a few percent, with fresh noise each pair."""
    rng = np.random.default_rng(seed)
    points = grid_points()
    return [field_of(rate * (1 + 0.05 * rng.standard_normal()) * (points - np.float32((620, 190))),
                     points, seed=seed + k) for k in range(n)]


def test_abrupt_is_quiet_on_a_steady_stream():
    """A steady approaching stream (a few percent of speed variation) raises no warning."""
    classifier = EgoMotionClassifier(T1)
    results = [classifier.update(f) for f in steady_stream(30)]
    assert not any(r.abrupt for r in results)
    assert all(r.motion == 'approaching' for r in results)


def test_abrupt_fires_on_a_class_flip_then_settles():
    """A pan after steady approaching pairs is a class flip; once the pan is history, not."""
    classifier = EgoMotionClassifier(T1)
    for field in steady_stream(10):
        classifier.update(field)
    flip = classifier.update(field_of((-8.0, 0.0)))
    assert flip.abrupt and flip.motion == 'pan_right'
    assert 'class approaching -> pan_right' in flip.abrupt_reason
    later = [classifier.update(field_of((-8.0, 0.0), seed=k)) for k in range(1, 8)]
    assert not later[-1].abrupt  # the turn is now the history


def test_abrupt_fires_on_a_speed_step():
    """Four times the expansion rate after a steady stream fires the magnitude rule."""
    classifier = EgoMotionClassifier(T1)
    for field in steady_stream(10):
        classifier.update(field)
    step = classifier.update(steady_stream(1, seed=99, rate=0.2)[0])
    assert step.motion == 'approaching' and step.abrupt
    assert 'median magnitude' in step.abrupt_reason


def test_no_abrupt_before_min_history_and_after_reset():
    """reset() forgets the history: the next pan after it raises no class flip."""
    classifier = EgoMotionClassifier(T1)
    for field in steady_stream(5):
        classifier.update(field)
    classifier.reset()
    assert not classifier.update(field_of((-8.0, 0.0))).abrupt


def test_smoothing_outvotes_a_single_odd_pair():
    """Pooled histograms outvote one odd pair, which still raises its raw warning."""
    classifier = EgoMotionClassifier(EgoMotionConfig(method='table1', smoothing_pairs=5))
    for field in steady_stream(6):
        classifier.update(field)
    odd = classifier.update(field_of((-2.0, 0.0)))
    assert odd.motion == 'approaching'
    assert odd.abrupt  # the raw pair still raises the warning


@pytest.mark.parametrize('clip, first, motion', [('seqA_straight', 12, 'approaching'),
                                                 ('seqB_right_turn', 12, 'pan_right')])
def test_real_kitti_pairs(clip, first, motion):
    """Real KITTI pairs: forward is approaching, the right turn pan_right; reversed, swapped."""
    estimator = MotionFieldEstimator()
    previous, current = kitti_frames(clip, first, 2)
    estimator.push(previous)
    field = estimator.push(current)
    result = classify(field, T1)
    assert result.motion == motion
    assert result.confidence > 0.5
    assert classify(field.reversed(), T1).motion == {'approaching': 'receding',
                                                     'pan_right': 'pan_left'}[motion]


def test_vectors_that_overflowed_do_not_vote_and_a_field_needs_its_size():
    """Non-finite vectors do not vote; a field with vectors but no image size is refused."""
    # An overflowed input is left out rather than turning the median or a peak into NaN.
    pan = field_of((-8.0, 0.0))
    clean = classify(pan, T1)
    extra_prev = np.float32([[np.nan, 5.0], [3e38, 5.0]])
    extra_cur = np.float32([[3, 5], [-3e38, 5]])
    broken = MotionField(np.vstack([pan.prev_points, extra_prev]),
                         np.vstack([pan.cur_points, extra_cur]),
                         np.zeros(len(pan) + 2, np.int32), np.zeros(len(pan) + 2, np.int32),
                         pan.image_size)
    with np.errstate(over='ignore'):  # the second extra vector's u overflows to -inf
        result = classify(broken, T1)
    assert result.motion == clean.motion == 'pan_right'  # the scene slides left
    assert result.right_peak_deg == clean.right_peak_deg
    assert result.median_magnitude == clean.median_magnitude
    with pytest.raises(ValueError, match='no image size'):
        classify(MotionField(pan.prev_points, pan.cur_points, pan.distance, pan.gap, (0, 0)), T1)
    assert classify(MotionField.empty(), T1).motion == 'uncertain'


def pointing(angle_deg, length=5.0):
    """Give the (u, v) displacement of a paper-convention orientation (0 = up, clockwise)."""
    angle = math.radians(angle_deg)
    return length * math.sin(angle), -length * math.cos(angle)


@pytest.mark.parametrize('angle', [-178.0, -172.0, -93.0, -2.0, 3.0, 88.0, 176.0, 180.0])
def test_every_orientation_is_counted_in_its_documented_bin(angle):
    """Every orientation votes in its bin: [-175 + 10 k, -165 + 10 k), the last wrapping round."""
    # Bins are centred on the multiples of 10 deg; [175, 185) holds (-180, -175) too.
    result = classify(field_of(pointing(angle), noise=0.0),
                      EgoMotionConfig(method='table1', weighting='count'))
    np.testing.assert_allclose(result.bin_edges_deg, np.arange(-175.0, 186.0, 10.0))
    expected = int((angle + 175.0) // 10.0) % 36
    for histogram, n in ((result.left_histogram, result.n_left),
                         (result.right_histogram, result.n_right)):
        assert n > 0 and histogram.sum() == n
        assert histogram[expected] == n


@pytest.mark.parametrize('uv, motion, peaks', [
    ((-5.0, 0.0), 'pan_right', (-90.0, -90.0)), ((5.0, 0.0), 'pan_left', (90.0, 90.0))])
@pytest.mark.parametrize('bin_width', [5.0, 10.0, 20.0, 45.0, 60.0])
def test_a_noise_free_pan_peaks_exactly_at_its_table_1_direction(uv, motion, peaks, bin_width):
    """A noise-free pan's peaks are exactly -90 or +90 for any width that divides 180."""
    # -90 and +90 are then bin centres, so a pure pan votes in the middle of one bin.
    result = classify(field_of(uv, noise=0.0),
                      EgoMotionConfig(method='table1', bin_width_deg=bin_width))
    assert result.motion == motion
    assert (result.left_peak_deg, result.right_peak_deg) == pytest.approx(peaks, abs=1e-9)


@pytest.mark.parametrize('bin_width', [5.0, 8.0, 10.0, 24.0, 40.0, 45.0])
def test_the_bins_are_symmetric_so_a_mirrored_field_votes_mirrored(bin_width):
    """The bins are symmetric about 0, so a mirrored field's peaks are the negatives swapped."""
    # Whatever the bin width: with 8, 24 or 40, which do not divide 180, +90 once fell on a bin
    # edge while -90 was a centre (a pan right read 94-126 deg, a pan left -90).
    config = EgoMotionConfig(method='table1', bin_width_deg=bin_width)
    edges = config.bin_edges_deg
    np.testing.assert_allclose(np.sort(np.mod(-edges[:-1] + 180.0, 360.0)),
                               np.sort(np.mod(edges[:-1] + 180.0, 360.0)), atol=1e-9)
    pan = field_of((-6.0, 0.5))
    original, mirrored = classify(pan, config), classify(pan.mirrored(), config)
    assert (original.motion, mirrored.motion) == ('pan_right', 'pan_left')
    assert mirrored.left_peak_deg == pytest.approx(-original.right_peak_deg, abs=1e-6)
    assert mirrored.right_peak_deg == pytest.approx(-original.left_peak_deg, abs=1e-6)


def test_a_vector_exactly_at_the_motion_floor_votes():
    """Vectors shorter than min_magnitude_px do not vote; one of exactly 1 px does."""
    result = classify(field_of((-1.0, 0.0), noise=0.0), T1)
    assert result.n_moving == result.n_vectors
    assert result.motion == 'pan_right'


def test_exactly_the_stationary_fraction_moving_is_not_stationary():
    """30 of 100 vectors moving (stationary_fraction 0.3) is a pan; 29 is stationary."""
    points = np.float32([(x, y) for x in (100, 1100) for y in range(10, 360, 7)])
    assert len(points) == 100
    uv = np.zeros_like(points)
    uv[(np.arange(100) % 50) < 15] = (-5.0, 0.0)
    field = field_of(uv, points, noise=0.0)
    result = classify(field, T1)
    assert result.n_moving == 30 and result.n_left == result.n_right == 15
    assert result.motion == 'pan_right'
    fewer = uv.copy()
    fewer[0] = 0.0  # 29 moving of 100
    assert classify(field_of(fewer, points, noise=0.0), T1).motion == 'stationary'


def test_support_exactly_at_min_support_is_reported():
    """Support exactly at min_support (0.6) is reported with it as confidence; above, not."""
    # 30 of the left half's 50 vectors point left: support 0.6.
    points = np.float32([(x, y) for x in (100, 1100) for y in range(10, 360, 7)])
    uv = np.tile(np.float32([-5.0, 0.0]), (len(points), 1))
    uv[:20] = (0.0, -5.0)  # 20 of the left half's 50 point up
    field = field_of(uv, points, noise=0.0)
    config = EgoMotionConfig(method='table1', weighting='count', min_support=0.6)
    result = classify(field, config)
    assert result.n_left == result.n_right == 50
    assert result.motion == 'pan_right' and result.confidence == pytest.approx(0.6)
    stricter = EgoMotionConfig(method='table1', weighting='count', min_support=0.61)
    assert classify(field, stricter).motion == 'uncertain'


def test_a_peak_exactly_at_the_tolerance_still_points():
    """A peak exactly peak_tolerance_deg (40) from -90 points left; one beyond it does not."""
    # Votes all in the bin -55..-45 give the peak -50; in the bin -45..-35 the peak -40.
    config = EgoMotionConfig(method='table1', peak_tolerance_deg=40.0, min_support=0.4)
    at_bound = classify(field_of(pointing(-52.0), noise=0.0), config)
    assert at_bound.left_peak_deg == pytest.approx(-50.0)
    assert at_bound.motion == 'pan_right'
    beyond = classify(field_of(pointing(-42.0), noise=0.0), config)
    assert beyond.left_peak_deg == pytest.approx(-40.0)
    assert beyond.motion == 'uncertain'


def test_abrupt_fires_when_a_peak_turns_beyond_the_orientation_jump():
    """A left turn after right turns moves both peaks by 180 deg (> 60): both peak reasons."""
    classifier = EgoMotionClassifier(T1)
    for seed in range(5):
        assert not classifier.update(field_of((-8.0, 0.0), seed=seed)).abrupt
    turned = classifier.update(field_of((8.0, 0.0), seed=9))
    assert turned.motion == 'pan_left' and turned.abrupt
    assert 'left peak' in turned.abrupt_reason and 'right peak' in turned.abrupt_reason


def test_abrupt_orientation_jump_threshold():
    """A peak turning by 40 deg is no orientation jump at 60 deg, and is one at 30 deg."""
    def last(config):
        classifier = EgoMotionClassifier(config)
        for seed in range(5):
            classifier.update(field_of(pointing(-90.0, 8.0), seed=seed))
        return classifier.update(field_of(pointing(-50.0, 8.0), seed=9))

    gentle = last(T1)
    assert gentle.motion == 'pan_right' and 'peak' not in gentle.abrupt_reason
    strict = last(EgoMotionConfig(method='table1', orientation_jump_deg=30.0))
    assert 'left peak' in strict.abrupt_reason and 'right peak' in strict.abrupt_reason


def test_magnitude_and_count_weighting_vote_differently():
    """Few long left vectors beat many short up ones by length (pan_right), not by count."""
    # weighting='magnitude' votes with each vector's length (px), 'count' one per vector.
    points = grid_points()
    left = points[:, 0] < 620
    uv = np.tile(np.float32([-10.0, 0.0]), (len(points), 1))
    short_up = left & (np.arange(len(points)) % 3 > 0)  # two thirds of the left half
    uv[short_up] = (0.0, -2.0)
    field = field_of(uv, points, noise=0.0)
    long_left = left & ~short_up
    by_length = classify(field, T1)
    by_count = classify(field, EgoMotionConfig(method='table1', weighting='count'))
    bin_left, bin_up = 8, 17  # -95..-85 and -5..5
    assert by_length.left_histogram[bin_left] == pytest.approx(10.0 * long_left.sum())
    assert by_length.left_histogram[bin_up] == pytest.approx(2.0 * short_up.sum())
    assert by_count.left_histogram[bin_left] == long_left.sum()
    assert by_count.left_histogram[bin_up] == short_up.sum()
    assert by_length.motion == 'pan_right'
    assert by_count.motion == 'uncertain'


# --- abrupt-motion rules and the decision's edge cases, each from a closed-form field ---------

def column_field(uv_per_half, per_half=60):
    """
    Make a noise-free field of two columns of vectors, one in each half.

    Noise-free field: `per_half` vectors in each half (columns x=100 and x=1100), the left
    ones moving by uv_per_half[0], the right ones by uv_per_half[1] (None = not moving).
    """
    points = np.float32([(x, 10 + 6 * k) for x in (100, 1100) for k in range(per_half)])
    uv = np.zeros_like(points)
    for half, displacement in enumerate(uv_per_half):
        if displacement is not None:
            uv[half * per_half:(half + 1) * per_half] = displacement
    return field_of(uv, points, noise=0.0)


def stream(classifier, fields):
    """Return the classifier's results for the fields in order."""
    return [classifier.update(f) for f in fields]


@pytest.mark.parametrize('min_history', [1, 3, 4])
def test_nothing_is_abrupt_before_min_history_pairs_of_history(min_history):
    """A pan left after min_history - 1 pans right is not abrupt; after min_history it is."""
    config = EgoMotionConfig(method='table1', min_history=min_history)
    pan_right, pan_left = column_field(((-8.0, 0.0),) * 2), column_field(((8.0, 0.0),) * 2)
    short = EgoMotionClassifier(config)
    stream(short, [pan_right] * (min_history - 1))
    early = short.update(pan_left)
    assert early.motion == 'pan_left' and not early.abrupt and early.abrupt_reason == ''
    enough = EgoMotionClassifier(config)
    assert not any(r.abrupt for r in stream(enough, [pan_right] * min_history))
    flip = enough.update(pan_left)
    assert flip.abrupt and 'class pan_right -> pan_left' in flip.abrupt_reason


@pytest.mark.parametrize('before, after, fires', [
    (10.0, 2.0, True),    # a drop by 5: hard braking
    (10.0, 4.0, True),    # a drop by exactly magnitude_jump_ratio (2.5) fires
    (10.0, 4.25, False),  # a drop by 2.35 does not
    (2.0, 10.0, True),    # the same steps upwards
    (4.0, 10.0, True),
    (4.25, 10.0, False),
])
def test_a_speed_change_either_way_is_abrupt_from_magnitude_jump_ratio(before, after, fires):
    """The median length falling or rising by magnitude_jump_ratio (2.5) or more fires."""
    # Symmetric, with both medians named in the reason.
    classifier = EgoMotionClassifier(T1)
    history = stream(classifier, [column_field(((-before, 0.0),) * 2)] * 5)
    assert not any(r.abrupt for r in history)
    assert history[-1].median_magnitude == pytest.approx(before, abs=1e-4)
    current = classifier.update(column_field(((-after, 0.0),) * 2))
    assert current.motion == 'pan_right'  # same class, same peaks: only the speed changed
    assert current.abrupt == fires
    assert current.abrupt_reason == (
        f'median magnitude {before:.1f} -> {after:.1f} px' if fires else '')


def test_lengths_under_the_floor_count_as_the_floor():
    """Jitter of 0.1 then 0.4 px is no speed change: both medians count as the 1 px floor."""
    classifier = EgoMotionClassifier(T1)
    stream(classifier, [column_field(((0.1, 0.0),) * 2)] * 5)
    current = classifier.update(column_field(((0.4, 0.0),) * 2))
    assert current.motion == 'stationary' and not current.abrupt


def test_an_uncertain_pair_after_a_steady_stream_is_no_class_flip():
    """An uncertain (vertical) pair of the same speed after steady pans raises no warning."""
    classifier = EgoMotionClassifier(T1)
    stream(classifier, [column_field(((-8.0, 0.0),) * 2)] * 5)
    current = classifier.update(column_field(((0.0, -8.0),) * 2))
    assert current.motion == 'uncertain'
    assert not current.abrupt and current.abrupt_reason == ''


def test_orientation_history_uses_only_table_1_pairs():
    """The orientation rule averages and counts only the history's Table-1 pairs' peaks."""
    # Upward peaks (0 deg) of uncertain pairs neither pull the mean nor count to min_history.
    pan = column_field(((-8.0, 0.0),) * 2)  # peaks -90
    up = column_field(((0.0, -8.0),) * 2)  # uncertain, peaks 0
    assert classify(up, T1).motion == 'uncertain'
    assert classify(up, T1).left_peak_deg == pytest.approx(0)
    # 3 pans and 2 uncertain pairs: mean -90 over the pans; a peak at -130 is 40 deg away (< 60).
    # Averaged with the uncertain peaks the mean would be -56 deg and -130 would be 74 away.
    classifier = EgoMotionClassifier(T1)
    stream(classifier, [pan, up, pan, up, pan])
    slanted = classifier.update(column_field((pointing(-130.0, 8.0),) * 2))
    assert slanted.motion == 'pan_right'
    assert slanted.left_peak_deg == pytest.approx(-130.0)
    assert not slanted.abrupt and slanted.abrupt_reason == ''
    # 2 pans (fewer than min_history = 3 Table-1 pairs) and 3 uncertain: no orientation rule,
    # and the 2 pans are not more than half of 5 pairs, so a pan left is not abrupt either
    classifier = EgoMotionClassifier(T1)
    stream(classifier, [up, pan, up, pan, up])
    turned = classifier.update(column_field(((8.0, 0.0),) * 2))
    assert turned.motion == 'pan_left' and not turned.abrupt


@pytest.mark.parametrize('n_left, motion', [(5, 'uncertain'), (9, 'uncertain'),
                                            (10, 'pan_right')])
def test_a_half_needs_min_vectors_moving_vectors_for_a_peak(n_left, motion):
    """A half with fewer than min_vectors (10) moving vectors has no peak: uncertain."""
    points = np.float32([(100, 10 + 30 * k) for k in range(n_left)] +
                        [(1100, 10 + 6 * k) for k in range(60)])
    result = classify(field_of((-8.0, 0.0), points, noise=0.0), T1)
    assert (result.n_left, result.n_right, result.n_moving) == (n_left, 60, n_left + 60)
    assert result.motion == motion
    assert math.isnan(result.left_peak_deg) == (n_left < 10)
    assert result.right_peak_deg == pytest.approx(-90.0)
    if n_left >= 10:
        assert result.left_peak_deg == pytest.approx(-90.0)


@pytest.mark.parametrize('n_vectors, n_moving, fraction, motion, confidence', [
    (100, 0, 0.3, 'stationary', 1.0),        # a still camera, nothing moving
    (100, 5, 0.3, 'stationary', 1 - 0.05 / 0.3),   # 5 moving: fewer than min_vectors move
    (100, 10, 0.3, 'stationary', 1 - 0.10 / 0.3),
    (100, 20, 0.3, 'stationary', 1 - 0.20 / 0.3),
    (100, 10, 0.5, 'stationary', 1 - 0.10 / 0.5),
    (10, 0, 0.3, 'stationary', 1.0),         # exactly min_vectors vectors is enough evidence
    (9, 0, 0.3, 'uncertain', 0.0),           # fewer is not
])
def test_stationary_is_judged_on_all_vectors_with_its_documented_confidence(
        n_vectors, n_moving, fraction, motion, confidence):
    """Stationary needs min_vectors vectors; its confidence is 1 - share / stationary_fraction."""
    points = np.float32([(100 + 1000 * (k % 2), 10 + 3 * k) for k in range(n_vectors)])
    uv = np.zeros_like(points)
    uv[:n_moving] = (0.0, 4.0)
    result = classify(field_of(uv, points, noise=0.0),
                      EgoMotionConfig(method='table1', stationary_fraction=fraction))
    assert (result.n_vectors, result.n_moving) == (n_vectors, n_moving)
    assert result.motion == motion
    assert result.confidence == pytest.approx(confidence, abs=1e-12)


def test_halves_are_split_by_each_vectors_midpoint():
    """A vector is in the half of its midpoint: reversing keeps the halves, mirroring swaps."""
    # Split at 0.5 * (1240 - 1) = 619.5: 600 -> 630 (midpoint 615) is left, 640 -> 610 right.
    ys = np.arange(10, 370, 6, dtype=np.float32)
    rightwards = np.stack([np.full_like(ys, 600.0), ys], axis=1)  # to x = 630
    leftwards = np.stack([np.full_like(ys, 640.0), ys], axis=1)  # to x = 610
    points = np.vstack([rightwards, leftwards[:20]])
    uv = np.vstack([np.tile(np.float32([30.0, 0.0]), (len(ys), 1)),
                    np.tile(np.float32([-30.0, 0.0]), (20, 1))])
    field = field_of(uv, points, noise=0.0)
    for variant, halves in ((field, (len(ys), 20)), (field.reversed(), (len(ys), 20)),
                            (field.mirrored(), (20, len(ys)))):
        result = classify(variant, T1)
        assert (result.n_left, result.n_right) == halves


# --- the table1 module's functions, on closed-form histograms -----------------------------------

def test_the_functions_give_what_classify_gives():
    """half_histograms and decide on a field give the classification classify reports."""
    field = expansion(0.05)
    config = Table1Config()
    histograms = half_histograms(field, config)
    decision = decide(histograms, config)
    result = classify(field, T1)
    assert (decision.motion, decision.confidence) == (result.motion, result.confidence)
    assert (decision.left_peak_deg, decision.right_peak_deg) == (result.left_peak_deg,
                                                                 result.right_peak_deg)
    np.testing.assert_array_equal(histograms.left_histogram, result.left_histogram)
    assert (histograms.n_left, histograms.n_right) == (result.n_left, result.n_right)


def test_method_table1_reports_no_model():
    """With method table1 the model's values are nan or None and no camera motion is kept."""
    result = classify(expansion(0.05), T1)
    assert result.camera is None and result.foe is None and not result.calibrated
    assert math.isnan(result.yaw_px) and math.isnan(result.expansion_rate)
    assert math.isnan(result.time_to_contact_s) and result.inliers == 0


def test_sector_share_splits_bins_by_overlap():
    """sector_share counts bins inside the sector fully and a bin the edge cuts pro rata."""
    edges = Table1Config().bin_edges_deg  # -175, -165, ..., 185
    histogram = np.zeros(36)
    histogram[int((-90.0 + 175.0) // 10)] = 3.0  # the bin -95..-85
    histogram[int((90.0 + 175.0) // 10)] = 1.0  # the bin 85..95
    assert sector_share(histogram, edges, -90.0, 45.0) == pytest.approx(0.75)
    assert sector_share(histogram, edges, 90.0, 45.0) == pytest.approx(0.25)
    # a sector -90 +- 40 ends at -50, in the middle of the bin -55..-45
    cut = np.zeros(36)
    cut[int((-50.0 + 175.0) // 10)] = 2.0
    assert sector_share(cut, edges, -90.0, 40.0) == pytest.approx(0.5)
    assert sector_share(np.zeros(36), edges, -90.0, 45.0) == 0.0


def test_a_sector_wraps_round_180():
    """A sector about 180 deg holds the bin 175..185 and the bins either side of it."""
    edges = Table1Config().bin_edges_deg
    histogram = np.zeros(36)
    histogram[[0, 34, 35]] = 1.0  # -175..-165, 165..175, 175..185
    assert sector_share(histogram, edges, 180.0, 15.0) == pytest.approx(1.0)
    assert sector_share(histogram, edges, -180.0, 5.0) == pytest.approx(1.0 / 3.0)


def test_pooled_sums_counts_and_takes_the_median_of_medians():
    """`pooled` adds histograms and counts and takes the median of the pairs' medians."""
    config = Table1Config()
    parts = [half_histograms(field_of((-u, 0.0), noise=0.0), config) for u in (2.0, 4.0, 9.0)]
    total = pooled(parts)
    np.testing.assert_allclose(total.left_histogram, sum(p.left_histogram for p in parts))
    assert total.n_left == sum(p.n_left for p in parts)
    assert total.n_vectors == 3 * len(grid_points())
    assert total.median_magnitude == pytest.approx(4.0)


@pytest.mark.parametrize('angle, wrapped', [(180.0, 180.0), (-180.0, 180.0), (190.0, -170.0),
                                            (540.0, 180.0), (-90.0, -90.0), (359.0, -1.0)])
def test_wrap_deg_gives_angles_in_the_half_open_circle(angle, wrapped):
    """wrap_deg maps any angle into (-180, 180], 180 included and -180 not."""
    assert float(wrap_deg(angle)) == pytest.approx(wrapped)


def test_circular_mean_crosses_180():
    """The circular mean of 170 and -170 deg is 180, not 0; weights pull it their way."""
    assert abs(float(wrap_deg(circular_mean_deg([170.0, -170.0])))) == pytest.approx(180.0)
    assert circular_mean_deg([0.0, 90.0], [1.0, 0.0]) == pytest.approx(0.0)


@pytest.mark.parametrize('width, centres', [(10.0, (-90.0, 90.0)), (20.0, (-90.0, 90.0)),
                                            (45.0, (-90.0, 90.0)), (8.0, (0.0,)),
                                            (24.0, (0.0,)), (40.0, (0.0,))])
def test_bin_edges_centre_the_table_1_directions(width, centres):
    """Edges start in [-180, -180 + width); -90/+90 are centres if width divides 180, else 0."""
    edges = Table1Config(bin_width_deg=width).bin_edges_deg
    assert -180.0 <= edges[0] < -180.0 + width
    assert edges[-1] - edges[0] == pytest.approx(360.0)
    assert len(edges) == round(360.0 / width) + 1
    bin_centres = 0.5 * (edges[:-1] + edges[1:])
    for centre in centres:
        assert np.min(np.abs(wrap_deg(bin_centres - centre))) == pytest.approx(0.0, abs=1e-9)


def test_table1_config_validates_on_its_own():
    """Table1Config refuses a width that does not divide 360 and a window under one bin."""
    for bad in ({'bin_width_deg': 7.0}, {'peak_window_deg': 5.0}, {'min_support': 1.5},
                {'weighting': 'area'}, {'smoothing_pairs': 0}):
        with pytest.raises(ValueError):
            Table1Config(**bad).validate()
    assert Table1Config().validate() == Table1Config()
