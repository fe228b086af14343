"""
The difference cue: |current - warped previous| above a threshold, opened and closed.

See docs/monitoring.md, "Vehicle surrounding monitoring", item 2 (Detection).
"""
from typing import Optional

import cv2
import numpy as np

from .detection_config import DetectionConfig
from .images import first_set_row


def blur(image: np.ndarray, size: int) -> np.ndarray:
    """Return the Gaussian blur both frames get before any differencing (size 1: none)."""
    return image if size <= 1 else cv2.GaussianBlur(image, (size, size), 0)


def clean_mask(mask: np.ndarray, config: DetectionConfig) -> np.ndarray:
    """Return the opening (speckle) and closing (small holes) every change mask gets."""
    if config.open_size > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((config.open_size,) * 2, np.uint8))
    if config.close_size > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                                np.ones((config.close_size,) * 2, np.uint8))
    return mask


def _masked_median(values: np.ndarray, where: np.ndarray, bins: int) -> Optional[float]:
    """
    Return the median of integer values in [0, bins) where ``where`` (uint8) is set, or None.

    As ``np.median`` gives it (the mean of the two middle values), from a histogram: a
    frame's worth of pixels is counted, not sorted.
    """
    counts = np.cumsum(cv2.calcHist([values], [0], where, [bins], [0, bins]).ravel()
                       .astype(np.int64))  # float32 counts are exact, their sums need not be
    total = int(counts[-1])
    if total == 0:
        return None
    low, high = np.searchsorted(counts, [(total - 1) // 2 + 1, total // 2 + 1])
    return 0.5 * (int(low) + int(high))


def median_departure(signed: np.ndarray, where: np.ndarray) -> int:
    """
    Return the median of integer departures in [-255, 255] where ``where`` (uint8) is set.

    0 where nothing is set. What a change of exposure adds to every pixel of a frame alike.
    """
    median = _masked_median((signed + 255).astype(np.uint16), where, 511)
    return int(median - 255) if median is not None else 0


def difference_mask(current: np.ndarray, warped_previous: np.ndarray, valid: np.ndarray,
                    config: DetectionConfig):
    """
    Return (uint8 mask of changed pixels with a source, threshold used) for two gray frames.

    The frames' median difference over the pixels with a source is taken out first: a change
    of exposure (a shadow over the road, a bridge overhead) shifts every pixel alike and is
    no object. Rows above the first with a source (a moving camera's sky) are not looked at,
    beyond what the blur and the morphology reach: the mask is the same as from whole frames.
    """
    top = first_set_row(valid, config.blur_size // 2 + config.open_size + config.close_size)
    current, warped_previous, valid = current[top:], warped_previous[top:], valid[top:]
    signed = cv2.subtract(blur(current, config.blur_size), blur(warped_previous, config.blur_size),
                          dtype=cv2.CV_16S)
    source = (valid > 0).astype(np.uint8)
    offset = median_departure(signed, source)
    difference = np.abs(signed - offset).astype(np.uint16)
    threshold = float(config.threshold)
    if config.adaptive:
        median = _masked_median(difference, source, 511)
        sigma = 1.4826 * median if median is not None else 0.0
        threshold = max(float(config.adaptive_floor), config.adaptive_k * sigma)
    mask = np.zeros((top + len(source), source.shape[1]), np.uint8)
    mask[top:] = clean_mask((difference > threshold).view(np.uint8) * source * np.uint8(255),
                            config)
    return mask, threshold
