"""
The bundled bags are what bags/README.md says.

The bundled bags are what bags/README.md says: unchanged since they were written, and the
script in tools/ makes them again from the shared data.
"""
import hashlib
import subprocess
import sys

from conftest import REPO, SHARED_DATA
import cv2
import numpy as np
import pytest
from syba_ros.io.frames import open_frames

BAGS = REPO / 'bags'
KITTI_FRAMES = SHARED_DATA / 'kitti_odometry_vo' / 'seqB_right_turn' / 'image_l'
HIGHWAY_VIDEO = SHARED_DATA / 'highway_moving_camera' / 'solidWhiteRight.mp4'


def listed_sums():
    lines = (BAGS / 'SHA256SUMS').read_text().splitlines()
    return {name: digest for digest, name in (line.split(None, 1) for line in lines)}


def sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def frames(path):
    return [(frame.stamp_ns, frame.image) for frame in open_frames(path)]


def test_every_bag_file_is_listed_with_its_checksum():
    sums = listed_sums()
    files = {str(p.relative_to(BAGS)) for p in BAGS.glob('*/*') if p.is_file()}
    assert files == set(sums)
    for name, digest in sums.items():
        assert sha256(BAGS / name) == digest, f'{name} differs from bags/SHA256SUMS'


@pytest.fixture(scope='module')
def regenerated(tmp_path_factory):
    if not (KITTI_FRAMES.is_dir() and HIGHWAY_VIDEO.is_file()):
        pytest.skip('shared data not available')
    out = tmp_path_factory.mktemp('bags')
    subprocess.run([sys.executable, str(REPO / 'tools' / 'make_sample_bag.py'),
                    '--data', str(SHARED_DATA), '--out', str(out)], check=True,
                   capture_output=True)
    return out


@pytest.mark.slow
def test_the_kitti_bag_holds_the_clip_losslessly_at_10_hz(regenerated):
    shipped = frames(BAGS / 'kitti_right_turn')
    pngs = sorted(KITTI_FRAMES.glob('*.png'))[:len(shipped)]
    assert len(shipped) == 26
    assert np.all(np.diff([stamp for stamp, _ in shipped]) == 100_000_000)
    for (_, image), png in zip(shipped, pngs):
        assert np.array_equal(image, cv2.imread(str(png), cv2.IMREAD_UNCHANGED))
    again = frames(regenerated / 'kitti_right_turn')
    assert [s for s, _ in again] == [s for s, _ in shipped]
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(again, shipped))


@pytest.mark.slow
def test_the_highway_bag_holds_the_videos_first_100_frames(regenerated):
    shipped = frames(BAGS / 'highway_passing')
    assert len(shipped) == 100
    assert np.all(np.diff([stamp for stamp, _ in shipped]) == 40_000_000)
    video = cv2.VideoCapture(str(HIGHWAY_VIDEO))
    for _, image in shipped:
        ok, original = video.read()
        assert ok and original.shape == image.shape
        # JPEG at quality 90 costs up to 0.95 gray levels on average; the next frame of the
        # video is 2.9 or more away from any of these
        assert np.abs(image.astype(np.int16) - original).mean() < 1.5
    video.release()
    again = frames(regenerated / 'highway_passing')
    assert [s for s, _ in again] == [s for s, _ in shipped]
    # another OpenCV's JPEG encoder may round differently: close, not necessarily equal
    assert all(np.abs(a.astype(np.int16) - b).mean() < 1.0
               for (_, a), (_, b) in zip(again, shipped))


def camera_infos(path):
    """(bag time, deserialised message, raw CDR bytes) of every /camera/camera_info message."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == '/camera/camera_info']
        assert [c.msgtype for c in connections] == ['sensor_msgs/msg/CameraInfo']
        return [(t, store.deserialize_cdr(raw, c.msgtype), bytes(raw))
                for c, t, raw in reader.messages(connections=connections)]


@pytest.mark.slow
def test_the_kitti_bag_s_camera_info_is_the_clip_s_calibration_once_per_frame(regenerated):
    """
    The KITTI bag's camera info is the clip's calibration once per frame.

    k and p are calib.txt's P0 (the rectified left camera), for the frames' size, no
    distortion, one message per frame at its stamp; the script writes the same bytes again.
    """
    shipped = camera_infos(BAGS / 'kitti_right_turn')
    stamps_and_images = frames(BAGS / 'kitti_right_turn')
    p0 = np.loadtxt(KITTI_FRAMES.parent / 'calib.txt')[0]
    height, width = stamps_and_images[0][1].shape
    assert len(shipped) == len(stamps_and_images) == 26
    for (bag_time, msg, _), (stamp, _) in zip(shipped, stamps_and_images):
        assert bag_time == stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert msg.header.frame_id == 'camera'
        assert (msg.width, msg.height) == (width, height) == (1241, 376)
        np.testing.assert_array_equal(msg.p, p0)
        np.testing.assert_array_equal(msg.k, p0.reshape(3, 4)[:, :3].ravel())
        np.testing.assert_array_equal(msg.r, np.eye(3).ravel())
        assert msg.distortion_model == 'plumb_bob' and not np.any(msg.d)
    assert (msg.k[0], msg.k[4], msg.k[2], msg.k[5]) == (718.856, 718.856, 607.1928, 185.2157)
    assert [raw for _, _, raw in camera_infos(regenerated / 'kitti_right_turn')] == [
        raw for _, _, raw in shipped]
