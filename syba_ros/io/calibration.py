"""Camera intrinsics for the command line: a camera_info YAML file, or a bag's camera_info.

The YAML is the format ROS's camera_calibration and camera_info_manager write
(``image_width``, ``image_height``, ``camera_matrix: {rows: 3, cols: 3, data: [...]}``); a
bag's is the first ``sensor_msgs/CameraInfo`` beside its image topic (``.../camera_info``).
Either gives ``(Intrinsics, (width, height))`` or ``InputError`` with a one-line reason.
"""
from pathlib import Path

import yaml

from ..core.camera_motion import Intrinsics
from ..ros.conversions import MessageError, camera_info_to_intrinsics
from .frames import InputError, one_line, open_bag

CAMERA_INFO_TYPE = 'sensor_msgs/msg/CameraInfo'


def read_calibration_yaml(path) -> tuple:
    """(Intrinsics, (width, height)) from a camera_info YAML file."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
        size = (int(document['image_width']), int(document['image_height']))
        matrix = document['camera_matrix']['data']
        if len(matrix) != 9:
            raise ValueError(f'camera_matrix has {len(matrix)} values, not 9')
        intrinsics = Intrinsics.from_matrix([float(v) for v in matrix])
    except OSError as error:
        raise InputError(one_line(error)) from None  # 'path: reason'
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as error:
        raise InputError(f'{path}: not a camera_info YAML with image_width, image_height and '
                         f'a 3x3 camera_matrix ({one_line(error)})') from None
    if min(size) <= 0:
        raise InputError(f'{path}: image size {size[0]}x{size[1]}')
    return intrinsics, size


def camera_info_topic_of(image_topic: str) -> str:
    """The camera_info beside an image topic: /camera/image_raw[/compressed] ->
    /camera/camera_info."""
    image = image_topic[:-len('/compressed')] if image_topic.endswith('/compressed') else (
        image_topic)
    return image.rsplit('/', 1)[0] + '/camera_info'


def bag_calibration(path, image_topic: str):
    """(Intrinsics, (width, height)) of the bag's first camera_info beside image_topic, or
    None when it has none."""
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
