"""Every conversion between ROS messages and numpy arrays lives here.

Decoders are duck-typed: they read the fields of rclpy messages and of rosbags' deserialised
dataclasses alike, so the nodes and the bag reader share one implementation. They raise
``MessageError`` (a ValueError) with a one-line reason; callers log, count and carry on.
Builders import the rclpy message classes lazily, so the command line works without a ROS graph.
"""
import cv2
import numpy as np

# encoding -> (channels, dtype, OpenCV code to reach BGR or None for gray/BGR already)
IMAGE_ENCODINGS = {
    'mono8': (1, np.uint8, None),
    'mono16': (1, np.uint16, None),
    'bgr8': (3, np.uint8, None),
    'rgb8': (3, np.uint8, cv2.COLOR_RGB2BGR),
    'bgra8': (4, np.uint8, cv2.COLOR_BGRA2BGR),
    'rgba8': (4, np.uint8, cv2.COLOR_RGBA2BGR),
}
COMPRESSED_FORMATS = ('jpeg', 'jpg', 'png')
MIN_IMAGE_SIDE = 30  # one SYBA feature region
MAX_IMAGE_SIDE = 16384  # px a side: beyond this no camera
MAX_IMAGE_PIXELS = 7680 * 4320  # 8K UHD: a field claiming more would cost a depth map's memory


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time (rclpy or rosbags) as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class MessageError(ValueError):
    """A message that cannot be used, with the reason."""


def image_to_array(msg) -> np.ndarray:
    """sensor_msgs/Image -> gray (H, W) uint8/uint16 or BGR (H, W, 3) uint8 array."""
    encoding = str(msg.encoding).lower()
    if encoding not in IMAGE_ENCODINGS:
        raise MessageError(f'unsupported encoding {msg.encoding!r} (supported: '
                           f'{", ".join(IMAGE_ENCODINGS)})')
    channels, dtype, code = IMAGE_ENCODINGS[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    _check_size(width, height)
    row_bytes = width * channels * np.dtype(dtype).itemsize
    if step < row_bytes:
        raise MessageError(f'step {step} is smaller than width x pixel size = {row_bytes}')
    data = msg.data
    size = len(data)
    if size != height * step:
        raise MessageError(f'data holds {size} bytes, expected height x step = {height * step}')
    buffer = np.frombuffer(data if isinstance(data, (bytes, bytearray, memoryview)) else
                           memoryview(data), np.uint8)
    rows = buffer.reshape(height, step)[:, :row_bytes]
    pixels = rows.view(np.dtype(dtype).newbyteorder('>' if msg.is_bigendian else '<'))
    pixels = pixels.astype(dtype, copy=False).reshape(height, width, channels)
    if channels == 1:
        return np.ascontiguousarray(pixels[:, :, 0])
    return cv2.cvtColor(pixels, code) if code is not None else np.ascontiguousarray(pixels)


def compressed_to_array(msg) -> np.ndarray:
    """sensor_msgs/CompressedImage (JPEG or PNG) -> gray or BGR array."""
    fmt = str(msg.format).lower()  # 'jpeg', 'png', 'bgr8; jpeg compressed bgr8', ...
    if 'compresseddepth' in fmt or not any(name in fmt for name in COMPRESSED_FORMATS):
        raise MessageError(f'unsupported compressed format {msg.format!r} (jpeg or png)')
    buffer = np.frombuffer(bytes(msg.data), np.uint8)
    if buffer.size == 0:
        raise MessageError('compressed image has no data')
    image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise MessageError(f'compressed image ({buffer.size} bytes, {msg.format!r}) does not '
                           f'decode')
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    _check_size(image.shape[1], image.shape[0])
    return image


def camera_info_to_intrinsics(msg):
    """sensor_msgs/CameraInfo -> (core Intrinsics, (width, height)); MessageError when the
    camera matrix is not a pinhole camera's (zero or negative focal lengths, NaN, no size).
    The images are taken as rectified (``image_rect``): the distortion is not applied."""
    from ..core.camera_motion import Intrinsics

    k = np.asarray(msg.k, np.float64).ravel()
    if k.size != 9:
        raise MessageError(f'camera_info k has {k.size} values, not 9')
    width, height = int(msg.width), int(msg.height)
    if width <= 0 or height <= 0:
        raise MessageError(f'camera_info is for {width}x{height} images: no size')
    try:
        return Intrinsics.from_matrix(k), (width, height)
    except ValueError as error:
        raise MessageError(f'camera_info k is not a pinhole camera matrix: {error}') from None


def intrinsics_to_camera_info(intrinsics, image_size, header=None):
    """(core Intrinsics, (width, height)) -> sensor_msgs/CameraInfo of a rectified pinhole
    camera (no distortion)."""
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo(width=int(image_size[0]), height=int(image_size[1]),
                     distortion_model='plumb_bob')
    if header is not None:
        msg.header = header
    fx, fy, cx, cy = intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy
    msg.k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    msg.d = [0.0] * 5
    return msg


def _check_size(width, height):
    """A camera image holds at least one feature region and is no larger than a motion field
    may claim (the ego-motion and monitor nodes would refuse its fields)."""
    if height < MIN_IMAGE_SIDE or width < MIN_IMAGE_SIDE:
        raise MessageError(f'image {width}x{height} is smaller than the {MIN_IMAGE_SIDE}x'
                           f'{MIN_IMAGE_SIDE} feature region')
    if height > MAX_IMAGE_SIDE or width > MAX_IMAGE_SIDE:
        raise MessageError(f'image {width}x{height} is larger than {MAX_IMAGE_SIDE} px a side')
    if height * width > MAX_IMAGE_PIXELS:
        raise MessageError(f'image {width}x{height} has more than {MAX_IMAGE_PIXELS} pixels '
                           f'(8K UHD)')


def array_to_image(array: np.ndarray, header=None):
    """gray uint8 (mono8), gray uint16 (mono16), BGR uint8 (bgr8) or float32 (32FC1) array ->
    sensor_msgs/Image."""
    from sensor_msgs.msg import Image

    array = np.ascontiguousarray(array)
    if array.ndim == 2 and array.dtype == np.uint8:
        encoding, channels = 'mono8', 1
    elif array.ndim == 2 and array.dtype == np.uint16:
        encoding, channels = 'mono16', 1
    elif array.ndim == 3 and array.shape[2] == 3 and array.dtype == np.uint8:
        encoding, channels = 'bgr8', 3
    elif array.ndim == 2 and array.dtype == np.float32:
        encoding, channels = '32FC1', 1
    else:
        raise MessageError(f'cannot encode a {array.dtype} array of shape {array.shape}')
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = array.shape[:2]
    msg.encoding = encoding
    msg.is_bigendian = False
    msg.step = array.shape[1] * channels * array.dtype.itemsize
    msg.data = array.tobytes()  # bytes, never an ndarray: 100x faster to assign
    return msg


def array_to_compressed(array: np.ndarray, header=None, fmt='jpeg', quality=90):
    """gray or BGR array -> sensor_msgs/CompressedImage (jpeg or png)."""
    from sensor_msgs.msg import CompressedImage

    ext, params = ('.png', []) if fmt == 'png' else ('.jpg', [cv2.IMWRITE_JPEG_QUALITY, quality])
    ok, encoded = cv2.imencode(ext, array, params)
    if not ok:
        raise MessageError(f'cannot encode a {array.dtype} array of shape {array.shape} as {fmt}')
    msg = CompressedImage()
    if header is not None:
        msg.header = header
    msg.format = 'png' if fmt == 'png' else 'jpeg'
    msg.data = encoded.tobytes()
    return msg


# --- PointCloud2 ---------------------------------------------------------------------------

_NUMPY_TO_POINTFIELD = {np.dtype('int8'): 1, np.dtype('uint8'): 2, np.dtype('int16'): 3,
                        np.dtype('uint16'): 4, np.dtype('int32'): 5, np.dtype('uint32'): 6,
                        np.dtype('float32'): 7, np.dtype('float64'): 8}
_POINTFIELD_TO_NUMPY = {code: dtype for dtype, code in _NUMPY_TO_POINTFIELD.items()}

# The `motion_field` layout: one point per vector. The image size and the previous frame's
# stamp ride along on every point (12 bytes) because PointCloud2 has no message-level slot for
# them; an empty field has neither.
MOTION_FIELD_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('u', '<f4'), ('v', '<f4'),
                               ('distance', '<f4'), ('gap', '<f4'),
                               ('image_width', '<u2'), ('image_height', '<u2'),
                               ('previous_sec', '<i4'), ('previous_nanosec', '<u4')])
MOTION_FIELD_REQUIRED = ('x', 'y', 'u', 'v')
PREVIOUS_STAMP_FIELDS = ('previous_sec', 'previous_nanosec')


def array_to_cloud(points: np.ndarray, header=None):
    """Structured numpy array (one row per point) -> sensor_msgs/PointCloud2, height 1."""
    from sensor_msgs.msg import PointCloud2, PointField

    # the message says little endian, so the bytes are made little endian (a '>f4' field kept
    # its bytes and decoded as garbage)
    points = np.ascontiguousarray(points, points.dtype.newbyteorder('<'))
    fields = []
    for name in points.dtype.names:
        dtype, offset = points.dtype.fields[name][:2]
        datatype = _NUMPY_TO_POINTFIELD.get(dtype.newbyteorder('='))
        if datatype is None:
            raise ValueError(f'point field {name!r} of dtype {dtype} has no PointField type')
        fields.append(PointField(name=name, offset=offset, count=1, datatype=datatype))
    msg = PointCloud2(height=1, width=len(points), fields=fields, is_bigendian=False,
                      point_step=points.dtype.itemsize,
                      row_step=points.dtype.itemsize * len(points), is_dense=True)
    if header is not None:
        msg.header = header
    msg.data = points.tobytes()
    return msg


def cloud_to_array(msg, field_names=None) -> np.ndarray:
    """sensor_msgs/PointCloud2 -> structured numpy array with one row per point.

    With ``field_names``, only those of the cloud's fields are read: others (of any type or
    count) are skipped, as a reader by name and offset does."""
    names, formats, offsets = [], [], []
    order = '>' if msg.is_bigendian else '<'
    for f in msg.fields:
        if field_names is not None and f.name not in field_names:
            continue
        if f.datatype not in _POINTFIELD_TO_NUMPY:
            raise MessageError(f'point field {f.name!r} has unknown datatype {f.datatype}')
        if f.count != 1:
            raise MessageError(f'point field {f.name!r} has count {f.count}, expected 1')
        names.append(f.name)
        formats.append(_POINTFIELD_TO_NUMPY[f.datatype].newbyteorder(order))
        offsets.append(f.offset)
    if int(msg.width) < 0 or int(msg.height) < 0:  # uint32 on the wire; hand-made messages
        raise MessageError(f'cloud size {msg.width}x{msg.height} is negative')
    count = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    try:
        dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                          'itemsize': step})
    except ValueError as error:
        raise MessageError(f'point fields do not fit point_step {step}: {error}') from None
    data = bytes(msg.data)
    if len(data) < count * step:
        raise MessageError(f'data holds {len(data)} bytes, expected {count} points x {step}')
    if int(msg.height) > 1 and int(msg.row_step) != int(msg.width) * step:
        raise MessageError('padded rows are not supported')
    return np.frombuffer(data, dtype=dtype, count=count)


def motion_field_to_cloud(field, header=None, previous_stamp_ns=None):
    """MotionField -> the `motion_field` PointCloud2 (x, y current; u, v = current - previous).

    ``previous_stamp_ns`` is the stamp of the frame the field starts from: after a lost frame
    it is not the one before the header's, and only with it can a consumer pair the field with
    the right previous image. It rides on every point, like the image size; None leaves its
    point fields out."""
    layout = MOTION_FIELD_DTYPE if previous_stamp_ns is not None else np.dtype(
        [(name, MOTION_FIELD_DTYPE.fields[name][0]) for name in MOTION_FIELD_DTYPE.names
         if name not in PREVIOUS_STAMP_FIELDS])
    points = np.zeros(len(field), layout)
    points['x'], points['y'] = field.cur_points[:, 0], field.cur_points[:, 1]
    displacement = field.displacement
    points['u'], points['v'] = displacement[:, 0], displacement[:, 1]
    points['distance'], points['gap'] = field.distance, field.gap
    points['image_width'], points['image_height'] = field.image_size
    if previous_stamp_ns is not None:
        points['previous_sec'], points['previous_nanosec'] = divmod(int(previous_stamp_ns),
                                                                    1_000_000_000)
    return array_to_cloud(points, header)


def _previous_stamp(points, msg):
    """The stamp (ns) of the frame the cloud's field starts from, or None when it does not say
    (no points, or a producer without the previous-stamp point fields)."""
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


def read_motion_field_cloud(msg, default_size=(0, 0)):
    """The `motion_field` PointCloud2 -> (MotionField, stamp in ns of the frame it starts from).

    The image size comes from the points' image_width/image_height fields; an empty cloud or
    one without them gets ``default_size``. The previous stamp is None when the cloud does not
    say (no points, or a producer without the previous_sec/previous_nanosec point fields); a
    cloud whose points disagree on either is a bad message.
    """
    points = cloud_to_array(msg, MOTION_FIELD_DTYPE.names)
    return _motion_field(points, default_size), _previous_stamp(points, msg)


def cloud_to_motion_field(msg, default_size=(0, 0)):
    """The `motion_field` PointCloud2 -> MotionField (``read_motion_field_cloud`` without the
    previous stamp, which is still checked)."""
    return read_motion_field_cloud(msg, default_size)[0]


def _motion_field(points, default_size):
    from ..core.motion_field import MotionField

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
    return MotionField.from_displacements(cur, uv, scores['distance'], scores['gap'], image_size)


# --- DiagnosticArray -----------------------------------------------------------------------

EGO_MOTION_STATUS = 'syba/ego_motion'
WARNING_STATUS_PREFIX = 'syba/vehicle/'
EGO_MOTION_VALUES = ('method', 'confidence', 'yaw_px', 'pitch_px', 'yaw_deg_s', 'pitch_deg_s',
                     'roll_deg_s', 'foe_x', 'foe_y', 'expansion_rate', 'time_to_contact_s',
                     'noise_px', 'inliers', 'z_expansion', 'calibrated', 'baseline_frames',
                     'repeated_frame', 'left_peak_deg', 'right_peak_deg', 'n_left', 'n_right',
                     'n_moving', 'n_vectors', 'median_magnitude', 'abrupt', 'abrupt_reason')
WARNING_VALUES = ('track_id', 'x', 'y', 'width', 'height', 'vx', 'vy', 'scale_rate', 'ttc_s',
                  'age')
LEVELS = {'OK': b'\x00', 'WARN': b'\x01', 'ERROR': b'\x02', 'STALE': b'\x03'}


def _value_text(value) -> str:
    """Numbers as repr (exact round trip through float()); bools as true/false."""
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return '' if value is None else str(value)


def _status(name, level, message, hardware_id, values):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    return DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=key, value=_value_text(value))
                                    for key, value in values])


def _diagnostic_array(header, statuses):
    from diagnostic_msgs.msg import DiagnosticArray

    msg = DiagnosticArray(status=statuses)
    if header is not None:
        msg.header = header
    return msg


def ego_motion_values(result) -> list:
    """(key, value) of every EGO_MOTION_VALUES entry of an EgoMotionResult (the FOE as foe_x
    and foe_y, nan when there is none)."""
    foe = result.foe if result.foe is not None else (float('nan'), float('nan'))
    extra = {'foe_x': foe[0], 'foe_y': foe[1]}
    return [(key, extra[key] if key in extra else getattr(result, key))
            for key in EGO_MOTION_VALUES]


def ego_motion_to_diagnostics(result, header=None):
    """EgoMotionResult -> the `ego_motion` DiagnosticArray: one status, WARN when abrupt."""
    frame_id = header.frame_id if header is not None else ''
    values = ego_motion_values(result)
    level = 'WARN' if result.abrupt else 'OK'
    return _diagnostic_array(header, [_status(EGO_MOTION_STATUS, level, result.motion, frame_id,
                                              values)])


def warnings_to_diagnostics(warnings, header=None):
    """VehicleWarnings -> the `warnings` DiagnosticArray: one status per warning (maybe none)."""
    frame_id = header.frame_id if header is not None else ''
    statuses = [_status(f'{WARNING_STATUS_PREFIX}{w.track_id}', w.level, w.event, frame_id,
                        [(key, getattr(w, key)) for key in WARNING_VALUES])
                for w in warnings]
    return _diagnostic_array(header, statuses)


# --- MarkerArray ---------------------------------------------------------------------------

MARKER_METRES_PER_PIXEL = 0.01  # image-plane markers: 1 px = 1 cm, x right, y down (z = 0)
_LEVEL_COLOURS = {'WARN': (1.0, 0.65, 0.0), 'ERROR': (1.0, 0.0, 0.0)}


def warnings_to_markers(warnings, header=None, lifetime_s=0.5):
    """VehicleWarnings -> MarkerArray: a box outline and a label per warning, in the image plane.

    The first marker is DELETEALL so boxes of vehicles no longer warned about disappear.
    """
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    def base(marker_id, marker_type, namespace):
        marker = Marker(ns=namespace, id=marker_id, type=marker_type, action=Marker.ADD)
        if header is not None:
            marker.header = header
        marker.pose.orientation.w = 1.0
        marker.lifetime = Duration(sec=int(lifetime_s), nanosec=int(lifetime_s % 1 * 1e9))
        return marker

    scale = MARKER_METRES_PER_PIXEL
    markers = [Marker(action=Marker.DELETEALL)]
    if header is not None:
        markers[0].header = header
    for w in warnings:
        r, g, b = _LEVEL_COLOURS.get(w.level, (1.0, 1.0, 0.0))
        box = base(int(w.track_id), Marker.LINE_STRIP, 'syba/vehicles')
        corners = [(w.x, w.y), (w.x + w.width, w.y), (w.x + w.width, w.y + w.height),
                   (w.x, w.y + w.height), (w.x, w.y)]
        box.points = [Point(x=float(px) * scale, y=float(py) * scale, z=0.0) for px, py in corners]
        box.scale.x = 2.0 * scale
        box.color.r, box.color.g, box.color.b, box.color.a = r, g, b, 1.0
        label = base(int(w.track_id), Marker.TEXT_VIEW_FACING, 'syba/labels')
        label.pose.position.x = float(w.x) * scale
        label.pose.position.y = (float(w.y) - 8.0) * scale
        label.scale.z = 12.0 * scale
        label.text = f'{w.track_id} {w.event}'
        label.color.r, label.color.g, label.color.b, label.color.a = r, g, b, 1.0
        markers += [box, label]
    return MarkerArray(markers=markers)
