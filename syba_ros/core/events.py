"""
What a tracked vehicle is doing, from its image position and motion (forward camera).

Each frame's event comes from the box's lateral offset in the ego lane and its rates; a track's
event is the vote of its last frames. See docs/monitoring.md, "Design notes: core/events.py".
"""
from collections import Counter, deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .config import check, setting
from .contact import ContactTimes, UNKNOWN_CONTACT
from .tracking import Track

EVENTS = ('passing', 'changing_lane', 'approaching_from_behind', 'slowing_ahead',
          'moving_vehicle')
IN_PATH = ('slowing_ahead', 'changing_lane')  # the events whose time to contact can be an ERROR
WARN, ERROR = 'WARN', 'ERROR'


@dataclass(frozen=True)
class EventConfig:
    horizon: float = setting(0.5, 'horizon row as a fraction of the image height (a level '
                                  'forward camera: 0.5)', 0.0, 0.95)
    vanishing_x: float = setting(0.5, 'vanishing point column as a fraction of the width', 0.0,
                                 1.0)
    ego_lane_width: float = setting(0.7, 'ego lane width at the bottom row, fraction of the '
                                         'image width', 0.05, 3.0)
    lane_margin: float = setting(1.2, 'changing_lane: how far outside the lane edge (in lane '
                                      'half-widths) lateral motion inwards already counts',
                                 0.0, 3.0)
    min_lateral_rate: float = setting(0.75, 'changing_lane: lateral offset change, lane '
                                            'half-widths per s', 0.01, 25.0)
    min_scale_rate: float = setting(0.25, 'relative size change per s that counts as closing '
                                          'in or moving ahead (log rate: 0.25 = contact in 4 s; '
                                          'a box ahead whose vectors keep contact further off '
                                          'than that is not slowing_ahead, one whose vectors '
                                          'span it and reach contact within it is, however '
                                          'its box grows)', 0.0025, 25.0)
    min_speed: float = setting(25.0, 'image motion that counts as moving in a direction, px/s',
                               0.0, 2500.0)
    lane_angle: float = setting(15.0, "passing: most angle between a box's bottom-centre motion "
                                      'and the line to the vanishing point for it to recede '
                                      'along its lane, deg', 0.0, 90.0)
    edge_margin: int = setting(4, 'px from the image border that count as touching it', 0, 100)
    window_s: float = setting(0.2, 'time of a track the rates and the vote use, s (rounded to '
                                   'frames of the stream, at least 2)', 0.01, 10.0)
    ttc_error_s: float = setting(2.0, 'time to contact below which a vehicle ahead in or moving '
                                      'into the ego lane is an ERROR; with a moving camera the '
                                      'vectors in its box must allow contact within it too, s',
                                 0.0, 60.0)

    def validate(self):
        check(self)
        return self


def lateral_offset(x: float, y: float, image_size, config: EventConfig) -> float:
    """
    Return the offset of road point (x, y) from the ego lane centre, in lane half-widths.

    x, y may be arrays of points.
    """
    width, height = image_size
    horizon = config.horizon * height
    depth = np.maximum(y - horizon, 1.0) / max(height - horizon, 1.0)
    half_width = 0.5 * config.ego_lane_width * width * depth
    return (x - config.vanishing_x * width) / half_width


def distance_on_road(foot_y: float, horizon_y: float, focal_px: float,
                     camera_height_m: float) -> float:
    """
    Return how far ahead the road seen at row ``foot_y`` is, m (inf at or above the horizon).

    A level camera ``camera_height_m`` above a flat road sees the road at depth Z on the row
    focal_px * camera_height_m / Z below the horizon (``horizon_y``: the focus of expansion's
    row, px).
    """
    below = foot_y - horizon_y
    return focal_px * camera_height_m / below if below > 0 else float('inf')


def vectors_allow_contact(contact: ContactTimes, within_s: float) -> Optional[bool]:
    """
    Return whether a box's vectors allow contact within ``within_s`` (None: they cannot say).

    ``contact``: the times to contact the vectors in the box allow. False is evidence that the
    box is not closing in that fast, True evidence besides the box's growth that it may be.
    """
    if np.isnan(contact.soonest):
        return None
    return bool(contact.soonest < within_s)


def vectors_reach_contact(contact: ContactTimes, within_s: float) -> bool:
    """
    Return whether a box's vectors reach contact within ``within_s`` even at their slowest.

    Evidence that the box closes in that fast that needs no growth of the box: a box that
    shrinks to a part of its vehicle, or grows by a part, from one frame to the next, still
    holds the vehicle's vectors.
    """
    return bool(contact.latest < within_s)  # False for nan


def time_to_contact(track: Track, period_s: float) -> float:
    """Seconds until contact at the current growth rate; nan when not closing in or unknown."""
    if track.scale_rate <= 0 or not np.isfinite(period_s) or period_s <= 0:
        return float('nan')
    return period_s / track.scale_rate


def window_frames(config: EventConfig, period_s: float) -> int:
    """Return the frames ``window_s`` spans at the stream's frame period (2 while unknown)."""
    if not np.isfinite(period_s) or period_s <= 0:
        return 2
    return max(int(round(config.window_s / period_s)), 2)


def _frame_event(track: Track, image_size, period_s: float, config: EventConfig,
                 contact: ContactTimes = UNKNOWN_CONTACT) -> str:
    """
    Return one frame's event of a track from its last ``window_s`` of boxes.

    Rates are per second (``period_s``: the stream's frame period), so the thresholds mean
    the same motion at any frame rate; while the period is unknown nothing is fast enough.
    A box ahead closes in when it grows faster than ``min_scale_rate``, or when the vectors in
    it, spanning it, reach contact within what that means at their slowest (``contact``: the
    times to contact they allow); not when they keep contact further off at their soonest.
    """
    recent = list(track.boxes)[-window_frames(config, period_s):]
    if len(recent) < 2:
        return 'moving_vehicle'
    width, height = image_size
    (f0, (x0, y0, w0, h0)), (f1, (x1, y1, w1, h1)) = recent[0], recent[-1]
    seconds = max(f1 - f0, 1) * period_s
    o0 = lateral_offset(x0 + w0 / 2, y0 + h0, image_size, config)
    o1 = lateral_offset(x1 + w1 / 2, y1 + h1, image_size, config)
    lateral_rate = (abs(o0) - abs(o1)) / seconds  # > 0: towards the lane centre
    scale_rate = np.log(np.sqrt(w1 * h1) / max(np.sqrt(w0 * h0), 1e-9)) / seconds
    rise = ((y0 + h0) - (y1 + h1)) / seconds  # > 0: bottom moves up, towards the horizon
    # Inward motion of the box's inner edge (the outer one may be held by the image border).
    inward = ((x1 + w1) - (x0 + w0)) / seconds if o1 < 0 else (x0 - x1) / seconds
    m = config.edge_margin
    at_side = (x1 <= m) if o1 < 0 else (x1 + w1 >= width - m)
    at_edge = at_side or (y1 + h1 >= height - m)
    # Receding along its lane, the bottom centre converges on the vanishing point: mostly
    # sideways for a vehicle in a side lane, where its rise alone is a fraction of it.
    # Not a sideways slide: that nears the vanishing point too, but off the line to it.
    vanishing = np.array([config.vanishing_x * width, config.horizon * height])
    foot0, foot1 = np.array([x0 + w0 / 2, y0 + h0]), np.array([x1 + w1 / 2, y1 + h1])
    to_vanishing = vanishing - foot0
    distance0 = np.hypot(*to_vanishing)
    converge = (distance0 - np.hypot(*(vanishing - foot1))) / seconds
    direction = to_vanishing / max(distance0, 1e-9)
    motion = (foot1 - foot0) / seconds
    off_line = abs(direction[0] * motion[1] - direction[1] * motion[0])
    along_lane = off_line <= np.tan(np.radians(config.lane_angle)) * converge
    receding = (scale_rate < -config.min_scale_rate or rise > config.min_speed
                or (not at_edge and along_lane and converge > config.min_speed))
    if abs(o1) > 1 and at_edge and inward > config.min_speed and not receding:
        return 'approaching_from_behind'
    if (not at_edge and abs(o1) <= 1 + config.lane_margin
            and lateral_rate > config.min_lateral_rate):
        return 'changing_lane'
    if abs(o1) <= 1:
        within_s = 1.0 / config.min_scale_rate
        closing = ((scale_rate > config.min_scale_rate
                    or vectors_reach_contact(contact, within_s))
                   and vectors_allow_contact(contact, within_s) is not False)
        return 'slowing_ahead' if closing else 'moving_vehicle'
    return 'passing' if receding else 'moving_vehicle'


class EventClassifier:
    """Per-track event votes; forget a track with ``drop`` when it ends."""

    def __init__(self, config: EventConfig = None):
        self.config = (config or EventConfig()).validate()
        self.votes = {}

    def classify(self, track: Track, image_size, period_s: float,
                 contact: ContactTimes = UNKNOWN_CONTACT) -> str:
        """
        Return a track's event: the vote of its frames' events over ``window_s``.

        ``contact``: the times to contact the vectors in its box allow this frame.
        """
        window = window_frames(self.config, period_s)
        votes = self.votes.setdefault(track.track_id, deque())
        votes.append(_frame_event(track, image_size, period_s, self.config, contact))
        while len(votes) > window:
            votes.popleft()
        counts = Counter(votes)
        # Ties go to the newest of the tied events.
        best = max(counts.values())
        return next(e for e in reversed(votes) if counts[e] == best)

    def level(self, track_id: int, event: str, ttc_s: float, period_s: float,
              contact: ContactTimes, vectors_read: bool) -> str:
        """
        Return ERROR or WARN for a track's event (docs/monitoring.md, item 4, Events).

        An ERROR needs a full ``window_s`` of votes (``period_s``: the stream's frame period)
        and a box closing in within ``ttc_error_s`` (``ttc_s``). Where the vectors in the box
        are read (``vectors_read``: a moving camera's model) they must allow contact within it
        too: ``contact``, the times to contact they allow, unknown when too few can say (a
        WARN). A moving camera's box also grows by joining what rides with it and by jitter,
        so its strongest alarm takes two cues that agree.
        """
        settled = len(self.votes.get(track_id, ())) >= window_frames(self.config, period_s)
        closing = event in IN_PATH and np.isfinite(ttc_s) and ttc_s < self.config.ttc_error_s
        confirmed = (vectors_allow_contact(contact, self.config.ttc_error_s) is True
                     if vectors_read else True)
        return ERROR if settled and closing and confirmed else WARN

    def drop(self, track_id: int):
        self.votes.pop(track_id, None)

    def reset(self):
        self.votes.clear()
