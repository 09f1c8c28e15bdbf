"""The Flatbush graph for full ROS 2 installs (ros2 launch ttcx_sim_bridge flatbush.launch.py).

Mirrors graphs/flatbush.yaml, which the script launcher (scripts/ttcx_launch.py) starts on
machines without ros2 launch. Not exercised on the PyPI-wheel machines (no launch package there).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    def cfg(pkg, name):
        return os.path.join(get_package_share_directory(pkg), 'config', name)

    scenario = LaunchConfiguration('scenario')
    seed = LaunchConfiguration('seed')
    cameras = ['1', '2', '3', '4', '5', '6']
    sim_time = {'use_sim_time': True}  # the bridge publishes /clock; everything else follows it
    actions = [
        DeclareLaunchArgument('scenario', default_value='flatbush',
                              description='shipped scenario name, network YAML or .sumocfg'),
        DeclareLaunchArgument('seed', default_value='0', description='run seed'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description='lockstep (reproducible) or free_run'),
        DeclareLaunchArgument('policy', default_value='picol',
                              description='picol | static | round_robin | uniform | greedy'),
        DeclareLaunchArgument('task', default_value='network',
                              description='picol loss: network | route | link'),
        DeclareLaunchArgument('epsilon', default_value='0.0', description='picol exploration'),
        Node(package='ttcx_sim_bridge', executable='sumo_bridge', name='sumo_bridge',
             parameters=[cfg('ttcx_sim_bridge', 'sumo_bridge.yaml'),
                         {'scenario': scenario, 'seed': seed,
                          'mode': LaunchConfiguration('mode'), 'min_truth_subscribers': 1}],
             on_exit=Shutdown()),
        Node(package='ttcx_predictor', executable='predictor_node', name='predictor',
             parameters=[cfg('ttcx_predictor', 'predictor.yaml'), sim_time]),
        Node(package='ttcx_sim_bridge', executable='monitor', name='monitor',
             parameters=[{'output_dir': 'runs/latest', 'use_sim_time': True}]),
        Node(package='ttcx_controller', executable='route_planner', name='route_planner',
             parameters=[sim_time]),
    ]
    actions += [Node(package='ttcx_controller', executable='controller_node',
                     name=f'controller_{c}',
                     parameters=[cfg('ttcx_controller', 'controller.yaml'),
                                 {'camera_id': c, 'seed': seed,
                                  'policy': LaunchConfiguration('policy'),
                                  'task': LaunchConfiguration('task'),
                                  'epsilon': LaunchConfiguration('epsilon')}, sim_time])
                for c in cameras]
    return LaunchDescription(actions)
