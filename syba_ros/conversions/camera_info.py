"""
sensor_msgs/CameraInfo <-> the core camera Intrinsics.

The images are taken as rectified. See docs/ros_interface.md, "Topics" (ego_motion's camera_info).
"""
import numpy as np

from ..core.camera_motion import Intrinsics
from ..errors import MessageError


def pinhole_intrinsics(matrix, width, height, matrix_name='camera_info k',
                       size_name='camera_info'):
    """
    Return (core Intrinsics, (width, height)) of a row-major 3x3 camera matrix and its image size.

    Raise MessageError naming ``matrix_name`` or ``size_name`` when they are no pinhole camera's
    (not 9 values, zero or negative focal lengths, NaN, no size). The one check of a
    calibration, whether it came as a message or as a camera_info YAML file.
    """
    k = np.asarray(matrix, np.float64).ravel()
    if k.size != 9:
        raise MessageError(f'{matrix_name} has {k.size} values, not 9')
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise MessageError(f'{size_name} is for {width}x{height} images: no size')
    try:
        return Intrinsics.from_matrix(k), (width, height)
    except ValueError as error:
        raise MessageError(f'{matrix_name} is not a pinhole camera matrix: {error}') from None


def camera_info_to_intrinsics(msg):
    """
    sensor_msgs/CameraInfo -> (core Intrinsics, (width, height)), by ``pinhole_intrinsics``.

    The images are taken as rectified (``image_rect``): the distortion is not applied.
    """
    return pinhole_intrinsics(msg.k, msg.width, msg.height)


def intrinsics_to_camera_info(intrinsics, image_size, header=None):
    """Return the CameraInfo of core Intrinsics and (width, height): rectified, no distortion."""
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
