"""ROS 2 glue: message conversions, parameters, QoS and the decoding API. Nodes live in syba_ros.nodes."""
