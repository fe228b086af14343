"""`syba_ros launch [BAG]`: the three nodes as separate processes, optionally fed by a bag.

What `ros2 launch syba_ros syba.launch.py` does on a full ROS install, for environments with
rclpy only. Each node gets its params file from the config folder; the player starts once the
nodes' subscriptions are in the graph, so no frame is played into the void. Ego-motion and
warnings are printed as they arrive. At the end of the bag (once the outputs have settled) or
on Ctrl-C every process gets SIGINT; the exit code is 0 when all of them ended cleanly.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..entry_points import INTERRUPTED_EXIT, module_command
from ..io.calibration import camera_info_topic_of
from ..io.frames import InputError, one_line, open_bag
from ..nodes import NODES
from .common import positive_number

IMAGE_TYPES = {'sensor_msgs/msg/Image': 'raw', 'sensor_msgs/msg/CompressedImage': 'compressed'}
DEFAULT_CAMERA = {'raw': '/camera/image_raw', 'compressed': '/camera/image_raw/compressed'}
STARTUP_TIMEOUT_S = 30.0
SETTLE_S = 1.5  # the outputs are complete once nothing arrived for this long after the bag
STOP_TIMEOUT_S = 10.0
# The player sees the nodes' readers before they have matched its writer; data sent in between
# is dropped by the reader. Give the reverse discovery this long (ros2 bag play --delay).
PLAY_DELAY_S = 1.0
SHM_PROFILE = 'fastdds_shm.xml'


def register(subparsers):
    parser = subparsers.add_parser('launch', help='run the three nodes (and play a bag into them)')
    parser.add_argument('bag', nargs='?', help='rosbag2 to play (omit to run on a live camera)')
    parser.add_argument('--rate', type=positive_number, default=1.0,
                        help='playback speed (default 1)')
    parser.add_argument('--params', metavar='DIR',
                        help='folder with <node>.yaml params files (default: the package config)')
    parser.add_argument('--topic', help='camera topic of the transport (default: the bag\'s '
                                        'image topic, else /camera/image_raw or its /compressed)')
    parser.add_argument('--transport', choices=('raw', 'compressed'),
                        help='camera transport (default: from the bag\'s message type, else raw)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='nodes on /clock time; the player publishes the bag time on /clock')
    parser.add_argument('--quiet', action='store_true', help='do not print each ego-motion')
    parser.set_defaults(func=run, needs_ros=True)


def config_dir() -> Path:
    """The package's config folder: the source tree (editable install) or share/syba_ros."""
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
        images = [(c.topic, c.msgtype) for c in reader.connections if c.msgtype in IMAGE_TYPES]
    finally:
        reader.close()
    if not images:
        raise InputError(f'{bag}: no Image or CompressedImage topic')
    return images


def camera_choice(args):
    """(topic, transport) of the camera: the options, checked against the bag when there is
    one (its image topic and that topic's type by default; a bag of several needs --topic, as
    for `field`). A relative topic is taken from the root namespace, where the nodes run."""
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
    transport = IMAGE_TYPES[images[topic]]
    if args.transport and args.transport != transport:
        raise InputError(f'{args.bag}: {topic} holds {images[topic]}, not --transport '
                         f'{args.transport}')
    return topic, transport


def check_params_file(path: Path):
    """InputError unless rcl itself parses path as a params file, found before any node starts
    (a node would find it while the others were still starting and were stopped mid-import).
    rcl is the judge: a hand-written check both missed its errors (a float array with an
    integer in it) and refused files it reads (nested namespaces, empty files)."""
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
    """(parameter overrides, remaps) of one node on top of its params file: the camera topic
    of the chosen transport (the nodes that take images), its camera_info (ego_motion), and
    the clock. syba.launch.py starts its nodes with these too."""
    overrides, remaps = {'use_sim_time': bool(use_sim_time)}, []
    if node == 'ego_motion':
        remaps.append(('camera_info', camera_info_topic_of(topic)))
    else:
        overrides['image_transport'] = transport
        remaps.append(('image/compressed' if transport == 'compressed' else 'image', topic))
    return overrides, remaps


def bag_topics(bag, topic) -> list:
    """The bag's topics to play: the camera and, when the bag holds it, its camera_info."""
    reader = open_bag(Path(bag))
    try:
        present = {c.topic for c in reader.connections}
    finally:
        reader.close()
    info = camera_info_topic_of(topic)
    return [topic] + ([info] if info in present else [])


def node_command(node, params: Path, topic, transport, use_sim_time=False):
    """The command line of one node, as `ros2 run syba_ros <node>` with our remaps."""
    overrides, remaps = node_settings(node, topic, transport, use_sim_time)
    command = module_command(node, '--ros-args', '--params-file', params / f'{node}.yaml')
    for name, value in overrides.items():
        command += ['-p', f'{name}:={str(value).lower() if isinstance(value, bool) else value}']
    for source, target in remaps:
        command += ['-r', f'{source}:={target}']
    return command


def shm_profile():
    """The package's Fast DDS shared-memory profile to load (large raw images are lost over
    the default transports with best effort), or None when the user chose a profile. It comes
    from the package's config folder whatever folder the params files come from."""
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' in os.environ:
        return None
    profile = config_dir() / SHM_PROFILE
    return profile if profile.exists() else None


def child_environment():
    """Our environment plus the shared-memory profile (see ``shm_profile``)."""
    env = dict(os.environ)
    profile = shm_profile()
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    env.setdefault('RCUTILS_CONSOLE_OUTPUT_FORMAT', '[{severity}] [{name}]: {message}')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def start_process(command, env):
    """A child in its own session: a terminal's Ctrl-C reaches only us, and we stop it."""
    return subprocess.Popen(command, env=env, start_new_session=True)


def nodes_ready(node, topic, namespace='/') -> bool:
    """True once the graph shows each node's own subscriptions (others' do not count), the
    nodes running in ``namespace``."""
    from rclpy.node import NodeNameNonExistentError

    field = namespace.rstrip('/') + '/motion_field'
    wanted = {'feature_matcher': {topic}, 'ego_motion': {field},
              'surround_monitor': {topic, field}}
    try:
        return all(topics <= {t for t, _ in node.get_subscriber_names_and_types_by_node(
            name, namespace)} for name, topics in wanted.items())
    except NodeNameNonExistentError:
        return False


# How a process launch (or a Ctrl-C to the whole group) stopped may end: cleanly, as a
# command that says it was interrupted (`play` while still loading), or by the signal itself
# (Python's own start and end, before and after any handler of ours).
STOPPED = (0, INTERRUPTED_EXIT, -signal.SIGINT, -signal.SIGTERM)


def stop_processes(processes: dict) -> int:
    """SIGINT to every process still running, then wait; 1 if any ended badly or hung."""
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    code = 0
    for name, process in processes.items():
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            print(f'syba_ros launch: {name} did not stop on SIGINT; killed', file=sys.stderr)
        if process.returncode not in STOPPED:
            print(f'syba_ros launch: {name} exited with code {process.returncode}',
                  file=sys.stderr)
            code = 1
    return code


def run(args) -> int:
    params = Path(args.params) if args.params else config_dir()
    missing = [n for n in NODES if not (params / f'{n}.yaml').exists()]
    if missing:
        raise InputError(f'{params}: no {", ".join(m + ".yaml" for m in missing)}')
    for node in NODES:
        check_params_file(params / f'{node}.yaml')
    topic, transport = camera_choice(args)
    env = child_environment()
    os.environ.update({k: env[k] for k in ('FASTRTPS_DEFAULT_PROFILES_FILE',) if k in env})

    from ..ros.runner import tool_session

    with tool_session():
        return Launch(args, params, topic, transport, env).run()


def ego_line(ego) -> str:
    """One printed line of a decoded ego_motion: the class and the rotation rate beside it
    (deg/s with intrinsics, else px per frame), the time to contact when approaching."""
    if ego.calibrated:
        rotation = f'yaw {ego.yaw_deg_s:+6.1f} deg/s'
    elif ego.yaw_px == ego.yaw_px:  # not nan: the camera model ran
        rotation = f'yaw {ego.yaw_px:+6.2f} px/frame'
    else:
        rotation = f'peaks {ego.left_peak_deg:.0f}/{ego.right_peak_deg:.0f} deg'
    contact = (f'  ttc {ego.time_to_contact_s:.1f} s'
               if ego.motion == 'approaching' and ego.time_to_contact_s == ego.time_to_contact_s
               else '')
    note = (f'  ABRUPT: {ego.abrupt_reason}' if ego.abrupt else '') + (
        '  (repeated frame)' if ego.repeated_frame else '')
    return (f'{ego.stamp_ns / 1e9:.3f}  ego_motion  {ego.motion:<11} confidence '
            f'{ego.confidence:.2f}  {rotation}{contact}{note}')


class Launch:
    def __init__(self, args, params, topic, transport, env):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from ..ros import qos

        self.args, self.topic, self.env = args, topic, env
        self.commands = {n: node_command(n, params, topic, transport, args.use_sim_time)
                         for n in NODES}
        self.processes = {}
        self.node = Node('syba_ros_launch')
        self.counts = {'ego_motion': 0, 'warnings': 0, 'vehicle warnings': 0}
        self.last_output = time.monotonic()
        self.outputs = [
            self.node.create_subscription(DiagnosticArray, 'ego_motion',
                                          self._printer(self._on_ego), qos.RESULTS),
            self.node.create_subscription(DiagnosticArray, 'warnings',
                                          self._printer(self._on_warnings), qos.RESULTS)]

    def _printer(self, callback):
        """A message some other publisher got wrong is reported, not fatal."""
        from ..ros.decoding import DecodeError

        def guarded(msg):
            try:
                callback(msg)
            except DecodeError as error:
                print(f'syba_ros launch: undecodable message: {error}', file=sys.stderr)
        return guarded

    def _on_ego(self, msg):
        from ..ros.decoding import decode_ego_motion

        ego = decode_ego_motion(msg)
        self.counts['ego_motion'] += 1
        self.last_output = time.monotonic()
        if not self.args.quiet or ego.abrupt:
            print(ego_line(ego), flush=True)

    def _on_warnings(self, msg):
        from ..ros.decoding import decode_warnings

        self.last_output = time.monotonic()
        self.counts['warnings'] += 1
        for w in decode_warnings(msg):
            self.counts['vehicle warnings'] += 1
            print(f'{w.stamp_ns / 1e9:.3f}  {w.level:<5} {w.event:<24} vehicle {w.track_id} at '
                  f'x={w.x:.0f} y={w.y:.0f} {w.width:.0f}x{w.height:.0f}', flush=True)

    def _start(self, name, command):
        self.processes[name] = start_process(command, self.env)

    def _spin(self, seconds):
        import rclpy

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=min(0.05, max(end - time.monotonic(), 0)))
            for name, process in self.processes.items():
                if name != 'play' and process.poll() is not None:
                    raise ChildProcessError(f'{name} ended early with code {process.returncode}')

    def run(self) -> int:
        code = 0
        try:
            for name, command in self.commands.items():
                self._start(name, command)
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            # our own output subscriptions matched too, or the first outputs would not be printed
            while not (nodes_ready(self.node, self.topic)
                       and all(s.get_publisher_count() for s in self.outputs)):
                if time.monotonic() > deadline:
                    raise ChildProcessError('the nodes did not come up in '
                                            f'{STARTUP_TIMEOUT_S:.0f} s')
                self._spin(0.1)
            print(f'nodes up ({", ".join(NODES)}), camera {self.topic}', flush=True)
            if not self.args.bag:
                while True:
                    self._spin(1.0)
            topics = bag_topics(self.args.bag, self.topic)
            self._start('play', module_command(
                'syba_ros', 'play', self.args.bag, '--rate', self.args.rate, '--topics',
                *topics, '--wait-subscribers', 2,  # the matcher and the monitor take images
                *[f'{info}=1' for info in topics[1:]],  # ego_motion alone takes camera_info
                '--delay', PLAY_DELAY_S, *(['--clock'] if self.args.use_sim_time else [])))
            while self.processes['play'].poll() is None:
                self._spin(0.1)
            self.last_output = max(self.last_output, time.monotonic())
            while time.monotonic() - self.last_output < SETTLE_S:
                self._spin(0.1)
        except KeyboardInterrupt:
            print('interrupted: stopping the nodes', flush=True)
        except ChildProcessError as error:
            print(f'syba_ros launch: {error}', file=sys.stderr, flush=True)
            code = 1
        finally:
            code = stop_processes(self.processes) or code
            self.node.destroy_node()
        print(f'received {self.counts["ego_motion"]} ego_motion and {self.counts["warnings"]} '
              f'warnings messages, {self.counts["vehicle warnings"]} vehicle warnings in them',
              flush=True)
        return code
