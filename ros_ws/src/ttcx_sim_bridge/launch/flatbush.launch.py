"""The Flatbush graph for full ROS 2 installs (ros2 launch ttcx_sim_bridge flatbush.launch.py).

Mirrors graphs/flatbush.yaml, which the script launcher (scripts/ttcx_launch.py) starts on
machines without ros2 launch. Not exercised on the PyPI-wheel machines (no launch package there).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetParameter


def generate_launch_description():
    def cfg(pkg, name):
        return os.path.join(get_package_share_directory(pkg), 'config', name)

    scenario = LaunchConfiguration('scenario')
    seed = LaunchConfiguration('seed')
    cameras = ['1', '2', '3', '4', '5', '6']
    actions = [
        DeclareLaunchArgument('scenario', default_value='flatbush',
                              description='shipped scenario name or network YAML path'),
        DeclareLaunchArgument('seed', default_value='0', description='run seed'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock from the simulator'),
        SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
        Node(package='ttcx_sim_bridge', executable='network_node', name='network',
             parameters=[cfg('ttcx_sim_bridge', 'network.yaml'), {'scenario': scenario}],
             respawn=True),
        Node(package='ttcx_predictor', executable='predictor_node', name='predictor',
             parameters=[cfg('ttcx_predictor', 'predictor.yaml')]),
    ]
    actions += [Node(package='ttcx_controller', executable='controller_node',
                     name=f'controller_{c}',
                     parameters=[cfg('ttcx_controller', 'controller.yaml'),
                                 {'camera_id': c, 'seed': seed}])
                for c in cameras]
    return LaunchDescription(actions)
