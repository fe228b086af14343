"""
Shared test helpers: synthetic motion fields, waits on events, the ROS graph, test data.

Synthetic motion fields with exact ground truth, for the camera-motion tests: a pinhole
camera (``INTRINSICS``, image ``SIZE``) moves through a static scene of random 3-D points.
Each pair's motion is a rotation vector ``w`` (rad, camera axes: x right, y down,
z forward, so w[0] > 0 pitches the nose up and w[1] > 0 turns right) and a translation ``t``
(m): the new camera's centre in the previous camera's coordinates, as in KITTI's
``inv(T_a) @ T_b``. Points are projected exactly (a rotation matrix, no small-motion model),
so a test of the model checks its instantaneous approximation too. The truth's FOE and each
point's depth and expansion (forward speed over depth, the inverse time to contact in pairs)
are those of the mid-pair camera (half the rotation, half the way), as the model reads each
vector at its midpoint.

``noise_px`` is the standard deviation of each displacement component: every observed
position gets ``noise_px / sqrt(2)`` of Gaussian noise, once per frame, so the fields of a
stream share their observations (a vector starts exactly where the previous pair's one of the
same point ended). Optional extras per pair: ``blobs``, clusters of points with their own
image motion (other road users), and ``overlay``, points that never move (a bonnet, burnt-in
text) in a fixed region.
"""
from dataclasses import dataclass
import importlib.util
import math
from pathlib import Path
import sys
import threading
import time
from typing import Optional

import cv2
import numpy as np
from syba_ros.core.camera_motion import Intrinsics
from syba_ros.core.motion_field import MotionField

SIZE = (1240, 380)  # a driving camera's wide frame, as KITTI's
INTRINSICS = Intrinsics(700.0, 700.0, 0.5 * (SIZE[0] - 1), 0.5 * (SIZE[1] - 1))
FRAME_NS = 100_000_000  # 10 Hz, as KITTI
BONNET = (0.0, 5 / 6, 1.0, 1.0)  # overlay region (fractions): the bottom sixth, a row of cells


@dataclass(frozen=True)
class Blob:
    """A disc of ``count`` points around ``centre`` (px) moving by ``uv`` px per pair."""

    centre: tuple
    radius: float
    count: int
    uv: tuple


@dataclass(frozen=True)
class Truth:
    """What made a pair's field. Per-vector arrays follow the field's vectors."""

    rotation: np.ndarray  # (3,) rad per pair
    translation: np.ndarray  # (3,) m, in the previous camera's frame
    foe: Optional[tuple]  # px, the translation's direction in the mid-pair camera; None if tz = 0
    static: np.ndarray  # (N,) bool: points of the static scene
    blob: np.ndarray  # (N,) bool: points of a moving blob
    overlay: np.ndarray  # (N,) bool: points that never move
    depth_m: np.ndarray  # (N,) depth of each scene point from the mid-pair camera (nan: none)
    expansion: np.ndarray  # (N,) its forward speed over that depth, 1/pair (nan: none)
    point_index: np.ndarray  # (N,) the scene point of each vector (-1: blob or overlay)

    @property
    def ttc_pairs(self) -> np.ndarray:
        """(N,) time to contact of each scene point, pairs: 1 / expansion (nan: none)."""
        with np.errstate(divide='ignore'):
            return 1.0 / self.expansion


def rotation_matrix(rotation) -> np.ndarray:
    """Return the 3x3 rotation of a rotation vector (rad)."""
    return cv2.Rodrigues(np.asarray(rotation, np.float64).reshape(3, 1))[0]


def scene_points(n=1500, seed=0, depth_m=(5.0, 80.0), spread=0.0, travel_m=0.0,
                 intrinsics=INTRINSICS, size=SIZE) -> np.ndarray:
    """
    Make n static points in the first camera's frame (m).

    (n, 3) static points in the first camera's frame, m: each in view of a camera that has
    driven straight ahead by a uniform share of ``travel_m`` (room for a stream to drive into),
    at pixels uniform over the image grown by ``spread`` of its size on each side (room to turn
    into), depths from that camera log-uniform in ``depth_m``.
    """
    rng = np.random.default_rng(seed)
    width, height = size
    u = rng.uniform(-spread * width, (1 + spread) * width, n)
    v = rng.uniform(-spread * height, (1 + spread) * height, n)
    z = np.exp(rng.uniform(math.log(depth_m[0]), math.log(depth_m[1]), n))
    points = points_at(np.stack([u, v], axis=1), z, intrinsics)
    points[:, 2] += rng.uniform(0.0, travel_m, n)
    return points


def points_at(pixels, depth_m, intrinsics=INTRINSICS) -> np.ndarray:
    """(N, 3) the points the first camera sees at ``pixels`` (N, 2) at depths ``depth_m``."""
    pixels = np.asarray(pixels, np.float64).reshape(-1, 2)
    z = np.broadcast_to(np.asarray(depth_m, np.float64), len(pixels))
    return np.stack([(pixels[:, 0] - intrinsics.cx) / intrinsics.fx * z,
                     (pixels[:, 1] - intrinsics.cy) / intrinsics.fy * z, z], axis=1)


def _project(points, pose, intrinsics):
    """(pixels (N, 2), depth (N,)) of world points seen from a 4x4 camera-to-world pose."""
    camera = (points - pose[:3, 3]) @ pose[:3, :3]  # R^T (P - c), row-wise
    z = camera[:, 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        pixels = np.stack([intrinsics.fx * camera[:, 0] / z + intrinsics.cx,
                           intrinsics.fy * camera[:, 1] / z + intrinsics.cy], axis=1)
    return pixels, z


def _in_region(pixels, region, size):
    x0, y0, x1, y1 = region
    width, height = size
    return ((pixels[:, 0] >= x0 * width) & (pixels[:, 0] < x1 * width)
            & (pixels[:, 1] >= y0 * height) & (pixels[:, 1] < y1 * height))


def stream(motions, noise_px=0.1, seed=0, points=None, blobs=(), overlay=0, overlay_region=BONNET,
           intrinsics=INTRINSICS, size=SIZE, min_depth_m=1.0):
    """
    Make the fields and truths of a camera moving through a static scene.

    [(MotionField, Truth)] of a camera moving by ``motions`` [(rotation, translation)], one
    pair each, through ``points`` (default ``scene_points(seed=seed)``). Each field holds the
    scene points in view (depth beyond ``min_depth_m``) in both frames, then the ``blobs``
    (fresh points each pair), then ``overlay`` fixed points in ``overlay_region`` (fractions
    x0, y0, x1, y1 of the image). Scene points inside the overlay region are hidden by it.
    """
    rng = np.random.default_rng(seed + 1)
    points = scene_points(seed=seed, intrinsics=intrinsics, size=size) if points is None \
        else np.asarray(points, np.float64)
    width, height = size
    x0, y0, x1, y1 = overlay_region
    fixed = np.stack([rng.uniform(x0 * width, x1 * width, overlay),
                      rng.uniform(y0 * height, y1 * height, overlay)], axis=1)
    jitter = noise_px / math.sqrt(2.0)
    poses = [np.eye(4)]
    for rotation, translation in motions:
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = rotation_matrix(rotation), translation
        poses.append(poses[-1] @ step)
    views = [_project(points, pose, intrinsics) for pose in poses]
    seen = [rng.normal(0.0, jitter, (len(points), 2)) + pixels for pixels, _ in views]
    overlay_seen = [fixed + rng.normal(0.0, jitter, fixed.shape) for _ in poses]
    pairs = []
    for k, (rotation, translation) in enumerate(motions):
        (pixels_a, z_a), (pixels_b, z_b) = views[k], views[k + 1]
        visible = np.ones(len(points), bool)
        for pixels, z in ((pixels_a, z_a), (pixels_b, z_b)):
            visible &= ((z > min_depth_m) & (pixels[:, 0] >= 0) & (pixels[:, 0] <= width - 1)
                        & (pixels[:, 1] >= 0) & (pixels[:, 1] <= height - 1))
            if overlay:
                visible &= ~_in_region(pixels, overlay_region, size)
        prev, cur = [seen[k][visible]], [seen[k + 1][visible]]
        # the mid-pair camera: half the rotation, half the way
        half = poses[k] @ _half_step(rotation, translation)
        velocity = rotation_matrix(0.5 * np.asarray(rotation)).T @ np.asarray(translation, float)
        depth = _project(points[visible], half, intrinsics)[1]
        n_blob = 0
        for blob in blobs:
            radius = blob.radius * np.sqrt(rng.uniform(0, 1, blob.count))
            angle = rng.uniform(0, 2 * np.pi, blob.count)
            start = np.float64(blob.centre) + np.stack([radius * np.cos(angle),
                                                        radius * np.sin(angle)], axis=1)
            prev.append(start + rng.normal(0.0, jitter, start.shape))
            cur.append(start + np.float64(blob.uv) + rng.normal(0.0, jitter, start.shape))
            n_blob += blob.count
        prev.append(overlay_seen[k])
        cur.append(overlay_seen[k + 1])
        n_scene = int(visible.sum())
        n = n_scene + n_blob + overlay
        labels = np.repeat([0, 1, 2], [n_scene, n_blob, overlay])
        nan = np.full(n - n_scene, np.nan)
        foe = None
        if abs(velocity[2]) > 1e-12:
            foe = tuple(intrinsics.pixels(velocity[:2] / velocity[2]))
        prev, cur = np.vstack(prev).astype(np.float32), np.vstack(cur).astype(np.float32)
        field = MotionField(prev, cur, np.zeros(n, np.int32), np.zeros(n, np.int32), size)
        truth = Truth(np.asarray(rotation, float), np.asarray(translation, float), foe,
                      labels == 0, labels == 1, labels == 2, np.r_[depth, nan],
                      np.r_[velocity[2] / depth, nan],
                      np.r_[np.flatnonzero(visible), np.full(n - n_scene, -1)])
        pairs.append((field, truth))
    return pairs


def _half_step(rotation, translation) -> np.ndarray:
    step = np.eye(4)
    step[:3, :3] = rotation_matrix(0.5 * np.asarray(rotation))
    step[:3, 3] = 0.5 * np.asarray(translation, float)
    return step


def pair(rotation=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0), noise_px=0.1, seed=0, **kwargs):
    """(MotionField, Truth) of one pair: ``stream`` with one motion."""
    return stream([(rotation, translation)], noise_px, seed, **kwargs)[0]


def degrees(rotation) -> np.ndarray:
    return np.degrees(np.asarray(rotation, np.float64))


def driving(n, speed_m=1.0, yaw_deg=0.0, seed=0):
    """
    Make n pair motions of a car driving ahead and turning right.

    n pair motions of a car driving ahead by ``speed_m`` and turning right by ``yaw_deg``
    per pair, with small random variations: 3 % of the speed, 1 cm sideways and up, 0.05 deg
    of yaw and 0.02 deg of pitch and roll (standard deviations).
    """
    rng = np.random.default_rng(seed)
    return [(np.radians([rng.normal(0, 0.02), yaw_deg + rng.normal(0, 0.05),
                         rng.normal(0, 0.02)]),
             (rng.normal(0, 0.01), rng.normal(0, 0.01), speed_m * (1 + 0.03 * rng.normal())))
            for _ in range(n)]


def route(motions, noise_px=0.2, seed=0, n_points=3000, **kwargs):
    """
    Make a ``stream`` through a scene laid out along the route.

    ``stream`` through a scene laid out along the route (points 5-80 m ahead of the camera
    wherever it is on the way, and beside the view to turn into).
    """
    travel = sum(max(translation[2], 0.0) for _, translation in motions)
    points = scene_points(n_points, seed, spread=0.3, travel_m=travel)
    return stream(motions, noise_px, seed, points=points, **kwargs)


def stamped(classifier, fields, first=0):
    """Give the classifier's results for fields one frame (FRAME_NS) apart, from ``first`` on."""
    return [classifier.update(field, (first + k + 1) * FRAME_NS, (first + k) * FRAME_NS)
            for k, field in enumerate(fields)]


def frozen(field) -> MotionField:
    """Give the field of a repeated frame: every vector stays where ``field``'s ended."""
    return MotionField(field.cur_points, field.cur_points.copy(), field.distance, field.gap,
                       field.image_size)


def load_tool(name: str):
    """Load a script of the repository's tools/ folder (not installed with the package)."""
    path = Path(__file__).resolve().parents[1] / 'tools' / f'{name}.py'
    spec = importlib.util.spec_from_file_location(f'tools_{name}', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- waiting on events ------------------------------------------------------------------------

def wait_until(predicate, timeout_s, interval_s=0.01):
    """Whether ``predicate()`` came true within ``timeout_s``, polled every ``interval_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(interval_s)
    return True


class LineReader:
    """The lines of a process's text stream, read in a thread as they come."""

    def __init__(self, stream):
        self.lines = []
        self.thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self.thread.start()

    def _read(self, stream):
        for line in stream:
            self.lines.append(line)

    def seen(self, text):
        """Whether a line holding ``text`` came already."""
        return any(text in line for line in list(self.lines))

    def wait_for(self, text, timeout_s):
        """Whether a line holding ``text`` came within ``timeout_s``."""
        return wait_until(lambda: self.seen(text), timeout_s)

    def text(self, timeout_s=15.0):
        """All of it, once the stream has ended (its process is gone)."""
        self.thread.join(timeout=timeout_s)
        return ''.join(self.lines)


# --- the ROS graph ----------------------------------------------------------------------------

def syba(*args):
    """Return the command line of ``syba_ros ARGS`` run by this interpreter."""
    return [sys.executable, '-m', 'syba_ros.cli.main', *map(str, args)]


class Listener:
    """An rclpy node spun in a thread, keeping every message of the topics it is given."""

    def __init__(self, name, topics):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from syba_ros.ros import qos

        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = Node(name, context=self.context)
        self.messages = {topic: [] for topic in topics}
        self.subscriptions = [
            self.node.create_subscription(kind, topic, self.messages[topic].append, qos.RESULTS)
            for topic, kind in topics.items()]
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def matched(self):
        """Whether every subscription is matched with a publisher."""
        return all(s.get_publisher_count() for s in self.subscriptions)

    def wait_for(self, predicate, timeout_s):
        """Whether ``predicate()`` came true within ``timeout_s`` (this node spins meanwhile)."""
        return wait_until(predicate, timeout_s)

    def close(self):
        import rclpy

        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


# --- test data --------------------------------------------------------------------------------

def write_image_bag(path, messages, compressed=False, encoding='mono8'):
    """Write an mcap bag of one /camera topic; messages: (log time, stamp, image or raw bytes)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    kind = 'sensor_msgs/msg/CompressedImage' if compressed else 'sensor_msgs/msg/Image'
    Message, Header, Time = (store.types[t] for t in (kind, 'std_msgs/msg/Header',
                                                      'builtin_interfaces/msg/Time'))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/camera', kind, typestore=store)
        for log_ns, stamp, image in messages:
            if isinstance(image, bytes):
                writer.write(connection, log_ns, image)
                continue
            head = Header(Time(stamp // 10**9, stamp % 10**9), 'camera')
            if compressed:
                msg = Message(head, 'png', cv2.imencode('.png', image)[1].ravel())
            else:
                msg = Message(head, image.shape[0], image.shape[1], encoding, 0, image.shape[1],
                              image.ravel())
            writer.write(connection, log_ns, store.serialize_cdr(msg, kind))
    return path


def pose_yaw_rates_deg_s(clip, fps=10.0):
    """Give the camera's true yaw rate (deg/s, > 0: right) per pair of a KITTI clip's poses."""
    import pytest

    from conftest import KITTI

    path = KITTI / clip / 'poses.txt'
    if not path.is_file():
        pytest.skip(f'{path} not available')
    rotations = np.loadtxt(path).reshape(-1, 3, 4)[:, :, :3]
    relative = [a.T @ b for a, b in zip(rotations[:-1], rotations[1:])]
    return [math.degrees(math.atan2(r[0, 2], r[2, 2])) * fps for r in relative]
