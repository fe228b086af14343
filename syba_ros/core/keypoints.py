"""
Keypoint detection with grid bucketing.

Harris, Shi-Tomasi, FAST, AKAZE or SIFT points, bucketed so the field covers the whole image.
See docs/benchmark.md, "What is measured".
"""
from dataclasses import dataclass

import cv2
import numpy as np

from .config import check, setting
from .descriptor import REGION_SIZE

DETECTORS = ('harris', 'gftt', 'fast', 'akaze', 'sift')


@dataclass(frozen=True)
class KeypointConfig:
    detector: str = setting('harris', 'keypoint detector', choices=DETECTORS)
    max_keypoints: int = setting(1000, 'most keypoints kept per frame', 1, 20000)
    grid_rows: int = setting(4, 'bucketing grid rows', 1, 64)
    grid_cols: int = setting(8, 'bucketing grid columns', 1, 64)
    quality: float = setting(0.001, 'harris/gftt: weakest corner kept, as a fraction of the '
                                    'strongest', 1e-6, 0.5)
    min_distance: int = setting(3, 'harris/gftt: side of the non-maximum suppression square, px '
                                   '(odd and at least 3: 1-3 are the same, an even side rounds '
                                   'up)', 1, 99)
    fast_threshold: int = setting(12, 'fast: intensity threshold', 1, 255)
    subpixel: bool = setting(False, 'harris/gftt: refine corners with cornerSubPix')

    def validate(self):
        """Raise ValueError naming the first invalid field."""
        return check(self)


_BAND_ROWS = 64  # rows per band: the response's float images stay in the CPU cache
# akaze and sift build scale spaces: below the SYBA region's side (where no point could be
# described anyway) they find nothing here; OpenCV's AKAZE corrupts the heap on a 1-row image
_MIN_SCALE_SPACE_SIDE = REGION_SIZE
_RESPONSE_PAD = 2  # context rows a 3x3 Sobel and a 3x3 block need on each side


def _response(image, harris):
    """Harris (k = 0.04) or minimum-eigenvalue response, 3x3 Sobel, 3x3 block."""
    return cv2.cornerHarris(image, 3, 3, 0.04) if harris else cv2.cornerMinEigenVal(image, 3, 3)


def local_maxima(gray8, harris=True, side=3, quality=0.0, wanted=None):
    """
    Return the local maxima of the corner response, (N, 2) pixels and (N,) responses.

    A pixel is a local maximum when its response is positive, the largest of its side x side
    square and above ``quality`` x the strongest such pixel.

    ``wanted`` = (left, top, right, bottom) limits the pixels to [left, right) x [top, bottom)
    (the floor follows the strongest of them); the rest of the image only gives context.
    Computed in bands of rows, each with the context its response and its squares need, so the
    result is the whole image's (up to float rounding: OpenCV's box filter keeps running sums,
    so a response depends in its last bit on where its band starts; the bands always start at
    multiples of ``_BAND_ROWS``, so ``wanted`` changes no response). Single-threaded this is
    about 1.5x faster on a KITTI frame than whole-image passes, as the float images of a band
    stay in the CPU cache. Each band already drops the pixels under quality x the strongest
    found so far, which can only be lower than the final floor.
    """
    height, width = gray8.shape[:2]
    left, top, right, bottom = wanted or (0, 0, width, height)
    pad = _RESPONSE_PAD + side // 2
    square = np.ones((side, side), np.uint8)
    points, responses = [], []
    strongest = 0.0
    for band in range(top - top % _BAND_ROWS, bottom, _BAND_ROWS):
        first = max(0, band - pad)
        response = _response(gray8[first:min(height, band + _BAND_ROWS + pad)], harris)
        band_top, band_bottom = max(band, top), min(band + _BAND_ROWS, bottom)
        rows = slice(band_top - first, band_bottom - first)
        inner = response[rows, left:right]
        square_max = cv2.dilate(response, square)[rows, left:right]
        # numpy, not cv2.compare: OpenCV takes a 1x1 band for a scalar
        found = cv2.findNonZero(((inner >= square_max) & (inner > quality * strongest))
                                .view(np.uint8))
        if found is not None:
            found = found.reshape(-1, 2)
            responses.append(inner[found[:, 1], found[:, 0]])
            points.append(found + np.int32([left, band_top]))
            strongest = max(strongest, float(responses[-1].max()))
    if not points:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    points, responses = np.concatenate(points).astype(np.float32), np.concatenate(responses)
    above = responses > quality * strongest
    return points[above], responses[above]


def _corners(gray8, config, harris, border=0):
    """
    Local maxima of the corner response above the floor, with the response as strength.

    The floor is ``quality`` x the strongest of these corners. With a border, only corners where
    points are wanted (border <= x <= width - border, likewise y) count, and the response is
    computed only there plus the context the Sobel, block and suppression squares need: the
    corners are the whole image's there, and a strong corner in the border (where no region
    fits) does not raise the floor.
    """
    side = max(3, config.min_distance | 1)  # odd square of about min_distance px
    context = _RESPONSE_PAD + side // 2
    height, width = gray8.shape
    if min(height, width) < 2 * border:  # no point is wanted
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    top, left = max(0, border - context), max(0, border - context)
    bottom = min(height, height - border + 1 + context)
    right = min(width, width - border + 1 + context)
    wanted = (border - left, border - top, min(width, width - border + 1) - left,
              min(height, height - border + 1) - top)
    corners, strength = local_maxima(gray8[top:bottom, left:right], harris, side,
                                     config.quality, wanted)
    corners += np.float32([left, top])
    if config.subpixel and len(corners):
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 10, 0.03)
        corners = cv2.cornerSubPix(gray8, corners.copy(), (3, 3), (-1, -1), criteria)
    return corners, strength


def _opencv_keypoints(detector, gray8):
    keypoints = detector.detect(gray8, None)
    points = np.array([k.pt for k in keypoints], np.float32).reshape(-1, 2)
    responses = np.array([k.response for k in keypoints], np.float32)
    return points, responses


def detect(gray8: np.ndarray, config: KeypointConfig, valid=None, border=0):
    """
    Return points (N, 2) float32 and responses (N,), bucketed and capped at max_keypoints.

    Detectors (all in pip OpenCV 4.x):

    * ``harris``: Harris corners (the paper's choice for hardware): local maxima of OpenCV's
      Harris response (3x3 Sobel, 3x3 block, k = 0.04) over an odd square of about
      ``min_distance`` px (at least 3), above ``quality`` x the strongest of them;
    * ``gftt``: Shi-Tomasi minimum-eigenvalue corners, same selection;
    * ``fast``: FAST-9 with non-maximum suppression;
    * ``akaze`` and ``sift``: scale-aware detectors. (SURF, the paper's detector, is patented
      and only in opencv-contrib's non-free build, so it is not offered.)

    SYBA describes a fixed 30x30 region whatever the detector's scale; scale-aware detectors
    only change where the points are.

    ``valid`` is an optional predicate on points (e.g. "the descriptor region fits") applied
    before bucketing, so no cell's quota is spent on points that would be thrown away.
    ``border`` (px) says no point is wanted nearer the edge than that; harris and gftt then
    skip the response there, and their floor follows the strongest corner inside.
    """
    if config.detector in ('harris', 'gftt'):
        points, responses = _corners(gray8, config, config.detector == 'harris', border)
    elif config.detector == 'fast':
        points, responses = _opencv_keypoints(
            cv2.FastFeatureDetector_create(config.fast_threshold, True), gray8)
    elif min(gray8.shape[:2]) < _MIN_SCALE_SPACE_SIDE:  # AKAZE corrupts the heap on one row
        points, responses = np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    elif config.detector == 'akaze':
        points, responses = _opencv_keypoints(cv2.AKAZE_create(), gray8)
    else:
        points, responses = _opencv_keypoints(cv2.SIFT_create(), gray8)
    if valid is not None and len(points):
        keep = valid(points)
        points, responses = points[keep], responses[keep]
    keep = bucket(points, responses, gray8.shape, config.grid_rows, config.grid_cols,
                  config.max_keypoints)
    return points[keep], responses[keep]


def bucket(points, responses, image_shape, rows, cols, max_count):
    """
    Return the indices of the points to keep: the strongest of each grid cell, max_count in all.

    Bucketing divides the image into a grid and keeps the strongest points of each cell, so the
    field covers the whole image instead of piling onto textured patches. Each cell may keep
    max_count / cells points; quota a sparse cell leaves unused goes to the strongest remaining
    points anywhere, so textureless cells do not shrink the field. With more cells than max_count,
    each cell offers its strongest point and the max_count strongest of these are kept; when fewer
    cells than max_count hold points, the rest of the quota goes to the strongest points left, as
    above.
    """
    n = len(points)
    if n <= max_count:
        return np.arange(n)
    height, width = image_shape[:2]
    col = np.clip((points[:, 0] * cols / width).astype(np.int64), 0, cols - 1)
    row = np.clip((points[:, 1] * rows / height).astype(np.int64), 0, rows - 1)
    cell = row * cols + col
    order = np.lexsort((-responses, cell))  # by cell, strongest first
    sorted_cells = cell[order]
    first_of_cell = np.searchsorted(sorted_cells, sorted_cells, side='left')
    rank = np.arange(n) - first_of_cell
    quota = max(1, max_count // (rows * cols))
    chosen = order[rank < quota]
    if len(chosen) > max_count:  # more cells than max_count: one point each, the strongest
        chosen = chosen[np.argsort(-responses[chosen], kind='stable')[:max_count]]
    spare = max_count - len(chosen)
    if spare > 0:
        rest = order[rank >= quota]
        rest = rest[np.argsort(-responses[rest], kind='stable')[:spare]]
        chosen = np.concatenate([chosen, rest])
    return np.sort(chosen[:max_count])
