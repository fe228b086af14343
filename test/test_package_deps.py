"""
The package declares what its code imports, for rosdep and for pip.

package.xml and setup.py declare what the code imports: a ROS install (rosdep) and a pip
install each get every dependency, and a new import fails here until it is declared.
"""
import ast
import re
import sys

from conftest import REPO

# module -> (rosdep key in package.xml, pip requirement in setup.py); None: not from there
DEPENDENCIES = {
    'numpy': ('python3-numpy', 'numpy'),
    'cv2': ('python3-opencv', 'opencv-python-headless'),
    'yaml': ('python3-yaml', 'PyYAML'),  # the launch file (and rclpy's own needs)
    'rosbags': (None, 'rosbags'),  # no rosdep key: package.xml says to pip install it
    'rclpy': ('rclpy', 'ros-jazzy-rclpy'),
    'std_msgs': ('std_msgs', 'ros-jazzy-std-msgs'),
    'sensor_msgs': ('sensor_msgs', 'ros-jazzy-sensor-msgs'),
    'geometry_msgs': ('geometry_msgs', 'ros-jazzy-geometry-msgs'),
    'visualization_msgs': ('visualization_msgs', 'ros-jazzy-visualization-msgs'),
    'diagnostic_msgs': ('diagnostic_msgs', 'ros-jazzy-diagnostic-msgs'),
    'builtin_interfaces': ('builtin_interfaces', 'ros-jazzy-builtin-interfaces'),
    'rosgraph_msgs': ('rosgraph_msgs', 'ros-jazzy-rosgraph-msgs'),
    'rcl_interfaces': ('rcl_interfaces', 'ros-jazzy-rcl-interfaces'),
    'ament_index_python': ('ament_index_python', 'ros-jazzy-ament-index-python'),
    'launch': ('launch', None),  # not wheels: a ROS install only
    'launch_ros': ('launch_ros', None),
}


def imported_modules():
    found = set()
    for path in [*(REPO / 'syba_ros').rglob('*.py'), *(REPO / 'launch').glob('*.py')]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found.add(node.module.split('.')[0])
    return found - set(sys.stdlib_module_names) - {'syba_ros'}


def test_every_import_is_declared_for_rosdep_and_pip():
    package_xml = (REPO / 'package.xml').read_text()
    declared = set(re.findall(r'<exec_depend>([^<]+)</exec_depend>', package_xml))
    setup_py = (REPO / 'setup.py').read_text()
    modules = imported_modules()
    assert modules - DEPENDENCIES.keys() == set(), 'add the new imports to DEPENDENCIES'
    for module in sorted(modules):
        rosdep, pip = DEPENDENCIES[module]
        if rosdep:
            assert rosdep in declared, f'{module}: <exec_depend>{rosdep}</exec_depend> missing'
        if pip:
            assert f"'{pip}" in setup_py, f'{module}: {pip} missing from setup.py'
    assert 'rosbags' in package_xml  # the pip-only dependency is named for ROS users


def test_the_launch_file_s_player_is_declared():
    """The launch file runs `ros2 bag play` on mcap bags: ros2bag and its mcap storage."""
    assert "'ros2', 'bag', 'play'" in (REPO / 'launch' / 'syba.launch.py').read_text()
    package_xml = (REPO / 'package.xml').read_text()
    for package in ('ros2bag', 'rosbag2_storage_mcap'):
        assert f'<exec_depend>{package}</exec_depend>' in package_xml, package
