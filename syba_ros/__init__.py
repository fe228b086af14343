"""syba_ros: SYBA sparse motion fields, ego-motion and vehicle surrounding monitoring for ROS 2."""
__version__ = '0.1.0'
