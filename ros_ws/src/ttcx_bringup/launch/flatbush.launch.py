# Generated from graphs/flatbush.yaml by ttcx_bringup.make_launch: do not edit;
# change the graph and regenerate (tests/test_launch_files.py fails when this file
# differs from what the graph gives):
#   python -m ttcx_bringup.make_launch graphs/flatbush.yaml \
#       > ros_ws/src/ttcx_bringup/launch/flatbush.launch.py
"""The flatbush graph for full ROS 2 installs.

    ros2 launch ttcx_bringup flatbush.launch.py [NAME:=VALUE ...]

Flatbush Avenue corridor, 6 pan-tilt cameras, SUMO twin in lockstep. The same nodes and parameters
as ``./ttcx launch graphs/flatbush.yaml`` starts with the script launcher.
"""

import json
import os
import subprocess
import time

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from ttcx_core.names import ros_token
import yaml

# the graph's args and their defaults (a launch argument each)
DEFAULTS = {
    'scenario': 'flatbush',
    'auto_cameras': 0,
    'cameras_file': '',
    'camera_placement': 'degree',
    'seed': 0,
    'begin_min': 0.0,
    'end_min': 1440.0,
    'mode': 'lockstep',
    'model': 'flatbush_stgp',
    'forecast_every': 5,
    'blind_after': -1,
    'incidents_file': '',
    'policy': 'picol',
    'task': 'network',
    'epsilon': 0.0,
    'gamma': 1.0,
    'forget': 0.0,
    'bonus': 0.0,
    'warmup_steps': 60,
    'origin': '',
    'destination': '',
    'trip_start_min': 290.0,
    'vision': '',
    'render_fps': 5.0,
    'dashboard_host': '127.0.0.1',
    'dashboard_port': 8765,
    'dashboard_token_file': '',
    'dashboard_foxglove_port': -1,
}
CAMERAS = []


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='flatbush', description=(
            "shipped scenario name, network YAML path, or a user's .sumocfg")),
        DeclareLaunchArgument('auto_cameras', default_value='0', description=(
            'a .sumocfg: place this many cameras (highest-degree junctions)')),
        DeclareLaunchArgument('cameras_file', default_value='', description=(
            "YAML with a cameras: mapping (instead of the scenario's / automatic)")),
        DeclareLaunchArgument('camera_placement', default_value='degree', description=(
            'auto_cameras: degree | busiest (most routed vehicles) | signals')),
        DeclareLaunchArgument('seed', default_value='0', description=(
            "run seed: demand, SUMO, and each camera's random stream")),
        DeclareLaunchArgument('begin_min', default_value='0.0', description=(
            'simulated start, minutes after midnight')),
        DeclareLaunchArgument('end_min', default_value='1440.0', description=(
            'simulated end (a whole day by default)')),
        DeclareLaunchArgument('mode', default_value='lockstep', description=(
            'lockstep | free_run')),
        DeclareLaunchArgument('model', default_value='flatbush_stgp', description=(
            'predictor: a shipped STGP model, a checkpoint path, or "" (persistence)')),
        DeclareLaunchArgument('forecast_every', default_value='5', description=(
            'predictor cycle in control steps (paper: 5; 1 = forecast every minute)')),
        DeclareLaunchArgument('blind_after', default_value='-1', description=(
            '>= 0: predictor-only baseline, observations discarded from this step')),
        DeclareLaunchArgument('incidents_file', default_value='', description=(
            'YAML with an incidents: list (lane closures), e.g. for the link task')),
        DeclareLaunchArgument('policy', default_value='picol', description=(
            'picol | lookahead | static | round_robin | uniform | greedy')),
        DeclareLaunchArgument('task', default_value='network', description=(
            'picol/greedy loss: network | route | link')),
        DeclareLaunchArgument('epsilon', default_value='0.0', description=(
            'picol exploration (paper: 0 network, 0.3 route and link)')),
        DeclareLaunchArgument('gamma', default_value='1.0', description=(
            'picol learning rate (paper: 1)')),
        DeclareLaunchArgument('forget', default_value='0.0', description=(
            "picol: discount of old log-weights (0 = the paper's PiCOL)")),
        DeclareLaunchArgument('bonus', default_value='0.0', description=(
            "lookahead: weight of a link's staleness (0 = expected capture only)")),
        DeclareLaunchArgument('warmup_steps', default_value='60', description=(
            'uniformly random steps before PiCOL takes over (paper: one hour)')),
        DeclareLaunchArgument('origin', default_value='', description=(
            'task=route: trip origin node (paper: 12)')),
        DeclareLaunchArgument('destination', default_value='', description=(
            'task=route: trip destination node (paper: 8)')),
        DeclareLaunchArgument('trip_start_min', default_value='290.0', description=(
            'route planner trip mode (origin/destination set): departure minute')),
        DeclareLaunchArgument('vision', default_value='', description=(
            'cameras observed by a detector node on rendered frames: "1,3", "all"')),
        DeclareLaunchArgument('render_fps', default_value='5.0', description=(
            'vision cameras: rendered frames per simulated second')),
        DeclareLaunchArgument('dashboard_host', default_value='127.0.0.1', description=(
            'the live view (docs/dashboard.md): address to listen on')),
        DeclareLaunchArgument('dashboard_port', default_value='8765', description=(
            'its port (0 = any free one; a taken one falls back to a free one)')),
        DeclareLaunchArgument('dashboard_token_file', default_value='', description=(
            'operator actions with the token in this file; "" = read-only')),
        DeclareLaunchArgument('dashboard_foxglove_port', default_value='-1', description=(
            'Foxglove live connection on this port (-1 = off; 0 = any free)')),
        DeclareLaunchArgument('cameras', default_value='', description=(
            'comma-separated camera ids; per-camera nodes start one per camera; "" = the ids '
            'the scenario loader gives (cameras_from)')),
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


def _cameras_from(a):
    """(camera ids, shipped scenario?, the scenario's own args) that the
    graph's cameras_from gives for these args."""
    pkg, name = 'ttcx_sim_bridge', 'scenario_cameras'
    exe = os.path.join(get_package_prefix(pkg), 'lib', pkg, name)
    args = [
        a['scenario'],
        '--cameras-file={cameras_file}'.format(**a),
        '--auto-cameras={auto_cameras}'.format(**a),
        '--placement={camera_placement}'.format(**a),
    ]
    r = subprocess.run([exe] + [str(x) for x in args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f'{exe}: {r.stderr.strip()}')
    answer = json.loads(r.stdout.strip().splitlines()[-1])
    return ([str(c) for c in answer['cameras']], bool(answer.get('shipped', True)),
            dict(answer.get('args') or {}))


def _nodes(context):
    a = _args(context)
    cameras = [c.strip() for c in context.launch_configurations['cameras'].split(',')
               if c.strip()]
    found, shipped, own = _cameras_from(a)
    cameras = cameras or found
    if not shipped:  # a user's scenario (user_scenario_args)
        own = {k: type(a[k])(v) for k, v in own.items() if k in DEFAULTS
               and isinstance(v, (int, float))
               and isinstance(DEFAULTS[k], (int, float))}
        for k, v in dict({'model': ''}, **own).items():
            if a[k] == DEFAULTS[k]:
                a[k] = v
    a['camera_ids'] = cameras
    nodes = []
    nodes.append(Node(
        package='ttcx_sim_bridge', executable='sumo_bridge',
        name='sumo_bridge', output='screen',
        on_exit=Shutdown(),
        parameters=[
            _config('ttcx_sim_bridge', 'sumo_bridge.yaml'),
            _params({
                'scenario': a['scenario'],
                'seed': a['seed'],
                'begin_min': a['begin_min'],
                'end_min': a['end_min'],
                'mode': a['mode'],
                'min_truth_subscribers': 1,
                'incidents_file': a['incidents_file'],
                'render_cameras': a['vision'],
                'render_fps': a['render_fps'],
                'snapshot_dir': '{run_dir}/bridge_state'.format(**a),
                'cameras_file': a['cameras_file'],
                'auto_cameras': a['auto_cameras'],
                'camera_placement': a['camera_placement'],
                'controllers': a['camera_ids'],
                'output_dir': '{run_dir}/sumo'.format(**a),
            }),
        ]))
    for camera in _per_camera(a['vision'], cameras):
        c = dict(a, camera=camera, camera_name=ros_token(camera))
        nodes.append(Node(
            package='ttcx_detector', executable='detector_node',
            name='detector_{camera_name}'.format(**c), output='screen',
            parameters=[
                _config('ttcx_detector', 'detector.yaml'),
                _params({
                    'camera_id': c['camera'],
                    'image_topic': '/ttcx/camera_{camera_name}/image'.format(**c),
                    'presets_from_twin': True,
                    'fps': c['render_fps'],
                    'origin_min': c['begin_min'],
                    'interval_s': 60.0,
                    'use_sim_time': True,
                }),
            ]))
    nodes.append(Node(
        package='ttcx_predictor', executable='predictor_node',
        name='predictor', output='screen',
        parameters=[
            _config('ttcx_predictor', 'predictor.yaml'),
            _params({
                'use_sim_time': True,
                'model_path': a['model'],
                'forecast_every': a['forecast_every'],
                'blind_after_step': a['blind_after'],
            }),
        ]))
    nodes.append(Node(
        package='ttcx_sim_bridge', executable='monitor',
        name='monitor', output='screen',
        parameters=[
            _config('ttcx_sim_bridge', 'monitor.yaml'),
            _params({
                'output_dir': a['run_dir'],
                'title': 'TTC-X on {scenario}, seed {seed}'.format(**a),
                'use_sim_time': True,
            }),
        ]))
    nodes.append(Node(
        package='ttcx_controller', executable='route_planner',
        name='route_planner', output='screen',
        parameters=[
            _config('ttcx_controller', 'route_planner.yaml'),
            _params({
                'trip_origin': a['origin'],
                'trip_destination': a['destination'],
                'trip_start_min': a['trip_start_min'],
                'use_sim_time': True,
            }),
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
                    'seed': c['seed'],
                    'use_sim_time': True,
                    'policy': c['policy'],
                    'task': c['task'],
                    'epsilon': c['epsilon'],
                    'gamma': c['gamma'],
                    'forget': c['forget'],
                    'bonus': c['bonus'],
                    'warmup_steps': c['warmup_steps'],
                    'origin': c['origin'],
                    'destination': c['destination'],
                    'policy_file': '{run_dir}/policies/'.format(**c),
                }),
            ]))
    return nodes
