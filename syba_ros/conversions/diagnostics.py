"""
diagnostic_msgs/DiagnosticArray builders.

The `ego_motion` and `warnings` topics and the nodes' health statuses. See docs/ros_interface.md,
"Topics".
"""
import numpy as np


EGO_MOTION_STATUS = 'syba/ego_motion'
WARNING_STATUS_PREFIX = 'syba/vehicle/'
EGO_MOTION_VALUES = ('method', 'confidence', 'yaw_px', 'pitch_px', 'yaw_deg_s', 'pitch_deg_s',
                     'roll_deg_s', 'foe_x', 'foe_y', 'expansion_rate', 'time_to_contact_s',
                     'noise_px', 'inliers', 'z_expansion', 'calibrated', 'baseline_frames',
                     'repeated_frame', 'left_peak_deg', 'right_peak_deg', 'n_left', 'n_right',
                     'n_moving', 'n_vectors', 'median_magnitude', 'abrupt', 'abrupt_reason')
WARNING_VALUES = ('track_id', 'x', 'y', 'width', 'height', 'vx', 'vy', 'scale_rate', 'ttc_s',
                  'age')
LEVELS = {'OK': b'\x00', 'WARN': b'\x01', 'ERROR': b'\x02', 'STALE': b'\x03'}


def _value_text(value) -> str:
    """Numbers as repr (exact round trip through float()); bools as true/false."""
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return '' if value is None else str(value)


def diagnostic_status(name, level, message, hardware_id, values):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    return DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=key, value=_value_text(value))
                                    for key, value in values])


def diagnostic_array(header, statuses):
    from diagnostic_msgs.msg import DiagnosticArray

    msg = DiagnosticArray(status=statuses)
    if header is not None:
        msg.header = header
    return msg


def ego_motion_values(result) -> list:
    """
    Return (key, value) of every EGO_MOTION_VALUES entry of an EgoMotionResult.

    The FOE is given as foe_x and foe_y, nan when there is none.
    """
    foe = result.foe if result.foe is not None else (float('nan'), float('nan'))
    extra = {'foe_x': foe[0], 'foe_y': foe[1]}
    return [(key, extra[key] if key in extra else getattr(result, key))
            for key in EGO_MOTION_VALUES]


def ego_motion_to_diagnostics(result, header=None):
    """
    Return the `ego_motion` DiagnosticArray of an EgoMotionResult.

    One status, WARN when the motion is abrupt.
    """
    frame_id = header.frame_id if header is not None else ''
    values = ego_motion_values(result)
    level = 'WARN' if result.abrupt else 'OK'
    return diagnostic_array(header, [diagnostic_status(EGO_MOTION_STATUS, level, result.motion,
                                                       frame_id, values)])


def warnings_to_diagnostics(warnings, header=None):
    """Return the `warnings` DiagnosticArray of VehicleWarnings: a status per warning (or none)."""
    frame_id = header.frame_id if header is not None else ''
    statuses = [diagnostic_status(f'{WARNING_STATUS_PREFIX}{w.track_id}', w.level, w.event,
                                  frame_id, [(key, getattr(w, key)) for key in WARNING_VALUES])
                for w in warnings]
    return diagnostic_array(header, statuses)
