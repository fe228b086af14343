"""
The synthetic basis images (SBIs) that SYBA compares every 5x5 cell against.

The bank is drawn by a documented rule (``generate_bank``) and the default one is stored as
literal bit masks. See docs/architecture.md, "Files by responsibility".
"""
import numpy as np

SBI_SIDE = 5
SBI_PIXELS = SBI_SIDE * SBI_SIDE  # N in the paper
SBI_ONES = 13  # K: ones per SBI
SBI_COUNT = 9  # M: SBIs needed for N=25, K=13
DEFAULT_SEED = 2016

# Bit i (LSB first) is pixel i of the 5x5 SBI in row-major order: the bank of DEFAULT_SEED
# (2016, the year of the SYBA journal paper). Stored as literals so the descriptor never depends
# on numpy's random stream staying the same; a test checks that generate_bank still reproduces it.
DEFAULT_BANK_MASKS = (
    0x1d4c38e, 0x07f8866, 0x155ab13, 0x05ef906, 0x1e4b712,
    0x051f13d, 0x0cf5e50, 0x1da4e83, 0x16269f2,
)


def generate_bank(seed: int = DEFAULT_SEED) -> np.ndarray:
    """
    Draw a bank by the documented rule: (9, 25) uint8 of 0/1, 13 ones per row.

    The paper draws the SBIs once "from normally distributed pseudo-random numbers" and reuses
    them; it does not say how. Our rule, so anyone can regenerate the bank::

        rng = numpy.random.Generator(numpy.random.PCG64(seed))
        for each of the M = 9 SBIs in turn:
            z = rng.standard_normal(25)             # one N(0, 1) draw per pixel, row-major
            ones = the K = 13 positions of the largest z (ties by the lower position)
        an SBI equal to an earlier one is redrawn (never happens for the default seed)
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    bank = []
    while len(bank) < SBI_COUNT:
        z = rng.standard_normal(SBI_PIXELS)
        order = np.argsort(-z, kind='stable')
        sbi = np.zeros(SBI_PIXELS, np.uint8)
        sbi[order[:SBI_ONES]] = 1
        if not any(np.array_equal(sbi, other) for other in bank):
            bank.append(sbi)
    return np.stack(bank)


def masks_to_bank(masks) -> np.ndarray:
    """(9, 25) 0/1 bank from 25-bit integer masks (bit i = pixel i)."""
    bits = (np.asarray(masks, np.int64)[:, None] >> np.arange(SBI_PIXELS)) & 1
    return bits.astype(np.uint8)


def bank_to_masks(bank: np.ndarray) -> tuple:
    """Inverse of masks_to_bank."""
    weights = np.left_shift(1, np.arange(SBI_PIXELS, dtype=np.int64))
    return tuple(int(m) for m in (bank.astype(np.int64) * weights).sum(axis=1))


def default_bank() -> np.ndarray:
    """Return the bank every syba_ros descriptor uses unless told otherwise."""
    return masks_to_bank(DEFAULT_BANK_MASKS)


def validate_bank(bank: np.ndarray) -> np.ndarray:
    """Return bank as (M, 25) uint8 or raise ValueError saying what is wrong."""
    bank = np.asarray(bank)
    if bank.ndim == 3:
        bank = bank.reshape(bank.shape[0], -1)
    if bank.ndim != 2 or bank.shape[1] != SBI_PIXELS:
        raise ValueError(f'SBI bank must be (M, 25) or (M, 5, 5), got shape {bank.shape}')
    if not 1 <= len(bank) <= SBI_COUNT:  # the matcher measures gaps up to 36 x 9 x 13
        raise ValueError(f"SBI bank must have 1..{SBI_COUNT} SBIs (the paper's M), got "
                         f'{len(bank)}')
    if not np.isin(bank, (0, 1)).all():
        raise ValueError('SBI bank must hold only 0 and 1')
    ones = bank.sum(axis=1)
    if (ones == 0).any():
        raise ValueError('an SBI needs at least one 1: an empty one measures nothing')
    if (ones > SBI_ONES).any():  # the matcher's codes hold SSMs of 0..K
        raise ValueError(f"an SBI may have at most {SBI_ONES} ones (the paper's K), got "
                         f'{int(ones.max())}')
    return bank.astype(np.uint8)
