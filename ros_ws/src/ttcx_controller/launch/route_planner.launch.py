"""The route planner for a full ROS 2 install (plan_route service; trip mode with an origin and a
destination).

    ros2 launch ttcx_controller route_planner.launch.py trip_origin:=12 trip_destination:=8
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetParameter


def generate_launch_description():
    args = [('trip_origin', '', 'trip mode: origin node ("" = service only)'),
            ('trip_destination', '', 'trip mode: destination node'),
            ('trip_start_min', '290.0', 'trip mode: departure, minute of the day')]
    return LaunchDescription([
        *[DeclareLaunchArgument(n, default_value=v, description=d) for n, v, d in args],
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock from the simulator'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_controller', executable='route_planner', name='route_planner',
             parameters=[{n: LaunchConfiguration(n) for n, _, _ in args}]),
    ])
