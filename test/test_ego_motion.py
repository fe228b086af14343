"""Ego-motion classification: Table 1 on synthetic fields, stationary/uncertain, abrupt motion,
and real KITTI pairs."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import kitti_frames
from syba_ros.core.ego_motion import (MOTIONS, EgoMotionClassifier, EgoMotionConfig, classify,
                                      histogram_peak_deg)
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.core.motion_field import MotionField, orientation_deg

SIZE = (1240, 380)  # a driving camera's wide frame, as KITTI's


def grid_points(step=20):
    xs, ys = np.meshgrid(np.arange(10, SIZE[0], step), np.arange(10, SIZE[1], step))
    return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float32)


def field_of(displacement, points=None, noise=0.3, seed=0):
    """A field with the given (N, 2) displacements (or one for all) plus Gaussian noise."""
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
    result = classify(field_of(displacement))
    assert result.motion == motion
    assert result.confidence > 0.9
    expected = math.degrees(math.atan2(displacement[0], -displacement[1]))
    assert result.left_peak_deg == pytest.approx(expected, abs=5)
    assert result.right_peak_deg == pytest.approx(expected, abs=5)


def test_table_1_approaching_and_receding():
    approaching = classify(expansion(0.05))
    assert approaching.motion == 'approaching'
    assert abs(approaching.left_peak_deg + 90) < 45 and abs(approaching.right_peak_deg - 90) < 45
    receding = classify(expansion(-0.05))
    assert receding.motion == 'receding'
    assert abs(receding.left_peak_deg - 90) < 45 and abs(receding.right_peak_deg + 90) < 45
    assert approaching.confidence > 0.6 and receding.confidence > 0.6


@settings(max_examples=30, deadline=None)
@given(rate=st.floats(0.01, 0.2), cx=st.floats(500, 740), cy=st.floats(110, 270))
def test_exact_variants_of_an_expansion(rate, cx, cy):
    """Mirroring keeps approaching; reversing the pair order makes it receding."""
    field = expansion(rate, (cx, cy))
    assert classify(field).motion == 'approaching'
    assert classify(field.mirrored()).motion == 'approaching'
    assert classify(field.reversed()).motion == 'receding'
    assert classify(field.reversed().mirrored()).motion == 'receding'


def test_mirrored_and_reversed_pans_swap():
    field = field_of((-5.0, 0.5))
    assert classify(field).motion == 'pan_right'
    assert classify(field.mirrored()).motion == 'pan_left'
    assert classify(field.reversed()).motion == 'pan_left'


@pytest.mark.parametrize('u, v, expected', [(0, -1, 0.0), (1, 0, 90.0), (0, 1, 180.0),
                                            (-1, 0, -90.0)])
def test_orientation_convention_at_the_compass_points(u, v, expected):
    """0 = up, clockwise positive; the histogram peak follows the same convention."""
    assert float(orientation_deg(u, v)) == pytest.approx(expected)
    result = classify(field_of((4.0 * u, 4.0 * v), noise=0.2))
    assert abs((result.left_peak_deg - expected + 180) % 360 - 180) < 3
    assert abs((result.right_peak_deg - expected + 180) % 360 - 180) < 3


def test_vertical_fields_match_no_row():
    for displacement in ((0.0, -5.0), (0.0, 5.0)):
        result = classify(field_of(displacement))
        assert result.motion == 'uncertain' and result.confidence == 0.0


def test_stationary_camera_with_a_few_moving_cars():
    points = grid_points()
    uv = np.zeros_like(points)
    cars = np.arange(len(points)) % 10 == 0  # 10 % of the vectors move
    uv[cars] = (0.0, 4.0)
    result = classify(field_of(uv, points, noise=0.1))
    assert result.motion == 'stationary'
    assert 0.0 < result.confidence <= 1.0
    assert result.n_moving == pytest.approx(cars.sum(), abs=3)


def test_ambiguous_fields_are_uncertain():
    rng = np.random.default_rng(3)
    points = grid_points()
    random_directions = rng.normal(0, 5, points.shape)
    assert classify(field_of(random_directions, points)).motion == 'uncertain'
    # left half pans right, right half pans left at equal strength: contradicts the weaker half
    half_and_half = np.where(points[:, :1] < 620, (-5.0, 0.0), (0.0, -5.0))
    assert classify(field_of(half_and_half, points)).motion == 'uncertain'


def test_too_few_vectors_is_uncertain_not_stationary():
    points = grid_points()[:5]
    assert classify(field_of((0.0, 0.0), points)).motion == 'uncertain'
    assert classify(MotionField.empty(SIZE)).motion == 'uncertain'


def test_weak_support_is_uncertain():
    """40 % of the left half moves up: the right-turn row has 60 % support there."""
    points = grid_points()
    uv = np.tile(np.float32([-5.0, 0.0]), (len(points), 1))
    left_up = (points[:, 0] < 620) & (np.arange(len(points)) % 5 < 2)
    uv[left_up] = (0.0, -5.0)
    assert classify(field_of(uv, points)).motion == 'pan_right'
    strict = EgoMotionConfig(min_support=0.7)
    assert classify(field_of(uv, points), strict).motion == 'uncertain'


def test_result_shapes_and_ranges():
    result = classify(expansion(0.05))
    config = EgoMotionConfig()
    assert result.motion in MOTIONS
    assert len(result.bin_edges_deg) == 360 / config.bin_width_deg + 1
    assert result.left_histogram.shape == result.right_histogram.shape == (36,)
    assert result.n_left + result.n_right == result.n_moving <= result.n_vectors
    assert not result.abrupt and result.abrupt_reason == ''


def test_plain_histogram_peak_is_the_fullest_bin():
    edges = np.linspace(-180, 180, 37)
    histogram = np.zeros(36)
    histogram[[3, 27]] = (5, 9)
    assert histogram_peak_deg(histogram, edges, 10.0) == pytest.approx(95.0)
    # a wide window prefers broad support over one narrow spike
    histogram[[7, 8, 9, 10, 11]] = 4
    assert histogram_peak_deg(histogram, edges, 60.0) == pytest.approx(-85.0, abs=5)


def test_config_validation():
    for bad in (dict(bin_width_deg=7.0), dict(min_history=6, history_pairs=5),
                dict(weighting='area'), dict(split_x=0.95), dict(peak_window_deg=5.0)):
        with pytest.raises(ValueError):
            dataclasses.replace(EgoMotionConfig(), **bad).validate()
    for f in dataclasses.fields(EgoMotionConfig):
        assert f.metadata['description']


def steady_stream(n, seed=0, rate=0.05):
    """Approaching pairs whose speed varies by a few percent, with fresh noise each pair."""
    rng = np.random.default_rng(seed)
    points = grid_points()
    return [field_of(rate * (1 + 0.05 * rng.standard_normal()) * (points - np.float32((620, 190))),
                     points, seed=seed + k) for k in range(n)]


def test_abrupt_is_quiet_on_a_steady_stream():
    classifier = EgoMotionClassifier()
    results = [classifier.update(f) for f in steady_stream(30)]
    assert not any(r.abrupt for r in results)
    assert all(r.motion == 'approaching' for r in results)


def test_abrupt_fires_on_a_class_flip_then_settles():
    classifier = EgoMotionClassifier()
    for field in steady_stream(10):
        classifier.update(field)
    flip = classifier.update(field_of((-8.0, 0.0)))
    assert flip.abrupt and flip.motion == 'pan_right'
    assert 'class approaching -> pan_right' in flip.abrupt_reason
    later = [classifier.update(field_of((-8.0, 0.0), seed=k)) for k in range(1, 8)]
    assert not later[-1].abrupt  # the turn is now the history


def test_abrupt_fires_on_a_speed_step():
    classifier = EgoMotionClassifier()
    for field in steady_stream(10):
        classifier.update(field)
    step = classifier.update(steady_stream(1, seed=99, rate=0.2)[0])
    assert step.motion == 'approaching' and step.abrupt
    assert 'median magnitude' in step.abrupt_reason


def test_no_abrupt_before_min_history_and_after_reset():
    classifier = EgoMotionClassifier()
    for field in steady_stream(5):
        classifier.update(field)
    classifier.reset()
    assert not classifier.update(field_of((-8.0, 0.0))).abrupt


def test_smoothing_outvotes_a_single_odd_pair():
    classifier = EgoMotionClassifier(EgoMotionConfig(smoothing_pairs=5))
    for field in steady_stream(6):
        classifier.update(field)
    odd = classifier.update(field_of((-2.0, 0.0)))
    assert odd.motion == 'approaching'
    assert odd.abrupt  # the raw pair still raises the warning


@pytest.mark.parametrize('clip, first, motion', [('seqA_straight', 12, 'approaching'),
                                                 ('seqB_right_turn', 12, 'pan_right')])
def test_real_kitti_pairs(clip, first, motion):
    estimator = MotionFieldEstimator()
    previous, current = kitti_frames(clip, first, 2)
    estimator.push(previous)
    field = estimator.push(current)
    result = classify(field)
    assert result.motion == motion
    assert result.confidence > 0.5
    assert classify(field.reversed()).motion == {'approaching': 'receding',
                                                 'pan_right': 'pan_left'}[motion]


def test_vectors_that_overflowed_do_not_vote_and_a_field_needs_its_size():
    """NaN or infinite vectors (an overflowed input) are left out rather than turning the
    median or a peak into NaN; a field with vectors but no image size cannot be split."""
    pan = field_of((-8.0, 0.0))
    clean = classify(pan)
    extra_prev, extra_cur = np.float32([[np.nan, 5.0], [3e38, 5.0]]), np.float32([[3, 5], [-3e38, 5]])
    broken = MotionField(np.vstack([pan.prev_points, extra_prev]),
                         np.vstack([pan.cur_points, extra_cur]),
                         np.zeros(len(pan) + 2, np.int32), np.zeros(len(pan) + 2, np.int32),
                         pan.image_size)
    with np.errstate(over='ignore'):  # the second extra vector's u overflows to -inf
        result = classify(broken)
    assert result.motion == clean.motion == 'pan_right'  # the scene slides left
    assert result.right_peak_deg == clean.right_peak_deg
    assert result.median_magnitude == clean.median_magnitude
    with pytest.raises(ValueError, match='no image size'):
        classify(MotionField(pan.prev_points, pan.cur_points, pan.distance, pan.gap, (0, 0)))
    assert classify(MotionField.empty()).motion == 'uncertain'
