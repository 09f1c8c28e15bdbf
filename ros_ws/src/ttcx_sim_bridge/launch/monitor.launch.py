"""The run monitor for a full ROS 2 install: ros2 launch ttcx_sim_bridge monitor.launch.py"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetParameter


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('use_sim_time', default_value='true',
                              description='follow /clock from the simulator'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_sim_bridge', executable='monitor', name='monitor', output='screen',
             parameters=[os.path.join(get_package_share_directory('ttcx_sim_bridge'), 'config',
                                      'monitor.yaml')]),
    ])
