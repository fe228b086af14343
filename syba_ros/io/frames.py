"""
Frame sources for the command line and benchmarks: an image folder, a video, a rosbag2.

Each yields ``Frame(index, stamp_ns, image)`` in order (see ``open_frames``). See
docs/reliability.md, "Command line".
"""
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..conversions.image import compressed_to_array, image_to_array
from ..conversions.stamps import stamp_ns
from ..errors import InputError, MessageError, one_line

IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.pgm', '.ppm', '.tif', '.tiff')
VIDEO_SUFFIXES = ('.mp4', '.avi', '.mkv', '.mov', '.webm', '.m4v', '.mpg', '.mpeg')
BAG_SUFFIXES = ('.mcap', '.db3')
IMAGE_TYPES = ('sensor_msgs/msg/Image', 'sensor_msgs/msg/CompressedImage')


def opencv_path(path) -> str:
    """
    Return the path as OpenCV's video classes take it, or InputError.

    A name that is not valid UTF-8 (its stray bytes are surrogates in Python) crashes OpenCV's
    string conversion.
    """
    text = str(path)
    try:
        text.encode('utf-8')
    except UnicodeEncodeError:
        raise InputError(f'{text!r}: the name is not valid UTF-8, which OpenCV cannot open; '
                         f'rename it') from None
    return text


def read_image(path) -> np.ndarray:
    """
    Return an image file as OpenCV decodes it (any depth and channels), or None.

    Read by Python, so any file name works.
    """
    try:
        data = np.fromfile(path, np.uint8)
    except OSError:
        return None
    return cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None


@dataclass(frozen=True)
class Frame:
    index: int
    stamp_ns: int  # header stamp (bags), or index / fps (videos, folders)
    image: np.ndarray


class ImageFolder:
    """
    The images of a folder, sorted by name.

    A file's stamp is its position / fps, so a skipped file leaves its gap in the timing.
    """

    def __init__(self, path: Path, fps: float):
        self.files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise InputError(f'{path}: folder holds no images ({", ".join(IMAGE_SUFFIXES)})')
        self.period_ns = int(round(1e9 / fps))
        self.skipped = []
        self.first_skip_reason = None

    def __len__(self):
        return len(self.files)

    def __iter__(self):
        index = 0
        for position, file in enumerate(self.files):
            image = read_image(file)
            if image is None:  # one unreadable file: skipped and named
                self.skipped.append(file.name)
                self.first_skip_reason = (self.first_skip_reason
                                          or 'not a file OpenCV decodes as an image')
                continue
            if image.ndim == 3 and image.shape[2] == 4:
                image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
            yield Frame(index, position * self.period_ns, image)
            index += 1


class VideoFile:
    def __init__(self, path: Path):
        self.path = path
        capture = cv2.VideoCapture(opencv_path(path))
        ok = capture.isOpened() and capture.read()[0]
        fps = capture.get(cv2.CAP_PROP_FPS) if ok else 0.0
        self.count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if ok else 0
        capture.release()
        if not ok:
            raise InputError(f'{path}: not a readable video')
        self.period_ns = int(round(1e9 / fps)) if fps and fps > 0 else int(1e9 / 30)
        self.skipped = []  # OpenCV ends a video at a frame it cannot decode
        self.first_skip_reason = None

    def __len__(self):
        return max(self.count, 0)

    def __iter__(self):
        capture = cv2.VideoCapture(opencv_path(self.path))
        try:
            index = 0
            while True:
                ok, image = capture.read()
                if not ok:
                    break
                yield Frame(index, index * self.period_ns, image)
                index += 1
        finally:
            capture.release()


class BagImages:
    """Image or CompressedImage messages of one topic of a rosbag2 (mcap or sqlite3)."""

    def __init__(self, path: Path, topic: str = None):
        from rosbags.typesys import Stores, get_typestore

        self.path = path
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        reader = open_bag(path)
        try:
            images = [c for c in reader.connections if c.msgtype in IMAGE_TYPES]
            if topic:
                chosen = [c for c in images if c.topic == topic]
                if not chosen:
                    listed = ', '.join(sorted({c.topic for c in images})) or 'none'
                    raise InputError(f'{path}: no image topic {topic!r} (image topics: {listed})')
            else:
                topics = sorted({c.topic for c in images})
                if not topics:
                    raise InputError(f'{path}: bag has no sensor_msgs Image or CompressedImage '
                                     f'topic')
                if len(topics) > 1:
                    raise InputError(f'{path}: several image topics ({", ".join(topics)}); '
                                     f'pick one with --topic')
                chosen = images
            self.topic = chosen[0].topic
            self.count = sum(c.msgcount for c in chosen)
            self.period_ns = _median_period(reader, chosen)
        finally:
            reader.close()
        self.skipped = []
        self.first_skip_reason = None

    def __len__(self):
        return self.count

    def __iter__(self):
        from rosbags.rosbag2 import Reader
        from rosbags.serde import SerdeError

        index = 0
        with Reader(self.path) as reader:
            connections = [c for c in reader.connections if c.topic == self.topic]
            try:
                for position, (connection, _, raw) in enumerate(
                        reader.messages(connections=connections)):
                    try:
                        msg = self.typestore.deserialize_cdr(raw, connection.msgtype)
                        compressed = connection.msgtype.endswith('CompressedImage')
                        image = compressed_to_array(msg) if compressed else image_to_array(msg)
                    except (MessageError, SerdeError, ValueError, KeyError, IndexError,
                            AssertionError) as error:  # one undecodable message: skipped, named
                        self.skipped.append(f'message {position}')
                        self.first_skip_reason = self.first_skip_reason or one_line(error)
                        continue
                    yield Frame(index, stamp_ns(msg.header.stamp), image)
                    index += 1
            except InputError:
                raise
            except Exception as error:  # a truncated or corrupt bag ends the stream with a reason
                raise InputError(f'{self.path}: bag is corrupt after {index} frames '
                                 f'({one_line(error)})') from error


def open_bag(path: Path):
    """Return an open rosbags Reader of the bag at path, or InputError with a one-line reason."""
    from rosbags.rosbag2 import Reader

    if not Path(path).exists():
        raise InputError(f'{path}: no such bag')
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # rosbags raises several types for an unreadable bag
        raise InputError(f'{path}: not a readable rosbag2 ({one_line(error)})') from error
    return reader


def _median_period(reader, connections, samples=50) -> int:
    """
    Return the topic's frame period from the log times of its first messages (0 when unknown).

    So that a video of a 25 Hz bag plays at 25 fps; no message is deserialized.
    """
    stamps = []
    try:
        for _, stamp, _ in reader.messages(connections=connections):
            stamps.append(stamp)
            if len(stamps) == samples:
                break
    except Exception:  # a damaged bag: iterating it says so, with its reason
        return 0
    steps = np.diff(stamps)
    steps = steps[steps > 0]
    return int(np.median(steps)) if len(steps) else 0


def is_bag(path: Path) -> bool:
    return (path.suffix.lower() in BAG_SUFFIXES
            or (path.is_dir() and (path / 'metadata.yaml').exists()))


def open_frames(path, topic: str = None, fps: float = 10.0):
    """
    Return the right source for path: an image folder (at fps), a video file or a rosbag2.

    Every source yields ``Frame(index, stamp_ns, image)`` in order, ``index`` counting the frames
    it yields. A path that cannot be used raises ``InputError`` with a one-line reason before any
    frame is produced; an image file or a bag message that does not decode is skipped and named
    in ``source.skipped`` (it costs one frame, not the run), the reason for the first in
    ``source.first_skip_reason``.
    """
    path = Path(path)
    if not fps > 0:
        raise InputError(f'frame rate must be > 0, got {fps}')
    if not path.exists():
        raise InputError(f'{path}: no such file or folder')
    if is_bag(path):
        return BagImages(path, topic)
    if path.is_dir():
        return ImageFolder(path, fps)
    if path.suffix.lower() in VIDEO_SUFFIXES:
        return VideoFile(path)
    raise InputError(f'{path}: not an image folder, a video ({", ".join(VIDEO_SUFFIXES)}) or a '
                     f'rosbag2 ({", ".join(BAG_SUFFIXES)} or a folder with metadata.yaml)')
