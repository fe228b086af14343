"""
The difference cue: |current - warped previous| above a threshold, opened and closed.

See docs/monitoring.md, "Vehicle surrounding monitoring", item 2 (Detection).
"""
import cv2
import numpy as np

from .detection_config import DetectionConfig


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


def difference_mask(current: np.ndarray, warped_previous: np.ndarray, valid: np.ndarray,
                    config: DetectionConfig):
    """
    Return (uint8 mask of changed pixels with a source, threshold used) for two gray frames.

    The frames' median difference over the pixels with a source is taken out first: a change
    of exposure (a shadow over the road, a bridge overhead) shifts every pixel alike and is
    no object.
    """
    a = blur(current, config.blur_size).astype(np.int16)
    b = blur(warped_previous, config.blur_size).astype(np.int16)
    signed = a - b
    inside = signed[valid > 0]
    offset = int(np.median(inside)) if inside.size else 0
    difference = np.abs(signed - offset).astype(np.uint16)
    threshold = float(config.threshold)
    if config.adaptive:
        inside = difference[valid > 0]
        sigma = 1.4826 * float(np.median(inside)) if inside.size else 0.0
        threshold = max(float(config.adaptive_floor), config.adaptive_k * sigma)
    mask = np.where((difference > threshold) & (valid > 0), 255, 0).astype(np.uint8)
    return clean_mask(mask, config), threshold
