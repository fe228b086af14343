"""
Camera intrinsics for the command line: a camera_info YAML file, or a bag's camera_info.

Either gives ``(Intrinsics, (width, height))`` or ``InputError`` with a one-line reason. See
docs/ego_motion.md, "Command line".
"""
from pathlib import Path

import yaml

from .frames import open_bag
from ..conversions.camera_info import camera_info_to_intrinsics, pinhole_intrinsics
from ..errors import InputError, MessageError, one_line

CAMERA_INFO_TYPE = 'sensor_msgs/msg/CameraInfo'


def read_calibration_yaml(path) -> tuple:
    """
    Return (Intrinsics, (width, height)) from a camera_info YAML file.

    The format ROS's camera_calibration and camera_info_manager write (``image_width``,
    ``image_height``, ``camera_matrix: {rows: 3, cols: 3, data: [...]}``); InputError with a
    one-line reason otherwise.
    """
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
        return pinhole_intrinsics(document['camera_matrix']['data'], document['image_width'],
                                  document['image_height'], matrix_name='camera_matrix',
                                  size_name='the calibration')
    except OSError as error:
        raise InputError(one_line(error)) from None  # 'path: reason'
    except MessageError as error:
        raise InputError(f'{path}: {error}') from None
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as error:
        raise InputError(f'{path}: not a camera_info YAML with image_width, image_height and '
                         f'a 3x3 camera_matrix ({one_line(error)})') from None


def camera_info_topic_of(image_topic: str) -> str:
    """
    Return the camera_info topic beside an image topic.

    /camera/image_raw[/compressed] -> /camera/camera_info.
    """
    image = image_topic[:-len('/compressed')] if image_topic.endswith('/compressed') else (
        image_topic)
    return image.rsplit('/', 1)[0] + '/camera_info'


def bag_calibration(path, image_topic: str):
    """
    Return (Intrinsics, (width, height)) of the bag's first camera_info beside image_topic.

    The first ``sensor_msgs/CameraInfo`` on ``camera_info_topic_of(image_topic)`` (also for a
    ``.../compressed`` image topic); None when the bag has none, InputError when it does not
    hold a pinhole camera.
    """
    from rosbags.typesys import Stores, get_typestore

    wanted = camera_info_topic_of(image_topic)
    reader = open_bag(Path(path))
    try:
        connections = [c for c in reader.connections
                       if c.topic == wanted and c.msgtype == CAMERA_INFO_TYPE]
        if not connections:
            return None
        typestore = get_typestore(Stores.ROS2_JAZZY)
        for connection, _, raw in reader.messages(connections=connections):
            try:
                return camera_info_to_intrinsics(
                    typestore.deserialize_cdr(raw, connection.msgtype))
            except MessageError as error:
                raise InputError(f'{path}: {wanted}: {error}') from None
        return None
    finally:
        reader.close()
