"""
Every picture the package draws, in BGR: the field, depth, histograms and the monitor's boxes.

Results are read by their fields, so drawing depends on no stage that it draws. See
docs/ego_motion.md, "Command line", and docs/monitoring.md, "Outputs of `syba_ros monitor`".
"""
import math

import cv2
import numpy as np

from .images import shrink, shrink_factors
from .motion_field import MotionField

GREEN, RED, YELLOW = (0, 255, 0), (0, 0, 255), (0, 255, 255)
WHITE, GRAY, CYAN = (255, 255, 255), (110, 110, 110), (255, 255, 0)


def as_bgr(image: np.ndarray) -> np.ndarray:
    """Return a BGR uint8 copy of a gray, mono16, BGR or BGRA image, for drawing on."""
    if image.dtype == np.uint16:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image.copy()


def fitted(image: np.ndarray, size) -> np.ndarray:
    """
    Return the frame at the size (width, height) of what is drawn on it.

    A field or depth map made on the frame shrunk (the estimator's ``max_pixels``) is drawn on
    the frame shrunk alike; any other size is drawn on the frame as it is.
    """
    if tuple(size) != (0, 0) and shrink_factors(image.shape, size) is not None:
        return shrink(image, size)
    return image


def draw_motion_field(image: np.ndarray, motion: MotionField, marker_size: int = 6) -> np.ndarray:
    """
    Return the current frame with the field drawn on it, as the paper shows it.

    Previous points as green crosses, current ones as red circles, yellow lines between: the
    paper's Figures 5, 8 and 9. A field of the frame shrunk is drawn on it shrunk.
    """
    canvas = as_bgr(fitted(image, motion.image_size))
    prev = np.rint(motion.prev_points).astype(np.int32)
    cur = np.rint(motion.cur_points).astype(np.int32)
    if len(prev):
        cv2.polylines(canvas, np.stack([prev, cur], axis=1).reshape(-1, 2, 1, 2)[:, :, 0],
                      False, YELLOW, 1, cv2.LINE_AA)
    for (x0, y0), (x1, y1) in zip(prev.tolist(), cur.tolist()):
        cv2.drawMarker(canvas, (x0, y0), GREEN, cv2.MARKER_CROSS, marker_size, 1)
        cv2.circle(canvas, (x1, y1), marker_size // 2, RED, 1, cv2.LINE_AA)
    return canvas


def depth_palette(n_classes: int) -> np.ndarray:
    """(n_classes, 3) BGR uint8: class 0 dark blue, then blue -> cyan -> yellow -> red (jet)."""
    if n_classes < 1:
        raise ValueError(f'n_classes must be >= 1, got {n_classes}')
    # Jet's 0 is dark blue; its pure red sits at 7/8 of the scale (beyond it turns dark red).
    levels = np.zeros(n_classes, np.uint8)
    if n_classes > 1:
        levels[1:] = np.rint(np.linspace(0.875, 0.25, n_classes - 1)[::-1] * 255).astype(np.uint8)
    return cv2.applyColorMap(levels.reshape(-1, 1), cv2.COLORMAP_JET).reshape(-1, 3)


def colorize_depth(classes: np.ndarray, n_classes: int) -> np.ndarray:
    """Return a BGR picture of a class map: dark blue for unknown/far, red for the nearest."""
    classes = np.asarray(classes)
    if classes.size and int(classes.max()) >= n_classes:
        raise ValueError(f'class {int(classes.max())} out of range for {n_classes} classes')
    return depth_palette(n_classes)[classes]


def overlay_depth(image: np.ndarray, result, alpha: float = 0.5) -> np.ndarray:
    """Return the frame with a DepthResult's classes blended over it (alpha: colours' weight)."""
    canvas = as_bgr(fitted(image, result.classes.shape[::-1]))
    if canvas.shape[:2] != result.classes.shape:
        raise ValueError(f'image is {canvas.shape[1]}x{canvas.shape[0]}, depth map is '
                         f'{result.classes.shape[1]}x{result.classes.shape[0]}')
    colours = colorize_depth(result.classes, result.n_classes)
    return cv2.addWeighted(colours, alpha, canvas, 1.0 - alpha, 0.0)


def depth_picture(image, depth, motion):
    """Return the depth overlay, with the focus of expansion marked when approaching."""
    picture = overlay_depth(image, depth)
    if motion == 'approaching' and depth.focus_of_expansion is not None:
        x, y = (int(round(c)) for c in depth.focus_of_expansion)
        cv2.drawMarker(picture, (x, y), WHITE, cv2.MARKER_TILTED_CROSS, 16, 2)
    return picture


def draw_histogram(histogram, edges, size, title, peak_deg):
    """
    Return a bar chart of an orientation histogram (the paper's Figure 6 (c), (d)).

    The bars run over the bins' own circle (from the first edge round to it again), with ticks
    at -90, 0, 90 and 180 deg.
    """
    width, height = size
    canvas = np.zeros((height, width, 3), np.uint8)
    left, right, top, bottom = 40, width - 15, 30, height - 30

    def x_of(angle):  # angles wrap round into the chart's circle, as the votes did
        return int(round(left + ((angle - edges[0]) % 360.0) / 360.0 * (right - left)))

    histogram = np.nan_to_num(np.asarray(histogram, np.float64), nan=0.0, neginf=0.0,
                              posinf=np.finfo(np.float64).max)  # an overflowed vote: the top
    peak_value = float(histogram.max()) if len(histogram) and histogram.max() > 0 else 1.0
    for k, value in enumerate(histogram):
        bar_top = int(round(bottom - value / peak_value * (bottom - top)))
        bar_left = x_of(edges[k])
        bar_right = bar_left + int(round((edges[k + 1] - edges[k]) / 360.0 * (right - left)))
        cv2.rectangle(canvas, (bar_left, bar_top), (bar_right - 1, bottom), WHITE, -1)
    for tick in (-90, 0, 90, 180):
        cv2.line(canvas, (x_of(tick), bottom), (x_of(tick), bottom + 5), GRAY, 1)
        cv2.putText(canvas, str(tick), (x_of(tick) - 15, bottom + 20),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, GRAY, 1, cv2.LINE_AA)
    if math.isfinite(peak_deg):
        cv2.line(canvas, (x_of(peak_deg), top), (x_of(peak_deg), bottom), CYAN, 1)
    cv2.putText(canvas, title, (left, top - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, WHITE, 1,
                cv2.LINE_AA)
    return canvas


def _degrees(value) -> str:
    return f'{value:.0f}' if value is not None and math.isfinite(value) else '-'


def figure6(image, field, result, depth):
    """
    Return the paper's Figure 6 as one PNG picture.

    Panels: (a) field, (b) depth, (c) left and (d) right histograms.
    """
    field_panel = draw_motion_field(image, field)
    height, width = field_panel.shape[:2]
    label = f'{result.motion} ({result.confidence:.2f})' + (' ABRUPT' if result.abrupt else '')
    (text_width, text_height), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.7, 2)
    cv2.rectangle(field_panel, (4, 4), (16 + text_width, 16 + text_height), (0, 0, 0), -1)
    cv2.putText(field_panel, label, (10, 10 + text_height), cv2.FONT_HERSHEY_SIMPLEX, 0.7, CYAN,
                2, cv2.LINE_AA)
    depth_panel = colorize_depth(depth.classes, depth.n_classes)
    histograms = [draw_histogram(h, result.bin_edges_deg, (width, height),
                                 f'{side} half: peak {_degrees(peak)} deg', peak)
                  for side, h, peak in (('left', result.left_histogram, result.left_peak_deg),
                                        ('right', result.right_histogram,
                                         result.right_peak_deg))]
    return np.vstack([np.hstack([field_panel, depth_panel]), np.hstack(histograms)])


LEVEL_COLOURS = {'WARN': (0, 200, 255), 'ERROR': (0, 0, 255)}  # warning boxes by level
CANDIDATE_COLOUR = (160, 160, 160)


def draw_monitor(image: np.ndarray, result, inset_fraction: float = 0.25):
    """
    Return the frame with a MonitorResult drawn on it.

    Candidate boxes (grey), tracked vehicles (orange WARN, red ERROR) labelled with id and
    event, the alignment status, and the difference mask as a top-right inset.
    """
    canvas = as_bgr(image)
    height, width = canvas.shape[:2]
    for box in result.detections:
        cv2.rectangle(canvas, (box.x, box.y), (box.x + box.width, box.y + box.height),
                      CANDIDATE_COLOUR, 1)
    for warning in result.warnings:
        colour = LEVEL_COLOURS[warning.level]
        top_left = (int(warning.x), int(warning.y))
        cv2.rectangle(canvas, top_left, (int(warning.x + warning.width),
                                         int(warning.y + warning.height)), colour, 2)
        cv2.putText(canvas, f'#{warning.track_id} {warning.event}',
                    (top_left[0], max(top_left[1] - 4, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    colour, 1, cv2.LINE_AA)
    cv2.putText(canvas, f'{result.status} inliers {result.inliers} ({result.inlier_ratio:.0%})',
                (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    inset_w, inset_h = max(int(width * inset_fraction), 1), max(int(height * inset_fraction), 1)
    inset = cv2.resize(result.difference_mask, (inset_w, inset_h),
                       interpolation=cv2.INTER_AREA)
    canvas[:inset_h, width - inset_w:] = cv2.cvtColor(inset, cv2.COLOR_GRAY2BGR)
    cv2.rectangle(canvas, (width - inset_w, 0), (width - 1, inset_h), (255, 255, 255), 1)
    return canvas
