"""
The node graph over real DDS, every node its own process, on a private ROS domain.

The bundled bag is played through the three nodes by `syba_ros launch` while an independent
subscriber (this process) records what comes out; the outputs must be what the core computes
for the same frames. Also: runtime parameter updates over the parameter services, a bad
message not killing a node, clean SIGINT shutdowns, and play + record keeping every message.
"""
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from conftest import bundled_bag
import cv2
from diagnostic_msgs.msg import DiagnosticArray
from helpers import LineReader, Listener, pose_yaw_rates_deg_s, syba
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Header
from syba_ros.conversions.image import array_to_image
from syba_ros.conversions.stamps import stamp_ns
from syba_ros.core.ego_motion import EgoMotionClassifier, MOTIONS
from syba_ros.core.events import EVENTS
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.io.frames import open_frames
from syba_ros.ros import qos
from syba_ros.ros.decoding import decode_ego_motion, decode_motion_field, decode_warnings
from syba_ros.ros.processes import module_command

REPO = Path(__file__).resolve().parents[1]
BUNDLED_BAG = REPO / 'bags' / 'kitti_right_turn'
KITTI_PNGS = REPO.parent / 'shared' / 'data' / 'kitti_odometry_vo' / 'seqB_right_turn' / 'image_l'
TOPIC = '/camera/image_raw'
CAMERA_INFO = '/camera/camera_info'
# ros_env (conftest.py) gives this module a private ROS domain and the shared-memory profile


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """
    Give the bundled bag, or write the same clip when it is not in the tree.

    The bundled bag, or the same clip (frames and camera_info) written here by
    tools/make_sample_bag.py's own functions when it is not in the tree.
    """
    if BUNDLED_BAG.exists():
        return BUNDLED_BAG
    import importlib.util

    from rosbags.typesys import Stores, get_typestore

    if not KITTI_PNGS.is_dir():
        pytest.skip('neither bags/kitti_right_turn nor the KITTI frames are available')
    spec = importlib.util.spec_from_file_location('make_sample_bag',
                                                  REPO / 'tools' / 'make_sample_bag.py')
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    data, store = KITTI_PNGS.parents[2], get_typestore(Stores.ROS2_JAZZY)
    images = list(tool.kitti_messages(data, store))
    size = (images[0][1].width, images[0][1].height)
    path = tmp_path_factory.mktemp('bag') / 'kitti_right_turn'
    tool.write_bag(path, [(TOPIC, 'sensor_msgs/msg/Image', images),
                          (CAMERA_INFO, 'sensor_msgs/msg/CameraInfo',
                           tool.kitti_camera_infos(data, store, size))], store)
    return path


@pytest.fixture(scope='module')
def frames(bag):
    return [(f.stamp_ns, f.image) for f in open_frames(bag)]


@pytest.fixture(scope='module')
def graph_run(bag, ros_env):
    """
    Run the nodes and play the bag through them; record what comes out.

    The nodes (`syba_ros launch`, no bag), an independent subscriber recording their
    outputs, and the bag played once the subscriber is matched with every node's publisher
    (volatile topics: what is published before the match is not delivered).
    """
    listener = Listener('graph_test_listener', {'/motion_field': PointCloud2,
                                                '/ego_motion': DiagnosticArray,
                                                '/warnings': DiagnosticArray, '/depth': Image,
                                                '/time_to_contact': Image})
    launch = subprocess.Popen(syba('launch', '--quiet'), env=ros_env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert listener.wait_for(listener.matched, 40.0), 'nodes not discovered'
        played = subprocess.run(syba('play', bag, '--wait-subscribers', 2,
                                     f'{CAMERA_INFO}=1', '--delay', 1),
                                env=ros_env, text=True, capture_output=True, timeout=60)
        assert played.returncode == 0, played.stderr
        expected = len(list(open_frames(bag))) - 1
        # every output of every pair (the tests check the counts and stamps)
        listener.wait_for(lambda: all(len(m) >= expected for m in listener.messages.values()),
                          20.0)
    finally:
        listener.close()
        launch.send_signal(signal.SIGINT)
        out, err = launch.communicate(timeout=30)
    return launch.returncode, out, err, listener.messages


@pytest.mark.graph
@pytest.mark.slow
def test_nodes_stop_cleanly_on_sigint(graph_run):
    code, out, err, _ = graph_run
    assert code == 0, err
    assert 'Traceback' not in err and 'nodes up' in out
    for node in ('feature_matcher', 'ego_motion', 'surround_monitor'):
        assert f'[{node}]: stopping;' in err


@pytest.mark.graph
@pytest.mark.slow
def test_launch_takes_a_compressed_bag_on_image_compressed(ros_env):
    bag = bundled_bag('highway_passing')
    # 25 fps JPEG decoded twice saturates a loaded 2-core machine; half rate checks the transport
    done = subprocess.run(syba('launch', bag, '--quiet', '--rate', 0.5), env=ros_env, text=True,
                          capture_output=True, timeout=90)
    assert done.returncode == 0, done.stderr
    assert 'Failed to publish' not in done.stderr
    count = len(list(open_frames(bag)))
    assert f'published {count} messages' in done.stdout
    assert f'received {count - 1} ego_motion' in done.stdout, done.stdout[-500:]
    assert 'camera: /camera/image_raw/compressed (compressed)' in done.stderr


def message_counts(bag):
    """{topic: messages} of a bag."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


@pytest.fixture(scope='module')
def launched(bag, ros_env):
    """`syba_ros launch BAG`, printing every ego-motion, run to the bag's end."""
    return subprocess.run(syba('launch', bag), env=ros_env, text=True, capture_output=True,
                          timeout=120)


@pytest.mark.graph
@pytest.mark.slow
def test_launch_plays_the_bag_and_stops_at_its_end(launched, bag):
    """
    Launch plays the bag and stops at its end.

    The camera and its camera_info are played (26 messages each); launch prints from the
    very first pair, warnings come one per pair (the right turn holds one vehicle: the car
    ahead in the curve, tracked from the second pair on, warning once seen 0.5 s, in all the
    pairs after but one: see test_turning_camera_with_parallax_flags_only_the_car_ahead), and
    every ego line gives the yaw rate in deg/s (ego_motion got the bag's camera_info through
    its remap): the poses' right turn within 1 deg/s.
    """
    done = launched
    assert done.returncode == 0, done.stderr
    counts = message_counts(bag)
    assert counts == {TOPIC: 26, CAMERA_INFO: 26}
    assert 'Traceback' not in done.stderr and 'published 52 messages' in done.stdout
    assert ('received 25 ego_motion and 25 warnings messages, 19 vehicle warnings in them'
            in done.stdout), done.stdout[-500:]
    assert ('[ego_motion]: camera_info: fx 718.9 fy 718.9 cx 607.2 cy 185.2 for 1241x376 '
            'images') in done.stderr, done.stderr
    lines = [line for line in done.stdout.splitlines() if '  ego_motion  ' in line]
    rates = [re.search(r'  yaw +([-+][0-9.]+) deg/s', line) for line in lines]
    assert len(lines) == 25 and all(rates), lines
    np.testing.assert_allclose([float(r.group(1)) for r in rates],
                               pose_yaw_rates_deg_s('seqB_right_turn'), atol=1.0)


@pytest.mark.graph
@pytest.mark.slow
def test_launch_plays_the_bag_once_the_nodes_subscribe(launched):
    """The player starts when the nodes' subscriptions are matched, not after a timeout."""
    assert launched.returncode == 0, launched.stderr
    assert 'still waiting for subscribers' not in launched.stdout, launched.stdout


@pytest.mark.graph
@pytest.mark.slow
def test_one_motion_field_per_consecutive_pair_stamped_with_its_image(graph_run, frames):
    fields = [decode_motion_field(m) for m in graph_run[3]['/motion_field']]
    stamps = [s for s, _ in frames]
    # the first frame has no predecessor; the bag is continuous (10 Hz, no loop): no resets
    assert [f.stamp_ns for f in fields] == stamps[1:]
    assert [f.previous_stamp_ns for f in fields] == stamps[:-1]
    assert all(f.frame_id == 'camera' for f in fields)


@pytest.mark.graph
@pytest.mark.slow
def test_fields_equal_the_core_result_for_the_same_frames(graph_run, frames):
    estimator = MotionFieldEstimator()
    core = [estimator.push(image) for _, image in frames][1:]
    received = {f.stamp_ns: f.field
                for f in map(decode_motion_field, graph_run[3]['/motion_field'])}
    for (stamp, _), expected in zip(frames[1:], core):
        got = received[stamp]
        assert got.image_size == expected.image_size == (1241, 376)
        np.testing.assert_array_equal(got.cur_points, expected.cur_points)
        np.testing.assert_allclose(got.prev_points, expected.prev_points, atol=1e-3)
        np.testing.assert_array_equal(got.distance, expected.distance)


@pytest.mark.graph
@pytest.mark.slow
def test_ego_motion_is_the_core_classification_and_mostly_pan_right(graph_run, frames, bag):
    """
    Ego motion is the core classification and mostly pan right.

    The node's ego-motion is the core classifier's on the fields it got, with the stamps
    and the intrinsics of the bag's camera_info (played beside the camera): the same class
    and yaw rate per pair.
    """
    from syba_ros.io.calibration import bag_calibration

    egos = [decode_ego_motion(m) for m in graph_run[3]['/ego_motion']]
    assert [e.stamp_ns for e in egos] == [s for s, _ in frames[1:]]
    assert all(e.motion in MOTIONS and e.level in ('OK', 'WARN') for e in egos)
    assert sum(e.motion == 'pan_right' for e in egos) >= 0.8 * len(egos)
    assert all(e.calibrated for e in egos)
    intrinsics, size = bag_calibration(bag, TOPIC)
    classifier = EgoMotionClassifier(intrinsics=intrinsics)
    core = [classifier.update(f.field, f.stamp_ns, f.previous_stamp_ns)
            for f in map(decode_motion_field, graph_run[3]['/motion_field'])]
    assert [e.motion for e in egos] == [r.motion for r in core]
    np.testing.assert_allclose([e.yaw_deg_s for e in egos], [r.yaw_deg_s for r in core],
                               rtol=1e-9)


@pytest.mark.graph
@pytest.mark.slow
def test_depth_is_one_mono8_class_per_pixel(graph_run):
    depth = graph_run[3]['/depth']
    assert len(depth) == 25
    assert all((d.encoding, d.width, d.height) == ('mono8', 1241, 376) for d in depth)


@pytest.mark.graph
@pytest.mark.slow
def test_time_to_contact_is_one_float_per_depth_cell(graph_run):
    """The right turn has no focus of expansion, so every cell is unknown (NaN)."""
    ttc = graph_run[3]['/time_to_contact']
    assert len(ttc) == 25
    assert all((t.encoding, t.width, t.height) == ('32FC1', 39, 12) for t in ttc)  # 32 px cells
    assert [stamp_ns(t.header.stamp) for t in ttc] == [stamp_ns(d.header.stamp)
                                                       for d in graph_run[3]['/depth']]


def expanding_field(scale=1.1, foe=(620.0, 187.5), size=(1241, 376)):
    """
    Make the field of a static scene at one depth approached along a line.

    A static scene at one depth approached along the line through ``foe`` (by default the
    principal point of the camera the model assumes without camera_info): every point moves
    away from it by ``scale``; 1.1 is contact 10 frames after the current frame.
    """
    from syba_ros.core.motion_field import MotionField

    xs, ys = np.meshgrid(np.arange(40.0, 1200.0, 12.0), np.arange(20.0, 360.0, 12.0))
    previous = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float32)
    foe = np.float32(foe)
    previous = previous[np.hypot(*(previous - foe).T) >= 30.0]
    zeros = np.zeros(len(previous), np.int32)
    return MotionField(previous, foe + (previous - foe) * np.float32(scale), zeros, zeros, size)


def published_ttc(field, spans):
    """
    Give the time_to_contact images an in-process ego_motion node publishes.

    The time_to_contact images (12 x 39 cells) an in-process ego_motion node publishes for
    the field sent at each (stamp, previous stamp or None).
    """
    from syba_ros.nodes.ego_motion import EgoMotionNode
    from syba_ros.conversions.field_cloud import motion_field_to_cloud

    def header(ns):
        h = Header(frame_id='camera')
        h.stamp.sec, h.stamp.nanosec = divmod(ns, 10**9)
        return h

    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    try:
        node = EgoMotionNode(context=context)
        published = []
        node.ttc_publisher.publish = published.append
        for stamp, previous in spans:
            node._on_field(motion_field_to_cloud(field, header(stamp), previous))
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert [stamp_ns(m.header.stamp) for m in published] == [stamp for stamp, _ in spans]
    assert all((m.encoding, m.width, m.height) == ('32FC1', 39, 12) for m in published)
    return [np.frombuffer(bytes(m.data), np.float32).reshape(12, 39) for m in published]


@pytest.mark.graph
def test_ego_motion_times_contact_over_the_span_of_each_field():
    """
    Ego motion times contact over the span of each field.

    A 10 % expansion: contact 10 frames after the pair's current frame, 11 after its
    previous one. The first field spans 0.2 s (the matcher lost a frame); a cloud that does not
    say where it starts is taken to span the time since the previous field (0.1 s): every cell
    of the first is twice the second's, 10 frames (1.0 s) from the current one.
    """
    first, second = published_ttc(expanding_field(), [(10_000_000_000, 9_800_000_000),
                                                      (10_100_000_000, None)])
    known = np.isfinite(first)
    assert known.mean() > 0.8 and np.array_equal(np.isfinite(second), known)
    np.testing.assert_allclose(first[known], 2.0 * second[known], rtol=1e-6)
    np.testing.assert_allclose(second[known], 1.0, rtol=1e-3)


@pytest.mark.graph
def test_time_to_contact_counts_from_the_current_frame():
    """
    Time to contact counts from the current frame.

    docs/ros_interface.md: the median of r0 / (r1 - r0) times the field's span; for a 10 %
    expansion over 0.1 s, 1.0 s in every known cell.
    """
    [ttc] = published_ttc(expanding_field(), [(10_100_000_000, 10_000_000_000)])
    known = ttc[np.isfinite(ttc)]
    assert len(known) > 0.8 * ttc.size
    np.testing.assert_allclose(known, 1.0, rtol=1e-3)


@pytest.mark.graph
def test_a_cloud_ego_motion_refuses_leaves_its_stream_clock_alone():
    """
    A cloud ego motion refuses leaves its stream clock alone.

    A sizeless cloud (before any sized one) stamped an hour ahead is refused; it used to
    set the node's last stamp first, so the next good field restarted as 'stamp_backwards'.
    """
    from syba_ros.core.motion_field import MotionField
    from syba_ros.nodes.ego_motion import EgoMotionNode
    from syba_ros.conversions.field_cloud import motion_field_to_cloud
    from syba_ros.conversions.pointcloud import array_to_cloud

    def header(ns):
        h = Header(frame_id='camera')
        h.stamp.sec, h.stamp.nanosec = divmod(ns, 10**9)
        return h

    sizeless = np.zeros(3, [(name, np.float32) for name in ('x', 'y', 'u', 'v')])
    field = MotionField(np.float32([[10, 10], [20, 30]]), np.float32([[12, 10], [22, 30]]),
                        np.int32([5, 5]), np.int32([50, 50]), (640, 480))
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    try:
        node = EgoMotionNode(context=context)
        t0 = 10_000_000_000
        with pytest.raises(ValueError, match='no image size'):  # no size seen yet to lend it
            node._on_field(array_to_cloud(sizeless, header(t0 + 3600 * 10**9)))
        node._on_field(motion_field_to_cloud(field, header(t0)))
        node._on_field(motion_field_to_cloud(field, header(t0 + 100_000_000)))
        counts = node.counts.copy()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert counts.handled['ego_motion'] == 2
    assert not +counts.restarts, counts.summary()


@pytest.mark.graph
@pytest.mark.slow
def test_warnings_decode_and_follow_the_fields(graph_run):
    messages = graph_run[3]['/warnings']
    field_stamps = [stamp_ns(m.header.stamp) for m in graph_run[3]['/motion_field']]
    assert [stamp_ns(m.header.stamp) for m in messages] == field_stamps, graph_run[2]
    for warning in (w for m in messages for w in decode_warnings(m)):
        assert warning.level in ('WARN', 'ERROR') and warning.event in EVENTS
        assert warning.width > 0 and warning.height > 0


@pytest.mark.parametrize('ending, launch_code', [
    ('sys.exit(0)', 0), ('sys.exit(130)', 0), ('sys.exit(3)', 1),
    ('signal.signal(signal.SIGINT, signal.SIG_DFL); os.kill(os.getpid(), signal.SIGINT)', 0)])
def test_launch_counts_an_interrupted_command_as_stopped(ending, launch_code, capsys):
    """
    Launch counts an interrupted command as stopped.

    `play` stopped while still loading says 130, interrupted, and a process in Python's own
    start or end dies by the signal: both are the stop launch (or a Ctrl-C to the whole group)
    asked for, not a failure; any other code is.
    """
    from syba_ros.ros.processes import stop_processes

    child = subprocess.Popen([sys.executable, '-c', f'import os, signal, sys; {ending}'])
    child.wait()
    assert stop_processes({'play': child}) == launch_code
    assert ('exited with code' in capsys.readouterr().err) == bool(launch_code)


@pytest.mark.graph
@pytest.mark.slow
def test_launch_on_sim_time_stops_cleanly_on_sigint(bag, ros_env):
    listener = Listener('sigint_test_listener', {'/ego_motion': DiagnosticArray})
    # at a tenth of its rate the bag (2.5 s) plays for 25 s, so the SIGINT comes while it plays
    # even when the nodes and this listener take seconds to find each other
    launch = subprocess.Popen(syba('launch', bag, '--rate', 0.1, '--quiet', '--use-sim-time'),
                              env=ros_env,
                              text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert listener.wait_for(lambda: len(listener.messages['/ego_motion']) >= 3, 40.0)
    finally:
        listener.close()
        launch.send_signal(signal.SIGINT)
        out, err = launch.communicate(timeout=30)
    assert launch.returncode == 0, err
    assert 'interrupted: stopping the nodes' in out and 'Traceback' not in err


@pytest.mark.graph
def test_runtime_parameters_bad_input_and_sigint(ros_env, frames):
    """A namespaced feature_matcher: parameter services, a bad image, stream restarts, Ctrl-C."""
    node = subprocess.Popen([sys.executable, '-m', 'syba_ros.nodes.feature_matcher', '--ros-args',
                             '--params-file', REPO / 'config' / 'feature_matcher.yaml',
                             '-r', '__ns:=/param_test'], env=ros_env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    log = LineReader(node.stderr)
    listener = Listener('param_test_client', {'/param_test/motion_field': PointCloud2})
    try:
        client = AsyncParameterClient(listener.node, '/param_test/feature_matcher')
        assert client.wait_for_services(timeout_sec=20.0)

        def set_one(name, value):
            future = client.set_parameters([Parameter(name, value=value)])
            assert listener.wait_for(future.done, 10.0)
            return future.result().results[0]

        accepted = set_one('max_stamp_jump', 2.0)
        assert accepted.successful
        odd = set_one('refine_window', 8)
        assert not odd.successful and odd.reason == 'refine_window must be odd, got 8'
        out_of_range = set_one('max_keypoints', 0)
        assert not out_of_range.successful and 'out of range' in out_of_range.reason
        future = client.get_parameters(['max_stamp_jump', 'refine_window'])
        assert listener.wait_for(future.done, 10.0)
        assert [v.double_value or v.integer_value for v in future.result().values] == [2.0, 9]

        publisher = listener.node.create_publisher(Image, '/param_test/image', qos.RESULTS)
        assert listener.wait_for(lambda: publisher.get_subscription_count() > 0, 10.0)
        assert listener.wait_for(listener.matched, 10.0)
        # The node's reader may match our writer after ours matched it (see launch) and miss
        # what comes before: the bad image again until the node logs it. Its log line is
        # throttled to one per 5 s, so each try waits that long for it.
        bad = Image(height=40, width=40, encoding='32FC1', step=160, data=bytes(6400))
        for _ in range(4):
            publisher.publish(bad)
            if log.wait_for("unsupported encoding '32FC1'", 5.0):
                break
        # 50.0 -> 50.1 is a pair; back to 50.0 (a bag loop) starts over; 53.1 jumps > 2 s
        # (and arrives as bgr8, like a colour camera). Each pair is sent once the node's field
        # of the previous one is here: the camera queue is best effort, 5 deep.
        sent = [(0, 50.0), (1, 50.1), (0, 50.0), (1, 50.1), (2, 53.1), (3, 53.2)]
        got = listener.messages['/param_test/motion_field']
        for k, (index, t) in enumerate(sent):
            header = Header(frame_id='camera')
            header.stamp.sec, header.stamp.nanosec = int(t), round(t % 1 * 10) * 100_000_000
            image = frames[index][1]
            if t > 53:
                image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
            publisher.publish(array_to_image(image, header))
            if k % 2:
                assert listener.wait_for(lambda: len(got) == k // 2 + 1, 10.0), (
                    k, [m.header.stamp for m in got])
        # no field more: the node's own count at its stop says 3 (below)
        assert [stamp_ns(m.header.stamp) for m in got] == [50_100_000_000, 50_100_000_000,
                                                           53_200_000_000]
    finally:
        listener.close()
        node.send_signal(signal.SIGINT)
        node.wait(timeout=15)
        err = log.text()
    assert node.returncode == 0, err
    assert 'Traceback' not in err
    assert "unsupported encoding '32FC1'" in err  # logged, counted, and the node carried on
    for count in ('fields: 3', 'images: 6', 'restart stamp_backwards: 1',
                  'restart stamp_jump: 1', 'skipped image: 1'):
        assert count in err, err


@pytest.mark.graph
@pytest.mark.slow
def test_play_and_record_keep_every_message(bag, frames, ros_env, tmp_path):
    output = tmp_path / 'recorded'
    recorder = subprocess.Popen(syba('record', '-o', output, TOPIC, '--use-sim-time'),
                                env=ros_env, text=True, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
    try:
        played = subprocess.run(syba('play', bag, '--rate', 2, '--wait-subscribers', 1,
                                     '--clock'), env=ros_env, text=True, capture_output=True,
                                timeout=60)
        assert played.returncode == 0, played.stderr
        # No event says the recorder has written the last message (the bag reads back only
        # once closed): 0.5 s of grace for its delivery before the stop.
        time.sleep(0.5)
    finally:
        recorder.send_signal(signal.SIGINT)
        out, err = recorder.communicate(timeout=15)
    assert recorder.returncode == 0 and 'Traceback' not in err, err
    assert f'recorded {len(frames)} messages' in out
    recorded = [(f.stamp_ns, f.image) for f in open_frames(output)]
    assert [s for s, _ in recorded] == [s for s, _ in frames]
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(recorded, frames))
    # the recorder ran on the player's /clock: bag times are the original ones (2011), not now
    from rosbags.rosbag2 import Reader

    with Reader(output) as reader:
        times = [t for _, t, _ in reader.messages()]
    assert all(abs(t - s) < 50_000_000 for t, (s, _) in zip(times, frames)), times[:3]


@pytest.mark.parametrize('name', ['os/path/join', 'sensor_msgs/msg/__init__', '../msg/Image',
                                  'sensor_msgs/srv/SetCameraInfo', 'rclpy/msg/Node'])
def test_message_class_imports_only_message_types(name):
    from syba_ros.ros.topics import message_class

    with pytest.raises(ValueError):
        message_class(name)
    assert message_class('sensor_msgs/msg/Image') is Image


@pytest.mark.parametrize('args, reason', [
    (('play', 'no/such/bag'), 'no/such/bag: no such bag'),
    (('play', BUNDLED_BAG, '--topics', '/nope'), 'no topic /nope'),
    (('play', BUNDLED_BAG, '--rate', 0), 'argument --rate: expected a number from 1e-06 to 1e+06'),
    (('play', BUNDLED_BAG, '--rate', 'nan'),
     'argument --rate: expected a number from 1e-06 to 1e+06'),
    (('play', BUNDLED_BAG, '--delay', -1),
     'argument --delay: expected 0 or a number from 1e-06 to 1e+06'),
    (('play', BUNDLED_BAG, '--qos-depth', -1),
     'argument --qos-depth: expected an integer from 1 to 1000000'),
    (('play', BUNDLED_BAG, '--qos-depth', 10**11), 'argument --qos-depth: expected an integer'),
    (('play', BUNDLED_BAG, '--delay', 1e300), 'argument --delay: expected 0 or a number'),
    (('record', '-o', REPO / 'nope', '/a', '--duration', 'nan'), 'argument --duration'),
    (('launch', BUNDLED_BAG, '--rate', -2),
     'argument --rate: expected a number from 1e-06 to 1e+06'),
    (('launch', BUNDLED_BAG, '--transport', 'compressed'), 'not --transport compressed'),
    (('launch', BUNDLED_BAG, '--topic', '/nope'), 'no image topic /nope'),
    (('play', BUNDLED_BAG, '--remap', '/camera/image_raw:=bad name'), 'not a valid topic name'),
    (('record', '-o', REPO / 'nope', 'bad topic'), '/bad topic: not a valid topic name'),
    (('record', '-o', REPO, '/camera/image_raw'), 'already exists'),
    (('launch', BUNDLED_BAG, '--params', REPO / 'docs'), 'no feature_matcher.yaml'),
])
@pytest.mark.graph
def test_tool_errors_are_one_line_with_exit_code_2(args, reason, ros_env):
    done = subprocess.run(syba(*args), env=ros_env, capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert reason in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


class Pairing:
    """
    surround_monitor's callbacks driven directly, without DDS.

    surround_monitor's callbacks driven directly (no DDS): feed images and fields by stamp
    (whole seconds); ``pairs`` holds (stamp, previous image's value, image's value).
    """

    def __init__(self):
        from syba_ros.nodes.surround_monitor import SurroundMonitorNode

        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = SurroundMonitorNode(context=self.context)
        self.pairs = []
        self.node._monitor = lambda pair: self.pairs.append(
            (pair.stamp, int(pair.previous_image[0, 0]), int(pair.image[0, 0])))

    @staticmethod
    def header(second):
        h = Header(frame_id='camera')
        h.stamp.sec = second
        return h

    def image(self, second):
        self.node._on_image(Image(header=self.header(second)),
                            np.full((40, 60), second, np.uint8))

    def field(self, second, previous=None, size=(60, 40)):
        """Send an empty field, which says no start, or one vector from ``previous``."""
        from syba_ros.core.motion_field import MotionField
        from syba_ros.conversions.field_cloud import motion_field_to_cloud

        if previous is None:
            field = MotionField.empty(size)
        else:
            field = MotionField(np.float32([[10, 10]]), np.float32([[12, 10]]), np.int32([5]),
                                np.int32([50]), size)
        self.node._on_field(motion_field_to_cloud(
            field, self.header(second), None if previous is None else previous * 10**9))

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def pairing():
    pairing = Pairing()
    yield pairing
    pairing.close()


@pytest.mark.graph
def test_each_drop_reason_gets_its_own_log_line(pairing, capfd):
    """
    Each drop reason gets its own log line.

    The drop line is throttled per reason: a size mismatch within 5 s of a lost image is
    logged too, a second lost image is only counted.
    """
    image, field = pairing.image, pairing.field
    image(1), image(3), field(2)                            # image 2 lost
    image(4), field(4, previous=3, size=(800, 484))         # another camera's field
    image(5), image(7), field(6)                            # image 6 lost: within 5 s
    err = capfd.readouterr().err
    assert err.count('motion field dropped: image_missing') == 1, err
    assert err.count('motion field dropped: size_mismatch') == 1, err
    assert pairing.node.counts.dropped['image_missing'] == 2


def wait_until_mapped(process, library, timeout_s=30.0):
    """
    Return once the process has mapped a shared object (or has ended).

    Return once the process has mapped a shared object whose path holds ``library`` (or has
    ended); Linux's /proc tells.
    """
    maps = Path(f'/proc/{process.pid}/maps')
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if library in maps.read_text():
                return
        except OSError:  # the process is gone
            return
        time.sleep(0.001)
    pytest.fail(f'{library} never loaded (exit code {process.poll()})')


@pytest.mark.parametrize('command, interrupted_code', [
    (['feature_matcher', '--ros-args', '-r', '__ns:=/loading'], 0),
    (['syba_ros', 'play', 'BAG'], 130),
])
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.graph
def test_a_signal_early_in_the_start_stops_without_a_traceback(command, interrupted_code,
                                                               signum, bag, ros_env):
    """
    A signal early in the start stops without a traceback.

    Sent while Python loads rclpy, numpy and OpenCV: no KeyboardInterrupt or ImportError
    traceback, no death by the signal; a node ends as a stopped node does (0), a tool as an
    interrupted run does (130). The signal goes once numpy's C extension is mapped: the
    executables hold signals from before that import (a fixed 0.1 s landed, on a loaded
    machine, in the interpreter's own start, which no Python code can guard).
    """
    command = [str(bag) if word == 'BAG' else word for word in command]
    process = subprocess.Popen(module_command(*command), env=ros_env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_until_mapped(process, '_multiarray_umath')
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=30)
    finally:  # a failed wait must not leave the node running into the next tests
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == interrupted_code, stderr
    # rclpy's own "Exception ignored in ... Executor.__del__" is the one traceback allowed
    assert 'Traceback' not in stderr or 'Executor.__del__' in stderr, stderr
    assert 'KeyboardInterrupt' not in stderr and 'ImportError' not in stderr, stderr


def started_node(name, ros_env, *ros_args):
    """
    Start a node process and wait until it spins.

    A node process, once it answers a parameter request (it is spinning then), and the
    listener that saw its output publisher.
    """
    output = {'ego_motion': '/ego_motion', 'feature_matcher': '/motion_field',
              'surround_monitor': '/warnings'}[name]
    kind = PointCloud2 if name == 'feature_matcher' else DiagnosticArray
    listener = Listener(f'{name}_watcher', {output: kind})
    process = subprocess.Popen(module_command(name, '--ros-args', *ros_args), env=ros_env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if not listener.wait_for(listener.matched, 40.0):
        process.kill()
        listener.close()
        pytest.fail(f'{name} did not come up')
    client = AsyncParameterClient(listener.node, f'/{name}')
    answered = False
    if client.wait_for_services(timeout_sec=20.0):
        # a request sent before the reply's reader has matched is lost (DDS discovers the
        # request and the reply topics apart): ask again until one is answered
        for _ in range(20):
            if listener.wait_for(client.get_parameters(['use_sim_time']).done, 1.0):
                answered = True
                break
    if not answered:
        process.kill()
        listener.close()
        pytest.fail(f'{name} does not spin')
    return process, listener


@pytest.mark.parametrize('gap_s', [0.005, 0.2])
@pytest.mark.parametrize('name', ['feature_matcher', 'ego_motion', 'surround_monitor'])
@pytest.mark.graph
def test_a_second_ctrl_c_during_the_stop_changes_nothing(name, gap_s, ros_env):
    """
    A second ctrl c during the stop changes nothing.

    A terminal and `ros2 launch` each send SIGINT: the second one, while the node cleans up
    or Python finalises, must not end it by the signal (-2) or with a traceback.
    """
    process, listener = started_node(name, ros_env)
    try:
        process.send_signal(signal.SIGINT)
        time.sleep(gap_s)  # the tested gap between the two signals
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=30)
    finally:
        listener.close()
    assert process.returncode == 0, stderr
    assert 'Traceback' not in stderr and 'stopping;' in stderr, stderr


@pytest.mark.graph
def test_an_exception_in_rclpys_own_callback_is_counted_not_fatal(ros_env):
    """
    An exception in rclpy's own callback is counted not fatal.

    Under use_sim_time a /clock message with a negative time makes rclpy's clock callback
    raise: the node logs and counts it and carries on (before: exit 2, "cannot start").
    """
    from rosgraph_msgs.msg import Clock

    process, listener = started_node('ego_motion', ros_env, '-p', 'use_sim_time:=true')
    log = LineReader(process.stderr)
    try:
        clock = listener.node.create_publisher(Clock, '/clock', qos.CLOCK)
        assert listener.wait_for(lambda: clock.get_subscription_count() > 0, 20.0)
        negative = Clock()
        negative.clock.sec = -5
        # again until the node logs it (20 s at most): the node's reader may match the writer
        # after the writer has matched it (discovery is not symmetric) and miss what came first
        for _ in range(200):
            clock.publish(negative)
            if log.wait_for('Seconds value must not be negative', 0.1):
                break
        assert process.poll() is None, log.text()
        process.send_signal(signal.SIGINT)
        process.wait(timeout=30)
        stderr = log.text()
    finally:
        listener.close()
    assert process.returncode == 0, stderr
    assert 'Seconds value must not be negative' in stderr, stderr
    assert re.search(r'callback errors: [1-9]', stderr), stderr


@pytest.mark.parametrize('ros_args', [('--params-file', '/no/such/params.yaml'),
                                      ('-p', 'min_vectors')])
@pytest.mark.graph
def test_a_node_that_rcl_cannot_start_says_why_with_exit_code_2(ros_args, ros_env):
    done = subprocess.run([sys.executable, '-m', 'syba_ros.nodes.ego_motion', '--ros-args',
                           *ros_args], env=ros_env, capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert 'EgoMotionNode: cannot start: failed to initialize rcl' in done.stderr
    assert 'Traceback' not in done.stderr


def interrupted_node(ros_env, node_class: str, class_lines, *said):
    """
    Start ``node_class`` (its ``class_lines``) under run_node; SIGINT it once it said ``said``.

    Each of ``said`` is a line the node prints on stdout before the signal is to come.
    """
    code = '\n'.join(['import sys, time',
                      'from rclpy.node import Node',
                      'from syba_ros.ros.counts import NodeCounts',
                      'from syba_ros.ros.lifecycle import run_node',
                      *class_lines,
                      f'sys.exit(run_node({node_class}))'])
    process = subprocess.Popen([sys.executable, '-c', code], env=ros_env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for line in said:
        assert process.stdout.readline().strip() == line
    process.send_signal(signal.SIGINT)
    return process


@pytest.mark.graph
def test_sigint_lets_the_callback_under_way_finish(ros_env):
    """
    SIGINT lets the callback under way finish, and the node stops at the next wait.

    As SIGTERM does: rclpy's handler shuts the context down. A KeyboardInterrupt raised at
    whatever line runs would cut the callback short, or land half-way through building one of
    rclpy's objects (whose ``__del__`` then prints "Exception ignored ... AttributeError").
    """
    process = interrupted_node(ros_env, 'Busy', [
        'class Busy(Node):',
        '    def __init__(self):',
        '        super().__init__("busy_callback")',
        '        self.counts = NodeCounts()',
        '        self.timer = self.create_timer(0.01, self.work)',
        '    def work(self):',
        '        self.timer.cancel()',
        '        print("working", flush=True)',
        '        time.sleep(1.5)',  # the SIGINT comes meanwhile
        '        print("done", flush=True)'], 'working')
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 0, stderr
    assert stdout.strip() == 'done', stderr
    assert 'Traceback' not in stderr and 'Exception ignored' not in stderr, stderr
    assert 'stopping; no messages' in stderr


@pytest.mark.graph
def test_sigint_while_the_node_is_built_is_a_clean_stop(ros_env):
    """
    SIGINT while the node is built is a clean stop.

    rclpy's handler shuts the context down before the node's rclpy part exists: rclpy then
    refuses to make it (NotInitializedException, no RuntimeError), and the node ends as a
    stopped node does (0, no traceback).
    """
    process = interrupted_node(ros_env, 'Slow', [
        'class Slow(Node):',
        '    def __init__(self):',
        '        print("building", flush=True)',
        '        time.sleep(1.5)',  # the SIGINT comes meanwhile
        '        super().__init__("slow_to_build")',
        '        self.counts = NodeCounts()'], 'building')
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 0, stderr
    assert 'Traceback' not in stderr, stderr


@pytest.mark.graph
@pytest.mark.slow
def test_a_node_whose_callback_never_returns_still_stops_on_sigint(ros_env):
    """
    A node whose callback never returns still stops on SIGINT.

    SIGINT raises nothing in a node (the callback under way may finish), so a callback stuck
    in a loop would keep it running for good: the stop watchdog is armed as soon as the
    context goes down, and ends the node STOP_GRACE_S later with STOP_HUNG_EXIT and its line.
    """
    from syba_ros.io.signals import STOP_HUNG_EXIT
    from syba_ros.ros.lifecycle import STOP_GRACE_S

    process = interrupted_node(ros_env, 'Looping', [
        'class Looping(Node):',
        '    def __init__(self):',
        '        super().__init__("looping_callback")',
        '        self.counts = NodeCounts()',
        '        self.timer = self.create_timer(0.01, self.work)',
        '    def work(self):',
        '        print("looping", flush=True)',
        '        while True:',  # the tested behaviour: a callback that does not return
        '            sum(range(1000))'], 'looping')
    start = time.monotonic()
    _, stderr = process.communicate(timeout=STOP_GRACE_S + 20)
    assert process.returncode == STOP_HUNG_EXIT, stderr
    assert time.monotonic() - start < STOP_GRACE_S + 5
    assert f'Looping: the stop took over {STOP_GRACE_S:g} s' in stderr, stderr


@pytest.mark.graph
@pytest.mark.slow
def test_a_node_whose_cleanup_blocks_still_stops_on_sigint(ros_env):
    """
    A node whose cleanup blocks still stops on SIGINT.

    launch once found surround_monitor still running 10 s after SIGINT (not reproduced
    since): should destroying its DDS entities block, the node ends anyway once STOP_GRACE_S
    has passed, with a line saying so, and exit code STOP_HUNG_EXIT: a hang is a failure.
    """
    from syba_ros.io.signals import STOP_HUNG_EXIT
    from syba_ros.ros.lifecycle import STOP_GRACE_S

    process = interrupted_node(ros_env, 'Stuck', [
        'class Stuck(Node):',
        '    def __init__(self):',
        '        super().__init__("stuck_cleanup")',
        '        self.counts = NodeCounts()',
        '        self.timer = self.create_timer(0.01, self.spinning)',
        '        print("up", flush=True)',
        '    def spinning(self):',  # a timer fires only in the spin
        '        self.timer.cancel()',
        '        print("spinning", flush=True)',
        '    def destroy_node(self):',
        '        time.sleep(3600)',  # the tested behaviour: a cleanup that blocks
    ], 'up', 'spinning')
    start = time.monotonic()
    _, stderr = process.communicate(timeout=STOP_GRACE_S + 20)
    assert process.returncode == STOP_HUNG_EXIT, stderr
    assert time.monotonic() - start < STOP_GRACE_S + 5
    assert f'Stuck: the stop took over {STOP_GRACE_S:g} s' in stderr, stderr
    assert 'no messages' in stderr  # the counts the stopping line would have given


@pytest.mark.graph
@pytest.mark.slow
def test_a_node_that_fails_shows_its_traceback_however_long_its_cleanup(ros_env):
    """
    A node that fails shows its traceback however long its cleanup.

    The stop watchdog is for a stop only: a node whose spin raises (a bug) and whose
    cleanup outlasts STOP_GRACE_S still ends with its traceback and exit 1, not a quiet 0.
    """
    from syba_ros.ros.lifecycle import STOP_GRACE_S

    code = '\n'.join([
        'import collections, sys, time',
        'from rclpy.node import Node',
        'from syba_ros.ros.counts import NodeCounts',
        'import syba_ros.ros.lifecycle as lifecycle',
        'class Failing(Node):',
        '    def __init__(self):',
        '        super().__init__("failing_node")',
        '        self.counts = NodeCounts()',
        '    def destroy_node(self):',
        f'        time.sleep({STOP_GRACE_S + 1.0})',  # the tested behaviour: a long cleanup
        '        super().destroy_node()',
        'def spin(node, executor):',
        '    raise RuntimeError("a bug in spin")',
        'lifecycle.spin = spin',
        'sys.exit(lifecycle.run_node(Failing))'])
    done = subprocess.run([sys.executable, '-c', code], env=ros_env, text=True,
                          capture_output=True, timeout=STOP_GRACE_S + 30)
    assert done.returncode == 1, done.stderr
    assert 'RuntimeError: a bug in spin' in done.stderr
    assert 'the stop took over' not in done.stderr


def test_shutdown_tolerates_losing_the_race_with_the_signal_handler(monkeypatch):
    """
    Shutdown tolerates losing the race with the signal handler.

    A SIGINT while a node starts can shut rclpy down between try_shutdown's check and its
    call ("rcl_shutdown already called"): that is a clean stop, any other failure is not.
    """
    import rclpy

    from syba_ros.ros import lifecycle

    def already_called():
        raise RuntimeError('rcl_shutdown already called')

    monkeypatch.setattr(rclpy, 'try_shutdown', already_called)
    monkeypatch.setattr(rclpy, 'ok', lambda: False)
    lifecycle.shut_down()
    monkeypatch.setattr(rclpy, 'ok', lambda: True)
    with pytest.raises(RuntimeError):
        lifecycle.shut_down()
