import numpy as np
import pytest
from syba_ros.core.basis import (bank_to_masks, default_bank, DEFAULT_SEED, generate_bank,
                                 masks_to_bank, SBI_COUNT, SBI_ONES, SBI_PIXELS, validate_bank)


def test_default_bank_shape_and_ones():
    bank = default_bank()
    assert bank.shape == (SBI_COUNT, SBI_PIXELS) == (9, 25)
    assert set(np.unique(bank)) == {0, 1}
    assert (bank.sum(axis=1) == SBI_ONES).all()
    assert len({tuple(row) for row in bank}) == SBI_COUNT  # all distinct


def test_documented_rule_reproduces_the_stored_bank():
    assert np.array_equal(generate_bank(DEFAULT_SEED), default_bank())


def test_rule_is_seedable_and_repeatable():
    assert np.array_equal(generate_bank(7), generate_bank(7))
    assert not np.array_equal(generate_bank(7), generate_bank(8))
    assert (generate_bank(7).sum(axis=1) == SBI_ONES).all()


def test_masks_round_trip():
    bank = generate_bank(3)
    assert np.array_equal(masks_to_bank(bank_to_masks(bank)), bank)


@pytest.mark.parametrize('bad', [np.zeros((9, 24)), np.full((9, 25), 2), np.zeros((9, 4, 4)),
                                 np.ones((9, 25)),  # 25 ones: more than the paper's K = 13
                                 np.zeros((10, 25)), np.zeros((0, 25)),  # M is 1..9
                                 np.zeros((9, 25)),  # SBIs that measure nothing
                                 np.vstack([generate_bank(3)[:8], np.zeros((1, 25))])])
def test_validate_bank_rejects(bad):
    with pytest.raises(ValueError):
        validate_bank(bad)
