"""The dashboard alone on a full ROS 2 install (the graphs start it themselves).

    ros2 launch ttcx_dashboard dashboard.launch.py port:=8765 token_file:=/etc/ttcx/token
    ros2 launch ttcx_dashboard dashboard.launch.py foxglove_port:=8766   # + the Foxglove app
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    params_file = os.path.join(get_package_share_directory('ttcx_dashboard'), 'config',
                               'dashboard.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('host', default_value='127.0.0.1',
                              description='address to listen on'),
        DeclareLaunchArgument('port', default_value='8765', description='TCP port'),
        DeclareLaunchArgument('token_file', default_value='',
                              description="operator's token file; empty = read-only"),
        DeclareLaunchArgument('foxglove_port', default_value='-1',
                              description='Foxglove WebSocket server port; -1 = off'),
        Node(package='ttcx_dashboard', executable='dashboard', name='dashboard',
             output='screen',
             parameters=[params_file,
                         {'host': ParameterValue(LaunchConfiguration('host'), value_type=str),
                          'port': ParameterValue(LaunchConfiguration('port'), value_type=int),
                          'token_file': ParameterValue(LaunchConfiguration('token_file'),
                                                       value_type=str),
                          'foxglove_port': ParameterValue(LaunchConfiguration('foxglove_port'),
                                                          value_type=int)}]),
    ])
