import numpy as np
import pytest
from syba_ros.core.matcher import match, MatchConfig, MAX_DISTANCE, radius_mask


def reference_match(prev_desc, cur_desc, prev_points=None, cur_points=None, radius=0.0):
    """Mutual-best L1 matching by brute force in numpy: the definition, not the fast path."""
    distances = np.abs(prev_desc[:, None, :].astype(np.int64)
                       - cur_desc[None, :, :].astype(np.int64)).sum(axis=2)
    if radius:
        apart = np.linalg.norm(prev_points[:, None, :] - cur_points[None, :, :], axis=2)
        distances = np.where(apart <= radius, distances, np.iinfo(np.int64).max)
    result = []
    for i in range(len(prev_desc)):
        row = distances[i]
        if row.min() == np.iinfo(np.int64).max:
            continue
        j = int(np.argmin(row))
        if int(np.argmin(distances[:, j])) != i:
            continue
        candidates = np.sort(row[row != np.iinfo(np.int64).max])
        second = candidates[1] if len(candidates) > 1 else MAX_DISTANCE
        result.append((i, j, int(row[j]), int(second - row[j])))
    return result


def as_tuples(matches):
    return list(zip(matches.prev_idx.tolist(), matches.cur_idx.tolist(),
                    matches.distance.tolist(), matches.gap.tolist()))


BRUTE_FORCE = MatchConfig(search_radius=0.0)


def random_descriptors(n, seed):
    return np.random.default_rng(seed).integers(0, 14, (n, 324), dtype=np.uint8)


def test_mutual_best_rule():
    # Previous points A (all 0) and C (all 2); one current point B (all 2).
    # A's best is B, but B's best is C: A-B is no match, C-B is.
    prev = np.vstack([np.zeros(324, np.uint8), np.full(324, 2, np.uint8)])
    cur = np.full((1, 324), 2, np.uint8)
    assert as_tuples(match(prev, cur, config=BRUTE_FORCE)) == [(1, 0, 0, MAX_DISTANCE)]


def test_gap_is_second_minus_best():
    prev = np.zeros((1, 324), np.uint8)
    cur = np.vstack([np.full(324, 1, np.uint8), np.full(324, 3, np.uint8)])
    result = match(prev, cur, config=BRUTE_FORCE)
    assert as_tuples(result) == [(0, 0, 324, 3 * 324 - 324)]


def test_unbounded_equals_brute_force_reference():
    prev, cur = random_descriptors(150, 1), random_descriptors(170, 2)
    noise = np.random.default_rng(3).integers(0, 2, (100, 324)).astype(np.uint8)
    cur[:100] = np.minimum(prev[:100] + noise, 13)
    assert as_tuples(match(prev, cur, config=BRUTE_FORCE)) == reference_match(prev, cur)


def test_radius_equals_brute_force_within_radius():
    rng = np.random.default_rng(4)
    prev, cur = random_descriptors(200, 5), random_descriptors(220, 6)
    prev_points = rng.uniform(0, 400, (200, 2)).astype(np.float32)
    cur_points = rng.uniform(0, 400, (220, 2)).astype(np.float32)
    for radius in (8.0, 30.0, 90.0):
        fast = match(prev, cur, prev_points, cur_points, MatchConfig(search_radius=radius))
        assert as_tuples(fast) == reference_match(prev, cur, prev_points, cur_points, radius)


def test_huge_radius_gives_exactly_the_brute_force_result():
    rng = np.random.default_rng(7)
    prev, cur = random_descriptors(120, 8), random_descriptors(130, 9)
    points_prev = rng.uniform(0, 300, (120, 2)).astype(np.float32)
    points_cur = rng.uniform(0, 300, (130, 2)).astype(np.float32)
    unbounded = match(prev, cur, points_prev, points_cur, MatchConfig(search_radius=0.0))
    huge = match(prev, cur, points_prev, points_cur, MatchConfig(search_radius=1e4))
    assert as_tuples(unbounded) == as_tuples(huge)


def test_without_a_second_candidate_the_gap_is_measured_to_324_x_13():
    """No second candidate, in the frame or within the radius: the gap is 4212 - best."""
    prev = np.zeros((1, 324), np.uint8)
    assert as_tuples(match(prev, np.ones((1, 324), np.uint8), config=BRUTE_FORCE)) == [
        (0, 0, 324, 4212 - 324)]
    cur = np.vstack([np.ones(324, np.uint8), np.zeros(324, np.uint8)])
    found = match(prev, cur, np.float32([[50, 50]]), np.float32([[52, 50], [90, 50]]),
                  MatchConfig(search_radius=10.0))
    assert as_tuples(found) == [(0, 0, 324, 4212 - 324)]


def test_the_ratio_test_keeps_a_match_exactly_at_the_ratio():
    """Only best > max_ratio x second-best is rejected: best 324 and second 648 pass at 0.5."""
    prev = np.zeros((1, 324), np.uint8)
    cur = np.vstack([np.ones(324, np.uint8), np.full(324, 2, np.uint8)])
    assert as_tuples(match(prev, cur, config=MatchConfig(search_radius=0.0, max_ratio=0.5))) == [
        (0, 0, 324, 324)]
    assert len(match(prev, cur, config=MatchConfig(search_radius=0.0, max_ratio=0.49))) == 0


def test_gap_and_ratio_thresholds_trade_matches_for_precision():
    prev, cur = random_descriptors(200, 10), random_descriptors(200, 11)
    cur[:80] = prev[:80]
    everything = match(prev, cur, config=BRUTE_FORCE)
    strict = match(prev, cur, config=MatchConfig(search_radius=0.0, min_gap=200))
    ratio = match(prev, cur, config=MatchConfig(search_radius=0.0, max_ratio=0.5))
    assert len(strict) < len(everything) and (strict.gap >= 200).all()
    assert len(ratio) < len(everything)
    assert set(as_tuples(strict)) <= set(as_tuples(everything))


def test_empty_inputs_give_no_matches():
    assert len(match(np.zeros((0, 324), np.uint8), random_descriptors(5, 0),
                     config=BRUTE_FORCE)) == 0


def test_radius_needs_points():
    with pytest.raises(ValueError):
        match(random_descriptors(3, 0), random_descriptors(3, 1),
              config=MatchConfig(search_radius=5))


@pytest.mark.parametrize('bad', [{'search_radius': -1.0}, {'min_gap': -1}, {'max_ratio': 0.0}])
def test_config_rejects(bad):
    with pytest.raises(ValueError):
        MatchConfig(**bad).validate()


def test_code_hamming_distance_is_the_l1_distance():
    import cv2
    from syba_ros.core.matcher import thermometer_codes
    # every pair of values 0..13 at every position class (low/mid/top parts, odd/even, bytes)
    levels = np.arange(14, dtype=np.uint8)
    a = np.tile(np.repeat(levels, 14), (324, 1)).T.copy()
    b = np.tile(np.tile(levels, 14), (324, 1)).T.copy()
    rng = np.random.default_rng(7)
    a = np.vstack([a, rng.integers(0, 14, (50, 324), dtype=np.uint8)])
    b = np.vstack([b, rng.integers(0, 14, (50, 324), dtype=np.uint8)])
    hamming = [cv2.norm(x, y, cv2.NORM_HAMMING) for x, y in
               zip(thermometer_codes(a), thermometer_codes(b))]
    assert hamming == np.abs(a.astype(int) - b).sum(axis=1).tolist()


def test_ssm_out_of_range_is_refused():
    bad = np.full((1, 324), 14, np.uint8)
    with pytest.raises(ValueError, match='0..13'):
        match(bad, bad, config=BRUTE_FORCE)


@pytest.mark.parametrize('bad', [np.full((2, 324), 269), np.full((2, 324), -243),
                                 np.zeros((2, 5), np.uint8), np.full((2, 324), 1.5),
                                 np.zeros((2, 326), np.uint8)])
def test_descriptors_that_are_not_ssms_are_refused(bad):
    with pytest.raises(ValueError):
        match(bad, random_descriptors(3, 0), config=BRUTE_FORCE)


def test_points_must_match_the_descriptors():
    prev, cur = random_descriptors(6, 1), random_descriptors(6, 2)
    with pytest.raises(ValueError, match='points'):
        match(prev, cur, np.zeros((4, 2)), np.zeros((6, 2)), MatchConfig(search_radius=10.0))


@pytest.mark.parametrize('bad', [np.nan, np.inf, -1e20, 2.0 ** 31, 1e39])
@pytest.mark.filterwarnings('error')  # 1e39 overflowed in the float32 cast before the check
def test_a_radius_search_refuses_positions_it_cannot_place(bad):
    """
    A radius search refuses positions it cannot place.

    Far past 1e18 px the strips' limits round onto the point itself (a point matched
    nothing the mask admitted), and NaN warned in a cast: both are refused with a reason.
    """
    prev, cur = random_descriptors(3, 1), random_descriptors(3, 2)
    points = np.zeros((3, 2))
    points[1, 0] = bad
    with pytest.raises(ValueError, match='finite and within'):
        match(prev, cur, points, np.zeros((3, 2)), MatchConfig(search_radius=10.0))
    assert len(match(prev, cur, points, np.zeros((3, 2)), BRUTE_FORCE)) > 0  # no radius: no use


@pytest.mark.parametrize('radius', [5.0, 30.0, 64.0, 100.0])
@pytest.mark.parametrize('sort_by_x', [True, False])
def test_many_ties_still_equal_the_reference(radius, sort_by_x):
    """
    Many ties still equal the reference.

    Descriptors drawn from a few prototypes tie often: ties, the search-back bound and the
    slice path (points sorted by x, as the estimator keeps them) must all follow the definition.
    """
    rng = np.random.default_rng(int(radius) + sort_by_x)
    prototypes = rng.integers(0, 3, (5, 324), dtype=np.uint8)
    prev, cur = prototypes[rng.integers(0, 5, 40)], prototypes[rng.integers(0, 5, 45)]
    prev_points = rng.uniform(0, 200, (40, 2)).astype(np.float32)
    cur_points = rng.uniform(0, 200, (45, 2)).astype(np.float32)
    if sort_by_x:
        prev_points = prev_points[np.argsort(prev_points[:, 0])]
        cur_points = cur_points[np.argsort(cur_points[:, 0])]
    found = match(prev, cur, prev_points, cur_points, MatchConfig(search_radius=radius))
    assert as_tuples(found) == reference_match(prev, cur, prev_points, cur_points, radius)


@pytest.mark.parametrize('blocker_first', [True, False])
def test_a_point_that_chose_another_still_blocks_through_its_second_best(blocker_first):
    """
    A point that chose another still blocks through its second best.

    The search back skips only points whose second-best is beyond the chooser's distance:
    A (all 0) chooses X (all 0) but is as close to J (all 1) as J's chooser B (all 2) is, so
    whichever of A and B has the lower index takes J in the search back.
    """
    a, b = np.zeros(324, np.uint8), np.full(324, 2, np.uint8)
    prev = np.vstack([a, b] if blocker_first else [b, a])
    cur = np.vstack([np.zeros(324, np.uint8), np.ones(324, np.uint8)])
    found = as_tuples(match(prev, cur, config=BRUTE_FORCE))
    assert found == reference_match(prev, cur)
    a_index = 0 if blocker_first else 1
    expected_pairs = [(a_index, 0)] if blocker_first else [(0, 1), (1, 0)]
    assert [(i, j) for i, j, _, _ in found] == expected_pairs


@pytest.mark.parametrize('radius', [100.00000001, 99.99999999, 64.0000001, 80.0])
def test_a_radius_not_exact_in_float32_keeps_every_pair_the_mask_admits(radius):
    """
    A radius not exact in float32 keeps every pair the mask admits.

    Strips are assigned in float64 and their limits carry a hair of slack, so a pair the
    radius admits is never lost at a strip edge (it was, with a float32 division).
    """
    descriptor = np.zeros((1, 324), np.uint8)
    for x in (2 * radius, 2 * max(radius, 64.0), 200.0):
        prev_points, cur_points = np.float32([[x, 0.0]]), np.float32([[x - radius, 0.0]])
        found = match(descriptor, descriptor, prev_points, cur_points,
                      MatchConfig(search_radius=radius))
        assert as_tuples(found) == reference_match(descriptor, descriptor, prev_points,
                                                   cur_points, radius)


def test_a_pair_the_float32_mask_admits_at_a_strip_edge_is_kept():
    """
    A pair the float32 mask admits at a strip edge is kept.

    63.99999999 px is 64 in float32, so the mask admits points 64 px apart: the strips'
    float64 limits (e.g. 128 - 63.99999999 > 64) must not cut such a pair off, either way.
    """
    radius = 63.99999999
    descriptor = np.zeros((1, 324), np.uint8)
    for a, b in ((128.0, 64.0), (np.nextafter(np.float32(64), np.float32(0)), 128.0)):
        for prev_points, cur_points in ((np.float32([[a, 7]]), np.float32([[b, 7]])),
                                        (np.float32([[b, 7]]), np.float32([[a, 7]]))):
            assert radius_mask(prev_points, cur_points, radius).tolist() == [[1]]
            found = match(descriptor, descriptor, prev_points, cur_points,
                          MatchConfig(search_radius=radius))
            assert as_tuples(found) == [(0, 0, 0, 4212)]


def test_each_match_names_its_runner_up_or_minus_one():
    """Test that runner_up is the second-best current index, -1 without a second candidate."""
    prev = np.zeros((1, 324), np.uint8)
    cur = np.vstack([np.full(324, 3, np.uint8), np.full(324, 1, np.uint8),
                     np.full(324, 2, np.uint8)])
    result = match(prev, cur, config=BRUTE_FORCE)
    assert result.cur_idx.tolist() == [1] and result.runner_up.tolist() == [2]
    alone = match(prev, cur[:1], config=BRUTE_FORCE)
    assert alone.runner_up.tolist() == [-1] and alone.gap.tolist() == [MAX_DISTANCE - 3 * 324]
    far = match(prev, cur, np.float32([[0, 0]]), np.float32([[0, 0], [5, 0], [500, 0]]),
                MatchConfig(search_radius=80.0))  # the second best is beyond the radius
    assert far.cur_idx.tolist() == [1] and far.runner_up.tolist() == [0]
    kept = result.select(np.array([True]))
    assert kept.runner_up.tolist() == [2]
