"""One detector node for a full ROS 2 install.

    ros2 launch ttcx_detector detector.launch.py camera_id:=1

Its parameters are config/detector.yaml's (tests/test_launch_files.py checks them); the whole
graph is ttcx_bringup's launch files, generated from graphs/*.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetParameter
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    camera_id = LaunchConfiguration('camera_id')
    params_file = os.path.join(get_package_share_directory('ttcx_detector'), 'config',
                               'detector.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('camera_id', description='camera this node serves'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock from the simulator'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_detector', executable='detector_node',
             name=['detector_', camera_id], output='screen',
             # a string: camera_id:=1 would otherwise reach the node as the integer 1
             parameters=[params_file, {'camera_id': ParameterValue(camera_id, value_type=str)}]),
    ])
