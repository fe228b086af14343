"""
A still camera: whether the camera is still, and its per-pixel background model.

The model's silhouettes replace frame differencing while the camera is still.
See docs/monitoring.md, "Vehicle surrounding monitoring", item 2 (Detection).
"""
import cv2
import numpy as np

from .alignment import Alignment, OK
from .cells import cell_lengths
from .detection_config import DetectionConfig
from .difference import blur, clean_mask, median_departure
from .motion_field import MotionField


def camera_is_still(field: MotionField, alignment: Alignment, still_motion: float) -> bool:
    """Return whether the background barely moved: the inliers' median is below still_motion."""
    inliers = field.magnitude[alignment.inlier_mask]  # none kept by a degenerate fit
    return bool(inliers.size) and float(np.median(inliers)) < still_motion


def still_alignment(field: MotionField, still_motion: float) -> Alignment:
    """
    Return a still camera's alignment: the identity.

    Its inliers are the vectors shorter than still_motion. A homography fitted on the whole
    field fits a vehicle whose features outnumber the background's, or no motion at all when
    two vehicles split the field.
    """
    inliers = field.magnitude < still_motion
    count = int(inliers.sum())
    return Alignment(OK, np.eye(3), inliers, count, count / max(len(field), 1))


def scene_keeps_still(field: MotionField, usable: np.ndarray, grid: tuple, still_motion: float,
                      share: float) -> bool:
    """
    Return whether the static scene keeps still.

    It does when at least ``share`` of the grid cells holding usable vectors have a median
    vector shorter than still_motion. A vehicle crossing a still camera's view moves the cells
    it covers and no others, and its features may outnumber the background's (a camera model
    then fits its motion); a jolt moves every cell. ``grid`` is (rows, cols); ``usable``
    leaves out vectors riding with the camera (a bonnet, burnt-in text), which keep still
    whatever it does.
    """
    if not usable.any():
        return False
    lengths = cell_lengths(field.select(usable), *grid)
    occupied = ~np.isnan(lengths)
    return bool(np.sum(lengths[occupied] < still_motion) >= share * occupied.sum())


class BackgroundModel:
    """
    Per-pixel running mean and variance of a still camera's blurred frames.

    Frame differencing marks where a car's image changed: its edges, and a uniform body only
    where it has moved off the road, so a slow or plain car falls apart into fragments. Against
    a background the whole silhouette differs. A pixel is foreground when it departs from the
    mean by more than ``k`` of its standard deviations and by more than the frame differencing
    threshold over sqrt(2) (a frame minus a mean of many has 1/sqrt(2) of the noise of a frame
    minus a frame, so both flag noise equally rarely), once the frame's median departure is
    taken out (a change of exposure moves every pixel alike; frame differencing takes it out
    too). The learning rate is 1/min(frames seen, ``frames``): a plain average at first, then
    exponential forgetting. Only what the detector finally calls background updates the mean,
    so a passing car does not smear into the model, while a ghost (a car that was there when
    the model started, or one that left after it was learnt) or a car that stopped, having no
    frame-difference support, is dropped and learnt away with the time constant ``ghost_s``
    (0: at the model's rate alone, at which it would stand, and join every car that passes
    it, for hundreds of frames); the variance learns only from pixels within the limit, so
    such a ghost does not inflate it. A ghost that touches a moving car's silhouette is
    confirmed with it and stays in the model, inside that car's box, until the two part.
    Until ``warmup`` frames are seen the model learns but frame differencing is used (a young
    model still carries the ghosts of what stood in its first frames). Given colour frames it
    keeps a colour mean too, for ``shadows``.
    """

    def __init__(self, frames: int, warmup: int, ghost_s: float = 0.0):
        self.frames, self.warmup, self.ghost_s = frames, warmup, ghost_s
        self.reset()

    def reset(self):
        self._mean = self._variance = self._colour = None
        self._seen = 0
        self._exposure = np.float32(0.0)  # the last frame's median departure (foreground)

    def fits(self, shape) -> bool:
        """Whether the model has started on frames of this shape."""
        return self._mean is not None and self._mean.shape == tuple(shape)

    @property
    def ready(self) -> bool:
        """Seen enough frames for its variances to mean something."""
        return self._seen >= self.warmup

    def foreground(self, blurred: np.ndarray, floor: float, k: float,
                   valid: np.ndarray) -> np.ndarray:
        """
        uint8 mask (255 = foreground) of a blurred gray frame against the model.

        The median departure from the mean over the ``valid`` pixels (uint8 mask) is taken out
        first, as frame differencing does: a change of exposure moves every pixel alike and
        is no object. ``learn`` then learns the variance net of it.
        """
        departure = blurred - self._mean  # within [-255, 255]: both are blurred 8-bit levels
        self._exposure = np.float32(median_departure(np.rint(departure).astype(np.int16),
                                                     (valid > 0).view(np.uint8)))
        limit = np.maximum(k * np.sqrt(self._variance), floor)
        return np.where(np.abs(departure - self._exposure) > limit, 255, 0).astype(np.uint8)

    def shadows(self, colour: np.ndarray, foreground: np.ndarray, darkest: float,
                k: float) -> np.ndarray:
        """
        Bool mask of the foreground pixels that are a shadow on the background.

        A shadow dims what it falls on without changing its colour: the blurred colour frame
        (HxWx3 float32) is the colour mean, under the frame's change of exposure, scaled by a
        brightness ratio from ``darkest`` up to 1, its distortion (the root mean square over
        the channels of what the scaled mean leaves) within ``k`` of the pixel's gray standard
        deviation (its noise, with no floor); a vehicle's body is not (its paint's colour
        differs, or it is brighter). False everywhere while the model has no colour mean, or
        for ``darkest`` >= 1.
        """
        found = np.zeros(foreground.shape, bool)
        if self._colour is None or self._colour.shape != colour.shape or darkest >= 1.0:
            return found
        x, y, width, height = cv2.boundingRect(foreground)  # judged there alone
        if not width:
            return found
        rows, cols = slice(y, y + height), slice(x, x + width)
        # the frame's change of exposure (foreground's median departure) dims or lights all
        seen, mean = colour[rows, cols], self._colour[rows, cols] + self._exposure
        ones = np.ones((1, 3), np.float32)
        along = cv2.transform(cv2.multiply(seen, mean), ones)  # seen . mean
        mean_sq = np.maximum(cv2.transform(cv2.multiply(mean, mean), ones), 1.0)
        ratio = along / mean_sq
        # |seen - ratio mean|^2 per channel, without forming it
        distortion_sq = (cv2.transform(cv2.multiply(seen, seen), ones) - along * ratio) / 3.0
        found[rows, cols] = ((foreground[rows, cols] > 0) & (ratio >= darkest) & (ratio < 1.0)
                             & (distortion_sq <= k * k * self._variance[rows, cols]))
        return found

    def start(self, blurred: np.ndarray, colour: np.ndarray = None):
        """Start over from this blurred frame (the first one, or one of a new size)."""
        self._mean = blurred.astype(np.float32)
        self._variance = np.zeros_like(self._mean)
        self._colour = None if colour is None else colour.astype(np.float32)
        self._seen = 1

    def learn(self, blurred: np.ndarray, background, quiet, ghosts=None,
              pair_s: float = float('nan'), colour: np.ndarray = None):
        """
        Update the mean where ``background`` (bool HxW) is true.

        The variance learns where also ``quiet`` (bool HxW: within the foreground limit).
        Where ``ghosts`` (bool HxW: silhouettes nothing moved in), the mean learns at least
        as fast as ``ghost_s`` asks over the ``pair_s`` s since the last frame (nan: unknown,
        the model's rate). The colour mean learns alike from ``colour`` (the blurred colour
        frame; without one, or of another shape, the model has no colour mean from now on).
        """
        self._seen += 1
        rate = 1.0 / min(self._seen, self.frames)
        faster = ghosts is not None and self.ghost_s > 0 and pair_s > 0
        ghost_rate = max(rate, -np.expm1(-pair_s / self.ghost_s)) if faster else rate
        if colour is None or self._colour is None or self._colour.shape != colour.shape:
            self._colour = None
        else:
            plain = background & ~ghosts if faster else background
            cv2.accumulateWeighted(colour, self._colour, rate, plain.view(np.uint8))
            if faster:
                cv2.accumulateWeighted(colour, self._colour, ghost_rate,
                                       (background & ghosts).view(np.uint8))
        if faster:  # float32, as the mean and the variance are
            rate = np.where(ghosts, np.float32(ghost_rate), np.float32(rate))
        deviation = blurred - self._mean
        self._mean = np.where(background, self._mean + rate * deviation, self._mean)
        noise = deviation - self._exposure
        self._variance = np.where(background & quiet,
                                  self._variance + rate * (noise ** 2 - self._variance),
                                  self._variance)


def confirmed(mask: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Return the connected components of mask (uint8) that hold at least one support pixel."""
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    keep = np.bincount(labels[support > 0], minlength=count) > 0
    keep[0] = False
    return np.where(keep[labels], 255, 0).astype(np.uint8)


def still_foreground(current: np.ndarray, valid: np.ndarray, difference: np.ndarray,
                     threshold: float, background: BackgroundModel, config: DetectionConfig,
                     pair_s: float = float('nan'), colour: np.ndarray = None):
    """
    Return a still camera's background silhouettes that frame differencing confirms.

    See ``BackgroundModel``; None while the model warms up (it learns all the same).
    ``pair_s``: s since the previous frame (nan: unknown). ``colour``: the current frame in
    colour (uint8 HxWx3, any channel order), whose shadows (``shadow_darkest``) are no part of
    the silhouettes; None for a gray camera.
    """
    blurred = blur(current, config.blur_size).astype(np.float32)
    blurred_colour = None if colour is None else blur(colour, config.blur_size).astype(np.float32)
    if not background.fits(blurred.shape):
        background.start(blurred, blurred_colour)
        return None
    floor = threshold / np.sqrt(2)
    silhouettes = background.foreground(blurred, floor, config.background_k, valid)
    silhouettes = np.where(valid > 0, silhouettes, 0).astype(np.uint8)
    shadows = (background.shadows(blurred_colour, silhouettes, config.shadow_darkest,
                                  config.background_k)
               if blurred_colour is not None else np.zeros(silhouettes.shape, bool))
    cleaned = clean_mask(np.where(shadows, 0, silhouettes).astype(np.uint8), config)
    mask = confirmed(cleaned, difference)
    # a shadow that moves with its vehicle is not learnt, as the vehicle is not; one that
    # nothing moves in is a ghost as any other silhouette (where the model holds a light grey
    # car, the road it left reads as that car dimmed)
    moving = (confirmed(clean_mask(silhouettes, config), difference) if shadows.any()
              else mask) > 0
    background.learn(blurred, (mask == 0) & ~(shadows & moving), silhouettes == 0,
                     ((cleaned > 0) | shadows) & ~moving, pair_s, blurred_colour)
    return mask if background.ready else None
