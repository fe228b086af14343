"""
syba_ros: SYBA sparse motion fields, ego-motion and vehicle surrounding monitoring for ROS 2.

See docs/architecture.md, "Layers".
"""
__version__ = '0.1.0'
