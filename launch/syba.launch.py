"""ros2 launch syba_ros syba.launch.py [bag:=PATH] [rate:=1.0] [camera:=/camera/image_raw]
   [transport:=raw|compressed] [params_dir:=DIR] [use_sim_time:=false] [shm:=true]

The three nodes with their params files from the share directory (or params_dir), the camera
remapped onto `image` / `image/compressed`, and optionally `ros2 bag play` of a bag (with
--clock when use_sim_time is true). shm:=true loads the Fast DDS shared-memory profile that
keeps large raw images from being lost with best-effort QoS (see docs/ros_interface.md).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node

NODES = ('feature_matcher', 'ego_motion', 'surround_monitor')


def generate_launch_description():
    config = os.path.join(get_package_share_directory('syba_ros'), 'config')
    arg = LaunchConfiguration
    arguments = [
        DeclareLaunchArgument('bag', default_value='', description='rosbag2 to play (optional)'),
        DeclareLaunchArgument('rate', default_value='1.0', description='bag playback rate'),
        DeclareLaunchArgument('camera', default_value='/camera/image_raw',
                              description='raw camera topic'),
        DeclareLaunchArgument('camera_compressed', default_value=[arg('camera'), '/compressed'],
                              description='compressed camera topic'),
        DeclareLaunchArgument('transport', default_value='raw', choices=['raw', 'compressed'],
                              description='which camera topic the nodes take'),
        DeclareLaunchArgument('params_dir', default_value=config,
                              description='folder with <node>.yaml params files'),
        DeclareLaunchArgument('use_sim_time', default_value='false'),
        DeclareLaunchArgument('shm', default_value='true',
                              description='use the Fast DDS shared-memory profile'),
    ]
    shm = SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                                 os.path.join(config, 'fastdds_shm.xml'),
                                 condition=IfCondition(arg('shm')))
    nodes = []
    for name in NODES:
        takes_camera = name != 'ego_motion'
        overrides = {'use_sim_time': arg('use_sim_time')}
        if takes_camera:
            overrides['image_transport'] = arg('transport')
        nodes.append(Node(
            package='syba_ros', executable=name, name=name, output='screen',
            parameters=[PathJoinSubstitution([arg('params_dir'), name + '.yaml']), overrides],
            remappings=[('image', arg('camera')), ('image/compressed', arg('camera_compressed'))]
            if takes_camera else []))
    has_bag = ["'", arg('bag'), "' != ''"]
    play = ExecuteProcess(cmd=['ros2', 'bag', 'play', arg('bag'), '--rate', arg('rate')],
                          output='screen', condition=IfCondition(PythonExpression(
                              has_bag + [" and '", arg('use_sim_time'), "' != 'true'"])))
    play_with_clock = ExecuteProcess(
        cmd=['ros2', 'bag', 'play', arg('bag'), '--rate', arg('rate'), '--clock'],
        output='screen', condition=IfCondition(PythonExpression(
            has_bag + [" and '", arg('use_sim_time'), "' == 'true'"])))
    return LaunchDescription(arguments + [shm] + nodes + [play, play_with_clock])
