"""
The QoS profiles of the syba_ros topics, in one place so publishers and subscribers agree.

See docs/ros_interface.md, "Topics".
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)

# Camera input: best effort, keep last 5; it matches reliable and best-effort camera drivers and
# bag players alike.
SENSOR = qos_profile_sensor_data
# Everything syba_ros publishes, reliable, keep last 10: a reliable publisher serves both
# reliable and best-effort subscribers, and warnings must not be lost. The nodes' own
# subscriptions to derived topics use it too, so no motion field is dropped.
RESULTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
PROFILES = {'sensor': SENSOR, 'reliable': RESULTS}


def profile(name: str, depth: int = None) -> QoSProfile:
    """Return the profile 'sensor' or 'reliable', optionally with another history depth."""
    if name not in PROFILES:
        raise ValueError(f'unknown QoS profile {name!r} (one of {", ".join(PROFILES)})')
    base = PROFILES[name]
    return base if depth is None else QoSProfile(history=base.history, depth=depth,
                                                 reliability=base.reliability,
                                                 durability=base.durability)
