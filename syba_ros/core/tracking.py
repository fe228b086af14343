"""
Frame-to-frame association of detection boxes into tracks.

Greedy matching against each track's predicted box (``Tracker``).
See docs/monitoring.md, "Vehicle surrounding monitoring", item 3 (Tracking).
"""
from collections import deque
from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

from .config import check, setting
from .timing import whole_frames, WHOLE_TOLERANCE


@dataclass(frozen=True)
class TrackerConfig:
    min_iou: float = setting(0.1, 'least IoU for a detection to continue a track', 0.0, 1.0)
    centroid_gate: float = setting(1.5, 'without overlap: farthest centroid jump from the '
                                        'predicted position, in box sizes',
                                   0.0, 10.0)
    max_missed_s: float = setting(0.08, 'longest a track survives without a detection, s, '
                                        'and at least one frame (frames lost in the stream '
                                        'count; 0.08: two frames at 25 fps; 0 = none)',
                                  0.0, 2.0)
    min_hits: int = setting(2, 'detections before a track is confirmed (reported)', 1, 30)
    smoothing: float = setting(0.5, 'weight of the newest frame in velocity and scale rate',
                               0.05, 1.0)
    history: int = setting(30, 'boxes remembered per track for the event rules (they use '
                               'the last window_s: 30 cover it up to 150 fps)', 2, 1000)

    def validate(self):
        check(self)
        return self


@dataclass(eq=False)
class Track:
    """One vehicle over time; boxes are (x, y, width, height) float px."""

    track_id: int
    box: tuple
    first_frame: float  # in frames of the stream, see Tracker.update
    last_frame: float
    hits: int = 1
    missed: float = 0.0  # frames since the last detection
    vx: float = 0.0  # px/frame, box centre
    vy: float = 0.0
    scale_rate: float = 0.0  # relative growth of sqrt(area) per frame (> 0: closing in)
    boxes: deque = field(default_factory=deque)  # (frame, box) recent history

    @property
    def age(self) -> int:
        """Frames since the track was born (0 on its first frame), rounded."""
        return int(round(self.last_frame - self.first_frame))

    @property
    def centre(self):
        x, y, w, h = self.box
        return x + w / 2.0, y + h / 2.0


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the IoU of every (x, y, w, h) row of a with every row of b."""
    if not len(a) or not len(b):
        return np.zeros((len(a), len(b)))
    ax0, ay0, aw, ah = (a[:, i:i + 1] for i in range(4))
    bx0, by0, bw, bh = (b[None, :, i] for i in range(4))
    w = np.clip(np.minimum(ax0 + aw, bx0 + bw) - np.maximum(ax0, bx0), 0, None)
    h = np.clip(np.minimum(ay0 + ah, by0 + bh) - np.maximum(ay0, by0), 0, None)
    inter = w * h
    return inter / np.maximum(aw * ah + bw * bh - inter, 1e-9)


def greedy_pairs(score: np.ndarray, allowed: np.ndarray):
    """Pairs (row, col) taken best score first, each row and column at most once."""
    pairs, rows, cols = [], set(), set()
    for flat in np.argsort(-score, axis=None):
        r, c = np.unravel_index(flat, score.shape)
        if allowed[r, c] and r not in rows and c not in cols:
            pairs.append((int(r), int(c)))
            rows.add(r)
            cols.add(c)
    return pairs


class Tracker:
    """
    Greedy association of each frame's boxes with the tracks, best pairs first.

    Boxes are matched against each track's box moved on by its velocity: by IoU, then (for
    small or fast boxes that do not overlap their prediction) by centroid distance within
    ``centroid_gate`` box sizes. A track keeps its id while it is missed for at most
    ``max_missed_s`` and at least one frame (the difference cue blinks when a vehicle pauses
    against the background; frames lost in the stream count; in seconds, so a camera at
    another frame rate coasts as long, and one at 10 fps still bridges a frame) and ends
    cleanly after that: one not found on the first update after a longer gap
    ends rather than be guessed far along its velocity.
    Velocity and scale change are exponentially smoothed per-frame rates; across a missed frame
    the change is spread over the frames elapsed, and an update may span several frames, or a
    fraction of one (the caller says how many: frames lost in the stream, or a stream thinned
    unevenly).
    """

    def __init__(self, config: TrackerConfig = None):
        self.config = (config or TrackerConfig()).validate()
        self.reset()

    def reset(self):
        self.tracks = []
        self.next_id = 1
        self.frame = -1

    def _predicted(self, track: Track):
        elapsed = self.frame - track.last_frame
        x, y, w, h = track.box
        return x + track.vx * elapsed, y + track.vy * elapsed, w, h

    def _associate(self, boxes: np.ndarray):
        tracks = np.array([self._predicted(t) for t in self.tracks], float).reshape(-1, 4)
        if not len(tracks) or not len(boxes):
            return []
        iou = iou_matrix(tracks, boxes)
        pairs = greedy_pairs(iou, iou >= max(self.config.min_iou, 1e-9))
        taken_t = {r for r, _ in pairs}
        taken_b = {c for _, c in pairs}
        centres_t = tracks[:, :2] + tracks[:, 2:] / 2
        centres_b = boxes[:, :2] + boxes[:, 2:] / 2
        distance = np.linalg.norm(centres_t[:, None] - centres_b[None], axis=2)
        size = np.maximum(tracks[:, 2:].max(axis=1), 1.0)[:, None]
        allowed = distance <= self.config.centroid_gate * size
        allowed[list(taken_t), :] = False
        allowed[:, list(taken_b)] = False
        return pairs + greedy_pairs(-distance, allowed)

    def _continue(self, track: Track, box: tuple):
        elapsed = self.frame - track.last_frame
        (cx0, cy0), x, y, w, h = track.centre, *box
        alpha = self.config.smoothing
        vx, vy = (x + w / 2 - cx0) / elapsed, (y + h / 2 - cy0) / elapsed
        growth = (np.sqrt(w * h) / max(np.sqrt(track.box[2] * track.box[3]), 1e-9)) ** (
            1.0 / elapsed) - 1.0
        first = track.hits == 1
        track.vx = vx if first else alpha * vx + (1 - alpha) * track.vx
        track.vy = vy if first else alpha * vy + (1 - alpha) * track.vy
        track.scale_rate = growth if first else alpha * growth + (1 - alpha) * track.scale_rate
        track.box, track.last_frame, track.missed = box, self.frame, 0
        track.hits += 1
        track.boxes.append((self.frame, box))

    def update(self, boxes, frames: float = 1.0, *, period_s: Optional[float]) -> list:
        """
        Advance ``frames`` frames with this frame's (x, y, w, h) boxes; return the ended tracks.

        ``frames`` is more than 1 when frames were lost, and a fraction for a stream whose
        intervals are no whole frames. ``period_s``: the stream's seconds per frame, which
        ``max_missed_s`` is counted in (None or nan while unknown); a track survives at least
        one missed frame unless ``max_missed_s`` is 0. The frames a track has been missed are
        read from the stamps, and a count within ``STAMP_JITTER_FRAMES`` of whole frames is
        taken as them (``timing.whole_frames``), so stamps that jitter by less than that end a
        track neither sooner nor later than steady ones.
        """
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        if not (np.isfinite(boxes).all() and (boxes[:, 2:] > 0).all()):
            raise ValueError('boxes need finite coordinates and a positive width and height')
        if not frames > 0:
            raise ValueError(f'an update spans a positive number of frames, got {frames}')
        self.frame += frames
        pairs = self._associate(boxes)
        matched_t = {r for r, _ in pairs}
        matched_b = {c for _, c in pairs}
        for r, c in pairs:
            self._continue(self.tracks[r], tuple(boxes[c].tolist()))
        ended = []
        max_missed = -math.inf  # frames: with max_missed_s 0 any missed update ends a track
        if self.config.max_missed_s > 0:  # at least the one frame a cue blinks for
            known = period_s is not None and period_s > 0  # False for nan
            max_missed = max(self.config.max_missed_s / period_s if known else 0.0, 1.0)
        for index, track in enumerate(self.tracks):
            if index not in matched_t:
                track.missed = self.frame - track.last_frame  # frames, a gap's included
                if whole_frames(track.missed) > max_missed + WHOLE_TOLERANCE:
                    ended.append(track)
        ended_ids = {t.track_id for t in ended}
        self.tracks = [t for t in self.tracks if t.track_id not in ended_ids]
        for c in range(len(boxes)):
            if c not in matched_b:
                box = tuple(boxes[c].tolist())
                track = Track(self.next_id, box, self.frame, self.frame,
                              boxes=deque([(self.frame, box)], maxlen=self.config.history))
                self.tracks.append(track)
                self.next_id += 1
        return ended

    def confirmed(self) -> list:
        """Tracks detected this frame with enough hits to report."""
        return [t for t in self.tracks
                if t.missed == 0 and t.hits >= self.config.min_hits]
