"""
Property-based fuzzing of every message decoder and of the core entry points.

Messages are duck-typed stand-ins (SimpleNamespace) with the field types rclpy and rosbags
deliver but arbitrary values: random shapes, dtypes, encodings, steps, lengths, field layouts,
NaN/inf, corrupt and truncated JPEG/PNG. The only allowed failure is the documented one: a
``MessageError`` / ``DecodeError`` (both ValueError) from decoders, a ValueError from the core.
Anything else (IndexError, OverflowError, TypeError, a crash) is a bug: the node would count it
and carry on, but a library user of the decoding API would not. Budgets keep the file < 90 s.
"""
from types import SimpleNamespace as Msg
import warnings

import cv2
from hypothesis import given, HealthCheck, settings, strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest
from syba_ros.conversions.diagnostics import EGO_MOTION_STATUS, EGO_MOTION_VALUES, WARNING_VALUES
from syba_ros.conversions.field_cloud import cloud_to_motion_field, MOTION_FIELD_DTYPE
from syba_ros.conversions.image import (COMPRESSED_FORMATS, compressed_to_array, IMAGE_ENCODINGS,
                                        image_to_array, MIN_IMAGE_SIDE)
from syba_ros.conversions.pointcloud import array_to_cloud, cloud_to_array, NUMPY_TO_POINTFIELD
from syba_ros.core.depth import DepthConfig, estimate_depth
from syba_ros.core.descriptor import describe, DESCRIPTOR_LENGTH
from syba_ros.core.ego_motion import classify, EgoMotionClassifier, EgoMotionConfig
from syba_ros.core.field_estimator import FieldConfig, MotionFieldEstimator
from syba_ros.core.matcher import match, MatchConfig
from syba_ros.core.monitor import SurroundMonitor
from syba_ros.core.motion_field import MotionField
from syba_ros.errors import MessageError
from syba_ros.ros.decoding import (decode_ego_motion, decode_motion_field, decode_warnings,
                                   DecodeError)

FAST = settings(max_examples=1000, deadline=None, suppress_health_check=list(HealthCheck))
SLOW = settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
DOCUMENTED = (MessageError, ValueError)

pytestmark = pytest.mark.filterwarnings('ignore::RuntimeWarning')  # NaN casts are expected


def survives(call, *args, **kwargs):
    """Return the call's result, or None when it raised a documented error."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RuntimeWarning)
            return call(*args, **kwargs)
    except DOCUMENTED:
        return None


header = st.builds(lambda s, n, f: Msg(stamp=Msg(sec=s, nanosec=n), frame_id=f),
                   st.integers(0, 2**31 - 1), st.integers(0, 999_999_999), st.text(max_size=8))
text = st.text(max_size=12)
any_float = st.floats(allow_nan=True, allow_infinity=True, width=32)


# --- Image -----------------------------------------------------------------------------------

@st.composite
def images(draw):
    encoding = draw(st.sampled_from(list(IMAGE_ENCODINGS) + ['MONO8', 'bgr16', '32FC1', 'yuv422',
                                                             '']) | text)
    height, width = draw(st.integers(-2, 70)), draw(st.integers(-2, 70))
    channels, dtype, _ = IMAGE_ENCODINGS.get(encoding.lower(), (1, np.uint8, None))
    row = max(width, 0) * channels * np.dtype(dtype).itemsize
    step = draw(st.sampled_from([row, row + 3, row - 1, 0, -row]) | st.integers(-10, 600))
    size = max(height, 0) * max(step, 0)
    length = draw(st.sampled_from([size, size - 1, size + 5, 0]) | st.integers(0, 3000))
    data = draw(st.binary(min_size=max(length, 0), max_size=max(length, 0)))
    return Msg(header=draw(header), height=height, width=width, encoding=encoding,
               is_bigendian=draw(st.booleans()), step=step,
               data=draw(st.sampled_from([bytes, bytearray, memoryview]))(data))


@FAST
@given(images())
@pytest.mark.slow
def test_image_to_array_returns_an_image_or_a_message_error(msg):
    image = survives(image_to_array, msg)
    if image is not None:
        assert image.shape[:2] == (msg.height, msg.width)
        assert image.ndim == 2 or image.shape[2] == 3
        assert min(image.shape[:2]) >= MIN_IMAGE_SIDE


# --- CompressedImage -------------------------------------------------------------------------

def _encoded(kind, shape, seed):
    array = np.random.default_rng(seed).integers(0, 256, shape, np.uint8)
    return cv2.imencode('.png' if kind == 'png' else '.jpg', array)[1].tobytes()


@st.composite
def compressed_images(draw):
    fmt = draw(st.sampled_from(list(COMPRESSED_FORMATS) + ['bgr8; jpeg compressed bgr8',
                                                           'png; compressedDepth', 'tiff', ''])
               | text)
    kind = draw(st.sampled_from(['jpeg', 'png']))
    shape = draw(st.tuples(st.integers(1, 64), st.integers(1, 64))
                 .flatmap(lambda hw: st.sampled_from([hw, hw + (3,), hw + (4,)])))
    data = _encoded(kind, shape, draw(st.integers(0, 99)))
    damage = draw(st.sampled_from(['none', 'truncate', 'flip', 'garbage', 'empty']))
    if damage == 'truncate':
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif damage == 'flip':
        at = draw(st.integers(0, len(data) - 1))
        data = data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1:]
    elif damage == 'garbage':
        data = draw(st.binary(max_size=400))
    elif damage == 'empty':
        data = b''
    return Msg(header=draw(header), format=fmt, data=data)


@FAST
@given(compressed_images())
@pytest.mark.slow
def test_compressed_to_array_returns_an_image_or_a_message_error(msg):
    image = survives(compressed_to_array, msg)
    if image is not None:
        assert image.ndim == 2 or image.shape[2] == 3
        assert min(image.shape[:2]) >= MIN_IMAGE_SIDE


# --- PointCloud2 -----------------------------------------------------------------------------

point_field = st.builds(lambda name, offset, datatype, count: Msg(name=name, offset=offset,
                                                                  datatype=datatype,
                                                                  count=count),
                        st.sampled_from(list(MOTION_FIELD_DTYPE.names) + ['z', '']) | text,
                        st.integers(-4, 40), st.integers(0, 9), st.sampled_from([1, 1, 1, 0, 2]))


@st.composite
def motion_field_layout(draw):
    """Return the real layout (maybe with fields dropped or retyped), filled with any values."""
    names = [n for n in MOTION_FIELD_DTYPE.names if n in 'xyuv' and draw(st.integers(0, 9))
             or draw(st.booleans())]
    sizes = ['<u2', '<i2', '<i1', '<f8', '<f4']
    dtype = np.dtype([(n, draw(st.sampled_from(sizes if n.startswith('image_') else
                                               ['<f4', '<f8', '<i2', '<u2'])))
                      for n in names])
    count = draw(st.integers(0, 40))
    points = np.zeros(count, dtype)
    for name in names:
        special = [np.nan, np.inf, -np.inf] if draw(st.integers(0, 4)) == 0 else [0.0, 65535.0]
        column = draw(hnp.arrays(np.float64, count, elements=st.floats(-2000, 2000)
                                 | st.sampled_from(special)))
        with np.errstate(invalid='ignore', over='ignore'):
            points[name] = column.astype(dtype[name])
    return points


@st.composite
def clouds(draw):
    if draw(st.booleans()):
        points = draw(motion_field_layout())
        fields = [Msg(name=n, offset=points.dtype.fields[n][1], count=1,
                      datatype=NUMPY_TO_POINTFIELD[
                          points.dtype.fields[n][0].newbyteorder('=')])
                  for n in points.dtype.names]
        step, width, data = points.dtype.itemsize, len(points), points.tobytes()
        damage = draw(st.sampled_from(['none', 'none', 'step', 'short', 'width']))
        if damage == 'step':
            step = draw(st.integers(-2, 40))
        elif damage == 'short':
            data = data[:draw(st.integers(0, max(len(data) - 1, 0)))]
        elif damage == 'width':
            width = draw(st.integers(-3, 100))
    else:
        fields = draw(st.lists(point_field, max_size=9))
        step, width = draw(st.integers(-2, 40)), draw(st.integers(-3, 50))
        data = draw(st.binary(max_size=1200))
    height = draw(st.sampled_from([1, 1, 1, 0, 2, -1]))
    return Msg(header=draw(header), height=height, width=width, fields=fields,
               is_bigendian=draw(st.booleans()), point_step=step,
               row_step=draw(st.sampled_from([step * max(width, 0), 0, 7])), data=data,
               is_dense=True)


@FAST
@given(clouds())
@pytest.mark.slow
def test_cloud_decoders_return_points_or_a_message_error(msg):
    points = survives(cloud_to_array, msg)
    if points is not None:
        assert len(points) == max(msg.width, 0) * max(msg.height, 0) or msg.width * msg.height < 0
    field = survives(cloud_to_motion_field, msg, default_size=(64, 48))
    if field is not None:
        assert np.isfinite(field.cur_points).all() and np.isfinite(field.prev_points).all()
    try:
        decode_motion_field(msg)
    except DecodeError:
        pass


# --- DiagnosticArray -------------------------------------------------------------------------

number_text = st.sampled_from(['1', '-3', '2.5', 'nan', 'inf', '-inf', '1e400', 'true', 'x', '',
                               '0x10', '1_000']) | text
level = st.sampled_from([b'\x00', b'\x01', b'\x02', b'\x03', b'\x07']) | st.integers(0, 255)


@st.composite
def diagnostic_arrays(draw):
    keys = list(EGO_MOTION_VALUES + WARNING_VALUES)

    def status():
        name = draw(st.sampled_from([EGO_MOTION_STATUS, 'syba/vehicle/3',
                                     'syba/vehicle/', 'other']) | text)
        chosen = [k for k in keys if draw(st.integers(0, 5))] + draw(st.lists(text, max_size=2))
        values = [Msg(key=k, value=draw(number_text)) for k in chosen]
        return Msg(level=draw(level), name=name, message=draw(text), hardware_id='',
                   values=values)
    return Msg(header=draw(header), status=[status() for _ in range(draw(st.integers(0, 3)))])


@FAST
@given(diagnostic_arrays())
@pytest.mark.slow
def test_diagnostic_decoders_return_values_or_a_decode_error(msg):
    for decode in (decode_ego_motion, decode_warnings):
        try:
            decode(msg)
        except DecodeError:
            pass


# --- core entry points -----------------------------------------------------------------------

small_images = hnp.arrays(
    st.sampled_from([np.uint8, np.uint16, np.float32, np.int16, np.bool_]),
    hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=70))
points = hnp.arrays(np.float32, st.tuples(st.integers(0, 30), st.sampled_from([2, 2, 3])),
                    elements=any_float)


@SLOW
@given(small_images, points)
def test_describe_keeps_fitting_points_or_raises_value_error(gray, pts):
    described = survives(describe, gray, pts)
    if described is not None:
        assert described.descriptors.shape == (len(described), DESCRIPTOR_LENGTH)
        assert len(described) + described.dropped == pts.size // 2


descriptors = st.integers(0, 20).flatmap(lambda n: hnp.arrays(
    np.uint8, (n, DESCRIPTOR_LENGTH), elements=st.integers(0, 13)))


@SLOW
@given(descriptors, descriptors, st.floats(0, 100), st.booleans(), st.integers(0, 99))
def test_match_gives_valid_index_pairs(prev, cur, radius, with_points, seed):
    rng = np.random.default_rng(seed)
    prev_pts = rng.uniform(0, 200, (len(prev), 2)) if with_points else None
    cur_pts = rng.uniform(0, 200, (len(cur), 2)) if with_points else None
    result = survives(match, prev, cur, prev_pts, cur_pts, MatchConfig(search_radius=radius))
    if result is not None:
        assert ((result.prev_idx >= 0) & (result.prev_idx < len(prev))).all()
        assert ((result.cur_idx >= 0) & (result.cur_idx < len(cur))).all()
        assert (result.gap >= 0).all()


frames = hnp.arrays(st.sampled_from([np.uint8, np.uint16, np.float32, np.int8]),
                    st.tuples(st.integers(0, 64), st.integers(0, 64))
                    .flatmap(lambda hw: st.sampled_from([hw, hw + (1,), hw + (3,), hw + (4,),
                                                         hw + (2,), hw[:1]])))


@SLOW
@given(st.lists(frames, min_size=1, max_size=3))
def test_estimator_push_gives_a_field_or_none_or_value_error(stream):
    estimator = MotionFieldEstimator(FieldConfig(max_keypoints=200))
    for image in stream:
        field = survives(estimator.push, image)
        if field is not None:
            assert field.image_size == (image.shape[1], image.shape[0])


arrays = hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=2, max_side=6),
                    elements=any_float)


@FAST
@given(arrays, arrays, arrays, arrays)
@pytest.mark.slow
def test_motion_field_construction_checks_its_shapes(prev, cur, distance, gap):
    survives(MotionField, prev, cur, distance, gap)
    survives(MotionField.from_displacements, cur, prev, None, None, (10, 10))


@st.composite
def motion_fields(draw, finite=True):
    n = draw(st.integers(0, 60))
    elements = st.floats(-500, 1500, width=32) if finite else any_float
    cur = draw(hnp.arrays(np.float32, (n, 2), elements=elements))
    uv = draw(hnp.arrays(np.float32, (n, 2), elements=elements))
    size = draw(st.tuples(st.integers(-1, 400), st.integers(-1, 300)))
    return MotionField.from_displacements(cur, uv, np.zeros(n), np.zeros(n), size)


@FAST
@given(motion_fields(finite=False), st.integers(1, 5))
@pytest.mark.slow
def test_classifiers_take_any_field(field, smoothing):
    result = survives(classify, field)
    if result is not None:
        assert 0.0 <= result.confidence <= 1.0 or np.isnan(result.confidence)
    classifier = EgoMotionClassifier(EgoMotionConfig(smoothing_pairs=smoothing))
    for _ in range(4):
        survives(classifier.update, field)


@FAST
@given(motion_fields(), st.sampled_from([None, 0.1, 0.0]))
@pytest.mark.slow
def test_estimate_depth_gives_classes_of_the_image_size(field, period):
    result = survives(estimate_depth, field, DepthConfig(), period_s=period)
    if result is not None:
        assert result.classes.shape == field.image_size[::-1]


@SLOW
@given(frames, frames, motion_fields(), st.integers(0, 2**62))
@pytest.mark.slow
def test_surround_monitor_update_takes_any_pair(prev, image, field, stamp):
    monitor = SurroundMonitor()
    for offset in (0, 100_000_000):
        survives(monitor.update, prev, image, field, stamp + offset)


# --- bugs the fuzzing found, kept as regression tests ---------------------------------------

def _ego_status_array(**overrides):
    values = dict.fromkeys(EGO_MOTION_VALUES, '1') | overrides
    return Msg(header=Msg(stamp=Msg(sec=1, nanosec=0), frame_id=''), status=[
        Msg(level=b'\x00', name=EGO_MOTION_STATUS, message='pan_left',
            hardware_id='', values=[Msg(key=k, value=v) for k, v in values.items()])])


@pytest.mark.parametrize('value', ['inf', '-inf', '1e400'])
def test_infinite_counts_are_a_decode_error(value):
    with pytest.raises(DecodeError):
        decode_ego_motion(_ego_status_array(n_left=value))


@pytest.mark.parametrize('width', [np.inf, -5.0, 1e9, 0.5])
def test_cloud_image_size_must_be_a_plausible_size(width):
    dtype = np.dtype([(n, '<f4') for n in ('x', 'y', 'u', 'v', 'image_width', 'image_height')])
    points = np.zeros(3, dtype)
    points['image_width'], points['image_height'] = width, 100
    msg = array_to_cloud(points)
    with pytest.raises(MessageError):
        cloud_to_motion_field(msg)


@pytest.mark.parametrize('width, height, accepted', [(7680, 4320, True), (16384, 16384, False),
                                                     (16384, 2026, False), (16384, 2025, True)])
def test_a_claimed_image_size_is_at_most_8k_uhd_of_pixels(width, height, accepted):
    """
    A claimed image size is at most 8k uhd of pixels.

    One 36-byte point claiming 16384 x 16384 px made ego_motion build a 268 MB depth image
    (over 1 GB at its peak, 5 s); a camera image that large is refused the same way.
    """
    from types import SimpleNamespace

    dtype = np.dtype([(n, '<f4') for n in ('x', 'y', 'u', 'v', 'image_width', 'image_height')])
    points = np.zeros(1, dtype)
    points['image_width'], points['image_height'] = width, height
    image = SimpleNamespace(encoding='mono8', width=width, height=height, step=width,
                            is_bigendian=False, data=b'')
    if accepted:
        assert cloud_to_motion_field(array_to_cloud(points)).image_size == (width, height)
        with pytest.raises(MessageError, match='bytes'):  # past the size check: the data
            image_to_array(image)
    else:
        with pytest.raises(MessageError, match='pixels'):
            cloud_to_motion_field(array_to_cloud(points))
        with pytest.raises(MessageError, match='pixels'):
            image_to_array(image)


@pytest.mark.parametrize('shape, dtype', [((0, 0), np.uint8), ((0, 5, 3), np.uint8),
                                          ((0, 0), np.uint16), ((40, 40, 3), np.int8),
                                          ((40, 40, 4), np.int16)])
def test_unusable_images_are_a_value_error(shape, dtype):
    image = np.zeros(shape, dtype)
    with pytest.raises(ValueError):
        MotionFieldEstimator().push(image)
    with pytest.raises(ValueError):
        SurroundMonitor().update(image, image, MotionField.empty((0, 0)), 0)


@pytest.mark.parametrize('value', [np.nan, np.inf, -np.inf, 1e30])
def test_non_finite_points_do_not_fit(value):
    described = describe(np.zeros((40, 40), np.uint8), np.float32([[20, 20], [value, value]]))
    assert len(described) == 1 and described.dropped == 1
