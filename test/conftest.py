"""Shared fixtures: the shared data folder and synthetic frames with exact motion."""
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / 'shared' / 'data'
KITTI = SHARED_DATA / 'kitti_odometry_vo'


def textured_scene(height=240, width=320, seed=0):
    """A corner-rich gray scene: blurred noise plus random rectangles."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.integers(0, 256, (height, width)).astype(np.float32), (0, 0), 2)
    scene = cv2.normalize(noise, None, 0, 255, cv2.NORM_MINMAX)
    for _ in range(60):
        x, y = rng.integers(0, width - 20), rng.integers(0, height - 20)
        w, h = rng.integers(6, 30, size=2)
        cv2.rectangle(scene, (int(x), int(y)), (int(x + w), int(y + h)), float(rng.integers(0, 256)), -1)
    return scene.astype(np.uint8)


def shifted(image, dx, dy):
    """The image moved by (dx, dy) px: content at (x, y) appears at (x + dx, y + dy)."""
    matrix = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(image, matrix, (image.shape[1], image.shape[0]),
                          borderMode=cv2.BORDER_REFLECT)


@pytest.fixture
def scene():
    return textured_scene()


def read_csv_rows(path):
    """The rows of a CSV file written by the command line, as dicts."""
    import csv
    with open(path, newline='') as handle:
        return list(csv.DictReader(handle))


def bundled_bag(name):
    """bags/<name>, or skip the test when the tree does not hold it."""
    bag = REPO / 'bags' / name
    if not bag.exists():
        pytest.skip(f'bags/{name} is not in the tree')
    return bag


def kitti_frames(clip, first, count):
    folder = KITTI / clip / 'image_l'
    if not folder.is_dir():
        pytest.skip(f'{folder} not available')
    files = sorted(folder.glob('*.png'))[first:first + count]
    return [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]


def pytest_configure(config):
    """A ROS environment that cannot meet another graph: no foreign RMW, logs in a temp dir."""
    import os
    import tempfile

    os.environ.pop('RMW_IMPLEMENTATION', None)  # only rmw_fastrtps_cpp exists in the wheels
    os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='syba_ros_log_'))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
