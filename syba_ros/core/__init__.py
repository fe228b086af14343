"""
The pure algorithms of syba_ros: numpy and OpenCV only, no ROS, no files, no printing.

See docs/architecture.md, "Layers".
"""
