"""One controller node for a full ROS 2 install.

    ros2 launch ttcx_controller controller.launch.py camera_id:=1
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node, SetParameter


def generate_launch_description():
    camera_id = LaunchConfiguration('camera_id')
    params_file = os.path.join(get_package_share_directory('ttcx_controller'), 'config',
                               'controller.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('camera_id', description='camera this node serves'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock from the simulator'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_controller', executable='controller_node',
             name=PythonExpression(["'controller_' + '", camera_id, "'"]),
             parameters=[params_file, {'camera_id': camera_id}]),
    ])
