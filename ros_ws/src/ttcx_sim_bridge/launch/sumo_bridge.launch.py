"""The SUMO bridge for a full ROS 2 install: ros2 launch ttcx_sim_bridge sumo_bridge.launch.py

Its parameters are config/sumo_bridge.yaml's; it publishes /clock itself (no use_sim_time). The
whole Flatbush graph is ttcx_bringup's flatbush.launch.py, generated from graphs/flatbush.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription([
        Node(package='ttcx_sim_bridge', executable='sumo_bridge', name='sumo_bridge',
             output='screen',
             parameters=[os.path.join(get_package_share_directory('ttcx_sim_bridge'), 'config',
                                      'sumo_bridge.yaml')]),
    ])
