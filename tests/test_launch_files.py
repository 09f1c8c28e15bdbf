"""The ros2 launch files never drift from the graph files: ttcx_bringup's launch files are what
``python -m ttcx_bringup.make_launch`` writes from graphs/*.yaml, byte for byte, and run on
stand-ins for launch / launch_ros (tests/helpers/fake_launch.py) they start the nodes and
parameters the script launcher resolves (``--dry-run``); each package's single-node launch file
starts its node with its config file and only parameters the node declares, at their defaults."""

from pathlib import Path
import shlex
import subprocess
import sys

from conftest import ROOT
from helpers import fake_launch
from helpers.node_params import config, declared, NODES, typed
import pytest
from ttcx_bringup.make_launch import generate
import yaml

SRC = ROOT / 'ros_ws/src'
LAUNCH_DIR = SRC / 'ttcx_bringup/launch'
GRAPHS = sorted((ROOT / 'graphs').glob('*.yaml'))
LAUNCHER = [sys.executable, str(ROOT / 'scripts/ttcx_launch.py')]
SINGLE = sorted(p for p in SRC.glob('*/launch/*.launch.py') if p.parent != LAUNCH_DIR)


def test_each_graph_launch_file_is_what_make_launch_writes_from_its_graph():
    assert sorted(p.name for p in LAUNCH_DIR.glob('*.launch.py')) == \
        sorted(f'{g.stem}.launch.py' for g in GRAPHS), 'one generated launch file per graph'
    for graph in GRAPHS:
        committed = (LAUNCH_DIR / f'{graph.stem}.launch.py').read_text()
        assert generate(graph) == committed, (
            f'{graph.stem}.launch.py is stale: python -m ttcx_bringup.make_launch '
            f'graphs/{graph.name} > ros_ws/src/ttcx_bringup/launch/{graph.stem}.launch.py')


def dry_run(graph: str, given: dict, run_dir: Path, env) -> dict:
    """{node: (package, executable, params files, parameters)} that the launcher resolves."""
    cmd = LAUNCHER + [str(ROOT / f'graphs/{graph}.yaml'), '--dry-run', '--log-dir', str(run_dir)]
    for k, v in given.items():
        cmd += ['--cameras', v] if k == 'cameras' else ['--arg', f'{k}={v}']
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    out = {}
    for line in r.stdout.splitlines():
        if '__node:=' not in line:  # a notice, e.g. a user's scenario's args
            continue
        words = shlex.split(line)
        nice = 0
        if words[0] == 'nice':  # nice -n N <command>
            nice, words = int(words[2]), words[3:]
        name = next(w.split(':=')[1] for w in words if w.startswith('__node:='))
        exe = Path(words[0])
        files = [Path(words[i + 1]) for i, w in enumerate(words) if w == '--params-file']
        mine = run_dir / 'params' / f'{name}.yaml'
        params = yaml.safe_load(mine.read_text())[name]['ros__parameters'] if mine in files \
            else {}
        out[name] = (exe.parent.name, exe.name, [f.resolve() for f in files if f != mine],
                     typed(params), nice)
    return out


def launched(graph: str, given: dict, run_dir: Path) -> dict:
    nodes = fake_launch.run(LAUNCH_DIR / f'{graph}.launch.py', run_dir=str(run_dir), **given)
    return {n.name: (n.package, n.executable, [f.resolve() for f in n.params_files],
                     typed(n.parameters), n.nice) for n in nodes}


CASES = {
    'flatbush': ('flatbush', {}),
    'flatbush-vision-and-args': ('flatbush', {
        'vision': '1,3', 'seed': '4', 'begin_min': '420', 'model': '', 'policy': 'round_robin',
        'epsilon': '0.3', 'cameras': '1,2,3'}),
    'flatbush-vision-all': ('flatbush', {'vision': 'all', 'render_fps': '2'}),
    'onvif': ('onvif', {}),
    'onvif-args': ('onvif', {'cameras_file': '/etc/ttcx/cameras.yaml', 'step_s': '30',
                             'dwell_steps': '3', 'cameras': '2,4'}),
}


@pytest.mark.parametrize('case', CASES)
def test_a_generated_launch_file_starts_the_nodes_and_parameters_the_launcher_resolves(
        case, ros_env, tmp_path):
    graph, given = CASES[case]
    want = dry_run(graph, given, tmp_path / 'launcher', ros_env)
    got = launched(graph, given, tmp_path / 'launcher')
    assert list(got) == list(want)  # the same nodes, in the same order
    for name in want:
        assert got[name] == want[name], name


def test_a_generated_launch_file_gives_a_users_scenario_what_the_launcher_gives(ros_env,
                                                                              tmp_path):
    """cameras_from and user_scenario_args: the cameras come from the user's .sumocfg, and the
    shipped forecaster (for Flatbush) is replaced by persistence, in both launchers."""
    from ttcx_sim_bridge.grid import make_grid
    cfg = make_grid(3, tmp_path / 'city', period=2.0, end_s=600.0)
    given = {'scenario': str(cfg), 'auto_cameras': '2'}
    want = dry_run('flatbush', given, tmp_path / 'launcher', ros_env)
    got = launched('flatbush', given, tmp_path / 'launcher')
    assert list(got) == list(want)
    for name in want:
        assert got[name] == want[name], name
    assert len([n for n in got if n.startswith('controller_')]) == 2
    assert got['predictor'][3][1]['model_path'] == ('str', '')  # persistence: no model for it


def test_a_generated_launch_file_refuses_what_the_launcher_refuses(ros_env, tmp_path):
    for given, says in (({'vision': '1,9'}, 'names cameras 9'), ({'seed': 'x'}, 'takes a int')):
        with pytest.raises(RuntimeError, match=says):
            launched('flatbush', given, tmp_path)
        arg = ['--arg', ','.join(f'{k}={v}' for k, v in given.items())]
        r = subprocess.run(LAUNCHER + [str(ROOT / 'graphs/flatbush.yaml'), '--dry-run',
                                       '--log-dir', str(tmp_path), *arg],
                           env=ros_env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, r.stdout + r.stderr


def test_every_node_has_a_single_node_launch_file():
    have = set()
    for path in SINGLE:
        description, _ = fake_launch.load(path)
        have |= {(e.package, e.executable) for e in description.entities
                 if isinstance(e, fake_launch.Node)}
    assert have == {(i.package, i.executable) for i in NODES.values()}


@pytest.mark.parametrize('path', SINGLE, ids=lambda p: p.name)
def test_a_single_node_launch_file_starts_its_node_with_its_config_file_and_defaults(path):
    description, _ = fake_launch.load(path)
    required = {e.name: '1' for e in description.entities
                if isinstance(e, fake_launch.DeclareLaunchArgument) and e.default_value is None}
    (node,) = fake_launch.run(path, **required)
    (name, info), = [(n, i) for n, i in NODES.items()
                     if (i.package, i.executable) == (node.package, node.executable)]
    assert path.parent.parent.name == info.package
    assert [(f.parent.name, f.name) for f in node.params_files] == [('config', info.config)]
    assert node.params_files[0].read_text() == info.config_path.read_text()
    key, defaults = config(info)
    assert key in (node.name, '/**')
    code = declared(info.source)
    for param, value in node.parameters.items():
        if param == 'use_sim_time':
            assert isinstance(value, bool)
            continue
        assert param in code, f'{node.name} declares no parameter {param}'
        assert typed(value)[0] == typed(code[param])[0], \
            f'{param}: {value!r} would be refused by a node that declares {code[param]!r}'
        if param in defaults and param not in required:  # a default restates the config
            assert typed(value) == typed(defaults[param]), param
    for param in required:  # a required argument reaches the node with the declared type
        assert typed(node.parameters[param])[0] == typed(code[param])[0]
