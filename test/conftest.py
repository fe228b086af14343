"""Shared fixtures: the shared data folder, synthetic frames, a private ROS domain, markers."""
import os
from pathlib import Path
import random
import tempfile

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / 'shared' / 'data'
KITTI = SHARED_DATA / 'kitti_odometry_vo'
SHM_PROFILE = str(REPO / 'config' / 'fastdds_shm.xml')


def textured_scene(height=240, width=320, seed=0):
    """Return a corner-rich gray scene: blurred noise plus random rectangles."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.integers(0, 256, (height, width)).astype(np.float32), (0, 0), 2)
    scene = cv2.normalize(noise, None, 0, 255, cv2.NORM_MINMAX)
    for _ in range(60):
        x, y = rng.integers(0, width - 20), rng.integers(0, height - 20)
        w, h = rng.integers(6, 30, size=2)
        cv2.rectangle(scene, (int(x), int(y)), (int(x + w), int(y + h)),
                      float(rng.integers(0, 256)), -1)
    return scene.astype(np.uint8)


def shifted(image, dx, dy):
    """Return the image moved by (dx, dy) px: content at (x, y) appears at (x + dx, y + dy)."""
    matrix = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(image, matrix, (image.shape[1], image.shape[0]),
                          borderMode=cv2.BORDER_REFLECT)


@pytest.fixture
def scene():
    return textured_scene()


def read_csv_rows(path):
    """Return the rows of a CSV file written by the command line, as dicts."""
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
    """
    Set a ROS environment that cannot meet another graph: no foreign RMW, logs in a temp dir.

    Fast DDS reads its profile once, at this process's first participant (in whichever test
    comes first): set it here, or the bgr8 frames the graph tests publish would go over UDP and
    be lost.
    """
    os.environ.pop('RMW_IMPLEMENTATION', None)  # only rmw_fastrtps_cpp exists in the wheels
    os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='syba_ros_log_'))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = SHM_PROFILE


@pytest.fixture(scope='module')
def ros_env(tmp_path_factory):
    """
    Give a private ROS domain to a test module's processes and to its in-process listeners.

    The child environment has the shared-memory profile `syba_ros launch` gives its nodes (for
    the player and the test process too); the domain is also set in this process's environment.
    """
    env = dict(os.environ)
    env.pop('RMW_IMPLEMENTATION', None)
    env.update(ROS_DOMAIN_ID=str(random.randint(30, 99)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(tmp_path_factory.mktemp('roslog')), PYTHONUNBUFFERED='1',
               FASTRTPS_DEFAULT_PROFILES_FILE=SHM_PROFILE)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'ROS_LOG_DIR')})
    return env
