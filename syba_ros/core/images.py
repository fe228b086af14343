"""
Camera frames as the core sees them.

Single-channel gray (``to_gray``), 16-bit gray on one 8-bit scale per stream (``Gray8``), and
frames of more pixels than the pipeline works on shrunk to that many (``shrunk_size``,
``shrink``), and points followed from one frame to another (``lucas_kanade``).
See docs/ros_interface.md, "Camera input", for the encodings.
"""
import math

import cv2
import numpy as np


def to_gray(image: np.ndarray) -> np.ndarray:
    """Single-channel view of an image: uint8/uint16 gray, BGR or BGRA become gray."""
    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16) or image.size == 0:  # before OpenCV sees it
        raise ValueError(f'need a non-empty uint8/uint16 image, got {image.dtype} {image.shape}')
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3 and image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        image = cv2.cvtColor(image, code)
    if image.ndim != 2 or image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f'need a uint8/uint16 gray, BGR or BGRA image, got {image.dtype} '
                         f'{image.shape}')
    return image


def narrowed(width: int, height: int, to_width: int) -> tuple:
    """Return the (width, height) of a frame narrowed to ``to_width``, aspect kept."""
    return int(to_width), max(int(round(height * to_width / width)), 1)


def shrunk_size(width: int, height: int, max_pixels: int) -> tuple:
    """
    Return the (width, height) a frame is worked on: at most ``max_pixels``, aspect kept.

    A frame of no more pixels (or ``max_pixels`` 0) keeps its size; a larger one is narrowed
    to the widest width whose frame (its height rounded to the aspect) fits ``max_pixels``, or
    to 1 px wide, over the count, when not even that does (a frame more than ``max_pixels``
    times as tall as it is wide).
    """
    if max_pixels <= 0 or width * height <= max_pixels:
        return int(width), int(height)
    fits, over = 1, int(width)  # the frame's pixels grow with its width
    while over - fits > 1:
        middle = (fits + over) // 2
        if math.prod(narrowed(width, height, middle)) <= max_pixels:
            fits = middle
        else:
            over = middle
    return narrowed(width, height, fits)


def shrink(image: np.ndarray, size) -> np.ndarray:
    """Return the image resized to ``size`` (width, height) by area averaging, or as it is."""
    if (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)


def shrink_factors(image_shape, size) -> tuple:
    """
    Return (sx, sy), px of ``size`` per px of frames of ``image_shape`` (h, w, ...), or None.

    None unless ``size`` is such frames narrowed (``narrowed``, as ``shrunk_size`` makes them
    for some pixel count; their own size included): a field or map of that size was made on
    them, shrunk.
    """
    height, width = image_shape[:2]
    if not 0 < size[0] <= width or tuple(size) != narrowed(width, height, size[0]):
        return None
    return size[0] / width, size[1] / height


def first_set_row(mask: np.ndarray, reach: int = 0) -> int:
    """
    Return the first row of ``mask`` with a set pixel, less ``reach`` (0 if none is set).

    Where work on a mask that is empty above some row (a moving camera's sky) may start, when
    a filter reaching ``reach`` rows is to give what it gives on the whole mask.
    """
    return max(int(np.argmax(mask.max(axis=1) > 0)) - int(reach), 0)


def lucas_kanade(source: np.ndarray, target: np.ndarray, points: np.ndarray, guess: np.ndarray,
                 window: int, levels: int, iterations: int) -> tuple:
    """
    Return ((N, 2) float32 px, (N,) bool): ``points`` of ``source`` followed into ``target``.

    Pyramidal Lucas-Kanade (``levels`` above the frame, a ``window`` px square, at most
    ``iterations`` or a 0.01 px step) from each point's ``guess`` (N, 2) px in ``target``:
    the motion a matcher or a camera model already gives, which leaves it the rest to follow.
    False where it lost the point. Each point is followed on its own.
    """
    moved, found, _ = cv2.calcOpticalFlowPyrLK(
        source, target, np.asarray(points, np.float32).reshape(-1, 1, 2),
        np.asarray(guess, np.float32).reshape(-1, 1, 2).copy(), winSize=(window, window),
        maxLevel=levels, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                   iterations, 0.01),
        flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    return moved.reshape(-1, 2), found.ravel() == 1


def resize_matrix(factors) -> np.ndarray:
    """
    Return the 3x3 map from a frame's px to its px resized by ``factors`` (sx, sy).

    Pixel centres as ``cv2.resize`` places them: the centre of px 0 lands on (0.5 sx - 0.5).
    """
    sx, sy = factors
    return np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])


class Gray8:
    """
    uint16 -> uint8 with one scale for a whole stream, so that frames compare.

    Each frame is shifted right by the bits above 8 of the largest value seen since the last
    reset (a 12-bit sensor: >> 4) instead of being stretched to its own range: Lucas-Kanade
    and frame differencing compare gray levels across frames. uint8 passes through.
    """

    def __init__(self):
        self.bits = 8

    def observe(self, gray: np.ndarray):
        """Widen the stream's scale to hold this frame's values."""
        if gray.dtype != np.uint8 and gray.size:
            self.bits = max(self.bits, int(gray.max()).bit_length())

    def convert(self, gray: np.ndarray) -> np.ndarray:
        """Return the frame on the stream's current scale (observe it first)."""
        if gray.dtype == np.uint8:
            return gray
        return (gray >> (self.bits - 8)).astype(np.uint8)

    def __call__(self, gray: np.ndarray) -> np.ndarray:
        self.observe(gray)
        return self.convert(gray)

    def reset(self):
        self.bits = 8
