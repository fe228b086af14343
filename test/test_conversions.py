"""Round trips of every message <-> array conversion syba_ros publishes or decodes."""
import math
import re

import cv2
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
import rclpy.serialization as rclpy_serialization
from std_msgs.msg import Header
from syba_ros.conversions.camera_info import camera_info_to_intrinsics, intrinsics_to_camera_info
from syba_ros.conversions.diagnostics import (ego_motion_to_diagnostics, EGO_MOTION_VALUES,
                                              warnings_to_diagnostics)
from syba_ros.conversions.field_cloud import (cloud_to_motion_field, MOTION_FIELD_DTYPE,
                                              motion_field_to_cloud, read_motion_field_cloud)
from syba_ros.conversions.image import (array_to_compressed, array_to_image, compressed_to_array,
                                        image_to_array)
from syba_ros.conversions.markers import warnings_to_markers
from syba_ros.conversions.pointcloud import array_to_cloud, cloud_to_array
from syba_ros.core.camera_motion import Intrinsics
from syba_ros.core.ego_motion import EgoMotionResult
from syba_ros.core.monitor import VehicleWarning
from syba_ros.core.motion_field import MotionField
from syba_ros.errors import MessageError
from syba_ros.ros.decoding import (decode_ego_motion, decode_motion_field, decode_warnings,
                                   DecodeError, TABLE1_VALUES)


def header(sec=1317646046, nanosec=100_000_000, frame_id='camera'):
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = sec, nanosec
    return h


def random_field(n, size=(1241, 376), seed=0):
    rng = np.random.default_rng(seed)
    cur = (rng.random((n, 2)) * size).astype(np.float32)
    prev = (cur - rng.normal(0, 20, (n, 2))).astype(np.float32)
    runner_up = rng.normal(0, 30, (n, 2)).astype(np.float32)
    runner_up[::7] = np.nan  # no second candidate
    return MotionField(prev, cur, rng.integers(0, 4000, n).astype(np.int32),
                       rng.integers(0, 500, n).astype(np.int32), size, runner_up=runner_up)


def over_the_wire(msg):
    """Return the message as a subscriber gets it (rclpy serialisation both ways)."""
    data = rclpy_serialization.serialize_message(msg)
    return rclpy_serialization.deserialize_message(data, type(msg))


def assert_same_field(decoded, field):
    np.testing.assert_array_equal(decoded.cur_points, field.cur_points)
    np.testing.assert_allclose(decoded.prev_points, field.prev_points, atol=1e-3)
    np.testing.assert_array_equal(decoded.distance, field.distance)
    np.testing.assert_array_equal(decoded.gap, field.gap)
    np.testing.assert_array_equal(decoded.runner_up, field.runner_up)  # NaN where none
    assert decoded.image_size == field.image_size


def test_motion_field_cloud_round_trip():
    field = random_field(500)
    msg = over_the_wire(motion_field_to_cloud(field, header(), 1317646045_999_999_999))
    assert (msg.height, msg.width, msg.point_step) == (1, 500, MOTION_FIELD_DTYPE.itemsize)
    assert [f.name for f in msg.fields][:6] == ['x', 'y', 'u', 'v', 'distance', 'gap']
    assert all(f.datatype == 7 for f in msg.fields[:6])  # float32
    assert_same_field(cloud_to_motion_field(msg), field)
    assert read_motion_field_cloud(msg)[1] == 1317646045_999_999_999
    decoded = decode_motion_field(msg)
    assert decoded.stamp_ns == 1317646046_100_000_000 and decoded.frame_id == 'camera'


def test_a_field_says_its_previous_stamp_only_when_it_knows_and_has_points():
    assert read_motion_field_cloud(motion_field_to_cloud(random_field(5), header()))[1] is None
    assert read_motion_field_cloud(motion_field_to_cloud(
        MotionField.empty((640, 480)), header(), 1317646046_000_000_000))[1] is None


@pytest.mark.parametrize('seconds, nanoseconds, reason', [
    ([1317646046] * 5, [0] * 4 + [1], 'disagree on the previous stamp'),
    ([1317646046] * 5, [100_000_000] * 5, 'not before its own stamp'),
    ([1317646047] * 5, [0] * 5, 'not before its own stamp'),
    ([1317646046] * 5, [np.nan] * 5, 'not a time'),
    ([1317646046.5] * 5, [0] * 5, 'not a time'),
    ([1317646046] * 5, [1e9] * 5, 'not a time'),
])
def test_bad_previous_stamps_are_rejected(seconds, nanoseconds, reason):
    """A foreign producer may send them as floats: anything but one earlier time is refused."""
    layout = np.dtype([('x', '<f4'), ('y', '<f4'), ('u', '<f4'), ('v', '<f4'),
                       ('previous_sec', '<f8'), ('previous_nanosec', '<f8')])
    points = np.zeros(5, layout)
    points['previous_sec'], points['previous_nanosec'] = seconds, nanoseconds
    msg = array_to_cloud(points, header())
    with pytest.raises(MessageError, match=reason):
        read_motion_field_cloud(msg)[1]


def test_displacement_is_current_minus_previous():
    field = MotionField(np.float32([[10, 20]]), np.float32([[13, 16]]), np.int32([5]),
                        np.int32([7]), (640, 480))
    points = cloud_to_array(motion_field_to_cloud(field))
    assert (points['x'][0], points['y'][0], points['u'][0], points['v'][0]) == (13, 16, 3, -4)


def test_empty_field_takes_the_default_size():
    msg = over_the_wire(motion_field_to_cloud(MotionField.empty((640, 480)), header()))
    assert msg.width == 0
    assert len(cloud_to_motion_field(msg)) == 0
    assert cloud_to_motion_field(msg, default_size=(640, 480)).image_size == (640, 480)


def test_rosbags_messages_decode_too():
    from rosbags.typesys import Stores, get_typestore

    field = random_field(50)
    raw = rclpy_serialization.serialize_message(motion_field_to_cloud(field, header()))
    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw, 'sensor_msgs/msg/PointCloud2')
    assert_same_field(cloud_to_motion_field(msg), field)


def test_foreign_cloud_with_other_layout_and_big_endian():
    layout = np.dtype([('u', '>f4'), ('pad', '>f8'), ('x', '>f4'), ('v', '>f4'), ('y', '>f4')])
    points = np.zeros(3, layout)
    points['x'], points['y'], points['u'], points['v'] = [1, 2, 3], [4, 5, 6], [1, 1, 1], [0, 2, 0]
    msg = array_to_cloud(points.astype(layout.newbyteorder('<')))
    msg.is_bigendian = True
    msg.data = points.tobytes()
    field = cloud_to_motion_field(msg, default_size=(100, 50))
    np.testing.assert_array_equal(field.prev_points, [[0, 4], [1, 3], [2, 6]])
    assert field.image_size == (100, 50) and field.distance.tolist() == [0, 0, 0]


def test_a_big_endian_array_makes_a_cloud_of_its_values():
    """
    A big endian array makes a cloud of its values.

    The cloud says little endian, so the bytes must be: a '>f4' array's bytes were sent as
    they were and (1.5, 2.5) came back as 6.9e-41.
    """
    points = np.array([(1.5, 2.5, -7)], dtype=[('x', '>f4'), ('y', '>f4'), ('n', '>i2')])
    msg = array_to_cloud(points)
    assert not msg.is_bigendian
    back = cloud_to_array(msg)
    assert back.tolist() == [(1.5, 2.5, -7)]
    with pytest.raises(ValueError, match="field 'xyz'"):
        array_to_cloud(np.zeros(2, [('xyz', '<f4', (3,))]))


def test_fields_a_motion_field_does_not_use_are_skipped_whatever_their_type():
    """
    Fields a motion field does not use are skipped whatever their type.

    A producer may add fields (a normal of 3 floats, flags of a type we do not know): the
    reader takes its own fields by name and offset; the cloud used to be refused whole.
    """
    from sensor_msgs.msg import PointField

    field = random_field(4)
    msg = motion_field_to_cloud(field, header(), 99)
    step = msg.point_step
    extra = np.arange(4 * 16, dtype=np.uint8).reshape(4, 16)
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(4, step)
    msg.data = np.hstack([rows, extra]).tobytes()
    msg.fields = list(msg.fields) + [
        PointField(name='normal', offset=step, datatype=PointField.FLOAT32, count=3),
        PointField(name='flags', offset=step + 12, datatype=0, count=1)]
    msg.point_step, msg.row_step = step + 16, (step + 16) * 4
    decoded, previous = read_motion_field_cloud(msg)
    assert_same_field(decoded, field)
    assert previous == 99


@pytest.mark.parametrize('breakage, reason', [
    (lambda m: setattr(m, 'fields', [f for f in m.fields if f.name != 'u']),
     'lacks point fields u'),
    (lambda m: setattr(m, 'data', bytes(m.data)[:-1]), 'bytes, expected'),
    (lambda m: setattr(m.fields[0], 'datatype', 42), 'unknown datatype'),
    (lambda m: setattr(m, 'point_step', 4), 'do not fit point_step'),
])
def test_broken_clouds_are_rejected_with_a_reason(breakage, reason):
    msg = motion_field_to_cloud(random_field(5))
    breakage(msg)
    with pytest.raises(MessageError, match=reason):
        cloud_to_motion_field(msg)
    with pytest.raises(DecodeError, match=reason):
        decode_motion_field(msg)


def test_a_cloud_without_runner_ups_says_none_is_known():
    """Another producer's or an older recording's cloud: every runner-up is NaN (not judged)."""
    field = random_field(5)
    points = cloud_to_array(motion_field_to_cloud(field, header()))
    kept = [name for name in points.dtype.names if not name.startswith('runner_up')]
    decoded = cloud_to_motion_field(array_to_cloud(points[kept], header()))
    assert np.isnan(decoded.runner_up).all() and decoded.runner_up.shape == (5, 2)
    np.testing.assert_array_equal(decoded.gap, field.gap)
    half = [name for name in points.dtype.names if name != 'runner_up_dy']
    with pytest.raises(MessageError, match='runner_up_dx without its pair'):
        cloud_to_motion_field(array_to_cloud(points[half], header()))


def test_non_finite_points_are_rejected():
    msg = motion_field_to_cloud(random_field(5))
    points = cloud_to_array(msg).copy()
    points['u'][2] = np.nan
    msg.data = points.tobytes()
    with pytest.raises(MessageError, match='non-finite'):
        cloud_to_motion_field(msg)


@pytest.mark.parametrize('field_name, value, reason', [
    ('distance', np.nan, 'distance must hold integers'),
    ('gap', np.inf, 'gap must hold integers'),
    ('distance', 1.7, 'distance must hold integers'),
    ('image_width', 99, 'disagree on the image size'),
    ('runner_up_dx', np.inf, 'runner-up offsets must be finite or NaN'),
])
def test_bad_scores_and_sizes_are_rejected(field_name, value, reason):
    """
    Bad scores and sizes are rejected.

    Scores are integer L1 distances and every point carries the same image size: a cloud
    that breaks either is a bad message, not silently cast.
    """
    msg = motion_field_to_cloud(random_field(5))
    points = cloud_to_array(msg).copy()
    points[field_name][2] = value
    msg.data = points.tobytes()
    with pytest.raises(MessageError, match=reason):
        cloud_to_motion_field(msg)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 300), width=st.integers(30, 4000), height=st.integers(30, 3000),
       seed=st.integers(0, 2**16))
def test_cloud_round_trip_property(n, width, height, seed):
    field = random_field(n, (width, height), seed)
    decoded = cloud_to_motion_field(motion_field_to_cloud(field), default_size=(width, height))
    assert_same_field(decoded, field)


def ego_result(**changes):
    """Return a calibrated right turn of the KITTI clip, as the model reports one pair."""
    values = {'motion': 'pan_right', 'confidence': 0.93, 'method': 'model', 'yaw_px': 33.59,
              'pitch_px': -0.41, 'yaw_deg_s': 26.77, 'pitch_deg_s': -0.33, 'roll_deg_s': 0.12,
              'foe': (612.5, 190.25), 'expansion_rate': 0.0156, 'time_to_contact_s': 6.41,
              'noise_px': 0.37, 'inliers': 512, 'z_expansion': 21.2, 'calibrated': True,
              'baseline_frames': 1, 'repeated_frame': False, 'left_peak_deg': -91.5,
              'right_peak_deg': -96.0, 'n_left': 120, 'n_right': 300, 'n_moving': 420,
              'n_vectors': 433, 'median_magnitude': 33.8, 'left_histogram': np.zeros(36),
              'right_histogram': np.zeros(36), 'bin_edges_deg': np.linspace(-180, 180, 37)}
    values.update(changes)
    return EgoMotionResult(**values)


def test_ego_motion_round_trip():
    result = ego_result()
    msg = over_the_wire(ego_motion_to_diagnostics(result, header()))
    assert len(msg.status) == 1 and msg.status[0].name == 'syba/ego_motion'
    assert msg.status[0].message == 'pan_right' and msg.status[0].level == b'\x00'
    ego = decode_ego_motion(msg)
    assert (ego.motion, ego.level, ego.abrupt) == ('pan_right', 'OK', False)
    for key in ('confidence', 'left_peak_deg', 'right_peak_deg', 'n_left', 'n_right', 'n_moving',
                'n_vectors', 'median_magnitude', 'method', 'yaw_px', 'yaw_deg_s',
                'time_to_contact_s', 'inliers', 'calibrated', 'baseline_frames'):
        assert getattr(ego, key) == getattr(result, key)
    assert ego.stamp_ns == 1317646046_100_000_000


def test_abrupt_ego_motion_is_warn_and_nan_peaks_survive():
    result = ego_result(motion='uncertain', left_peak_deg=math.nan, abrupt=True,
                        abrupt_reason='yaw rate 26.8 -> -25.8 deg/s; speed x0.48 in one frame')
    ego = decode_ego_motion(over_the_wire(ego_motion_to_diagnostics(result, header())))
    assert ego.level == 'WARN' and ego.abrupt and ego.abrupt_reason == result.abrupt_reason
    assert math.isnan(ego.left_peak_deg)


MODEL_VALUES = ('method', 'yaw_px', 'pitch_px', 'yaw_deg_s', 'pitch_deg_s', 'roll_deg_s',
                'foe_x', 'foe_y', 'expansion_rate', 'time_to_contact_s', 'noise_px', 'inliers',
                'z_expansion', 'calibrated', 'baseline_frames', 'repeated_frame')


def test_every_ego_motion_value_round_trips_with_the_foe_as_two_numbers():
    """
    Every ego motion value round trips with the FOE as two numbers.

    All EGO_MOTION_VALUES, in order, decode to what the result holds: the FOE as foe_x and
    foe_y, the flags as bools, the counts as ints.
    """
    result = ego_result(calibrated=False, yaw_deg_s=math.nan, pitch_deg_s=math.nan,
                        roll_deg_s=math.nan, baseline_frames=2, repeated_frame=True)
    msg = over_the_wire(ego_motion_to_diagnostics(result, header()))
    assert [kv.key for kv in msg.status[0].values] == list(EGO_MOTION_VALUES)
    assert set(MODEL_VALUES) | set(TABLE1_VALUES) == set(EGO_MOTION_VALUES)
    ego = decode_ego_motion(msg)
    assert (ego.foe_x, ego.foe_y) == (612.5, 190.25)
    for key in (k for k in MODEL_VALUES if not k.startswith('foe')):
        got, sent = getattr(ego, key), getattr(result, key)
        assert type(got) is type(sent), key
        assert got == sent or (isinstance(sent, float) and math.isnan(sent)
                               and math.isnan(got)), key


def test_no_focus_of_expansion_is_nan_foe_x_and_foe_y():
    """A pure turn has no FOE: both of its values are nan on the wire and decoded."""
    msg = over_the_wire(ego_motion_to_diagnostics(ego_result(foe=None), header()))
    values = {kv.key: kv.value for kv in msg.status[0].values}
    assert (values['foe_x'], values['foe_y']) == ('nan', 'nan')
    ego = decode_ego_motion(msg)
    assert math.isnan(ego.foe_x) and math.isnan(ego.foe_y)


def test_an_older_producer_s_ego_motion_still_decodes_without_the_model():
    """
    An older producer's ego motion still decodes without the model.

    A status with only the Table-1 values (an ego_motion node before the camera model)
    decodes: its Table-1 values as sent, the model's nan, 0, false or 1 frame.
    """
    from diagnostic_msgs.msg import DiagnosticArray

    msg = over_the_wire(ego_motion_to_diagnostics(ego_result(), header()))
    status = msg.status[0]
    status.values = [kv for kv in status.values if kv.key in TABLE1_VALUES]
    assert len(status.values) == len(TABLE1_VALUES)
    ego = decode_ego_motion(over_the_wire(DiagnosticArray(header=msg.header, status=[status])))
    assert (ego.motion, ego.confidence, ego.n_moving, ego.right_peak_deg) == (
        'pan_right', 0.93, 420, -96.0)
    for key in ('yaw_px', 'pitch_px', 'yaw_deg_s', 'pitch_deg_s', 'roll_deg_s', 'foe_x', 'foe_y',
                'expansion_rate', 'time_to_contact_s', 'noise_px', 'z_expansion'):
        assert math.isnan(getattr(ego, key)), key
    assert (ego.method, ego.inliers, ego.calibrated, ego.baseline_frames,
            ego.repeated_frame) == ('', 0, False, 1, False)


# --- CameraInfo -> intrinsics ---------------------------------------------------------------

KITTI_K = [718.856, 0.0, 607.1928, 0.0, 718.856, 185.2157, 0.0, 0.0, 1.0]


def camera_info(k=KITTI_K, width=1241, height=376):
    """Make a duck-typed sensor_msgs/CameraInfo (as rosbags gives one), of any k values."""
    from types import SimpleNamespace
    return SimpleNamespace(k=list(k), width=width, height=height)


def test_camera_info_round_trips_through_intrinsics():
    """
    Camera info round trips through intrinsics.

    intrinsics_to_camera_info gives a rectified pinhole CameraInfo (k, p, no distortion)
    that camera_info_to_intrinsics reads back exactly, over the wire.
    """
    intrinsics = Intrinsics(718.856, 712.5, 607.1928, 185.2157)
    msg = over_the_wire(intrinsics_to_camera_info(intrinsics, (1241, 376), header()))
    assert (msg.width, msg.height, msg.header.frame_id) == (1241, 376, 'camera')
    assert list(msg.k) == [718.856, 0.0, 607.1928, 0.0, 712.5, 185.2157, 0.0, 0.0, 1.0]
    assert list(msg.p) == [718.856, 0.0, 607.1928, 0.0, 0.0, 712.5, 185.2157, 0.0, 0.0, 0.0,
                           1.0, 0.0]
    assert list(msg.r) == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    assert msg.distortion_model == 'plumb_bob' and not any(msg.d)
    assert camera_info_to_intrinsics(msg) == (intrinsics, (1241, 376))
    assert camera_info_to_intrinsics(camera_info()) == (
        Intrinsics(718.856, 718.856, 607.1928, 185.2157), (1241, 376))


def with_k(index, value):
    k = list(KITTI_K)
    k[index] = value
    return k


@pytest.mark.parametrize('msg, reason', [
    (camera_info(with_k(0, 0.0)), 'focal lengths must be positive, got fx=0.0'),
    (camera_info([0.0] * 9), 'focal lengths must be positive, got fx=0.0, fy=0.0'),
    (camera_info(with_k(4, -718.856)), 'focal lengths must be positive, got fx=718.856, '
                                       'fy=-718.856'),
    (camera_info(with_k(0, math.inf)), 'camera matrix values must be finite numbers'),
    (camera_info(KITTI_K[:8]), 'camera_info k has 8 values, not 9'),
    (camera_info(width=0), 'camera_info is for 0x376 images: no size'),
    (camera_info(height=0), 'camera_info is for 1241x0 images: no size'),
], ids=['zero_fx', 'all_zero_k', 'negative_fy', 'inf_fx', 'eight_values', 'zero_width',
        'zero_height'])
def test_a_camera_info_that_is_no_pinhole_camera_is_refused_with_the_reason(msg, reason):
    """
    A camera info that is no pinhole camera is refused with the reason.

    An uncalibrated driver's all-zero K, a negative or infinite focal length, a short K or
    no image size: MessageError naming what is wrong.
    """
    with pytest.raises(MessageError, match=re.escape(reason)):
        camera_info_to_intrinsics(msg)


@pytest.mark.parametrize('index', range(9))
def test_a_nan_anywhere_in_k_is_refused(index):
    """K with a NaN (a corrupt calibration) is not a camera matrix, wherever the NaN is."""
    with pytest.raises(MessageError, match='not a pinhole camera matrix'):
        camera_info_to_intrinsics(camera_info(with_k(index, math.nan)))


def test_ego_motion_decoding_errors():
    msg = ego_motion_to_diagnostics(ego_result(), header())
    msg.status[0].values = [kv for kv in msg.status[0].values if kv.key != 'n_left']
    with pytest.raises(DecodeError, match='lacks values n_left'):
        decode_ego_motion(msg)
    msg.status = []
    with pytest.raises(DecodeError, match="expected one 'syba/ego_motion' status"):
        decode_ego_motion(msg)


def vehicle(track_id=3, level='WARN', event='passing'):
    return VehicleWarning(track_id, event, level, 100.0, 150.5, 80.0, 60.0, -3.0, 0.5, 0.02,
                          math.nan, 7)


def test_warnings_round_trip():
    sent = [vehicle(), vehicle(9, 'ERROR', 'slowing_ahead')]
    msg = over_the_wire(warnings_to_diagnostics(sent, header()))
    assert [s.level for s in msg.status] == [b'\x01', b'\x02']
    decoded = decode_warnings(msg)
    assert [(w.track_id, w.event, w.level) for w in decoded] == [
        (3, 'passing', 'WARN'), (9, 'slowing_ahead', 'ERROR')]
    assert (decoded[0].x, decoded[0].y, decoded[0].width, decoded[0].height) == (100, 150.5,
                                                                                 80, 60)
    assert decoded[0].extra['vx'] == -3.0 and math.isnan(decoded[0].extra['ttc_s'])
    assert decoded[0].stamp_ns == 1317646046_100_000_000
    assert decode_warnings(warnings_to_diagnostics([], header())) == []


def test_warning_decoding_errors():
    msg = warnings_to_diagnostics([vehicle()], header())
    msg.status[0].values[1].value = 'left'
    with pytest.raises(DecodeError, match='is not a number'):
        decode_warnings(msg)
    msg.status[0].name = 'other/thing'
    with pytest.raises(DecodeError, match='is not a syba/vehicle/<id> warning'):
        decode_warnings(msg)


def test_markers_clear_then_box_and_label_per_warning():
    from visualization_msgs.msg import Marker

    markers = over_the_wire(warnings_to_markers([vehicle(), vehicle(9, 'ERROR')], header()))
    assert markers.markers[0].action == Marker.DELETEALL
    boxes = [m for m in markers.markers if m.type == Marker.LINE_STRIP]
    assert [m.id for m in boxes] == [3, 9] and len(boxes[0].points) == 5
    assert boxes[1].color.r == 1.0 and boxes[1].color.g == 0.0  # ERROR is red
    assert all(m.header.frame_id == 'camera' for m in markers.markers)


def test_rosbags_diagnostics_decode_too():
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    raw = rclpy_serialization.serialize_message(ego_motion_to_diagnostics(ego_result(abrupt=True),
                                                                          header()))
    ego = decode_ego_motion(store.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray'))
    assert (ego.motion, ego.level) == ('pan_right', 'WARN')
    raw = rclpy_serialization.serialize_message(warnings_to_diagnostics([vehicle()], header()))
    [warning] = decode_warnings(store.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray'))
    assert (warning.track_id, warning.level) == (3, 'WARN')


def test_cloud_of_negative_size_is_rejected():
    """Hand-made messages (rosbags, fakes) can carry sizes a uint32 on the wire cannot."""
    from types import SimpleNamespace
    msg = SimpleNamespace(height=-1, width=-1, fields=[], is_bigendian=False, point_step=0,
                          row_step=0, data=b'', is_dense=True)
    with pytest.raises(MessageError, match='negative'):
        cloud_to_array(msg)


# --- Image and CompressedImage decoding, by pixel value ------------------------------------

def raw_image(encoding, rows, step, is_bigendian=0, width=30):
    """Return a duck-typed sensor_msgs/Image (as rosbags gives one) of the given row bytes."""
    from types import SimpleNamespace
    data = b''.join(row.ljust(step, b'\xee') for row in rows)  # 0xee fills any row padding
    return SimpleNamespace(encoding=encoding, height=len(rows), width=width, step=step,
                           is_bigendian=is_bigendian, data=data)


def ramp(height=30, width=30, scale=1, offset=0):
    """Return a (height, width) array in which every pixel has its own value."""
    return np.arange(height * width, dtype=np.int64).reshape(height, width) * scale + offset


@pytest.mark.parametrize('is_bigendian, order', [(0, '<'), (1, '>')])
def test_mono16_follows_the_message_byte_order(is_bigendian, order):
    """is_bigendian=1 rows are read most significant byte first, 0 least significant first."""
    expected = ramp(scale=70, offset=300).astype(np.uint16)  # both bytes vary
    rows = [row.astype(order + 'u2').tobytes() for row in expected]
    decoded = image_to_array(raw_image('mono16', rows, 60, is_bigendian))
    assert decoded.dtype == np.uint16
    np.testing.assert_array_equal(decoded, expected)


@pytest.mark.parametrize('encoding', ['mono8', 'mono16', 'bgr8', 'rgb8'])
def test_padded_rows_are_cut_at_width_times_pixel_size(encoding):
    """A step larger than width x pixel size: each row's padding bytes are not pixels."""
    channels, size = {'mono8': (1, 1), 'mono16': (1, 2), 'bgr8': (3, 1), 'rgb8': (3, 1)}[encoding]
    pixels = (ramp(width=30 * channels) % 251).astype(np.uint16 if size == 2 else np.uint8)
    rows = [row.astype('<u2').tobytes() if size == 2 else row.tobytes() for row in pixels]
    decoded = image_to_array(raw_image(encoding, rows, 30 * channels * size + 6))
    expected = pixels.reshape(30, 30, channels)[:, :, ::-1] if encoding == 'rgb8' else pixels
    np.testing.assert_array_equal(decoded, expected.reshape(decoded.shape))


@pytest.mark.parametrize('encoding, pixel', [
    ('bgr8', (30, 20, 10)), ('rgb8', (10, 20, 30)), ('bgra8', (30, 20, 10, 255)),
    ('rgba8', (10, 20, 30, 255))])
def test_colour_encodings_decode_to_bgr(encoding, pixel):
    """Blue 30, green 20, red 10 in any colour encoding decodes to BGR (30, 20, 10)."""
    rows = [bytes(pixel) * 30] * 30
    decoded = image_to_array(raw_image(encoding, rows, 30 * len(pixel)))
    assert decoded.shape == (30, 30, 3) and decoded.dtype == np.uint8
    assert (decoded == (30, 20, 10)).all()


@pytest.mark.parametrize('encoding, array', [
    ('mono8', (ramp(40, 50) % 256).astype(np.uint8)),
    ('mono16', ramp(40, 50, 29).astype(np.uint16)),
    ('bgr8', (ramp(40, 150) % 253).astype(np.uint8).reshape(40, 50, 3))])
def test_array_to_image_round_trips_pixels_and_header(encoding, array):
    """Gray uint8 -> mono8, gray uint16 -> mono16, BGR -> bgr8, and back to the same pixels."""
    msg = over_the_wire(array_to_image(array, header()))
    assert msg.encoding == encoding
    assert (msg.header.frame_id, msg.header.stamp.sec) == ('camera', 1317646046)
    decoded = image_to_array(msg)
    assert decoded.dtype == array.dtype
    np.testing.assert_array_equal(decoded, array)


@pytest.mark.parametrize('array', [
    (ramp(40, 50) % 256).astype(np.uint8),
    (ramp(40, 150) % 253).astype(np.uint8).reshape(40, 50, 3)], ids=['gray', 'bgr'])
def test_png_compressed_images_decode_to_the_same_pixels(array):
    """PNG is lossless: gray stays gray and BGR stays BGR, pixel for pixel."""
    msg = over_the_wire(array_to_compressed(array, header(), fmt='png'))
    assert msg.format == 'png'
    np.testing.assert_array_equal(compressed_to_array(msg), array)


def test_a_bgra_png_decodes_to_its_bgr_pixels():
    """A PNG with alpha decodes to BGR: the colour channels kept, in order, alpha dropped."""
    bgra = np.dstack([np.full((30, 40), 30), np.full((30, 40), 20), np.full((30, 40), 10),
                      (ramp(30, 40) % 256)]).astype(np.uint8)
    ok, png = cv2.imencode('.png', bgra)
    from types import SimpleNamespace
    decoded = compressed_to_array(SimpleNamespace(format='png', data=png.tobytes()))
    assert decoded.shape == (30, 40, 3) and (decoded == (30, 20, 10)).all()


def test_jpeg_compressed_images_keep_the_colour_order():
    """A JPEG of a blue-left, red-right BGR image decodes to about the same BGR pixels."""
    bgr = np.zeros((32, 64, 3), np.uint8)
    bgr[:, :32] = (200, 40, 40)
    bgr[:, 32:] = (40, 40, 200)
    decoded = compressed_to_array(over_the_wire(array_to_compressed(bgr, header(), quality=95)))
    assert decoded.shape == bgr.shape
    inside = np.s_[8:24, list(range(4, 24)) + list(range(40, 60))]  # away from the colour edge
    assert np.abs(decoded[inside].astype(int) - bgr[inside]).max() < 10  # JPEG noise only


def test_statuses_name_the_image_frame_id():
    """hardware_id of the ego-motion status and of every warning status is the frame_id."""
    ego = ego_motion_to_diagnostics(ego_result(), header(frame_id='cam_left'))
    assert ego.status[0].hardware_id == 'cam_left'
    warnings = warnings_to_diagnostics([vehicle(), vehicle(9, 'ERROR')],
                                       header(frame_id='cam_left'))
    assert [s.hardware_id for s in warnings.status] == ['cam_left', 'cam_left']
    assert warnings.header.frame_id == 'cam_left'


# --- What the mutation review found unpinned ----------------------------------------------

@pytest.mark.parametrize('n', [0, 1, 37])
def test_a_published_cloud_says_its_row_is_width_points_long(n):
    """Height 1, so row_step (bytes in a row) is point_step x width, as a reader by rows needs."""
    msg = over_the_wire(motion_field_to_cloud(random_field(n), header(), 5))
    assert msg.height == 1 and msg.width == n
    assert msg.row_step == msg.point_step * msg.width == len(msg.data)
    points = np.zeros(4, [('a', '<f8'), ('b', '<u1')])
    msg = array_to_cloud(points)
    assert (msg.point_step, msg.row_step) == (points.dtype.itemsize, 4 * points.dtype.itemsize)


def two_row_cloud(padding):
    """Return the 6 points of a field as a 2 x 3 cloud, each row followed by `padding` bytes."""
    field = random_field(6)
    msg = motion_field_to_cloud(field, header())
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(2, 3 * msg.point_step)
    msg.data = np.hstack([rows, np.full((2, padding), 0xee, np.uint8)]).tobytes()
    msg.height, msg.width, msg.row_step = 2, 3, 3 * msg.point_step + padding
    return msg, field


def test_a_cloud_of_padded_rows_is_refused_and_of_packed_rows_read():
    """
    A cloud of padded rows is refused and of packed rows read.

    Rows of height > 1 clouds are read as packed: a row_step beyond width x point_step
    (padding the reader would take for points) is refused; a packed 2 x 3 cloud is 6 points.
    """
    msg, field = two_row_cloud(0)
    assert_same_field(cloud_to_motion_field(msg), field)
    msg, _ = two_row_cloud(8)
    with pytest.raises(MessageError, match='padded rows'):
        cloud_to_motion_field(msg)


def test_a_read_point_field_of_several_values_is_refused():
    """
    A read point field of several values is refused.

    A field the reader uses must hold one value a point (count 1): a 'u' of count 2 is a
    layout this reader does not understand, so the cloud is refused, not read half.
    """
    msg = motion_field_to_cloud(random_field(4), header())
    [u] = [f for f in msg.fields if f.name == 'u']
    u.count = 2
    with pytest.raises(MessageError, match="'u' has count 2"):
        cloud_to_motion_field(msg)


@pytest.mark.parametrize('field_name, value', [
    ('distance', 2.0 ** 31), ('gap', 2.0 ** 31), ('distance', -2.0 ** 32), ('gap', 1e12)])
def test_scores_beyond_int32_are_refused_not_wrapped(field_name, value):
    """
    Scores beyond int32 are refused not wrapped.

    Scores become int32: an integer value of 2**31 or more in size (1e12) is a bad
    message, not wrapped round to another score.
    """
    msg = motion_field_to_cloud(random_field(5))
    points = cloud_to_array(msg).copy()
    points[field_name][2] = value
    msg.data = points.tobytes()
    with pytest.raises(MessageError, match=f'{field_name} must hold integers'):
        cloud_to_motion_field(msg)


def test_the_largest_int32_scores_are_kept():
    """2**31 - 128 (float32's largest integer under 2**31) still reads as that score."""
    msg = motion_field_to_cloud(random_field(5))
    points = cloud_to_array(msg).copy()
    points['distance'][2] = points['gap'][3] = 2.0 ** 31 - 128
    msg.data = points.tobytes()
    field = cloud_to_motion_field(msg)
    assert field.distance[2] == field.gap[3] == 2 ** 31 - 128


def test_points_disagreeing_on_the_image_height_are_refused():
    """
    Points disagreeing on the image height are refused.

    Every point carries the same image size: one point with another height is refused, as
    one with another width is.
    """
    msg = motion_field_to_cloud(random_field(5))
    points = cloud_to_array(msg).copy()
    points['image_height'][2] = 99
    msg.data = points.tobytes()
    with pytest.raises(MessageError, match='disagree on the image size'):
        cloud_to_motion_field(msg)


def test_a_field_image_size_over_8k_pixels_is_refused():
    """16384 px a side is allowed, but 16384 x 16384 is more than 7680 x 4320 pixels."""
    msg = motion_field_to_cloud(random_field(5, (16384, 16384)))
    with pytest.raises(MessageError, match='is not a size'):
        cloud_to_motion_field(msg)


@pytest.mark.parametrize('width, height', [(29, 30), (30, 29), (16384, 2100)])
def test_camera_images_narrower_than_a_region_or_over_8k_pixels_are_refused(width, height):
    """
    Camera images narrower than a region or over 8k pixels are refused.

    Either side under 30 px, or more than 7680 x 4320 pixels in all, is refused for its
    size before the data is looked at.
    """
    from types import SimpleNamespace
    msg = SimpleNamespace(encoding='mono8', height=height, width=width, step=width,
                          is_bigendian=0, data=b'')
    with pytest.raises(MessageError, match='smaller than the 30x30|more than .* pixels'):
        image_to_array(msg)


def test_numbers_in_statuses_round_trip_exactly():
    """Values are written as repr: 0.1 + 0.2, 1/3 and 1234567.891 decode to the same floats."""
    exact = VehicleWarning(3, 'passing', 'WARN', 0.1 + 0.2, 1234567.891, 80.0, 60.0, 1 / 3,
                           -2 / 3, 1e-7, 12.345678901, 7)
    [decoded] = decode_warnings(over_the_wire(warnings_to_diagnostics([exact], header())))
    assert (decoded.x, decoded.y) == (0.1 + 0.2, 1234567.891)
    assert decoded.extra['vx'] == 1 / 3 and decoded.extra['vy'] == -2 / 3
    assert decoded.extra['scale_rate'] == 1e-7 and decoded.extra['ttc_s'] == 12.345678901
    ego = decode_ego_motion(ego_motion_to_diagnostics(ego_result(confidence=1 / 3,
                                                                 median_magnitude=33.8000001),
                                                      header()))
    assert (ego.confidence, ego.median_magnitude) == (1 / 3, 33.8000001)


@pytest.mark.parametrize('fmt', ['16UC1; compressedDepth png', '32FC1; compressedDepth png',
                                 'compressedDepth'])
def test_compressed_depth_images_are_refused_even_when_their_png_decodes(fmt):
    """
    Compressed depth images are refused even when their PNG decodes.

    compressedDepth carries depth, not a camera image: refused by its format, even with a
    payload that is a plain 16-bit PNG.
    """
    from types import SimpleNamespace
    ok, png = cv2.imencode('.png', ramp(40, 50, 29).astype(np.uint16))
    assert ok
    with pytest.raises(MessageError, match='unsupported compressed format'):
        compressed_to_array(SimpleNamespace(format=fmt, data=png.tobytes()))


def test_marker_label_sits_above_its_box_and_the_outline_is_a_thin_line():
    """
    Marker label sits above its box and the outline is a thin line.

    At 1 px = 1 cm: the label starts at the box's left edge, above its top by less than
    its own text height (so it reads as the box's); the LINE_STRIP outline is a few px wide.
    """
    from syba_ros.conversions.markers import MARKER_METRES_PER_PIXEL as scale
    from visualization_msgs.msg import Marker

    markers = warnings_to_markers([vehicle()]).markers
    [box] = [m for m in markers if m.type == Marker.LINE_STRIP]
    [label] = [m for m in markers if m.type == Marker.TEXT_VIEW_FACING]
    top = min(p.y for p in box.points)
    assert top == pytest.approx(150.5 * scale)
    assert label.pose.position.x == pytest.approx(100.0 * scale)
    assert top - label.scale.z < label.pose.position.y < top
    assert 0 < box.scale.x <= 4 * scale


@pytest.mark.parametrize('lifetime_s, sec, nanosec', [(0.5, 0, 500_000_000),
                                                      (1.25, 1, 250_000_000), (2.0, 2, 0)])
def test_markers_live_for_their_lifetime_fractions_included(lifetime_s, sec, nanosec):
    """
    Markers live for their lifetime fractions included.

    Box and label last lifetime_s (0.5 s by default, as documented), not its whole seconds:
    a lifetime of 0 would make them last forever in RViz.
    """
    markers = over_the_wire(warnings_to_markers([vehicle()], header(), lifetime_s)).markers[1:]
    assert [(m.lifetime.sec, m.lifetime.nanosec) for m in markers] == [(sec, nanosec)] * 2
    default = warnings_to_markers([vehicle()]).markers[1]
    assert (default.lifetime.sec, default.lifetime.nanosec) == (0, 500_000_000)
