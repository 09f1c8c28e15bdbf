"""The ONVIF adapter for real cameras on a full ROS 2 install.

    ros2 launch ttcx_onvif onvif_adapter.launch.py cameras_file:=/etc/ttcx/cameras.yaml
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetParameter
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    params_file = os.path.join(get_package_share_directory('ttcx_onvif'), 'config',
                               'onvif_adapter.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('cameras_file',
                              description='YAML with the cameras: mapping (address, username, '
                                          'password_env/password_file, profile, presets)'),
        DeclareLaunchArgument('set_tilt_service', default_value='/ttcx/set_tilt',
                              description='SetTilt service name the controllers call'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='stamp messages with /clock (moves are timed on the '
                                          'wall clock regardless)'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_onvif', executable='onvif_adapter', name='onvif_adapter',
             output='screen',
             parameters=[params_file,
                         {name: ParameterValue(LaunchConfiguration(name), value_type=str)
                          for name in ('cameras_file', 'set_tilt_service')}]),
    ])
