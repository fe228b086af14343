"""
Conversions between ROS messages and numpy arrays or core types, one module per message kind.

Decoders read rclpy messages and rosbags' deserialised dataclasses alike (duck-typed, so the
nodes and the bag reader share them) and raise ``MessageError`` with a one-line reason, while
builders import the message classes lazily and nothing here imports rclpy, so the command line
works without a ROS graph. See docs/architecture.md, "Layers", and docs/ros_interface.md.
"""
