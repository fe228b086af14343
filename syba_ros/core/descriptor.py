"""
The SYBA descriptor: 36 cells x 9 SBI similarity measures of a binarised 30x30 region.

Exactly the paper's definition, in integer arithmetic (``describe``).
See docs/architecture.md, "Files by responsibility".
"""
from dataclasses import dataclass

import cv2
import numpy as np

from .basis import default_bank, SBI_SIDE, validate_bank

REGION_SIZE = 30
REGION_HALF = REGION_SIZE // 2
CELLS_PER_SIDE = REGION_SIZE // SBI_SIDE
CELL_COUNT = CELLS_PER_SIDE * CELLS_PER_SIDE
DESCRIPTOR_LENGTH = CELL_COUNT * 9
PACKED_BYTES = DESCRIPTOR_LENGTH // 2  # 4 bits per SSM: 1296 bits


@dataclass(frozen=True)
class DescribedKeypoints:
    """Keypoints that got a descriptor, and how many were dropped at the border."""

    points: np.ndarray  # (K, 2) float32 x, y as detected (sub-pixel if the detector gives it)
    descriptors: np.ndarray  # (K, 324) uint8, values 0..13
    kept: np.ndarray  # (K,) int indices into the input points
    dropped: int  # input points whose 30x30 region leaves the image

    def __len__(self):
        return len(self.points)


def region_origins(points: np.ndarray) -> np.ndarray:
    """Top-left corner (col, row) of each keypoint's 30x30 region, as int64."""
    centres = np.floor(np.asarray(points, np.float64) + 0.5).astype(np.int64)
    return centres - REGION_HALF


def region_fits(points: np.ndarray, image_shape) -> np.ndarray:
    """Boolean mask: whose 30x30 region lies wholly inside an image of image_shape (h, w, ...)."""
    height, width = image_shape[:2]
    points = np.asarray(points, np.float64).reshape(-1, 2)
    # NaN, inf and huge values cast to INT64_MIN, and the origin would wrap around into range
    castable = (np.abs(points) < 2**31).all(axis=1)
    origins = region_origins(np.where(castable[:, None], points, -REGION_SIZE))
    return (castable & (origins[:, 0] >= 0) & (origins[:, 1] >= 0)
            & (origins[:, 0] + REGION_SIZE <= width) & (origins[:, 1] + REGION_SIZE <= height))


def binary_regions(gray: np.ndarray, origins: np.ndarray) -> np.ndarray:
    """
    (K, 30, 30) uint8 binary FRIs: 1 where a pixel is brighter than its region's mean.

    For integers, 900 p > sum exactly when p > floor(sum / 900), so the test runs on the
    pixels' own dtype against one integer threshold per region.
    """
    windows = np.lib.stride_tricks.sliding_window_view(gray, (REGION_SIZE, REGION_SIZE))
    regions = windows[origins[:, 1], origins[:, 0]]
    flat = regions.reshape(len(origins), -1)
    if gray.dtype == np.uint8:  # OpenCV's int32 row sums are exact and 10x faster than numpy's
        sums = cv2.reduce(flat, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[:, 0]
    else:  # OpenCV has no 16-bit -> int32 row sum
        sums = flat.sum(axis=1, dtype=np.int64)
    thresholds = (sums // (REGION_SIZE * REGION_SIZE)).astype(gray.dtype)
    return (regions > thresholds[:, None, None]).view(np.uint8)


def similarity_measures(binary: np.ndarray, bank: np.ndarray) -> np.ndarray:
    """
    Return the SSMs (K, 36, M) of binary FRIs (K, 30, 30): per cell and SBI, the ones they share.

    The FRIs are transposed once (pixel-major, keypoints along rows), so pixel (r, q) of every
    cell is a (6, 6, K) view whose rows run over the keypoints; an SBI's measures for all
    cells are then the sum of the 13 views at its ones: integer adds over long rows, no
    multiplication, and one more transpose gives the keypoint-major result.
    """
    bank = validate_bank(bank)
    binary = np.ascontiguousarray(binary, np.uint8)  # 0/1 of any dtype; OpenCV takes no bool
    k = binary.shape[0]
    if k == 0:
        return np.zeros((0, CELL_COUNT, len(bank)), np.uint8)
    pixels = cv2.transpose(binary.reshape(k, REGION_SIZE * REGION_SIZE)).reshape(
        CELLS_PER_SIDE, SBI_SIDE, CELLS_PER_SIDE, SBI_SIDE, k)  # (cell row, r, cell col, q, K)
    measures = np.zeros((CELLS_PER_SIDE, CELLS_PER_SIDE, len(bank), k), np.uint8)
    for m, sbi in enumerate(bank):
        for position in np.flatnonzero(sbi):
            measures[:, :, m] += pixels[:, position // SBI_SIDE, :, position % SBI_SIDE]
    return cv2.transpose(measures.reshape(CELL_COUNT * len(bank), k)).reshape(
        k, CELL_COUNT, len(bank))


def check_gray(gray: np.ndarray) -> np.ndarray:
    """Accept a 2-D uint8 or uint16 image; raise ValueError otherwise."""
    gray = np.asarray(gray)
    if gray.ndim != 2:
        raise ValueError(f'SYBA needs a single-channel image, got shape {gray.shape}')
    if gray.dtype not in (np.uint8, np.uint16):
        raise ValueError(f'SYBA needs a uint8 or uint16 image, got {gray.dtype}')
    return gray


def describe(gray: np.ndarray, points: np.ndarray, bank: np.ndarray = None) -> DescribedKeypoints:
    """
    Return the SYBA descriptors of the keypoints whose region fits in the image.

    Exactly the paper's definition, in integer arithmetic:

    * the feature region image (FRI) is the 30x30 block of rows y-15..y+14 and columns
      x-15..x+14 around the keypoint (x, y), taken as float32 (as the detectors give it),
      rounded to the nearest pixel (halves round up);
    * a pixel is 1 when it is brighter than the mean of the 900 pixels, tested exactly in
      integers as 900 * p > sum(FRI);
    * the binary FRI is split into 6x6 non-overlapping 5x5 cells (row-major), and each cell's
      SYBA similarity measure (SSM) against SBI m is the number of positions that are 1 in both
      (0..13).

    The descriptor is the 324 SSMs, cell-major then SBI (index = 9 * cell + m), as uint8.
    Keypoints whose region does not fit inside the image are dropped and counted, never padded.
    """
    gray = check_gray(gray)
    points = np.asarray(points, np.float32).reshape(-1, 2)
    bank = default_bank() if bank is None else bank
    fits = region_fits(points, gray.shape)
    kept = np.flatnonzero(fits)
    if len(kept):
        binary = binary_regions(gray, region_origins(points[kept]))
        descriptors = similarity_measures(binary, bank).reshape(len(kept), -1)
    else:
        descriptors = np.zeros((0, CELL_COUNT * len(bank)), np.uint8)
    return DescribedKeypoints(points[kept], descriptors, kept, int(len(points) - len(kept)))


def pack(descriptors: np.ndarray) -> np.ndarray:
    """Pack (K, 324) SSMs into (K, 162) bytes, 4 bits each (even index in the high nibble)."""
    d = np.asarray(descriptors, np.uint8)
    if d.shape[-1] % 2 or (d > 15).any():
        raise ValueError('packing needs an even number of SSMs, each 0..15')
    return (d[..., 0::2] << 4) | d[..., 1::2]


def unpack(packed: np.ndarray) -> np.ndarray:
    """Inverse of pack."""
    p = np.asarray(packed, np.uint8)
    out = np.empty(p.shape[:-1] + (p.shape[-1] * 2,), np.uint8)
    out[..., 0::2] = p >> 4
    out[..., 1::2] = p & 0x0F
    return out
