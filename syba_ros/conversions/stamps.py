"""
Message stamps as integer nanoseconds.

See docs/ros_interface.md, "Topics" (outputs carry the camera image's header).
"""


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time (rclpy or rosbags) as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
