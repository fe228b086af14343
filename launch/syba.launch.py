"""
The three nodes, and optionally `ros2 bag play` of a bag, started as `syba_ros launch` does.

    ros2 launch syba_ros syba.launch.py [bag:=PATH] [rate:=1.0] [camera:=TOPIC]
        [transport:=raw|compressed] [params_dir:=DIR] [use_sim_time:=false] [shm:=true]

See docs/ros_interface.md, "With a ROS 2 Jazzy install".
"""
import os
from types import SimpleNamespace

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, ExecuteProcess, LogInfo, OpaqueFunction,
                            SetEnvironmentVariable)
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from syba_ros.errors import InputError
from syba_ros.io.calibration import camera_info_topic_of
from syba_ros.nodes import NODES
from syba_ros.ros.node_setup import (bag_topics, camera_choice, node_settings, PLAY_DELAY_S,
                                     shm_profile)
import yaml

# ros2 launch cannot wait for the nodes' readers as `syba_ros launch` does: the player also
# waits for the nodes to start (about 0.4 s here) before the discovery delay
NODE_START_S = 1.0


def _parameter_true(text):
    """
    Return a boolean launch argument that becomes a ROS parameter, read as the nodes read it.

    As YAML reads it: true, True, yes, on, ...
    """
    return yaml.safe_load(text or 'false') is True


def _condition_true(text):
    """Return a boolean launch argument read as launch's IfCondition reads it: true/false, 1/0."""
    value = text.strip().lower()
    if value not in ('true', 'false', '1', '0'):
        raise RuntimeError(f'syba.launch.py: expected true, false, 1 or 0, got {text!r}')
    return value in ('true', '1')


def _setup(context):
    """
    Return the launch actions: the nodes, the shm profile and the player.

    The three nodes with their params files from the share directory (or params_dir), and
    optionally `ros2 bag play` of a bag (with --clock when use_sim_time is true), as
    `syba_ros launch` starts them: the camera topic and transport default to the bag's image
    topic and its message type (else /camera/image_raw, raw), and the player waits
    PLAY_DELAY_S after the nodes' start so the first frames are not lost to discovery.
    shm:=true loads the package's Fast DDS shared-memory profile (whatever params_dir is) that
    keeps large raw images from being lost with best-effort QoS, unless
    FASTRTPS_DEFAULT_PROFILES_FILE is already set.
    """
    def value(name):
        return LaunchConfiguration(name).perform(context)

    bag, params_dir = value('bag'), value('params_dir')
    use_sim_time = _parameter_true(value('use_sim_time'))
    actions = []
    choice = SimpleNamespace(bag=bag or None, topic=value('camera') or None,
                             transport=value('transport') or None)
    try:
        topic, transport = camera_choice(choice)
    except InputError as error:
        raise RuntimeError(f'syba.launch.py: {error}') from None
    except ImportError:  # rosbags (pip only) reads the bag's topics
        topic, transport = camera_choice(SimpleNamespace(**{**vars(choice), 'bag': None}))
        actions.append(LogInfo(msg='syba.launch.py: rosbags is not installed, so the camera '
                                   f'is {topic} ({transport}) from the arguments'))
    profile = shm_profile() if _condition_true(value('shm')) else None
    if profile:
        actions.append(SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE', str(profile)))
    for name in NODES:
        overrides, remaps = node_settings(name, topic, transport, use_sim_time)
        actions.append(Node(package='syba_ros', executable=name, name=name, output='screen',
                            parameters=[os.path.join(params_dir, name + '.yaml'), overrides],
                            remappings=remaps))
    if bag:
        try:
            topics = bag_topics(bag, topic)  # the camera and its camera_info
        except ImportError:
            topics = [topic, camera_info_topic_of(topic)]
        actions.append(ExecuteProcess(
            cmd=['ros2', 'bag', 'play', bag, '--rate', value('rate'), '--topics', *topics,
                 '--delay', str(NODE_START_S + PLAY_DELAY_S)]
            + (['--clock'] if use_sim_time else []), output='screen'))
    return actions


def generate_launch_description():
    config = os.path.join(get_package_share_directory('syba_ros'), 'config')
    return LaunchDescription([
        DeclareLaunchArgument('bag', default_value='', description='rosbag2 to play (optional)'),
        DeclareLaunchArgument('rate', default_value='1.0', description='bag playback rate'),
        DeclareLaunchArgument('camera', default_value='',
                              description="camera topic of the transport (default: the bag's "
                                          'image topic, else /camera/image_raw or its '
                                          '/compressed)'),
        DeclareLaunchArgument('transport', default_value='', choices=['', 'raw', 'compressed'],
                              description="camera transport (default: from the bag's message "
                                          'type, else raw)'),
        DeclareLaunchArgument('params_dir', default_value=config,
                              description='folder with <node>.yaml params files'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='nodes on /clock time; the player publishes it'),
        DeclareLaunchArgument('shm', default_value='true',
                              description='use the Fast DDS shared-memory profile'),
        OpaqueFunction(function=_setup),
    ])
