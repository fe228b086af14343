"""
The time base of a stream of frames: how long a frame lasts, from the stamps alone.

And ``RecentValues`` and ``RecentMedian``: a value's updates over the last seconds of the
stream, and their median.

See docs/monitoring.md, "Vehicle surrounding monitoring", item 4 (Events), on how the tracks
count time in frames of the stream.
"""
from collections import deque
import math

import numpy as np

STAMP_JITTER_FRAMES = 0.25  # a gap this close to whole frames is them (2.06: two frames)
WHOLE_TOLERANCE = 1e-6  # frames: a time over a period that makes it whole frames
# a span this close to whole frames is them: over an estimated period (a median of jittered
# intervals, a fraction of a percent off) 0.2 s at 25 fps reads 5.01 frames
SPAN_SNAP_FRAMES = 0.125


def whole_frames(frames: float, tolerance: float = STAMP_JITTER_FRAMES) -> float:
    """Return a frame count as whole frames when within ``tolerance`` (the jitter) of them."""
    nearest = round(frames)
    return float(nearest) if abs(frames - nearest) <= tolerance else frames


class FrameClock:
    """
    The time between updates in frames of the stream, and how long a frame lasts.

    A frame lasts the median of the recent intervals between updates that look like one
    frame: of the last ``INTERVALS``, leaving out near-duplicates (under half their median),
    those under 1.5x their lower quartile. Frames lost in the stream only lengthen intervals,
    by whole frames (a gap, every other frame, two in three), and the quartile alone would sit
    low in stamp jitter; this holds while at least a third of the updates come on time. An
    update counts as its interval in frames, fractions included, so the tracks' rates are per
    frame of the stream, and a time to contact (a frame over a per-frame rate) is the boxes'
    own time whatever the estimate of the frame: exact across lost frames and where intervals
    are no whole multiples (a 25 Hz camera thinned to 10 Hz: 80, 120, 80 ms). An update counts
    as at least half a frame (a near-duplicate stamp would magnify the boxes' jitter into
    rates); the first counts as one, as does one whose stamp is not after the last.
    ``period_s`` (seconds per frame, nan before two updates) is estimated once per tick.
    """

    INTERVALS = 9
    MIN_FRAMES = 0.5

    def __init__(self):
        self.last_stamp_ns = None
        self.period_s = math.nan
        self._intervals = deque(maxlen=self.INTERVALS)

    def tick(self, stamp_ns: int) -> float:
        """Return the frames since the last update (at least ``MIN_FRAMES``)."""
        frames = 1.0
        if self.last_stamp_ns is not None and stamp_ns > self.last_stamp_ns:
            interval = (stamp_ns - self.last_stamp_ns) * 1e-9
            self._intervals.append(interval)
            seconds = np.asarray(self._intervals)
            seconds = seconds[seconds >= 0.5 * np.median(seconds)]
            quartile = np.percentile(seconds, 25, method='lower')
            self.period_s = float(np.median(seconds[seconds < 1.5 * quartile]))
            frames = max(self.MIN_FRAMES, interval / self.period_s)
        self.last_stamp_ns = stamp_ns
        return frames


class RecentValues:
    """
    The values of the updates of the last ``span_s`` of a stream (stamps, ns), oldest first.

    The update that ends a span is the first one left out of it. Once the stream's frame is
    known, an update's age is read in frames and taken as whole frames within
    ``STAMP_JITTER_FRAMES`` (``whole_frames``), and the span too, within ``SPAN_SNAP_FRAMES``:
    a span holds as many updates whatever the stamps' jitter (0.2 s at 25 fps would swap 5 and
    6, 0.5 s at 30 fps 15 and 16), and a span that is no whole number of frames (0.5 s at
    12.5 fps, 6.25) holds the updates up to the last whole frame within it (7).
    """

    def __init__(self, span_s: float):
        self.span_s = span_s
        self._values = deque()  # (stamp ns, value)

    def update(self, stamp_ns: int, value, period_s: float = math.nan) -> list:
        """Add this update's value and return the values over the span up to it."""
        self._values.append((stamp_ns, value))
        while self._ended(stamp_ns - self._values[0][0], period_s):
            self._values.popleft()
        return [v for _, v in self._values]

    def _ended(self, age_ns: int, period_s: float) -> bool:
        """Whether an update ``age_ns`` old is out of the span (``period_s``: nan if unknown)."""
        if not period_s > 0:  # the frame not yet known: the span in time
            return age_ns >= max(self.span_s * 1e9, 1.0)
        span = whole_frames(self.span_s / period_s, SPAN_SNAP_FRAMES)
        return age_ns > 0 and whole_frames(age_ns * 1e-9 / period_s) >= span

    def clear(self):
        self._values.clear()

    def __len__(self) -> int:
        return len(self._values)


class RecentMedian:
    """
    The median of a value over the updates of the last ``span_s`` of the stream (``RecentValues``).

    For what moves slowly but is estimated noisily pair by pair (a car camera's horizon).
    """

    def __init__(self, span_s: float):
        self._recent = RecentValues(span_s)

    def update(self, stamp_ns: int, value: float, period_s: float = math.nan) -> float:
        """Add this update's value and return the median over the span up to it."""
        return float(np.median(self._recent.update(stamp_ns, float(value), period_s)))
