"""
The sparse motion field between two frames: a value type.

Orientation follows the paper's convention (``orientation_deg``).
See docs/ros_interface.md, "`motion_field` (sensor_msgs/PointCloud2)", for the topic's layout.
"""
from dataclasses import dataclass, field

import numpy as np

from .images import shrink_factors

LINK_DISTANCE = 1.0  # px: a vector starts where one of the previous pair's ended (its refined end)
HASH_STRIDE = 1 << 32  # row stride of the cell keys that hash points


def orientation_deg(u, v) -> np.ndarray:
    """
    Return the paper-convention orientation of displacement (u, v) in degrees, in (-180, 180].

    The angle between the vector and the image's vertical axis pointing up, 0 = straight up,
    positive clockwise (pointing right = +90, left = -90, down = 180). Image y grows downwards,
    so a vector (u, v) has orientation atan2(u, -v). A zero-length vector has orientation 0
    (arctan2 of +-0 would give +-180); consumers filter by magnitude first.
    """
    u, v = np.asarray(u, np.float64), np.asarray(v, np.float64)
    angle = np.degrees(np.arctan2(u, -v))
    return np.where((u == 0) & (v == 0), 0.0, np.where(angle <= -180.0, 180.0, angle))


@dataclass(frozen=True)
class MotionField:
    """
    Vectors from previous-frame points to their matches in the current frame.

    ``runner_up`` is where the second-best candidate of each match lies, as an offset from the
    match's current point (px; NaN where there is none or the producer did not say): on
    repeated texture the vector to it can be the true one.
    """

    prev_points: np.ndarray  # (N, 2) float32 x, y in the previous frame
    cur_points: np.ndarray  # (N, 2) float32 x, y in the current frame
    distance: np.ndarray  # (N,) int32 L1 descriptor distance of the match
    gap: np.ndarray  # (N,) int32 second-best minus best L1 distance
    image_size: tuple = (0, 0)  # (width, height) of the frames, px; (0, 0) = not known
    stats: dict = field(default_factory=dict, compare=False)  # counts for logs and health
    runner_up: np.ndarray = field(default=None, compare=False, kw_only=True)  # (N, 2) dx, dy

    def __post_init__(self):
        n = len(self.prev_points)
        if self.runner_up is None:
            object.__setattr__(self, 'runner_up', np.full((n, 2), np.nan, np.float32))
        shapes = (np.shape(self.prev_points), np.shape(self.cur_points),
                  np.shape(self.distance), np.shape(self.gap), np.shape(self.runner_up))
        if shapes != ((n, 2), (n, 2), (n,), (n,), (n, 2)):
            raise ValueError(f'inconsistent motion field arrays: {shapes}')
        kinds = {np.asarray(a).dtype.kind
                 for a in (self.prev_points, self.cur_points, self.distance, self.gap,
                           self.runner_up)}
        if n and not kinds <= set('biuf'):  # object, complex or text arrays fail later, oddly
            raise ValueError(f'motion field arrays must be real numbers, got kinds {kinds}')
        size = self.image_size
        if len(size) != 2 or not all(float(v).is_integer() for v in size):  # nan, 640.5
            raise ValueError(f'image_size must be (width, height) in whole px, got {size}')
        # stored as ints: 640.0 sizes grids and images downstream, where a float cannot
        object.__setattr__(self, 'image_size', (int(size[0]), int(size[1])))

    @classmethod
    def empty(cls, image_size=(0, 0)):
        zero = np.zeros((0, 2), np.float32)
        return cls(zero, zero, np.zeros(0, np.int32), np.zeros(0, np.int32), image_size)

    @classmethod
    def from_displacements(cls, cur_points, displacements, distance=None, gap=None,
                           image_size=(0, 0), runner_up=None):
        """Build from current positions and (u, v) displacements (the topic's layout)."""
        cur = np.asarray(cur_points, np.float32).reshape(-1, 2)
        uv = np.asarray(displacements, np.float32).reshape(-1, 2)
        n = len(cur)
        distance = np.zeros(n, np.int32) if distance is None else np.asarray(distance, np.int32)
        gap = np.zeros(n, np.int32) if gap is None else np.asarray(gap, np.int32)
        if runner_up is not None:
            runner_up = np.asarray(runner_up, np.float32).reshape(-1, 2)
        return cls(cur - uv, cur, distance, gap, tuple(image_size), runner_up=runner_up)

    def made_on(self, image_shape) -> bool:
        """
        Return whether the field can belong to frames of image_shape (h, w, ...).

        Its size is theirs, theirs shrunk (``images.shrunk_size``: the estimator's
        ``max_pixels``), or not known.
        """
        return self.image_size == (0, 0) or shrink_factors(image_shape,
                                                           self.image_size) is not None

    def __len__(self):
        return len(self.prev_points)

    @property
    def displacement(self) -> np.ndarray:
        """(N, 2) float32 (u, v) = current - previous."""
        return self.cur_points - self.prev_points

    @property
    def magnitude(self) -> np.ndarray:
        u, v = self.displacement.T
        return np.hypot(u, v)

    @property
    def orientation_deg(self) -> np.ndarray:
        u, v = self.displacement.T
        return orientation_deg(u, v)

    def finite(self):
        """Return the field without vectors whose ends or displacement are NaN or infinite."""
        keep = (np.isfinite(self.prev_points).all(axis=1)
                & np.isfinite(self.cur_points).all(axis=1)
                & np.isfinite(self.displacement).all(axis=1))
        return self if keep.all() else self.select(keep)

    def select(self, keep):
        """Return a field with only the vectors picked by a boolean mask or index array."""
        return MotionField(self.prev_points[keep], self.cur_points[keep], self.distance[keep],
                           self.gap[keep], self.image_size, dict(self.stats),
                           runner_up=self.runner_up[keep])

    def reversed(self):  # noqa: A003 (a MotionField method, not the builtin)
        """
        Return the same vectors from the current frame back to the previous one.

        The runner-ups, candidates in the current frame, are not known for them.
        """
        return MotionField(self.cur_points, self.prev_points, self.distance, self.gap,
                           self.image_size, dict(self.stats))

    def mirrored(self):
        """Return the field of the left-right mirrored frames (x -> width - 1 - x)."""
        width = self.image_size[0]
        flip = np.array([-1.0, 1.0], np.float32)
        shift = np.array([width - 1, 0.0], np.float32)
        return MotionField(self.prev_points * flip + shift, self.cur_points * flip + shift,
                           self.distance, self.gap, self.image_size, dict(self.stats),
                           runner_up=self.runner_up * flip)


def nearest_within(queries: np.ndarray, points: np.ndarray, radius: float = LINK_DISTANCE):
    """
    Return (index, distance) of each query's nearest point within radius (inf where none).

    Points are hashed into cells of the radius, and each query looks in its cell's 3 x 3
    neighbourhood. How consecutive fields chain: a vector continues the one of the previous pair
    that ended within ``LINK_DISTANCE`` of its start.
    """
    index = np.zeros(len(queries), np.int64)
    distance = np.full(len(queries), np.inf)
    if not len(points) or not len(queries):
        return index, distance
    cells = np.floor(points / radius).astype(np.int64)
    keys = cells[:, 0] * HASH_STRIDE + cells[:, 1]
    order = np.argsort(keys)
    keys = keys[order]
    query_cells = np.floor(queries / radius).astype(np.int64)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            wanted = (query_cells[:, 0] + dx) * HASH_STRIDE + query_cells[:, 1] + dy
            first = np.searchsorted(keys, wanted, side='left')
            last = np.searchsorted(keys, wanted, side='right')
            while True:  # a cell holds few points: walk them all
                present = first < last
                if not present.any():
                    break
                candidate = order[np.minimum(first, len(order) - 1)]
                gap = np.hypot(*(points[candidate] - queries).T)
                better = present & (gap < distance)
                index[better], distance[better] = candidate[better], gap[better]
                first = first + present
    distance[distance > radius] = np.inf
    return index, distance


def chain_links(prev_points: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """
    Return (K, 2) int index pairs (vector, earlier vector) of the vectors that continue a chain.

    A vector continues the one of the previous pair (``ends``: that pair's vector ends) that
    ended within ``LINK_DISTANCE`` px of its start (``prev_points``).
    """
    index, distance = nearest_within(np.asarray(prev_points, np.float64),
                                     np.asarray(ends, np.float64))
    starts = np.flatnonzero(np.isfinite(distance))
    return np.column_stack([starts, index[starts]])
