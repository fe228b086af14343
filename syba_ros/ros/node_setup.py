"""
How the three nodes are wired, for `syba_ros launch`, syba.launch.py and the benchmarks.

The config folder, the camera topic and transport, each node's remaps and overrides, and the
Fast DDS profile. See docs/ros_interface.md, "Running without a ROS install (this venv)".
"""
import os
from pathlib import Path
import sys

from ..errors import InputError, one_line
from ..io.calibration import camera_info_topic_of
from ..io.frames import IMAGE_TYPES, open_bag

CAMERA_TRANSPORTS = dict(zip(IMAGE_TYPES, ('raw', 'compressed')))  # message type -> transport
DEFAULT_CAMERA = {'raw': '/camera/image_raw', 'compressed': '/camera/image_raw/compressed'}
# The player sees the nodes' readers before they have matched its writer; data sent in between
# is dropped by the reader. Give the reverse discovery this long (ros2 bag play --delay).
PLAY_DELAY_S = 1.0
SHM_PROFILE = 'fastdds_shm.xml'


def config_dir() -> Path:
    """Return the package's config folder: the source tree (editable install) or share/syba_ros."""
    candidates = [Path(__file__).resolve().parents[2] / 'config']
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory('syba_ros')) / 'config')
    except Exception:  # no ament index (plain venv) or package not in it
        pass
    candidates.append(Path(sys.prefix) / 'share' / 'syba_ros' / 'config')
    for candidate in candidates:
        if (candidate / 'feature_matcher.yaml').exists():
            return candidate
    raise InputError('cannot find the syba_ros config folder (looked in '
                     f'{", ".join(map(str, candidates))}); pass --params DIR')


def _bag_camera(bag: Path):
    reader = open_bag(bag)
    try:
        images = [(c.topic, c.msgtype) for c in reader.connections
                  if c.msgtype in CAMERA_TRANSPORTS]
    finally:
        reader.close()
    if not images:
        raise InputError(f'{bag}: no Image or CompressedImage topic')
    return images


def camera_choice(args):
    """
    Return (topic, transport) of the camera, from a bag or the options.

    The options, checked against the bag when there is one (its image topic and that topic's type
    by default; a bag of several needs --topic, as for `field`). A relative topic is taken from
    the root namespace, where the nodes run.
    """
    topic = args.topic and ('/' + args.topic.lstrip('/'))
    if not args.bag:
        transport = args.transport or 'raw'
        return topic or DEFAULT_CAMERA[transport], transport
    images = dict(_bag_camera(Path(args.bag)))
    if not topic and len(images) > 1:
        raise InputError(f'{args.bag}: several image topics ({", ".join(sorted(images))}); '
                         f'pick one with --topic')
    topic = topic or next(iter(images))
    if topic not in images:
        raise InputError(f'{args.bag}: no image topic {topic} (has {", ".join(images)})')
    transport = CAMERA_TRANSPORTS[images[topic]]
    if args.transport and args.transport != transport:
        raise InputError(f'{args.bag}: {topic} holds {images[topic]}, not --transport '
                         f'{args.transport}')
    return topic, transport


def check_params_file(path: Path):
    """
    Raise InputError unless rcl itself parses path as a params file.

    Checked before any node starts: a node would find the error while the others were still
    starting and were stopped mid-import. rcl is the judge, as a hand-written check misses its
    errors (a float array with an integer in it) and refuses files it reads (nested namespaces,
    empty files).
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    stderr = os.dup(2)  # rcl also logs the failure on stderr: the one-line reason says it
    try:
        with open(os.devnull, 'w') as devnull:
            os.dup2(devnull.fileno(), 2)
            rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context,
                       signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as error:
        reason = one_line(error).split('Error: ')[-1]
        raise InputError(f'{path}: not a params file rcl reads ({reason})') from None
    finally:
        os.dup2(stderr, 2)
        os.close(stderr)
        rclpy.try_shutdown(context=context)


def node_settings(node, topic, transport, use_sim_time=False):
    """
    Return (parameter overrides, remaps) of one node on top of its params file.

    The camera topic of the chosen transport (the nodes that take images), its camera_info
    (ego_motion), and the clock. syba.launch.py starts its nodes with these too.
    """
    overrides, remaps = {'use_sim_time': bool(use_sim_time)}, []
    if node == 'ego_motion':
        remaps.append(('camera_info', camera_info_topic_of(topic)))
    else:
        overrides['image_transport'] = transport
        remaps.append(('image/compressed' if transport == 'compressed' else 'image', topic))
    return overrides, remaps


def bag_topics(bag, topic) -> list:
    """Return the bag's topics to play: the camera and, when the bag holds it, its camera_info."""
    reader = open_bag(Path(bag))
    try:
        present = {c.topic for c in reader.connections}
    finally:
        reader.close()
    info = camera_info_topic_of(topic)
    return [topic] + ([info] if info in present else [])


def shm_profile():
    """
    Return the package's Fast DDS shared-memory profile to load, or None.

    Large raw images are lost over the default transports with best effort. None when the user
    chose a profile (FASTRTPS_DEFAULT_PROFILES_FILE) or the config folder has none. It comes
    from the package's config folder whatever folder the params files come from.
    """
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' in os.environ:
        return None
    profile = config_dir() / SHM_PROFILE
    return profile if profile.exists() else None
