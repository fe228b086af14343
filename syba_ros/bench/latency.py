"""
`syba_ros bench latency`: end-to-end latency and drops of the node graph over real DDS.

What is measured is said in ``run``.
See docs/ros_interface.md, "Transport: measured loss and latency (`syba_ros bench latency`)".
"""
import json
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import numpy as np

from ..cli.common import positive_count, positive_number

ENCODINGS = ('mono8', 'bgr8', 'jpeg')
PROFILES = ('default', 'shm')
NAMESPACE = '/latency'  # apart from other syba_ros graphs on the host and domain
TOPIC = f'{NAMESPACE}/camera/image_raw'
SETTLE_S = 2.0


def register(subparsers):
    parser = subparsers.add_parser('latency', help='image stamp -> ego_motion / warnings latency '
                                                   'and drops, per encoding and DDS profile')
    parser.add_argument('--bag', default=str(Path(__file__).resolve().parents[2] / 'bags' /
                                             'kitti_right_turn'),
                        help='bag whose frames are published (default the KITTI sample)')
    parser.add_argument('--rates', type=positive_number, nargs='+', default=[1.0, 3.0],
                        help='playback speeds, x the bag period (default 1 3)')
    parser.add_argument('--encodings', nargs='+', choices=ENCODINGS, default=list(ENCODINGS),
                        help='camera encodings to publish (default all)')
    parser.add_argument('--profiles', nargs='+', choices=PROFILES, default=list(PROFILES),
                        help='Fast DDS profiles: the default transports and/or shared memory '
                             '(default both)')
    parser.add_argument('--repeat', type=positive_count, default=2,
                        help='passes over the bag per rate')
    parser.add_argument('--period', type=positive_number, default=0.1,
                        help='bag frame period at 1x, s')
    parser.set_defaults(func=run)


def run(args) -> int:
    """
    Run one worker per encoding and profile and print a row per rate.

    For each camera encoding (mono8, bgr8 raw images; jpeg CompressedImage) and Fast DDS profile
    (the default transports; config/fastdds_shm.xml), a worker process starts the three nodes,
    publishes the bag's frames restamped with the current time at 1x and 3x the bag rate
    (reliable publisher, the nodes' sensor-data subscriptions), and measures receive time minus
    image stamp for ego_motion and warnings. Drops per node: feature_matcher = camera pairs
    without a motion field (lost images cost fields), ego_motion / surround_monitor = fields
    without an output.
    """
    from ..ros.node_setup import SHM_PROFILE, config_dir
    from ..errors import InputError
    from ..io.frames import open_frames

    if len(open_frames(args.bag)) < 2:
        raise InputError(f'{args.bag}: fewer than two frames to publish')
    params = config_dir()
    print(f'{"encoding":8} {"profile":8} {"rate":>4} {"frames":>6} {"ego p50/p95 ms":>15} '
          f'{"warn p50/p95 ms":>16} {"drops fm/ego/mon":>17}', flush=True)
    failed = 0
    for encoding in args.encodings:
        for profile in args.profiles:
            env = dict(os.environ)
            env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
            if profile == 'shm':
                env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(params / SHM_PROFILE)
            job = {'bag': args.bag, 'rates': args.rates, 'encoding': encoding,
                   'repeat': args.repeat, 'period': args.period, 'params': str(params)}
            done = subprocess.run([sys.executable, '-m', __name__, json.dumps(job)], env=env,
                                  capture_output=True, text=True, timeout=300)
            rows = [json.loads(line) for line in done.stdout.splitlines() if line.startswith('{')]
            if done.returncode != 0 or not rows:
                tail = (done.stderr.strip().splitlines() or ['no output'])[-1]
                print(f'{encoding:8} {profile:8} failed: {tail}', flush=True)
                failed += 1
                continue
            for row in rows:
                print(f'{encoding:8} {profile:8} {row["rate"]:>4g} {row["frames"]:>6} '
                      f'{row["ego_p50"]:>7.1f}/{row["ego_p95"]:<7.1f} '
                      f'{row["warn_p50"]:>8.1f}/{row["warn_p95"]:<7.1f} '
                      f'{row["drop_matcher"]:>7}/{row["drop_ego"]}/{row["drop_monitor"]}',
                      flush=True)
    return 1 if failed else 0


def _messages(frames, encoding, header_factory):
    """Return the frames as the encoding's messages (built before timing starts)."""
    import cv2

    from ..conversions.image import array_to_compressed, array_to_image

    if encoding == 'jpeg':
        return [array_to_compressed(f, header_factory()) for f in frames]
    if encoding == 'bgr8':
        return [array_to_image(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR), header_factory())
                for f in frames]
    return [array_to_image(f, header_factory()) for f in frames]


def _percentiles(values):
    if not values:
        return float('nan'), float('nan')
    return float(np.percentile(values, 50)), float(np.percentile(values, 95))


def worker(job) -> int:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import CompressedImage, Image, PointCloud2
    from std_msgs.msg import Header

    from ..ros.processes import node_command, nodes_ready, start_process, stop_processes
    from ..core.images import to_gray
    from ..io.frames import open_frames
    from ..ros import qos
    from ..conversions.stamps import stamp_ns
    from ..ros.lifecycle import tool_session

    frames = [to_gray(f.image) for f in open_frames(job['bag'])]
    compressed = job['encoding'] == 'jpeg'
    topic = TOPIC + '/compressed' if compressed else TOPIC
    transport = 'compressed' if compressed else 'raw'
    params = Path(job['params'])
    with tool_session():
        node = Node('syba_ros_bench_latency')
        received = {'motion_field': {}, 'ego_motion': {}, 'warnings': {}}
        lock = threading.Lock()

        def receiver(name):
            def callback(msg):
                now = time.time_ns()
                with lock:
                    received[name][stamp_ns(msg.header.stamp)] = now
            return callback

        node.create_subscription(PointCloud2, f'{NAMESPACE}/motion_field',
                                 receiver('motion_field'), qos.RESULTS)
        for name in ('ego_motion', 'warnings'):
            node.create_subscription(DiagnosticArray, f'{NAMESPACE}/{name}', receiver(name),
                                     qos.RESULTS)
        publisher = node.create_publisher(CompressedImage if compressed else Image, topic,
                                          qos.RESULTS)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)

        spinner = threading.Thread(target=spin)
        spinner.start()
        processes = {n: start_process(node_command(n, params, topic, transport)
                                      + ['-r', f'__ns:={NAMESPACE}'], os.environ)
                     for n in ('feature_matcher', 'ego_motion', 'surround_monitor')}
        try:
            deadline = time.monotonic() + 30
            while not (nodes_ready(node, topic, NAMESPACE)
                       and publisher.get_subscription_count() >= 2):
                if time.monotonic() > deadline:
                    raise RuntimeError('nodes did not come up')
                time.sleep(0.1)
            time.sleep(1.0)  # the nodes' readers match our writer after we see them (see play)
            messages = _messages(frames, job['encoding'], lambda: Header(frame_id='camera'))
            for rate in job['rates']:
                stamps = []
                period = job['period'] / rate
                start = time.monotonic()
                for index in range(len(messages) * job['repeat']):
                    time.sleep(max(0.0, start + index * period - time.monotonic()))
                    msg = messages[index % len(messages)]
                    msg.header.stamp = node.get_clock().now().to_msg()
                    stamps.append(stamp_ns(msg.header.stamp))
                    publisher.publish(msg)
                time.sleep(SETTLE_S)
                with lock:
                    got = {k: {s: t for s, t in v.items() if s in set(stamps)}
                           for k, v in received.items()}
                ego = [(got['ego_motion'][s] - s) / 1e6 for s in got['ego_motion']]
                warn = [(got['warnings'][s] - s) / 1e6 for s in got['warnings']]
                fields = set(got['motion_field'])
                row = {'rate': rate, 'frames': len(stamps)}
                row['ego_p50'], row['ego_p95'] = _percentiles(ego)
                row['warn_p50'], row['warn_p95'] = _percentiles(warn)
                row['drop_matcher'] = len(stamps) - 1 - len(fields)
                row['drop_ego'] = len(fields - set(got['ego_motion']))
                row['drop_monitor'] = len(fields - set(got['warnings']))
                print(json.dumps(row), flush=True)
                time.sleep(1.0)  # > max_stamp_jump: the next rate starts a fresh stream
        finally:
            code = stop_processes(processes)
            stop.set()
            spinner.join()
            executor.shutdown()
            node.destroy_node()
    return code


if __name__ == '__main__':
    sys.exit(worker(json.loads(sys.argv[1])))
