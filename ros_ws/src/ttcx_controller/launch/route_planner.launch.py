"""The route planner for a full ROS 2 install (plan_route service; trip mode with an origin and a
destination).

    ros2 launch ttcx_controller route_planner.launch.py trip_origin:=12 trip_destination:=8

Its defaults are config/route_planner.yaml's (tests/test_launch_files.py checks them).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetParameter
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    params_file = os.path.join(get_package_share_directory('ttcx_controller'), 'config',
                               'route_planner.yaml')
    # name, default, description, type (a node id "12" stays a string, 300 becomes 300.0)
    args = [('trip_origin', '', 'trip mode: origin node ("" = service only)', str),
            ('trip_destination', '', 'trip mode: destination node', str),
            ('trip_start_min', '290.0', 'trip mode: departure, minute of the day', float)]
    return LaunchDescription([
        *[DeclareLaunchArgument(n, default_value=v, description=d) for n, v, d, _ in args],
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock from the simulator'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_controller', executable='route_planner', name='route_planner',
             output='screen',
             parameters=[params_file,
                         {n: ParameterValue(LaunchConfiguration(n), value_type=t)
                          for n, _, _, t in args}]),
    ])
