"""
Frames in, motion fields out: keypoints -> SYBA descriptors -> mutual-best matches.

``MotionFieldEstimator`` remembers the previous frame's described keypoints, so every frame is
detected and described once, whether it arrives from a topic, a bag or a folder.
See docs/benchmark.md, "What is measured", and docs/ego_motion.md, "Nuisances of real footage".
"""
from collections import deque
from dataclasses import dataclass
import time
from typing import Optional

import cv2
import numpy as np

from .basis import default_bank, validate_bank
from .config import check, setting
from .descriptor import describe, DescribedKeypoints, region_fits, REGION_HALF
from .images import Gray8, lucas_kanade, shrink, shrunk_size, to_gray
from .keypoints import detect, KeypointConfig
from .matcher import match_codes, MatchConfig, thermometer_codes
from .motion_field import MotionField

REFINE_ITERATIONS = 20  # the polish's Lucas-Kanade steps: it starts within a px or two


@dataclass(frozen=True)
class FieldConfig(KeypointConfig, MatchConfig):
    """
    Every knob of the motion-field pipeline, flat (the node's parameters mirror it).

    A frame that repeats the last one kept (``skip_repeated``: frame-rate conversion repeats
    every 5th or 6th frame of a 25 or 24 fps source) gives no field: pairing it would show a
    camera that stopped for one frame. It is detected from the frames alone, against the
    stream's own typical difference (``RepeatDetector``), before any keypoint is described.

    Frames of more than ``max_pixels`` pixels are shrunk to at most that many (area averaging,
    aspect kept) before any keypoint is detected, and the field is in the shrunk frame's
    pixels (its ``image_size`` says which): every threshold in pixels, here and downstream,
    was chosen on frames of at most 960x540 px (KITTI's 1241x376 has fewer), cost grows with
    the pixels, and 1280x720 and 1920x1080 dashcams worked on at 960x540 give as few false
    boxes as at their own size or fewer (docs/monitoring.md, "Other resolutions").

    Slow motion (``keyframe_frames`` > 1, off by default): while a field's motion is too short
    to resolve against the matcher's precision (``keyframe_motion_px``), the next frame is
    matched against the same start frame, up to ``keyframe_frames`` back, so the baseline
    grows; the field's previous stamp (on the topic) and ``stats['baseline_frames']`` say
    which frame it started from.

    Beyond the paper, ``refine`` polishes each matched current point to sub-pixel accuracy with
    a Lucas-Kanade track started at the SYBA match (one pyramid level, at most 20 iterations,
    stopping below 0.01 px; fixed), then tracks it back to the previous frame.
    The match is dropped when the polish moves it more than ``refine_max_shift`` px (SYBA picked
    a neighbouring corner) or the track back misses the previous point by more than
    ``refine_max_backtrack`` px (the patch is ambiguous). SYBA finds the correspondence anywhere
    within the search radius; LK only fixes the last pixel and vetoes the doubtful.
    """

    max_pixels: int = setting(518400, 'frames of more pixels than this are shrunk to at most '
                                      'that many before matching, aspect kept (518400 = '
                                      "960x540); the field is in the shrunk frame's px (0 = "
                                      'never)', 0, 100000000)
    refine: bool = setting(True, 'polish matched points to sub-pixel with a Lucas-Kanade track')
    refine_max_shift: float = setting(1.0, 'drop a match the polish moves further than this, px',
                                      0.1, 10.0)
    refine_max_backtrack: float = setting(0.3, 'drop a match whose polished point tracks back '
                                               'further than this from its previous point, px',
                                          0.05, 10.0)
    refine_window: int = setting(9, 'Lucas-Kanade window side for the polish, px (odd)', 3, 31)
    keyframe_frames: int = setting(1, "most frames a field may span: while a field's motion "
                                      'stays under keyframe_motion_px, the next frame is '
                                      'matched against the same older frame (1 = consecutive '
                                      'pairs only)', 1, 30)
    keyframe_motion_px: float = setting(0.5, 'a field whose upper quartile of vector lengths '
                                             'is under this keeps its start frame for the next '
                                             'field (with keyframe_frames > 1), px', 0.0,
                                        100.0)
    skip_repeated: bool = setting(True, 'skip a frame that repeats the last one (frame-rate '
                                        'conversion): the next frame pairs with the one kept')
    repeated_ratio: float = setting(0.1, 'a frame repeats the last one kept when their mean '
                                         'absolute difference is under this share of the '
                                         "stream's recent median difference", 0.001, 1.0)

    def validate(self):
        check(self)
        if self.refine_window % 2 == 0:
            raise ValueError(f'refine_window must be odd, got {self.refine_window}')
        return self


@dataclass(frozen=True)
class FrameFeatures:
    """One frame's described keypoints and its size."""

    features: DescribedKeypoints
    codes: np.ndarray  # the descriptors' thermometer codes, made once per frame for matching
    image_size: tuple  # (width, height)
    gray8: np.ndarray  # the 8-bit image the detector saw (kept for the refinement)
    bits: Optional[int] = None  # the stream's bits when a uint16 frame's gray8 was made
    # (see Gray8); None for a uint8 frame, whose gray8 is the frame on no stream's scale


def detect_describable(gray8: np.ndarray, config: KeypointConfig):
    """Return the pipeline's keypoints: bucketed, and only where a SYBA region fits."""
    return detect(gray8, config, valid=lambda p: region_fits(p, gray8.shape), border=REGION_HALF)


class RepeatDetector:
    """
    Whether a frame repeats the last one kept.

    Their mean absolute difference (at a quarter of the resolution, which averages the sensor and
    compression noise) is under ``ratio`` times the median of the last ``RECENT`` differences
    between kept frames. A repeated frame differs from its original by re-encoding noise alone,
    tens of times less than consecutive frames of a moving camera; a still camera's frames all
    differ little, so none stands out. No frame is judged before ``MIN_RECENT`` differences are
    known.
    """

    RECENT = 9
    MIN_RECENT = 3
    SCALE = 4

    def __init__(self, ratio: float):
        self.ratio = ratio
        self.reset()

    def reset(self):
        self._kept = None
        self._differences = deque(maxlen=self.RECENT)

    def repeats(self, gray8: np.ndarray) -> bool:
        """Judge a frame; a frame that does not repeat becomes the last one kept."""
        height, width = gray8.shape
        small = cv2.resize(gray8, (max(width // self.SCALE, 1), max(height // self.SCALE, 1)),
                           interpolation=cv2.INTER_AREA)
        if self._kept is None or self._kept.shape != small.shape:
            self._kept = small
            self._differences.clear()
            return False
        difference = float(cv2.absdiff(small, self._kept).mean())
        if (len(self._differences) >= self.MIN_RECENT
                and difference < self.ratio * float(np.median(self._differences))):
            return True
        self._differences.append(difference)
        self._kept = small
        return False


class MotionFieldEstimator:
    """
    Stateful SYBA motion-field estimator over a stream of frames.

    Each field runs from the reference frame (the keyframe) to the frame pushed. After a push,
    ``kept`` says whether that frame became the reference of the next field, ``repeated``
    whether it was skipped as a repeat (``push`` then returned None), and ``baseline`` how
    many frames pushed the field spans (repeats not counted).
    """

    def __init__(self, config: FieldConfig = None, bank: np.ndarray = None):
        self.config = (config or FieldConfig()).validate()
        self.bank = validate_bank(default_bank() if bank is None else bank)
        self._previous: Optional[FrameFeatures] = None
        self._gray8 = Gray8()
        self._repeats = RepeatDetector(self.config.repeated_ratio)
        self.repeated = False
        self.kept = False
        self.baseline = self._since = 0  # frames pushed since the reference

    def _gray(self, image: np.ndarray) -> np.ndarray:
        """Return the frame's gray, shrunk to ``max_pixels``."""
        gray = to_gray(image)
        return shrink(gray, shrunk_size(gray.shape[1], gray.shape[0], self.config.max_pixels))

    def describe_frame(self, image: np.ndarray) -> FrameFeatures:
        gray = self._gray(image)
        return self._describe(image, gray, self._gray8(gray))

    def _describe(self, image, gray, gray8) -> FrameFeatures:
        if np.may_share_memory(gray8, image):  # kept for the next pair's polish: a caller
            gray8 = gray8.copy()  # that refills one buffer must not change it under us
        points, _ = detect_describable(gray8, self.config)
        points = points[np.argsort(points[:, 0], kind='stable')]  # left to right: see matcher
        features = describe(gray, points, self.bank)
        return FrameFeatures(features, thermometer_codes(features.descriptors),
                             (gray.shape[1], gray.shape[0]), gray8,
                             None if gray.dtype == np.uint8 else self._gray8.bits)

    def field_between(self, previous: FrameFeatures, current: FrameFeatures) -> MotionField:
        if previous.image_size != current.image_size:
            raise ValueError(f'frame size changed from {previous.image_size} to '
                             f'{current.image_size}')
        p, c = previous.features, current.features
        matches = match_codes(previous.codes, current.codes, p.points, c.points, self.config)
        cur_points = c.points[matches.cur_idx]
        runner_up = np.where((matches.runner_up >= 0)[:, None],
                             c.points[matches.runner_up] - cur_points, np.nan)
        motion = MotionField(p.points[matches.prev_idx], cur_points, matches.distance,
                             matches.gap, current.image_size, runner_up=runner_up.astype(
                                 np.float32))
        if self.config.refine:
            # a 16-bit frame that raised the stream's bits: bring the previous 16-bit one to
            # the same scale (an 8-bit frame is full range on any scale)
            rescale = previous.bits is not None and current.bits is not None
            prev_gray8 = (previous.gray8 >> (current.bits - previous.bits)
                          if rescale and current.bits > previous.bits else previous.gray8)
            motion = self._refined(motion, prev_gray8, current.gray8)
        motion.stats.update(keypoints_prev=len(p), keypoints_cur=len(c), matches=len(matches),
                            vectors=len(motion))
        return motion

    def _refined(self, motion: MotionField, prev_gray8, cur_gray8) -> MotionField:
        if not len(motion):
            return motion

        def track(source, target, start, guess):
            return lucas_kanade(source, target, start, guess, self.config.refine_window, 0,
                                REFINE_ITERATIONS)

        refined, forward_ok = track(prev_gray8, cur_gray8, motion.prev_points, motion.cur_points)
        shift = np.hypot(*(refined - motion.cur_points).T)
        keep = np.flatnonzero(forward_ok & (shift <= self.config.refine_max_shift))
        if len(keep):  # only the polish survivors are tracked back
            back, backward_ok = track(cur_gray8, prev_gray8, refined[keep],
                                      motion.prev_points[keep])
            backtrack = np.hypot(*(back - motion.prev_points[keep]).T)
            keep = keep[backward_ok & (backtrack <= self.config.refine_max_backtrack)]
        refined = refined[keep].astype(np.float32)
        runner_up = motion.cur_points[keep] + motion.runner_up[keep] - refined  # from the polish
        return MotionField(motion.prev_points[keep], refined, motion.distance[keep],
                           motion.gap[keep], motion.image_size, runner_up=runner_up)

    def push(self, image: np.ndarray) -> Optional[MotionField]:
        """
        Return the field from the previous frame to this one.

        None for the first frame after a reset and for a repeated frame (``repeated``).
        A frame that raises is not kept: the next one pairs with the frame before it.
        """
        start = time.perf_counter()
        gray = self._gray(image)
        gray8 = self._gray8(gray)
        self._repeats.ratio = self.config.repeated_ratio
        self.repeated = self.config.skip_repeated and self._repeats.repeats(gray8)
        self.kept = False
        if self.repeated:
            return None
        current = self._describe(image, gray, gray8)
        previous = self._previous
        if previous is None or previous.image_size != current.image_size:
            self._previous, self.kept, self._since = current, True, 0
            return None
        motion = self.field_between(previous, current)
        self._since += 1
        self.baseline = self._since
        motion.stats.update(baseline_frames=self._since,
                            elapsed_ms=1000.0 * (time.perf_counter() - start))
        if self._since >= self.config.keyframe_frames or resolved(
                motion, self.config.keyframe_motion_px):
            self._previous, self.kept, self._since = current, True, 0
        return motion

    def reset(self):
        """Forget the previous frame (after a stamp jump, a loop, a resolution change)."""
        self._previous = None
        self._gray8.reset()
        self._repeats.reset()
        self.repeated = self.kept = False
        self.baseline = self._since = 0


def resolved(field: MotionField, least_px: float) -> bool:
    """
    Whether a field's motion is long enough to keep its start as the next field's.

    The upper quartile of its vector lengths reaches ``least_px`` (the upper quartile, as vectors
    that ride with the camera, a bonnet or burnt-in text, stay at zero whatever the speed).
    """
    return bool(len(field)) and float(np.percentile(field.magnitude, 75)) >= least_px
