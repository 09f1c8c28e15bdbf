# Generated from graphs/onvif.yaml by ttcx_bringup.make_launch: do not edit;
# change the graph and regenerate (tests/test_launch_files.py fails when this file
# differs from what the graph gives):
#   python -m ttcx_bringup.make_launch graphs/onvif.yaml \
#       > ros_ws/src/ttcx_bringup/launch/onvif.launch.py
"""The onvif graph for full ROS 2 installs.

    ros2 launch ttcx_bringup onvif.launch.py [NAME:=VALUE ...]

real PTZ cameras over ONVIF, controllers on a timer. The same nodes and parameters as ``./ttcx
launch graphs/onvif.yaml`` starts with the script launcher.
"""

import os
import time

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from ttcx_core.names import ros_token
import yaml

# the graph's args and their defaults (a launch argument each)
DEFAULTS = {
    'scenario': 'flatbush',
    'cameras_file': '',
    'policy': 'picol',
    'task': 'network',
    'step_s': 0.0,
    'dwell_steps': 5,
    'dashboard_host': '127.0.0.1',
    'dashboard_port': 8765,
    'dashboard_token_file': '',
    'dashboard_foxglove_port': -1,
}
CAMERAS = ['1', '2', '3', '4', '5', '6']


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='flatbush', description=(
            'network the cameras belong to (shipped name or network YAML path)')),
        DeclareLaunchArgument('cameras_file', default_value='', description=(
            "the adapter's cameras file (address, user, password_env, presets)")),
        DeclareLaunchArgument('policy', default_value='picol', description=(
            'picol | static | round_robin | uniform | greedy')),
        DeclareLaunchArgument('task', default_value='network', description=(
            'picol/greedy loss: network | route | link')),
        DeclareLaunchArgument('step_s', default_value='0.0', description=(
            "control period [s]; 0 = the network's step")),
        DeclareLaunchArgument('dwell_steps', default_value='5', description=(
            'round_robin: steps per orientation')),
        DeclareLaunchArgument('dashboard_host', default_value='127.0.0.1', description=(
            'the live view (docs/dashboard.md): address to listen on')),
        DeclareLaunchArgument('dashboard_port', default_value='8765', description=(
            'its port (0 = any free one; a taken one falls back to a free one)')),
        DeclareLaunchArgument('dashboard_token_file', default_value='', description=(
            'operator actions with the token in this file; "" = read-only')),
        DeclareLaunchArgument('dashboard_foxglove_port', default_value='-1', description=(
            'Foxglove live connection on this port (-1 = off; 0 = any free)')),
        DeclareLaunchArgument('cameras', default_value='1,2,3,4,5,6', description=(
            'comma-separated camera ids; per-camera nodes start one per camera')),
        DeclareLaunchArgument('run_dir', default_value='', description=(
            'run folder (${run_dir} of the graph: policy files, the summary); "" = '
            'runs/launch-<time> under the working directory')),
        OpaqueFunction(function=_nodes),
    ])


def _args(context):
    """The graph's args from the launch arguments, typed as the script launcher types --arg."""
    a = {}
    for name, default in DEFAULTS.items():
        text = context.launch_configurations[name]
        value = text if isinstance(default, str) else yaml.safe_load(text) if text else ''
        if isinstance(default, float) and type(value) is int:
            value = float(value)
        if type(value) is not type(default):
            raise RuntimeError(f'{name}:={text}: {name} takes a {type(default).__name__}')
        a[name] = value
    run_dir = context.launch_configurations['run_dir'] or os.path.join(
        'runs', time.strftime('launch-%Y%m%d-%H%M%S'))
    a['run_dir'] = os.path.abspath(run_dir)
    return a


def _per_camera(text, cameras):
    """The cameras a per_camera string names: "all", none ("") or comma-separated ids."""
    text = str(text).strip()
    if text == 'all':
        return list(cameras)
    ids = [c.strip() for c in text.split(',') if c.strip()]
    bad = [c for c in ids if c not in cameras]
    if bad:
        raise RuntimeError(f'{text!r} names cameras {", ".join(bad)} that the run does not have '
                           f'({", ".join(cameras)})')
    return ids


def _config(package, name):
    """A graph's params entry <package>/<file>: share/<package>/config/<file>."""
    return os.path.join(get_package_share_directory(package), 'config', name)


def _graph_file(path):
    """Any other params entry: a path, relative to the installed graphs."""
    return os.path.join(get_package_share_directory('ttcx_bringup'), 'graphs', path)


def _params(values):
    """Strings stay strings (launch_ros would read a "1" as an integer)."""
    return {k: ParameterValue(v, value_type=str) if isinstance(v, str) else v
            for k, v in values.items()}


def _nodes(context):
    a = _args(context)
    cameras = [c.strip() for c in context.launch_configurations['cameras'].split(',')
               if c.strip()]
    nodes = []
    nodes.append(Node(
        package='ttcx_core', executable='network_node',
        name='network', output='screen',
        on_exit=Shutdown(),
        parameters=[
            _config('ttcx_core', 'network.yaml'),
            _params({
                'scenario': a['scenario'],
            }),
        ]))
    nodes.append(Node(
        package='ttcx_onvif', executable='onvif_adapter',
        name='onvif_adapter', output='screen',
        on_exit=Shutdown(),
        parameters=[
            _config('ttcx_onvif', 'onvif_adapter.yaml'),
            _params({
                'cameras_file': a['cameras_file'],
                'state_file': '{run_dir}/onvif_state.json'.format(**a),
            }),
        ]))
    nodes.append(Node(
        package='ttcx_predictor', executable='predictor_node',
        name='predictor', output='screen',
        parameters=[
            _config('ttcx_predictor', 'predictor.yaml'),
        ]))
    nodes.append(Node(
        package='ttcx_dashboard', executable='dashboard',
        name='dashboard', output='screen',
        parameters=[
            _config('ttcx_dashboard', 'dashboard.yaml'),
            _params({
                'host': a['dashboard_host'],
                'port': a['dashboard_port'],
                'token_file': a['dashboard_token_file'],
                'foxglove_port': a['dashboard_foxglove_port'],
            }),
        ]))
    for camera in cameras:
        c = dict(a, camera=camera, camera_name=ros_token(camera))
        nodes.append(Node(
            package='ttcx_controller', executable='controller_node',
            name='controller_{camera_name}'.format(**c), output='screen',
            parameters=[
                _config('ttcx_controller', 'controller.yaml'),
                _params({
                    'camera_id': c['camera'],
                    'policy': c['policy'],
                    'task': c['task'],
                    'trigger': 'timer',
                    'step_s': c['step_s'],
                    'dwell_steps': c['dwell_steps'],
                    'policy_file': '{run_dir}/policies/'.format(**c),
                }),
            ]))
    return nodes
