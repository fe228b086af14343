"""
`syba_ros bench soak`: hours-in-a-car in minutes: memory, drops and exceptions of the node graph.

What is measured is said in ``soak``. See docs/reliability.md, "Soak (`syba_ros bench soak`)".
"""
from dataclasses import asdict, dataclass, field
import json
import os
from pathlib import Path
import re
import subprocess
import tempfile
import threading
import time

import numpy as np

from ..cli.common import positive_number
from ..errors import InputError

NAMESPACE = '/soak'
TOPIC = f'{NAMESPACE}/camera/image_raw'
BAG = Path(__file__).resolve().parents[2] / 'bags' / 'kitti_right_turn'
FRAME_SIZE = (1241, 376)
SAMPLE_PERIOD_S = 1.0
SETTLE_S = 2.0


def register(subparsers):
    parser = subparsers.add_parser('soak', help='the three nodes on 1241x376 frames for minutes: '
                                                'RSS slope, drops, exceptions')
    parser.add_argument('--minutes', type=positive_number, default=10.0,
                        help='feeding time (default 10)')
    parser.add_argument('--rate', type=positive_number, default=30.0,
                        help='camera rate, Hz (default 30)')
    parser.add_argument('--warmup', type=float, default=None, metavar='S',
                        help='seconds left out of the slope (default: a third, at most 60)')
    parser.add_argument('--json', metavar='PATH', help='also write the figures as JSON')
    parser.set_defaults(func=run)


@dataclass
class NodeFigures:
    name: str
    rss_start_mb: float = float('nan')  # first sample after the warm-up
    rss_end_mb: float = float('nan')
    rss_peak_mb: float = float('nan')
    slope_mb_per_min: float = float('nan')
    counts: dict = field(default_factory=dict)
    traceback: bool = False
    exit_code: int = None


@dataclass
class SoakFigures:
    seconds: float
    rate_hz: float
    frames: int = 0
    fields: int = 0
    ego_motion: int = 0
    warnings: int = 0
    nodes: list = field(default_factory=list)

    @property
    def drops(self):
        """Camera pairs without a field; fields without an ego_motion / a warnings output."""
        return {'feature_matcher': max(self.frames - 1 - self.fields, 0),
                'ego_motion': max(self.fields - self.ego_motion, 0),
                'surround_monitor': max(self.fields - self.warnings, 0)}


def rss_mb(pid: int) -> float:
    """Return the resident set size of a process, MB (nan once it is gone)."""
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return float('nan')
    match = re.search(r'^VmRSS:\s+(\d+) kB', text, re.M)
    return int(match.group(1)) / 1024.0 if match else float('nan')


def slope_per_minute(times_s, values) -> float:
    """Return the least-squares slope of values over time, per minute (nan under 3 samples)."""
    times, values = np.asarray(times_s, float), np.asarray(values, float)
    keep = np.isfinite(values)
    if keep.sum() < 3:
        return float('nan')
    return float(np.polyfit(times[keep] / 60.0, values[keep], 1)[0])


def stop_counts(text: str) -> dict:
    """Return the counts a node logs when it stops ('stopping; fields: 3, images: 4')."""
    for line in text.splitlines():
        if 'stopping;' in line:
            return {key.strip(): int(value) for key, value in
                    re.findall(r'([a-z][a-z_/ ]*): (\d+)', line.split('stopping;', 1)[1])}
    return {}


def camera_frames():
    """Return mono8 frames of FRAME_SIZE: the bundled clip, or else a panning synthetic scene."""
    import cv2

    if BAG.exists():
        from ..io.frames import open_frames

        frames = [f.image for f in open_frames(BAG)]
        return [f if f.ndim == 2 else cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
    rng = np.random.default_rng(0)
    width, height = FRAME_SIZE
    scene = cv2.GaussianBlur(rng.integers(0, 256, (height, width + 300)).astype(np.float32),
                             (0, 0), 2)
    scene = cv2.normalize(scene, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return [np.ascontiguousarray(scene[:, 3 * k:3 * k + width]) for k in range(100)]


class Feeder:
    """This process's ROS side: the camera publisher and counters of the three outputs."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import Image, PointCloud2

        from ..ros import qos

        self.node = Node('syba_ros_soak')
        self.camera = self.node.create_publisher(Image, TOPIC, qos.RESULTS)
        self.received = {'motion_field': 0, 'ego_motion': 0, 'warnings': 0}
        self.outputs = [self.node.create_subscription(kind, f'{NAMESPACE}/{topic}',
                                                      self._counter(topic), qos.RESULTS)
                        for topic, kind in (('motion_field', PointCloud2),
                                            ('ego_motion', DiagnosticArray),
                                            ('warnings', DiagnosticArray))]
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _counter(self, topic):
        def count(_):
            self.received[topic] += 1
        return count

    def _spin(self):
        while not self.stopping.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def ready(self) -> bool:
        """Return whether both camera readers and every output's publisher are in the graph."""
        return (self.camera.get_subscription_count() >= 2
                and all(s.get_publisher_count() for s in self.outputs))

    def close(self):
        self.stopping.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()


def soak(seconds: float, rate: float, warmup_s: float = None, out=print) -> SoakFigures:
    """
    Run the graph for ``seconds`` of feeding at ``rate`` Hz; return the figures.

    Starts the three nodes as separate processes (the command lines of `syba_ros launch`),
    feeds them 1241x376 mono8 frames at ``rate`` Hz (the bundled KITTI clip looped, restamped
    with the current time so the stream never restarts), and samples every node's resident
    memory (VmRSS from /proc/<pid>/status). Reports per node the RSS slope after a warm-up
    (MB/min, least squares), the node's own counts (logged when it stops), exceptions (a
    traceback in its output) and its exit code; and the drops along the graph: camera pairs
    without a motion field, fields without an ego_motion or a warnings output. Queues are
    bounded by QoS depth (sensor: keep last 5; results: keep last 10), so a flat RSS is the
    check that nothing else grows.
    """
    from ..nodes import NODES
    from ..ros.node_setup import PLAY_DELAY_S, config_dir
    from ..ros.processes import STARTUP_TIMEOUT_S, child_environment, node_command, stop_processes
    from ..conversions.image import array_to_image
    from ..ros.lifecycle import tool_session

    warmup_s = min(seconds / 3.0, 60.0) if warmup_s is None else warmup_s
    params = config_dir()
    env = child_environment()
    messages = [array_to_image(image) for image in camera_frames()]
    figures = SoakFigures(seconds, rate, nodes=[NodeFigures(name) for name in NODES])
    logs = {name: tempfile.TemporaryFile('w+') for name in NODES}
    processes = {}
    samples = {name: [] for name in NODES}  # (seconds since feeding started, RSS MB)
    with tool_session():
        feeder = Feeder()
        try:
            for name in NODES:
                command = node_command(name, params, TOPIC, 'raw') + ['-r', f'__ns:={NAMESPACE}']
                processes[name] = subprocess.Popen(command, env=env, stdout=logs[name],
                                                   stderr=subprocess.STDOUT,
                                                   start_new_session=True)
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            while not feeder.ready():
                if time.monotonic() > deadline:
                    raise ChildProcessError(f'the nodes did not come up in '
                                            f'{STARTUP_TIMEOUT_S:.0f} s')
                time.sleep(0.1)
            time.sleep(PLAY_DELAY_S)
            out(f'feeding {FRAME_SIZE[0]}x{FRAME_SIZE[1]} mono8 at {rate:g} Hz for '
                f'{seconds:g} s (RSS slope after {warmup_s:g} s)')
            start = time.monotonic()
            next_sample = 0.0
            while True:
                elapsed = time.monotonic() - start
                if elapsed >= seconds:
                    break
                if elapsed >= next_sample:
                    for name, process in processes.items():
                        samples[name].append((elapsed, rss_mb(process.pid)))
                        if process.poll() is not None:
                            raise ChildProcessError(f'{name} ended with code '
                                                    f'{process.returncode}')
                    next_sample += SAMPLE_PERIOD_S
                msg = messages[figures.frames % len(messages)]
                stamp = feeder.node.get_clock().now().to_msg()
                msg.header.stamp, msg.header.frame_id = stamp, 'camera'
                feeder.camera.publish(msg)
                figures.frames += 1
                time.sleep(max(start + figures.frames / rate - time.monotonic(), 0.0))
            time.sleep(SETTLE_S)  # the last frames through the graph
        finally:
            feeder.close()
            stop_processes(processes)
    figures.fields = feeder.received['motion_field']
    figures.ego_motion = feeder.received['ego_motion']
    figures.warnings = feeder.received['warnings']
    for node in figures.nodes:
        logs[node.name].seek(0)
        text = logs[node.name].read()
        logs[node.name].close()
        after = [(t, mb) for t, mb in samples[node.name] if t >= warmup_s]
        if after:
            node.rss_start_mb, node.rss_end_mb = after[0][1], after[-1][1]
            node.rss_peak_mb = max(mb for _, mb in samples[node.name])
            node.slope_mb_per_min = slope_per_minute(*zip(*after))
        node.counts, node.traceback = stop_counts(text), 'Traceback' in text
        node.exit_code = processes[node.name].returncode if node.name in processes else None
    return figures


def table(figures: SoakFigures) -> str:
    drops = figures.drops
    lines = [f'{figures.seconds:g} s at {figures.rate_hz:g} Hz: {figures.frames} frames, '
             f'{figures.fields} motion fields, {figures.ego_motion} ego_motion, '
             f'{figures.warnings} warnings',
             f'{"node":17} {"RSS start/end/peak MB":>22} {"slope MB/min":>12} {"drops":>6} '
             f'{"traceback":>9} {"exit":>4}  counts']
    for node in figures.nodes:
        counts = ', '.join(f'{k}: {v}' for k, v in sorted(node.counts.items()))
        lines.append(f'{node.name:17} {node.rss_start_mb:7.1f}/{node.rss_end_mb:6.1f}/'
                     f'{node.rss_peak_mb:6.1f}  {node.slope_mb_per_min:12.2f} '
                     f'{drops[node.name]:6d} {"yes" if node.traceback else "no":>9} '
                     f'{node.exit_code!s:>4}  {counts}')
    return '\n'.join(lines)


def run(args) -> int:
    if args.json and not os.access(Path(args.json).resolve().parent, os.W_OK):
        raise InputError(f'{args.json}: its folder is not writable (checked before the run)')
    figures = soak(args.minutes * 60.0, args.rate, args.warmup)
    print(table(figures), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(asdict(figures) | {'drops': figures.drops},
                                              indent=1))
    healthy = all(n.exit_code == 0 and not n.traceback for n in figures.nodes)
    return 0 if healthy else 1
