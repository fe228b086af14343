import numpy as np
import pytest
from syba_ros.core.basis import default_bank
from syba_ros.core.descriptor import (describe, DESCRIPTOR_LENGTH, pack, PACKED_BYTES,
                                      similarity_measures, unpack)


def textured(height=120, width=160, seed=0):
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (height, width), dtype=np.uint8)


def reference_descriptor(gray, x, y, bank):
    """Return the paper's definition written as plainly as possible, one keypoint, Python loops."""
    cx, cy = int(np.floor(x + 0.5)), int(np.floor(y + 0.5))
    region = gray[cy - 15:cy + 15, cx - 15:cx + 15].astype(np.int64)
    mean_times_900 = int(region.sum())
    binary = [[1 if int(p) * 900 > mean_times_900 else 0 for p in row] for row in region]
    values = []
    for cell_row in range(6):
        for cell_col in range(6):
            cell = [binary[cell_row * 5 + r][cell_col * 5 + c] for r in range(5) for c in range(5)]
            for sbi in bank:
                values.append(sum(a & int(b) for a, b in zip(cell, sbi)))
    return np.array(values, np.uint8)


def test_matches_plain_reference_implementation():
    gray = textured()
    points = np.array([[40.0, 40.0], [80.4, 60.6], [120.5, 90.2]], np.float32)
    result = describe(gray, points)
    assert result.descriptors.shape == (3, DESCRIPTOR_LENGTH) == (3, 324)
    for (x, y), descriptor in zip(points, result.descriptors):
        assert np.array_equal(descriptor, reference_descriptor(gray, x, y, default_bank()))


def test_figure2_like_cell_gives_known_measures():
    # A cell with ones in its top two rows and left column; SBI 1 shares exactly 2 of them,
    # SBI 2 shares 10 (like the paper's Figure 2, where the measures are 2 and 10).
    cell = np.zeros((5, 5), np.uint8)
    cell[:2, :] = 1
    cell[:, 0] = 1
    sbi1 = np.zeros(25, np.uint8)
    sbi1[[0, 1]] = 1  # two of the cell's ones
    sbi1[[12, 13, 14, 17, 18, 19, 22, 23, 24, 16, 21]] = 1  # eleven of its zeros
    sbi2 = np.zeros(25, np.uint8)
    sbi2[[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]] = 1  # ten ones of the cell
    sbi2[[12, 13, 14]] = 1
    bank = np.stack([sbi1, sbi2])
    assert (bank.sum(axis=1) == 13).all()
    region = np.zeros((1, 30, 30), np.uint8)
    region[0, :5, :5] = cell  # the upper-left cell, as highlighted in Figure 2
    region[0, 25:, 25:] = 1  # the lower-right cell: all ones share all 13 of each SBI
    measures = similarity_measures(region, bank)
    assert measures.shape == (1, 36, 2)
    assert measures[0, 0].tolist() == [2, 10]
    assert measures[0, 35].tolist() == [13, 13]
    assert measures[0, 1:35].sum() == 0


def test_every_value_in_range_and_repeatable():
    gray = textured(200, 300, seed=5)
    rng = np.random.default_rng(1)
    points = rng.uniform(15, [285, 185], (500, 2)).astype(np.float32)
    first = describe(gray, points).descriptors
    assert first.dtype == np.uint8 and first.min() >= 0 and first.max() <= 13
    assert np.array_equal(first, describe(gray.copy(), points.copy()).descriptors)


@pytest.mark.parametrize('gain,offset', [(2, 10), (1, 100), (3, 0)])
def test_invariant_to_intensity_gain_and_offset(gain, offset):
    gray = textured(seed=2) // 4  # 0..63 leaves room for a*I + b without saturation
    points = np.array([[30, 30], [70, 50], [110, 80], [130, 95]], np.float32)
    brighter = (gray.astype(np.int32) * gain + offset).astype(np.uint8)
    assert np.array_equal(describe(gray, points).descriptors,
                          describe(brighter, points).descriptors)


def test_uint16_images_are_described_like_their_8bit_values():
    gray = textured(seed=3)
    points = np.array([[50, 50], [100, 70]], np.float32)
    wide = gray.astype(np.uint16) * 257
    assert np.array_equal(describe(gray, points).descriptors, describe(wide, points).descriptors)


def test_regions_leaving_the_image_are_dropped_and_counted():
    gray = textured(100, 100)
    points = np.array([[15, 15], [14.4, 50], [50, 85], [50, 85.6], [84, 50], [85, 50]],
                      np.float32)
    result = describe(gray, points)
    # 15 -> rows 0..29 fits; 14.4 rounds to 14 -> starts at -1; 85 -> rows 70..99 fits;
    # 85.6 rounds to 86 -> ends at 100; x = 84 fits; x = 85 fits (cols 70..99).
    assert result.kept.tolist() == [0, 2, 4, 5]
    assert result.dropped == 2
    assert np.array_equal(result.points, points[[0, 2, 4, 5]])


def test_pack_is_1296_bits_and_round_trips():
    descriptors = describe(textured(), np.array([[60, 60], [90, 70]], np.float32)).descriptors
    packed = pack(descriptors)
    assert packed.shape == (2, PACKED_BYTES) and PACKED_BYTES * 8 == 1296
    assert np.array_equal(unpack(packed), descriptors)


def test_rejects_colour_and_float_images():
    with pytest.raises(ValueError):
        describe(np.zeros((60, 60, 3), np.uint8), np.array([[30, 30]]))
    with pytest.raises(ValueError):
        describe(np.zeros((60, 60), np.float32), np.array([[30, 30]]))
