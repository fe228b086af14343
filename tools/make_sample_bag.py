#!/usr/bin/env python3
"""
Write the sample rosbag2 (mcap) bags in bags/ from the real clips in the shared data folder.

The bags let anyone replay real camera footage into the nodes without the original datasets
(see ``main``). See docs/ros_interface.md, "Running without a ROS install (this venv)".
"""
import argparse
from pathlib import Path
import shutil
import sys

import cv2
import numpy as np
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

KITTI_CLIP = 'kitti_odometry_vo/seqB_right_turn'
KITTI_FRAMES = 26
KITTI_EPOCH_NS = 1_317_646_046 * 1_000_000_000  # 2011-10-03 12:47:26 UTC, a KITTI 2011_10_03 drive
KITTI_PERIOD_NS = 100_000_000  # 10 Hz
HIGHWAY_VIDEO = 'highway_moving_camera/solidWhiteRight.mp4'
HIGHWAY_FRAMES = 100
HIGHWAY_EPOCH_NS = 1_483_228_800 * 1_000_000_000  # 2017-01-01 00:00:00 UTC; the clip has no date
HIGHWAY_PERIOD_NS = 40_000_000  # 25 fps
JPEG_QUALITY = 90
FRAME_ID = 'camera'
BAG_LIMIT_BYTES = 20 * 1024 * 1024

# Sensor-data QoS (best effort, keep last 5, volatile), as a camera driver offers it.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)
SENSOR_QOS = Qos(history=QosHistory.KEEP_LAST, depth=5, reliability=QosReliability.BEST_EFFORT,
                 durability=QosDurability.VOLATILE, deadline=_INFINITE, lifespan=_INFINITE,
                 liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_INFINITE,
                 avoid_ros_namespace_conventions=False)


class MissingData(Exception):
    """The input data is not where it should be."""


def kitti_images(data: Path):
    folder = data / KITTI_CLIP / 'image_l'
    paths = sorted(folder.glob('*.png'))[:KITTI_FRAMES]
    if len(paths) < KITTI_FRAMES:
        raise MissingData(f'{folder}: need {KITTI_FRAMES} PNG frames, found {len(paths)}')
    for path in paths:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise MissingData(f'{path}: not a readable image')
        yield image


def highway_jpegs(data: Path):
    path = data / HIGHWAY_VIDEO
    if not path.is_file():
        raise MissingData(f'{path}: no such file')
    capture = cv2.VideoCapture(str(path))
    try:
        for index in range(HIGHWAY_FRAMES):
            ok, frame = capture.read()
            if not ok:
                raise MissingData(f'{path}: could only decode {index} of {HIGHWAY_FRAMES} frames')
            ok, jpeg = cv2.imencode('.jpg', frame, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            yield jpeg.ravel()
    finally:
        capture.release()


def header(ts, stamp_ns):
    time_type = ts.types['builtin_interfaces/msg/Time']
    stamp = time_type(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    return ts.types['std_msgs/msg/Header'](stamp=stamp, frame_id=FRAME_ID)


def write_bag(path: Path, streams, ts):
    """
    Write the streams to one bag: (topic, msgtype, messages), messages (stamp_ns, message).

    Written in stamp order, bag time = header stamp, so replays keep the timing.
    """
    if path.exists():
        shutil.rmtree(path)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        timeline = []
        for order, (topic, msgtype, messages) in enumerate(streams):
            connection = writer.add_connection(topic, msgtype, typestore=ts,
                                               offered_qos_profiles=[SENSOR_QOS])
            timeline += [(stamp_ns, order, connection, msgtype, message)
                         for stamp_ns, message in messages]
        for stamp_ns, _, connection, msgtype, message in sorted(timeline, key=lambda m: m[:2]):
            writer.write(connection, stamp_ns, ts.serialize_cdr(message, msgtype))


def kitti_messages(data: Path, ts):
    image_type = ts.types['sensor_msgs/msg/Image']
    for index, image in enumerate(kitti_images(data)):
        stamp_ns = KITTI_EPOCH_NS + index * KITTI_PERIOD_NS
        height, width = image.shape
        yield stamp_ns, image_type(header=header(ts, stamp_ns), height=height, width=width,
                                   encoding='mono8', is_bigendian=0, step=width,
                                   data=np.ascontiguousarray(image).ravel())


def kitti_camera_matrix(data: Path) -> np.ndarray:
    """Return the rectified 3x4 projection matrix P0 of the clip's left camera (calib.txt)."""
    path = data / KITTI_CLIP / 'calib.txt'
    try:
        first = path.read_text().split('\n', 1)[0].split()
        values = [float(v) for v in (first[1:] if first[0].endswith(':') else first)]
    except (OSError, ValueError, IndexError) as error:
        raise MissingData(f'{path}: no P0 line ({error})') from None
    if len(values) != 12:
        raise MissingData(f'{path}: P0 has {len(values)} values, not 12')
    return np.array(values).reshape(3, 4)


def kitti_camera_infos(data: Path, ts, size):
    """Yield one CameraInfo per frame of the rectified left camera, at the frames' stamps."""
    info_type = ts.types['sensor_msgs/msg/CameraInfo']
    roi_type = ts.types['sensor_msgs/msg/RegionOfInterest']
    projection = kitti_camera_matrix(data)
    width, height = size
    for index in range(KITTI_FRAMES):
        stamp_ns = KITTI_EPOCH_NS + index * KITTI_PERIOD_NS
        yield stamp_ns, info_type(
            header=header(ts, stamp_ns), height=height, width=width,
            distortion_model='plumb_bob', d=np.zeros(5), k=projection[:, :3].ravel().copy(),
            r=np.eye(3).ravel(), p=projection.ravel().copy(), binning_x=0, binning_y=0,
            roi=roi_type(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))


def highway_messages(data: Path, ts):
    compressed_type = ts.types['sensor_msgs/msg/CompressedImage']
    for index, jpeg in enumerate(highway_jpegs(data)):
        stamp_ns = HIGHWAY_EPOCH_NS + index * HIGHWAY_PERIOD_NS
        yield stamp_ns, compressed_type(header=header(ts, stamp_ns), format='jpeg', data=jpeg)


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob('*') if p.is_file())


def check_inputs(data: Path):
    """Fail before writing anything, so a missing clip never leaves half a bag behind."""
    if not data.is_dir():
        raise MissingData(f'{data}: data folder not found (pass --data)')
    if not (data / KITTI_CLIP / 'image_l').is_dir():
        raise MissingData(f'{data / KITTI_CLIP / "image_l"}: not found')
    kitti_camera_matrix(data)
    if not (data / HIGHWAY_VIDEO).is_file():
        raise MissingData(f'{data / HIGHWAY_VIDEO}: not found')


def main(argv=None) -> int:
    """
    Write bags/kitti_right_turn and bags/highway_passing; return the exit code.

    Deterministic: fixed epochs, fixed frame lists, lossless mono8 for KITTI (with its
    camera_info from the clip's calib.txt) and a fixed JPEG quality for the highway clip, so a
    rerun gives the same messages. Nothing is downloaded.

        python tools/make_sample_bag.py --data ../shared/data --out bags
    """
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--data', type=Path, default=Path('../shared/data'),
                        help='shared data folder (default ../shared/data)')
    parser.add_argument('--out', type=Path, default=Path('bags'), help='bag folder (default bags)')
    args = parser.parse_args(argv)
    ts = get_typestore(Stores.ROS2_JAZZY)
    try:
        check_inputs(args.data)
        args.out.mkdir(parents=True, exist_ok=True)
        kitti = args.out / 'kitti_right_turn'
        images = list(kitti_messages(args.data, ts))
        size = (images[0][1].width, images[0][1].height)
        write_bag(kitti, [('/camera/image_raw', 'sensor_msgs/msg/Image', images),
                          ('/camera/camera_info', 'sensor_msgs/msg/CameraInfo',
                           kitti_camera_infos(args.data, ts, size))], ts)
        print(f'{kitti}: {KITTI_FRAMES} frames and camera_info, '
              f'{folder_bytes(kitti) / 1e6:.1f} MB')
        highway = args.out / 'highway_passing'
        write_bag(highway, [('/camera/image_raw/compressed', 'sensor_msgs/msg/CompressedImage',
                             highway_messages(args.data, ts))], ts)
        print(f'{highway}: {HIGHWAY_FRAMES} frames, {folder_bytes(highway) / 1e6:.1f} MB')
    except MissingData as error:
        print(f'make_sample_bag: error: {error}', file=sys.stderr)
        return 2
    total = folder_bytes(args.out)
    if total > BAG_LIMIT_BYTES:
        print(f'make_sample_bag: error: {args.out} holds {total / 1e6:.1f} MB, over the '
              f'{BAG_LIMIT_BYTES / 1e6:.0f} MB the repo allows', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
