"""
`syba_ros launch [BAG]`: the three nodes as separate processes, optionally fed by a bag.

What `ros2 launch syba_ros syba.launch.py` does on a full ROS install, for environments with
rclpy only. See docs/ros_interface.md, "Running without a ROS install (this venv)".
"""
import os
from pathlib import Path
import sys
import time

from .common import positive_number
from ..errors import InputError
from ..nodes import NODES
from ..ros.node_setup import (bag_topics, camera_choice, check_params_file, config_dir,
                              PLAY_DELAY_S)
from ..ros.processes import (child_environment, module_command, node_command, nodes_ready,
                             start_process, STARTUP_TIMEOUT_S, stop_processes)

SETTLE_S = 1.5  # the outputs are complete once nothing arrived for this long after the bag


def register(subparsers):
    parser = subparsers.add_parser('launch', help='run the three nodes (and play a bag into them)')
    parser.add_argument('bag', nargs='?', help='rosbag2 to play (omit to run on a live camera)')
    parser.add_argument('--rate', type=positive_number, default=1.0,
                        help='playback speed (default 1)')
    parser.add_argument('--params', metavar='DIR',
                        help='folder with <node>.yaml params files (default: the package config)')
    parser.add_argument('--topic', help="camera topic of the transport (default: the bag's "
                                        'image topic, else /camera/image_raw or its /compressed)')
    parser.add_argument('--transport', choices=('raw', 'compressed'),
                        help="camera transport (default: from the bag's message type, else raw)")
    parser.add_argument('--use-sim-time', action='store_true',
                        help='nodes on /clock time; the player publishes the bag time on /clock')
    parser.add_argument('--quiet', action='store_true', help='do not print each ego-motion')
    parser.set_defaults(func=run, needs_ros=True)


def run(args) -> int:
    """
    Run the nodes (and play the bag into them) until the bag ends or Ctrl-C.

    Each node gets its params file from the config folder; the player starts once the nodes'
    subscriptions are in the graph, so no frame is played into the void. Ego-motion and
    warnings are printed as they arrive. At the end of the bag (once the outputs have settled)
    or on Ctrl-C every process gets SIGINT; the exit code is 0 when all of them ended cleanly.
    """
    params = Path(args.params) if args.params else config_dir()
    missing = [n for n in NODES if not (params / f'{n}.yaml').exists()]
    if missing:
        raise InputError(f'{params}: no {", ".join(m + ".yaml" for m in missing)}')
    for node in NODES:
        check_params_file(params / f'{node}.yaml')
    topic, transport = camera_choice(args)
    env = child_environment()
    os.environ.update({k: env[k] for k in ('FASTRTPS_DEFAULT_PROFILES_FILE',) if k in env})

    from ..ros.lifecycle import tool_session

    with tool_session():
        return Launch(args, params, topic, transport, env).run()


def ego_line(ego) -> str:
    """
    Return the printed line of a decoded ego_motion.

    The class and the rotation rate beside it (deg/s with intrinsics, else px per frame), the time
    to contact when approaching.
    """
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
        """Wrap an output callback: a message some other publisher got wrong is reported."""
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
