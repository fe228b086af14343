"""The QoS profiles of the syba_ros topics, in one place so publishers and subscribers agree.

Camera input uses sensor-data QoS (best effort, keep last 5): it matches reliable and best-effort
camera drivers and bag players alike. Everything syba_ros publishes is reliable, keep last 10:
a reliable publisher serves both reliable and best-effort subscribers, and warnings must not be
lost. Our own subscriptions to derived topics are reliable so no motion field is dropped.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

SENSOR = qos_profile_sensor_data
RESULTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
PROFILES = {'sensor': SENSOR, 'reliable': RESULTS}


def profile(name: str, depth: int = None) -> QoSProfile:
    """A named profile ('sensor' or 'reliable'), optionally with another history depth."""
    if name not in PROFILES:
        raise ValueError(f'unknown QoS profile {name!r} (one of {", ".join(PROFILES)})')
    base = PROFILES[name]
    return base if depth is None else QoSProfile(history=base.history, depth=depth,
                                                 reliability=base.reliability,
                                                 durability=base.durability)
