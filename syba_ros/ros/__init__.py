"""
ROS 2 runtime of the nodes and tools: rclpy lifecycle, parameters, QoS, health, camera input.

Also the decoding API for consumers; message conversions live in syba_ros.conversions. See
docs/architecture.md, "Files by responsibility".
"""
