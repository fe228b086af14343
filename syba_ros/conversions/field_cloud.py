"""
The `motion_field` PointCloud2 <-> core MotionField: the layout and its checks.

See docs/ros_interface.md, "`motion_field` (sensor_msgs/PointCloud2)".
"""
import numpy as np

from .image import MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE
from .pointcloud import array_to_cloud, cloud_to_array
from .stamps import stamp_ns
from ..core.motion_field import MotionField
from ..errors import MessageError

# The `motion_field` layout: one point per vector. The image size and the previous frame's
# stamp ride along on every point (12 bytes) because PointCloud2 has no message-level slot for
# them; an empty field has neither.
MOTION_FIELD_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('u', '<f4'), ('v', '<f4'),
                               ('distance', '<f4'), ('gap', '<f4'),
                               ('runner_up_dx', '<f4'), ('runner_up_dy', '<f4'),
                               ('image_width', '<u2'), ('image_height', '<u2'),
                               ('previous_sec', '<i4'), ('previous_nanosec', '<u4')])
MOTION_FIELD_REQUIRED = ('x', 'y', 'u', 'v')
RUNNER_UP_FIELDS = ('runner_up_dx', 'runner_up_dy')
PREVIOUS_STAMP_FIELDS = ('previous_sec', 'previous_nanosec')


def motion_field_to_cloud(field, header=None, previous_stamp_ns=None):
    """
    Return the `motion_field` PointCloud2 of a MotionField (x, y current; u, v = cur - previous).

    ``previous_stamp_ns`` is the stamp of the frame the field starts from: after a lost frame
    it is not the one before the header's, and only with it can a consumer pair the field with
    the right previous image. It rides on every point, like the image size; None leaves its
    point fields out.
    """
    layout = MOTION_FIELD_DTYPE if previous_stamp_ns is not None else np.dtype(
        [(name, MOTION_FIELD_DTYPE.fields[name][0]) for name in MOTION_FIELD_DTYPE.names
         if name not in PREVIOUS_STAMP_FIELDS])
    points = np.zeros(len(field), layout)
    points['x'], points['y'] = field.cur_points[:, 0], field.cur_points[:, 1]
    displacement = field.displacement
    points['u'], points['v'] = displacement[:, 0], displacement[:, 1]
    points['distance'], points['gap'] = field.distance, field.gap
    points['runner_up_dx'], points['runner_up_dy'] = field.runner_up[:, 0], field.runner_up[:, 1]
    points['image_width'], points['image_height'] = field.image_size
    if previous_stamp_ns is not None:
        points['previous_sec'], points['previous_nanosec'] = divmod(int(previous_stamp_ns),
                                                                    1_000_000_000)
    return array_to_cloud(points, header)


def _previous_stamp(points, msg):
    """
    Return the stamp (ns) of the frame the cloud's field starts from, or None.

    None when the cloud does not say (no points, or a producer without the previous-stamp point
    fields).
    """
    if not len(points) or not set(PREVIOUS_STAMP_FIELDS) <= set(points.dtype.names or ()):
        return None
    seconds, nanoseconds = (points[name].astype(np.float64) for name in PREVIOUS_STAMP_FIELDS)
    whole = (np.mod(seconds, 1) == 0) & (np.mod(nanoseconds, 1) == 0)  # NaN and inf are not
    if not (whole.all() and (nanoseconds >= 0).all() and (nanoseconds < 1e9).all()):
        raise MessageError('motion field previous stamp is not a time')
    if (seconds != seconds[0]).any() or (nanoseconds != nanoseconds[0]).any():
        raise MessageError('motion field points disagree on the previous stamp')
    previous = int(seconds[0]) * 1_000_000_000 + int(nanoseconds[0])
    if previous >= stamp_ns(msg.header.stamp):
        raise MessageError('motion field previous stamp is not before its own stamp')
    return previous


def _integer_scores(values: np.ndarray, name: str) -> np.ndarray:
    """L1 distances and gaps are integers: anything else (NaN, 1.7, 1e12) is a bad message."""
    values = values.astype(np.float64)
    if not (np.isfinite(values).all() and (values == np.round(values)).all()
            and (np.abs(values) < 2**31).all()):
        raise MessageError(f'motion field {name} must hold integers')
    return values.astype(np.int32)


def _runner_ups(points, names):
    """
    Return (N, 2) float32 runner-up offsets, NaN where none, or None when the cloud has none.

    NaN is the layout's "no second candidate"; an infinite offset is a bad message.
    """
    present = set(RUNNER_UP_FIELDS) & set(names)
    if not present:
        return None
    if len(present) < len(RUNNER_UP_FIELDS):
        raise MessageError(f'motion field cloud has {present.pop()} without its pair')
    offsets = np.stack([points[name] for name in RUNNER_UP_FIELDS], axis=1).astype(np.float32)
    if np.isinf(offsets).any():
        raise MessageError('motion field runner-up offsets must be finite or NaN')
    return offsets


def read_motion_field_cloud(msg, default_size=(0, 0)):
    """
    Return (MotionField, stamp in ns of the frame it starts from) of a `motion_field` cloud.

    The image size comes from the points' image_width/image_height fields; an empty cloud or
    one without them gets ``default_size``. The previous stamp is None when the cloud does not
    say (no points, or a producer without the previous_sec/previous_nanosec point fields); a
    cloud whose points disagree on either is a bad message.
    """
    points = cloud_to_array(msg, MOTION_FIELD_DTYPE.names)
    return _motion_field(points, default_size), _previous_stamp(points, msg)


def cloud_to_motion_field(msg, default_size=(0, 0)):
    """
    Return the MotionField of a `motion_field` PointCloud2.

    ``read_motion_field_cloud`` without the previous stamp, which is still checked.
    """
    return read_motion_field_cloud(msg, default_size)[0]


def _motion_field(points, default_size):
    names = points.dtype.names or ()
    missing = [name for name in MOTION_FIELD_REQUIRED if name not in names]
    if missing:
        raise MessageError(f'motion field cloud lacks point fields {", ".join(missing)} '
                           f'(has {", ".join(names) or "none"})')
    cur = np.stack([points['x'], points['y']], axis=1).astype(np.float32)
    uv = np.stack([points['u'], points['v']], axis=1).astype(np.float32)
    if not np.isfinite(cur).all() or not np.isfinite(uv).all():
        raise MessageError('motion field cloud holds non-finite coordinates')
    scores = {name: _integer_scores(points[name], name) if name in names else None
              for name in ('distance', 'gap')}
    image_size = tuple(default_size)
    if len(points) and 'image_width' in names and 'image_height' in names:
        widths, heights = points['image_width'], points['image_height']
        if (widths != widths[0]).any() or (heights != heights[0]).any():
            raise MessageError('motion field points disagree on the image size')
        size = (float(widths[0]), float(heights[0]))
        if not (all(side.is_integer() and 0 < side <= MAX_IMAGE_SIDE for side in size)
                and size[0] * size[1] <= MAX_IMAGE_PIXELS):
            raise MessageError(f'motion field image size {size[0]:g}x{size[1]:g} is not a size '
                               f'of 1 .. {MAX_IMAGE_SIDE} px a side and at most '
                               f'{MAX_IMAGE_PIXELS} pixels')
        image_size = (int(size[0]), int(size[1]))
    return MotionField.from_displacements(cur, uv, scores['distance'], scores['gap'], image_size,
                                          _runner_ups(points, names))
