"""
The bad-input catalogue (docs/reliability.md): every case over real DDS and on the command line.

Node level: each node runs in its own process on a private domain and namespace; this process
publishes a bad message and then good ones, and checks per case that the node
* logs a one-line reason (its stderr, within the case's time window),
* counts it (the "N skipped so far" of that line, or the counts logged at stop),
* publishes nothing for the bad message, and
* carries on: the next good message gets its output.
The nodes throttle these log lines to one per 5 s per input topic, so the cases of one node are
spaced 5.3 s apart; the five node processes run their cases at the same time.

CLI level: exit code 2, one line on stderr, no traceback, outputs already written kept intact.
The `field` subcommand's cases live in test_cli_field.py; here the other subcommands.
"""
from dataclasses import dataclass, field as dataclass_field
import math
import re
import signal
import subprocess
import threading
import time

from conftest import bundled_bag, REPO, shifted, textured_scene
import cv2
from diagnostic_msgs.msg import DiagnosticArray
from helpers import Listener, syba, wait_until
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointCloud2, PointField
from std_msgs.msg import Header
from syba_ros.bench.soak import stop_counts
from syba_ros.conversions.field_cloud import motion_field_to_cloud
from syba_ros.conversions.image import array_to_compressed, array_to_image
from syba_ros.conversions.stamps import stamp_ns
from syba_ros.core.field_estimator import MotionFieldEstimator
from syba_ros.ros import qos
from syba_ros.ros.decoding import (decode_ego_motion, decode_motion_field, decode_warnings,
                                   DecodeError)
from syba_ros.ros.node_setup import config_dir
from syba_ros.ros.processes import child_environment, node_command

THROTTLE_GAP_S = 5.3  # the nodes' LOG_THROTTLE_S plus a margin
OUTPUT_TIMEOUT_S = 10.0
PERIOD_NS = 100_000_000
T0_NS = 1_700_000_000 * 10**9
SCENE = textured_scene(120, 160, seed=3)


def frame(k, size=(160, 120)):
    """Frame k of a scene panning 2 px per frame, at size (width, height)."""
    image = shifted(SCENE, 2 * k, 0)
    return image if size == (160, 120) else cv2.resize(image, size)


def header(t_ns):
    h = Header(frame_id='camera')
    h.stamp.sec, h.stamp.nanosec = t_ns // 10**9, t_ns % 10**9
    return h


# --- bad messages ------------------------------------------------------------------------------

def image_msg(t_ns, k=0, **changes):
    msg = array_to_image(frame(k), header(t_ns))
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


def jpeg(t_ns, k=0, **changes):
    msg = array_to_compressed(frame(k), header(t_ns))
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


def cloud(t_ns, fields, point_step, data, width):
    return PointCloud2(header=header(t_ns), height=1, width=width, fields=fields,
                       is_bigendian=False, point_step=point_step, row_step=point_step * width,
                       data=data, is_dense=True)


def xyuv(values):
    points = np.asarray(values, np.float32).reshape(-1, 4)
    fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, n in enumerate('xyuv')]
    return fields, points


GOOD_FIELDS = {}  # k -> the core's MotionField from frame k-1 to frame k


def good_field(k):
    if k not in GOOD_FIELDS:
        estimator = MotionFieldEstimator()
        estimator.push(frame(k - 1))
        GOOD_FIELDS[k] = estimator.push(frame(k))
    return GOOD_FIELDS[k]


def good_cloud(t_ns, k):
    return motion_field_to_cloud(good_field(k), header(t_ns))


@dataclass
class Case:
    """One catalogue entry sent to one node: what to publish, what the node must log."""

    name: str
    bad: object  # t_ns -> [(topic key, message)]
    reason: str  # regex the node's log line must match
    count: str = None  # counts key that must go up (skipped ... / restart ...)
    accepted: bool = False  # the message is fine (an empty field): its output must come
    good_frames: int = 1  # good frames after it until one must have an output
    sent_at: float = 0.0
    done_at: float = 0.0
    bad_stamps: list = dataclass_field(default_factory=list)
    good_stamp: int = None
    good_output: bool = False


def bad_image(**changes):
    return lambda t: [('image', image_msg(t, **changes))]


IMAGE_CASES = [
    Case('image_data_length_mismatch', lambda t: [('image', image_msg(
        t, data=bytes(160 * 120 - 7)))], r'data holds 19193 bytes, expected height x step',
        'skipped image'),
    Case('image_step_too_small', lambda t: [('image', image_msg(
        t, step=100, data=bytes(100 * 120)))], r'step 100 is smaller than width x pixel size',
        'skipped image'),
    Case('image_zero_width_height', bad_image(width=0, height=0, step=0, data=b''),
         r'image 0x0 is smaller than the 30x30 feature region', 'skipped image'),
    Case('image_larger_than_a_field_may_be', bad_image(width=70000, height=40, step=70000,
                                                       data=b''),
         r'image 70000x40 is larger than 16384 px a side', 'skipped image'),
    Case('image_smaller_than_feature_region', lambda t: [('image', array_to_image(
        frame(0)[:20, :25], header(t)))], r'image 25x20 is smaller than the 30x30',
        'skipped image'),
    Case('image_unsupported_encoding', bad_image(encoding='yuv422'),
         r"unsupported encoding 'yuv422'", 'skipped image'),
]

COMPRESSED_CASES = [
    Case('compressed_corrupt', lambda t: [('image', jpeg(t, data=b'\xff\xd8\xff\xe0' + bytes(
        range(256)) * 8))], r'compressed image \(2052 bytes, .jpeg.\) does not decode',
        'skipped image/compressed'),
    Case('compressed_truncated', lambda t: [('image', jpeg(t, data=jpeg(t).data[:1500]))],
         r'compressed image \(1500 bytes, .jpeg.\) does not decode', 'skipped image/compressed'),
    Case('compressed_unknown_format', lambda t: [('image', jpeg(t, format='tiff'))],
         r"unsupported compressed format 'tiff'", 'skipped image/compressed'),
    Case('compressed_png_truncated', lambda t: [('image', CompressedImage(
        header=header(t), format='png', data=cv2.imencode('.png', frame(0))[1].tobytes()[:900]))],
        r'compressed image \(900 bytes, .png.\) does not decode', 'skipped image/compressed'),
]

# Stamp and size cases restart the stream: the bad frame itself gets no field, the next one does.
STAMP_CASES = [
    Case('stamp_duplicate', lambda t: [('image', image_msg(t - PERIOD_NS, 5))],
         r'starting over: stamp_backwards', 'restart stamp_backwards'),
    Case('stamp_out_of_order', lambda t: [('image', image_msg(t - 3 * PERIOD_NS // 2, 5))],
         r'starting over: stamp_backwards', 'restart stamp_backwards'),
    # the next normal frame is then "backwards" and restarts again: the second one gets a field
    Case('stamp_far_future', lambda t: [('image', image_msg(t + 3600 * 10**9, 5))],
         r'starting over: stamp_jump', 'restart stamp_jump', good_frames=2),
    Case('resolution_change', lambda t: [('image', array_to_image(frame(5, (200, 150)),
                                                                  header(t)))],
         r'starting over: resolution_change', 'restart resolution_change'),
]


def nan_cloud(value):
    def make(t):
        fields, points = xyuv([[10, 10, 1, 1]] * 3)
        points[1, 0] = value
        return [('motion_field', cloud(t, fields, 16, points.tobytes(), 3))]
    return make


CLOUD_CASES = [
    Case('cloud_lacks_fields', lambda t: [('motion_field', cloud(
        t, xyuv([])[0][:2], 8, np.float32([[1, 2]] * 4).tobytes(), 4))],
        r'motion field cloud lacks point fields u, v', 'skipped motion_field'),
    Case('cloud_wrong_point_step', lambda t: [('motion_field', cloud(
        t, xyuv([])[0], 12, bytes(48), 4))], r'point fields do not fit point_step 12',
        'skipped motion_field'),
    Case('cloud_nan', nan_cloud(np.nan), r'motion field cloud holds non-finite coordinates',
         'skipped motion_field'),
    Case('cloud_inf', nan_cloud(np.inf), r'motion field cloud holds non-finite coordinates',
         'skipped motion_field'),
    Case('cloud_empty', lambda t: [('motion_field', motion_field_to_cloud(
        good_field(1).empty(), header(t)))], r'', accepted=True),
]

FRAME_K = [150.0, 0.0, 79.5, 0.0, 150.0, 59.5, 0.0, 0.0, 1.0]  # a pinhole camera for the frames


def camera_info(t_ns, k=FRAME_K, width=160, height=120):
    msg = CameraInfo(header=header(t_ns), width=width, height=height,
                     distortion_model='plumb_bob')
    msg.k = [float(v) for v in k]
    return msg


def with_k(index, value):
    k = list(FRAME_K)
    k[index] = value
    return k


# A refused camera_info leaves the node uncalibrated: the next field's output still comes.
CAMERA_INFO_CASES = [
    Case('camera_info_zero_k', lambda t: [('camera_info', camera_info(t, [0.0] * 9))],
         r'camera_info: skipped a message .*focal lengths must be positive, got fx=0.0, '
         r'fy=0.0', 'skipped camera_info'),
    Case('camera_info_nan_focal', lambda t: [('camera_info', camera_info(
        t, with_k(0, float('nan'))))], r'camera_info: skipped a message .*camera matrix values '
         r'must be finite numbers, got \[nan', 'skipped camera_info'),
    Case('camera_info_no_size', lambda t: [('camera_info', camera_info(t, width=0, height=0))],
         r'camera_info: skipped a message .*camera_info is for 0x0 images: no size',
         'skipped camera_info'),
]

MONITOR_CASES = [
    Case('monitor_image_unsupported_encoding', bad_image(encoding='16UC3'),
         r"unsupported encoding '16UC3'", 'skipped image'),
    Case('monitor_cloud_nan', nan_cloud(np.nan), r'holds non-finite coordinates',
         'skipped motion_field'),
    Case('monitor_cloud_previous_not_before', lambda t: [('motion_field', motion_field_to_cloud(
        good_field(1), header(t), t))], r'previous stamp is not before its own stamp',
        'skipped motion_field'),
]


class NodeUnderTest:
    """One node process in namespace /<namespace>, its stderr lines kept with arrival times."""

    def __init__(self, node, namespace, transport, env):
        params = config_dir()
        camera = f'/{namespace}/image' + ('/compressed' if transport == 'compressed' else '')
        command = node_command(node, params, camera, transport)
        self.namespace = namespace
        self.process = subprocess.Popen(command + ['-r', f'__ns:=/{namespace}'], env=env,
                                        text=True, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE)
        self.lines = []  # (monotonic time, line)
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.process.stderr:
            self.lines.append((time.monotonic(), line.rstrip('\n')))

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.reader.join(timeout=5)
        return self.process.returncode

    def counts(self):
        """Return the counts the node logged when it stopped: {'skipped image': 5, ...}."""
        return stop_counts('\n'.join(line for _, line in self.lines))


# Which outputs prove "carries on", per node: topic key -> (output topic, its stamps).
def _field_stamps(msgs):
    return [decode_motion_field(m).stamp_ns for m in msgs]


def _ego_stamps(msgs):
    return [decode_ego_motion(m).stamp_ns for m in msgs]


def _warning_stamps(msgs):
    return [stamp_ns(m.header.stamp) for m in msgs]


SCENARIOS = {
    # namespace: (node, transport, input topics, output topic, output type, stamps, cases)
    'bad_fm': ('feature_matcher', 'raw', {'image': ('image', Image)}, 'motion_field',
               PointCloud2, _field_stamps, IMAGE_CASES),
    'bad_fmc': ('feature_matcher', 'compressed', {'image': ('image/compressed', CompressedImage)},
                'motion_field', PointCloud2, _field_stamps, COMPRESSED_CASES),
    'bad_fms': ('feature_matcher', 'raw', {'image': ('image', Image)}, 'motion_field',
                PointCloud2, _field_stamps, STAMP_CASES),
    'bad_ego': ('ego_motion', 'raw', {'motion_field': ('motion_field', PointCloud2),
                                      'camera_info': ('camera_info', CameraInfo)},
                'ego_motion', DiagnosticArray, _ego_stamps, CLOUD_CASES + CAMERA_INFO_CASES),
    'bad_mon': ('surround_monitor', 'raw', {'image': ('image', Image),
                                            'motion_field': ('motion_field', PointCloud2)},
                'warnings', DiagnosticArray, _warning_stamps, MONITOR_CASES),
}


class Scenario(threading.Thread):
    """Feeds one node its cases, each followed by good input, THROTTLE_GAP_S apart."""

    def __init__(self, namespace, listener, node):
        super().__init__(daemon=True)
        (self.node_name, transport, inputs, output, _, self.stamps_of,
         cases) = SCENARIOS[namespace]
        self.namespace, self.listener, self.transport = namespace, listener, transport
        self.node = node  # its NodeUnderTest
        self.cases = [Case(**{k: v for k, v in vars(c).items()
                              if k in ('name', 'bad', 'reason', 'count', 'accepted',
                                       'good_frames')})
                      for c in cases]
        self.publishers = {key: listener.node.create_publisher(kind, f'/{namespace}/{topic}',
                                                               qos.RESULTS)
                           for key, (topic, kind) in inputs.items()}
        self.output = f'/{namespace}/{output}'
        self.k, self.t = 0, T0_NS
        self.error = None

    def outputs(self):
        return self.stamps_of(list(self.listener.messages[self.output]))

    def _good(self, size=(160, 120)):
        """Return the next good frame (and, for the monitor, its field); its stamp."""
        self.k, self.t = self.k + 1, self.t + PERIOD_NS
        k, t = self.k, self.t
        if 'motion_field' in self.publishers and 'image' not in self.publishers:
            self.publishers['motion_field'].publish(good_cloud(t, k))
            return t
        image = frame(k, size)
        msg = (array_to_compressed(image, header(t)) if self.transport == 'compressed'
               else array_to_image(image, header(t)))
        self.publishers['image'].publish(msg)
        if 'motion_field' in self.publishers:  # the monitor: the field after its image
            time.sleep(0.05)  # pacing, as a camera and the matcher would: no event to wait for
            self.publishers['motion_field'].publish(good_cloud(t, k))
        return t

    def _await(self, stamp, timeout_s=OUTPUT_TIMEOUT_S):
        return wait_until(lambda: stamp in self.outputs(), timeout_s)

    def run(self):
        try:
            # Good input until an output comes: the node's readers may match our writers after
            # ours matched them (see syba_ros launch PLAY_DELAY_S) and miss what came first.
            deadline = time.monotonic() + 40.0
            self._good()
            while not self._await(self._good(), 0.5):
                assert time.monotonic() < deadline, f'{self.namespace}: no output for good input'
            for case in self.cases:
                self._run_case(case)
        except Exception as error:  # reported by the tests
            self.error = error

    def _run_case(self, case):
        case.sent_at = time.monotonic()
        self.t += PERIOD_NS
        for key, msg in case.bad(self.t):
            case.bad_stamps.append(stamp_ns(msg.header.stamp))
            self.publishers[key].publish(msg)
        if case.accepted:
            case.good_stamp = self.t
        else:
            # the good input once the node has logged the bad message (the tests check the line)
            wait_until(lambda: any(at >= case.sent_at and re.search(case.reason, line)
                                   for at, line in list(self.node.lines)), OUTPUT_TIMEOUT_S)
            size = (200, 150) if case.name == 'resolution_change' else (160, 120)
            for _ in range(case.good_frames):
                case.good_stamp = self._good(size)
                time.sleep(0.05)  # pacing, as above
        case.good_output = self._await(case.good_stamp)
        # the tested behaviour: the nodes log one line per LOG_THROTTLE_S, so cases keep apart
        remaining = case.sent_at + THROTTLE_GAP_S - time.monotonic()
        time.sleep(max(remaining, 0))
        case.done_at = time.monotonic()


@pytest.fixture(scope='module')
def catalogue_run(ros_env):
    """Every node-level case, all scenarios at once; the nodes stopped and their logs kept."""
    env = child_environment() | {k: ros_env[k] for k in (
        'ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR',
        'FASTRTPS_DEFAULT_PROFILES_FILE')}
    nodes = {ns: NodeUnderTest(spec[0], ns, spec[1], env) for ns, spec in SCENARIOS.items()}
    listener = Listener('bad_input_listener', {f'/{ns}/{spec[3]}': spec[4]
                                               for ns, spec in SCENARIOS.items()}
                        | {'/diagnostics': DiagnosticArray})
    scenarios = {ns: Scenario(ns, listener, nodes[ns]) for ns in SCENARIOS}
    try:
        def matched():
            return listener.matched() and all(
                p.get_subscription_count() for s in scenarios.values()
                for p in s.publishers.values())
        assert listener.wait_for(matched, 40.0), 'nodes not discovered: ' + '; '.join(
            f'{ns}: code {n.process.poll()} {n.lines[-3:]}' for ns, n in nodes.items())
        for scenario in scenarios.values():  # each waits for the reverse match first (run)
            scenario.start()
        for scenario in scenarios.values():
            scenario.join(timeout=90)
    finally:
        listener.close()
        codes = {ns: node.stop() for ns, node in nodes.items()}
    return scenarios, nodes, codes


ALL_CASES = [(ns, c.name) for ns, spec in SCENARIOS.items() for c in spec[6]]


@pytest.mark.parametrize('namespace, name', ALL_CASES, ids=[n for _, n in ALL_CASES])
@pytest.mark.graph
@pytest.mark.slow
def test_node_logs_counts_publishes_nothing_wrong_and_carries_on(catalogue_run, namespace, name):
    scenarios, nodes, codes = catalogue_run
    scenario, node = scenarios[namespace], nodes[namespace]
    assert scenario.error is None, scenario.error
    case = next(c for c in scenario.cases if c.name == name)
    assert case.done_at, f'{name} was not run'
    outputs = scenario.outputs()
    assert case.good_output, f'no output for the good message after {name}: {outputs[-5:]}'
    assert codes[namespace] == 0 and not any('Traceback' in line for _, line in node.lines)
    counts = node.counts()
    if case.accepted:  # not bad input: the output is there and says nothing confident
        egos = [decode_ego_motion(m) for m in scenario.listener.messages[scenario.output]]
        ego = next(e for e in egos if e.stamp_ns == case.good_stamp)
        assert (ego.motion, ego.n_vectors) == ('uncertain', 0)
        assert counts.get('skipped motion_field') == sum(c.count == 'skipped motion_field'
                                                         for c in scenario.cases)
        return
    if case.count == 'skipped camera_info':  # never a good one: the node runs uncalibrated
        egos = [decode_ego_motion(m) for m in scenario.listener.messages[scenario.output]]
        ego = next(e for e in egos if e.stamp_ns == case.good_stamp)
        assert not ego.calibrated and math.isnan(ego.yaw_deg_s) and ego.n_vectors > 0, ego
    for stamp in case.bad_stamps:  # nothing computed from the bad message
        assert outputs.count(stamp) == (1 if name == 'stamp_duplicate' else 0), (stamp, outputs)
    window = [line for at, line in node.lines if case.sent_at <= at < case.done_at]
    matching = [line for line in window if re.search(case.reason, line)]
    assert len(matching) == 1, f'{name}: expected one log line matching {case.reason!r}: {window}'
    line = matching[0]
    assert re.match(rf'\[(WARN|INFO)\] \[{namespace}\.{scenario.node_name}\]: ', line), line
    before = [c for c in scenario.cases[:scenario.cases.index(case) + 1] if c.count == case.count]
    expected = sum(c.count == case.count for c in scenario.cases)
    if case.count.startswith('skipped'):  # the log line carries the running count
        assert f'{len(before)} skipped so far' in line, line
        assert counts.get(case.count, 0) == expected, counts
    else:  # a far-future stamp restarts once more on the way back
        assert counts.get(case.count, 0) >= expected, counts


@pytest.mark.parametrize('namespace', list(SCENARIOS))
@pytest.mark.graph
@pytest.mark.slow
def test_health_reports_count_the_rejections_by_cause(catalogue_run, namespace):
    """The node's last /diagnostics report names each rejected cause with the stop count."""
    scenarios, nodes, _ = catalogue_run
    node_name = SCENARIOS[namespace][0]
    reports = [s for m in scenarios[namespace].listener.messages['/diagnostics'] for s in m.status
               if s.name == f'syba_ros/{namespace}/{node_name}'
               and s.hardware_id == f'/{namespace}/{node_name}']
    counts = nodes[namespace].counts()
    rejected = {key[len('skipped '):]: n for key, n in counts.items() if key.startswith('skipped')}
    assert reports, f'no health report from /{namespace}/{node_name}'
    matching = [r for r in reports if {kv.key: kv.value for kv in r.values}.get('rejected')
                == str(sum(rejected.values()))]
    assert matching, f'no report with {rejected}: {reports[-1]}'
    values = {kv.key: kv.value for kv in matching[-1].values}
    assert all(values[f'rejected {cause}'] == str(n) for cause, n in rejected.items()), values


@pytest.mark.graph
@pytest.mark.slow
def test_resolution_change_field_has_the_new_size(catalogue_run):
    scenarios = catalogue_run[0]
    scenario = scenarios['bad_fms']
    case = next(c for c in scenario.cases if c.name == 'resolution_change')
    fields = [decode_motion_field(m) for m in scenario.listener.messages[scenario.output]]
    assert next(f for f in fields if f.stamp_ns == case.good_stamp).field.image_size == (200, 150)


# --- the decoding API on DiagnosticArrays it cannot parse ---------------------------------------

def _status(name, values, level=b'\x00'):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    return DiagnosticStatus(name=name, level=level, message='pan_left',
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


EGO_VALUES = dict.fromkeys(('confidence', 'left_peak_deg', 'right_peak_deg', 'n_left',
                            'n_right', 'n_moving', 'n_vectors', 'median_magnitude', 'abrupt',
                            'abrupt_reason'), '1')


@pytest.mark.parametrize('statuses, reason', [
    ([], "expected one 'syba/ego_motion' status, got 0"),
    ([_status('syba/ego_motion', {'confidence': '1'})], 'lacks values'),
    ([_status('syba/ego_motion', EGO_VALUES | {'n_left': 'many'})], "n_left='many' is not a"),
    ([_status('syba/ego_motion', EGO_VALUES, level=b'\x09')], 'unknown level'),
])
def test_unparseable_ego_motion_is_a_decode_error(statuses, reason):
    with pytest.raises(DecodeError, match=re.escape(reason)):
        decode_ego_motion(DiagnosticArray(status=statuses))


@pytest.mark.parametrize('statuses, reason', [
    ([_status('other/thing', {})], 'is not a syba/vehicle/<id> warning'),
    ([_status('syba/vehicle/1', {'track_id': '1', 'x': '1', 'y': '1', 'width': 'nan',
                                 'height': '1'})], 'non-finite box'),
])
def test_unparseable_warnings_are_a_decode_error(statuses, reason):
    with pytest.raises(DecodeError, match=re.escape(reason)):
        decode_warnings(DiagnosticArray(status=statuses))


# --- command line ------------------------------------------------------------------------------

def run_cli(*args, timeout=60):
    return subprocess.run(syba(*args), capture_output=True, text=True, timeout=timeout, cwd=REPO)


def one_line_error(result, reason):
    assert result.returncode == 2, result.stdout[-300:] + result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert reason in result.stderr and 'Traceback' not in result.stderr, result.stderr


def truncated_bag(tmp_path):
    import shutil

    bundled = bundled_bag('kitti_right_turn')
    bag = tmp_path / 'truncated'
    shutil.copytree(bundled, bag)
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    return bag


def damaged_bag(tmp_path):
    """
    Copy the bundled bag with 200 kB of its mcap overwritten.

    The bundled bag with 200 kB of its mcap overwritten across a record boundary (bytes
    6 000 000 to 6 199 999): it opens, and reading fails half way, after 11 frames (22
    messages with their camera_info). The damage lies in the chunk that starts with frame 11's
    camera_info, at frame 11's stamp, so the reader, in stamp order, stops before frame 11.
    """
    import shutil

    bag = tmp_path / 'damaged'
    shutil.copytree(bundled_bag('kitti_right_turn'), bag)
    mcap = next(bag.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    data[6_000_000:6_200_000] = b'\xab' * 200_000
    mcap.write_bytes(bytes(data))
    return bag


BAD_INPUTS = {
    'missing': (lambda tmp: tmp / 'missing', 'no such file or folder'),
    'empty_folder': (lambda tmp: (tmp / 'empty').mkdir() or tmp / 'empty', 'no images'),
    'not_media': (lambda tmp: (tmp / 'notes.txt').write_text('hi') and tmp / 'notes.txt',
                  'not an image folder, a video'),
    'corrupt_bag': (lambda tmp: (tmp / 'b.mcap').write_bytes(b'garbage') and tmp / 'b.mcap',
                    'not a readable rosbag2'),
    'truncated_bag': (truncated_bag, 'not a readable rosbag2'),
    'damaged_bag': (damaged_bag, 'bag is corrupt after'),
}


def cases(*names):
    """Give the case names as parameters, the damaged bag's (a run half way) marked slow."""
    return [pytest.param(name, marks=pytest.mark.slow) if name == 'damaged_bag' else name
            for name in names]


@pytest.mark.slow
@pytest.mark.parametrize('command', ['ego', 'monitor'])
@pytest.mark.parametrize('case', cases(*BAD_INPUTS))
def test_cli_bad_input_is_one_line_and_keeps_earlier_outputs(command, case, tmp_path):
    out = tmp_path / 'out'
    out.mkdir()
    kept = out / 'earlier.csv'
    kept.write_text('from an earlier run\n')
    make, reason = BAD_INPUTS[case]
    one_line_error(run_cli(command, make(tmp_path), '-o', out, '--quiet'), reason)
    assert kept.read_text() == 'from an earlier run\n'
    assert sorted(p.name for p in out.iterdir()) == ['earlier.csv'], list(out.iterdir())


@pytest.mark.slow
@pytest.mark.parametrize('command', ['field', 'ego', 'monitor'])
@pytest.mark.parametrize('case', cases('empty_folder', 'damaged_bag'))
def test_a_failed_run_leaves_no_output_folder_it_made(command, case, tmp_path):
    """
    A failed run leaves no output folder it made.

    A fresh -o (here two levels deep) is made when the run starts; a run that fails, early
    or half way (a bag damaged after 12 frames), removes what it made and left empty.
    """
    make, reason = BAD_INPUTS[case]
    out = tmp_path / 'new' / 'out'
    one_line_error(run_cli(command, make(tmp_path), '-o', out, '--quiet'), reason)
    assert not (tmp_path / 'new').exists()


@pytest.mark.slow
@pytest.mark.parametrize('output, reason', [('a_file', 'a_file: cannot be the output folder '
                                                       '(File exists)'),
                                            ('a_file/out', 'cannot be the output folder')])
def test_an_output_folder_that_cannot_be_made_is_one_line(output, reason, tmp_path):
    """Not Python's "[Errno 17] File exists: '...'" but the path and the reason."""
    (tmp_path / 'a_file').write_text('not a folder')
    result = run_cli('field', bundled_bag('kitti_right_turn'), '-o', tmp_path / output)
    one_line_error(result, reason)
    assert '[Errno' not in result.stderr


def test_cli_bag_without_the_topic(tmp_path):
    bundled = bundled_bag('kitti_right_turn')
    one_line_error(run_cli('ego', bundled, '-o', tmp_path / 'o', '--topic', '/nope'),
                   "no image topic '/nope'")


@pytest.mark.parametrize('command', ['play', 'launch'])
@pytest.mark.parametrize('case', cases('corrupt_bag', 'truncated_bag', 'damaged_bag'))
@pytest.mark.graph
def test_tools_refuse_a_bad_bag_in_one_line(command, case, tmp_path, ros_env):
    """
    Tools refuse a bad bag in one line.

    A bag damaged in the middle opens and plays its first frames, then fails with one line
    (it was rosbags' traceback and exit 1); under launch the nodes have run by then, and say
    so as they stop.
    """
    bag = BAD_INPUTS[case][0](tmp_path)
    result = subprocess.run(syba(command, bag), env=ros_env, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode != 0 and 'Traceback' not in result.stderr, result.stderr
    if case == 'damaged_bag':
        errors = [line for line in result.stderr.splitlines() if 'error' in line]
        assert len(errors) == 1 and 'bag is corrupt after 22 messages' in errors[0], errors
    else:
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.mark.parametrize('before', [True, False])
def test_debug_shows_the_traceback(tmp_path, before):
    args = ['ego', tmp_path / 'missing', '-o', tmp_path / 'o']
    result = run_cli(*(['--debug', *args] if before else [*args, '--debug']))
    assert result.returncode != 0 and 'Traceback' in result.stderr, result.stderr


def test_debug_shows_the_bag_readers_own_error_under_ours(tmp_path):
    """--debug is for finding the cause: the traceback holds rosbags' exception too."""
    result = run_cli('--debug', 'field', damaged_bag(tmp_path), '-o', tmp_path / 'o')
    assert 'InputError' in result.stderr and 'bag is corrupt after 11 frames' in result.stderr
    assert 'The above exception was the direct cause' in result.stderr, result.stderr


def first_camera_messages(bag, count, cut=None):
    """
    Write a bag of the bundled KITTI bag's first camera messages.

    A bag of the bundled KITTI bag's first ``count`` camera messages, message ``cut``
    truncated to 40 bytes.
    """
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    with Reader(bundled_bag('kitti_right_turn')) as reader, Writer(
            bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        (source,) = [c for c in reader.connections if c.topic == '/camera/image_raw']
        target = writer.add_connection(source.topic, source.msgtype, typestore=None,
                                       msgdef=source.msgdef.data, rihs01=source.digest)
        for index, (_, stamp, raw) in enumerate(reader.messages(connections=[source])):
            if index == count:
                break
            writer.write(target, stamp, raw[:40] if index == cut else raw)
    return bag


@pytest.mark.graph
def test_play_refuses_to_loop_a_bag_without_duration(tmp_path, ros_env):
    """One message (or none) spans 0 s: a loop would republish it as fast as it can."""
    bag = first_camera_messages(tmp_path / 'one_message', 1)
    result = subprocess.run(syba('play', bag, '--loop'), env=ros_env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'cannot loop 1 message(s) in a bag of 0.000 s' in result.stderr, result.stderr


@pytest.mark.graph
def test_a_loop_of_some_topics_keeps_the_bag_s_period(tmp_path, ros_env):
    """
    A loop of some topics keeps the bag's period.

    Two /a messages 100 ns apart and one /b 0.5 s later: looping /a alone replays it once
    per 0.5 s bag, not as fast as it can.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    String = typestore.types['std_msgs/msg/String']
    bag = tmp_path / 'short_a_long_b'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        a = writer.add_connection('/a', String.__msgtype__, typestore=typestore)
        b = writer.add_connection('/b', String.__msgtype__, typestore=typestore)
        raw = typestore.serialize_cdr(String(data='x'), String.__msgtype__)
        start = 1_000_000_000
        for connection, stamp in ((a, start), (a, start + 100), (b, start + 500_000_000)):
            writer.write(connection, stamp, raw)
    player = subprocess.Popen(syba('play', bag, '--topics', '/a', '--loop'), env=ros_env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = player.stdout.readline()  # 'playing ...': the loop starts now
        assert line.startswith('playing'), line
        time.sleep(1.2)  # the tested behaviour: three passes at most in this time
    finally:
        player.send_signal(signal.SIGINT)
        out, err = player.communicate(timeout=30)
    published = int(re.search(r'published (\d+) messages', out).group(1))
    assert 2 <= published <= 10, (out, err)  # about 6: a pass per 0.5 s, two messages each


@pytest.mark.slow
def test_an_undecodable_message_in_a_bag_is_skipped_and_counted(tmp_path):
    """A message whose CDR bytes do not deserialize is one bad frame, not a corrupt bag."""
    bag = first_camera_messages(tmp_path / 'one_bad_message', 6, cut=2)
    result = run_cli('field', bag, '-o', tmp_path / 'out', '--frames', 'none', '--quiet')
    assert result.returncode == 0, result.stderr
    (line,) = result.stderr.splitlines()  # with rosbags' reason, which is its own wording
    assert line.startswith(f'syba_ros: note: {bag}: 1 undecodable frames skipped (message 2); '
                           'message 2: ') and len(line) > len(str(bag)) + 70, line
    assert (tmp_path / 'out' / 'motion_field.csv').exists()
    ego = run_cli('ego', bag, '-o', tmp_path / 'ego', '--quiet')
    assert ego.returncode == 0 and '1 undecodable frames skipped' in ego.stderr, ego.stderr


@pytest.mark.parametrize('content, reason', [
    ('/**:\n  ros__parameters:\n    bin_width_deg: [1, \n', 'Error parsing'),
    ('/**:\n  ros__parameters:\n    thresholds_px: [2, 5.0]\n', 'Sequence should be of same type'),
])
@pytest.mark.graph
def test_launch_checks_the_params_files_before_any_node_starts(content, reason, tmp_path,
                                                               ros_env):
    """
    Launch checks the params files before any node starts.

    A broken ego_motion.yaml is one line and exit 2 before anything runs; rcl would find it
    in one node while the others were stopped mid-start, with their tracebacks.
    """
    params = tmp_path / 'params'
    params.mkdir()
    for path in (REPO / 'config').glob('*'):
        (params / path.name).write_bytes(path.read_bytes())
    (params / 'ego_motion.yaml').write_text(content)
    result = subprocess.run(syba('launch', bundled_bag('kitti_right_turn'), '--params', params),
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert 'ego_motion.yaml: not a params file rcl reads' in line and reason in line, line


def test_launch_takes_the_params_files_rcl_reads(tmp_path):
    """Nested namespaces and an empty file are params files to rcl: no refusal for them."""
    from syba_ros.ros.node_setup import check_params_file

    for name, content in (('nested', '/**:\n  ego_motion:\n    ros__parameters:\n      a: 5.0\n'),
                          ('empty', '')):
        (tmp_path / f'{name}.yaml').write_text(content)
        check_params_file(tmp_path / f'{name}.yaml')
