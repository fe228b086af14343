"""
sensor_msgs/PointCloud2 <-> structured numpy arrays, one row per point.

See docs/ros_interface.md, "`motion_field` (sensor_msgs/PointCloud2)".
"""
import numpy as np

from ..errors import MessageError

NUMPY_TO_POINTFIELD = {np.dtype('int8'): 1, np.dtype('uint8'): 2, np.dtype('int16'): 3,
                       np.dtype('uint16'): 4, np.dtype('int32'): 5, np.dtype('uint32'): 6,
                       np.dtype('float32'): 7, np.dtype('float64'): 8}  # PointField datatypes
_POINTFIELD_TO_NUMPY = {code: dtype for dtype, code in NUMPY_TO_POINTFIELD.items()}


def array_to_cloud(points: np.ndarray, header=None):
    """Structured numpy array (one row per point) -> sensor_msgs/PointCloud2, height 1."""
    from sensor_msgs.msg import PointCloud2, PointField

    # the message says little endian, so the bytes are made little endian (a '>f4' field copied
    # as it is would decode as garbage)
    points = np.ascontiguousarray(points, points.dtype.newbyteorder('<'))
    fields = []
    for name in points.dtype.names:
        dtype, offset = points.dtype.fields[name][:2]
        datatype = NUMPY_TO_POINTFIELD.get(dtype.newbyteorder('='))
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
    """
    sensor_msgs/PointCloud2 -> structured numpy array with one row per point.

    With ``field_names``, only those of the cloud's fields are read: others (of any type or
    count) are skipped, as a reader by name and offset does.
    """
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
