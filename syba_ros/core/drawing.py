"""Paper-style pictures: previous points as green crosses, current points as red circles,
yellow lines between them (Figures 5, 8 and 9 of the paper). BGR colours."""
import cv2
import numpy as np

from .motion_field import MotionField

GREEN, RED, YELLOW = (0, 255, 0), (0, 0, 255), (0, 255, 255)


def as_bgr(image: np.ndarray) -> np.ndarray:
    """A BGR uint8 copy of a gray, mono16, BGR or BGRA image, for drawing on."""
    if image.dtype == np.uint16:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image.copy()


def draw_motion_field(image: np.ndarray, motion: MotionField, marker_size: int = 6) -> np.ndarray:
    """The current frame with the field drawn on it, as the paper shows it."""
    canvas = as_bgr(image)
    prev = np.rint(motion.prev_points).astype(np.int32)
    cur = np.rint(motion.cur_points).astype(np.int32)
    if len(prev):
        cv2.polylines(canvas, np.stack([prev, cur], axis=1).reshape(-1, 2, 1, 2)[:, :, 0],
                      False, YELLOW, 1, cv2.LINE_AA)
    for (x0, y0), (x1, y1) in zip(prev.tolist(), cur.tolist()):
        cv2.drawMarker(canvas, (x0, y0), GREEN, cv2.MARKER_CROSS, marker_size, 1)
        cv2.circle(canvas, (x1, y1), marker_size // 2, RED, 1, cv2.LINE_AA)
    return canvas
