"""
The node executables, one module each; NODES names them in graph order.

See docs/ros_interface.md, "Topics".
"""
NODES = ('feature_matcher', 'ego_motion', 'surround_monitor')
