"""
Decoding API for ADAS nodes that consume syba_ros topics: plain dataclasses, no core needed.

Each function raises ``DecodeError`` (a ValueError) naming what it could not parse. See
docs/ros_interface.md, "Decoding API for other nodes".
"""
from dataclasses import dataclass, field
import math
from typing import Optional

from ..conversions.diagnostics import (EGO_MOTION_STATUS, LEVELS, WARNING_STATUS_PREFIX,
                                       WARNING_VALUES)
from ..conversions.field_cloud import read_motion_field_cloud
from ..conversions.stamps import stamp_ns
from ..errors import MessageError

_LEVEL_NAMES = {code: name for name, code in LEVELS.items()}
# what every producer of ego_motion sends; the camera model's values are read when present
TABLE1_VALUES = ('confidence', 'left_peak_deg', 'right_peak_deg', 'n_left', 'n_right',
                 'n_moving', 'n_vectors', 'median_magnitude', 'abrupt', 'abrupt_reason')
MODEL_FLOATS = ('yaw_px', 'pitch_px', 'yaw_deg_s', 'pitch_deg_s', 'roll_deg_s', 'foe_x', 'foe_y',
                'expansion_rate', 'time_to_contact_s', 'noise_px', 'z_expansion')
MODEL_COUNTS = ('inliers', 'baseline_frames')
MODEL_FLAGS = ('calibrated', 'repeated_frame')


class DecodeError(ValueError):
    """A message that is not what the topic's contract says, with the reason."""


@dataclass(frozen=True)
class DecodedMotionField:
    stamp_ns: int  # the current image's stamp
    frame_id: str
    field: object  # syba_ros.core.motion_field.MotionField (x, y current; displacement; size)
    previous_stamp_ns: Optional[int] = None  # the frame it starts from (None: not said)


NAN = float('nan')


@dataclass(frozen=True)
class DecodedEgoMotion:
    stamp_ns: int
    motion: str  # pan_left, pan_right, approaching, receding, stationary, uncertain
    level: str  # 'OK', or 'WARN' on abrupt motion
    confidence: float
    left_peak_deg: float  # nan when the half had too few moving vectors
    right_peak_deg: float
    n_left: int
    n_right: int
    n_moving: int
    n_vectors: int
    median_magnitude: float
    abrupt: bool
    abrupt_reason: str
    # the camera-motion model (nan, or the defaults, from a producer that does not say)
    method: str = ''
    yaw_px: float = NAN  # per frame, px (> 0: turning right)
    pitch_px: float = NAN
    yaw_deg_s: float = NAN  # nan without intrinsics
    pitch_deg_s: float = NAN
    roll_deg_s: float = NAN
    foe_x: float = NAN
    foe_y: float = NAN
    expansion_rate: float = NAN  # 1/frame
    time_to_contact_s: float = NAN
    noise_px: float = NAN
    inliers: int = 0
    z_expansion: float = NAN
    calibrated: bool = False
    baseline_frames: int = 1
    repeated_frame: bool = False


@dataclass(frozen=True)
class DecodedWarning:
    stamp_ns: int
    track_id: int
    event: str  # passing, changing_lane, approaching_from_behind, slowing_ahead, moving_vehicle
    level: str  # 'WARN' or 'ERROR'
    x: float  # box top-left and size in the image, px
    y: float
    width: float
    height: float
    extra: dict = field(default_factory=dict)  # the other values (vx, vy, scale_rate, ttc_s, age)


def decode_motion_field(msg) -> DecodedMotionField:
    """
    Return the DecodedMotionField of a `motion_field` PointCloud2.

    Like every decoder here it takes the rclpy message or a rosbags-deserialised one (fields
    are read by name).
    """
    try:
        motion, previous = read_motion_field_cloud(msg)
    except (MessageError, ValueError, AttributeError, TypeError) as error:
        raise DecodeError(f'not a motion_field cloud: {error}') from None
    return DecodedMotionField(stamp_ns(msg.header.stamp), str(msg.header.frame_id), motion,
                              previous)


def _level(status) -> str:
    level = bytes(status.level) if not isinstance(status.level, int) else bytes([status.level])
    if level not in _LEVEL_NAMES:
        raise DecodeError(f'status {status.name!r} has unknown level {status.level!r}')
    return _LEVEL_NAMES[level]


def _values(status, required) -> dict:
    values = {kv.key: kv.value for kv in status.values}
    missing = [key for key in required if key not in values]
    if missing:
        raise DecodeError(f'status {status.name!r} lacks values {", ".join(missing)}')
    return values


def _number(values, key, kind, status):
    try:
        return kind(float(values[key])) if kind is int else kind(values[key])
    except (ValueError, OverflowError):  # int('inf') overflows
        raise DecodeError(f'status {status.name!r}: {key}={values[key]!r} is not a '
                          f'number') from None


def decode_ego_motion(msg) -> DecodedEgoMotion:
    """Return the DecodedEgoMotion of an `ego_motion` DiagnosticArray."""
    statuses = [s for s in msg.status if s.name == EGO_MOTION_STATUS]
    if len(statuses) != 1:
        raise DecodeError(f'expected one {EGO_MOTION_STATUS!r} status, got {len(statuses)} '
                          f'(of {len(msg.status)})')
    status = statuses[0]
    values = _values(status, TABLE1_VALUES)
    floats = {key: _number(values, key, float, status)
              for key in ('confidence', 'left_peak_deg', 'right_peak_deg', 'median_magnitude')}
    counts = {key: _number(values, key, int, status)
              for key in ('n_left', 'n_right', 'n_moving', 'n_vectors')}
    model = {key: _number(values, key, float, status) for key in MODEL_FLOATS if key in values}
    model.update({key: _number(values, key, int, status) for key in MODEL_COUNTS
                  if key in values})
    model.update({key: values[key] == 'true' for key in MODEL_FLAGS if key in values})
    if 'method' in values:
        model['method'] = values['method']
    return DecodedEgoMotion(stamp_ns(msg.header.stamp), str(status.message), _level(status),
                            abrupt=values['abrupt'] == 'true',
                            abrupt_reason=values['abrupt_reason'], **floats, **counts, **model)


def decode_warnings(msg) -> list:
    """
    Return the [DecodedWarning] of a `warnings` DiagnosticArray.

    The list is empty when no vehicle is warned about.
    """
    stamp = stamp_ns(msg.header.stamp)
    warnings = []
    for status in msg.status:
        if not status.name.startswith(WARNING_STATUS_PREFIX):
            raise DecodeError(f'status {status.name!r} is not a {WARNING_STATUS_PREFIX}<id> '
                              f'warning')
        values = _values(status, WARNING_VALUES[:5])
        box = {key: _number(values, key, float, status) for key in ('x', 'y', 'width', 'height')}
        if not all(math.isfinite(v) for v in box.values()):
            raise DecodeError(f'status {status.name!r} has a non-finite box')
        extra = {key: _number(values, key, float, status) for key in WARNING_VALUES[5:]
                 if key in values}
        warnings.append(DecodedWarning(stamp, _number(values, 'track_id', int, status),
                                       str(status.message), _level(status), extra=extra, **box))
    return warnings
