"""make_launch: write the ``ros2 launch`` file of a graph file, so that the two never drift.

    python -m ttcx_bringup.make_launch graphs/flatbush.yaml \\
        > ros_ws/src/ttcx_bringup/launch/flatbush.launch.py

The graph file (``graphs/*.yaml``, read by the script launcher ``ttcx_bringup.launcher``) is the
one description of a graph; the launch file for full ROS installs is generated from it and
committed (``tests/test_launch_files.py`` fails when regenerating gives other bytes). In the
generated file:

- every graph arg is a ``DeclareLaunchArgument`` with the graph's default and, as its
  description, the comment beside it in the graph file; the values are typed at launch time as
  the launcher types ``--arg`` (a float arg takes ``420``, an integer arg refuses ``x``);
- ``cameras`` (comma-separated ids, default the graph's list) plays ``--cameras``, and ``run_dir``
  (default ``runs/launch-<time>`` under the working directory) is the launcher's run folder,
  ``${run_dir}``;
- the nodes are built in an ``OpaqueFunction`` at launch time, so ``per_camera: true`` expands
  over the cameras and ``per_camera: "${vision}"`` over the ids that arg names (``all``; ``""``
  starts none), as the launcher does;
- ``required: true`` becomes ``on_exit=Shutdown()``, ``respawn`` / ``respawn_delay`` the Node's,
  ``nice: N`` ``prefix='nice -n N'``,
  ``params: [<package>/<file>]`` ``share/<package>/config/<file>``; string parameters are wrapped
  in ``ParameterValue(..., value_type=str)`` so that ``camera_id: "1"`` stays a string.
"""

import argparse
from pathlib import Path
import re
import sys
import textwrap
from typing import Dict, List

import yaml

from .launcher import GRAPH_KEYS, NODE_KEYS, RESPAWN_DELAY_S

WIDTH = 99
SUBST = re.compile(r'\$\{(\w+)\}')
BUILT_IN = ('cameras', 'run_dir')  # launch arguments of every generated file


class GenerateError(Exception):
    """The graph cannot be written as a launch file."""


def arg_comments(text: str) -> Dict[str, str]:
    """The comment beside each entry of the graph's top-level ``args:`` mapping."""
    out, inside = {}, False
    for line in text.splitlines():
        if re.match(r'args:\s*(#.*)?$', line):
            inside = True
            continue
        if inside and line.strip() and not line[0].isspace():
            break
        m = re.match(r'\s+([A-Za-z_]\w*):(.*)$', line) if inside else None
        if m:
            comment = _comment(m.group(2))
            if comment:
                out[m.group(1)] = comment
    return out


def _comment(rest: str) -> str:
    """The text after the first ``#`` outside quotes (YAML: preceded by a space)."""
    quote = None
    for i, ch in enumerate(rest):
        if quote:
            if ch == quote:
                quote = None
        elif ch in '\'"':
            quote = ch
        elif ch == '#' and (i == 0 or rest[i - 1].isspace()):
            return rest[i + 1:].strip()
    return ''


def _text(value) -> str:
    """A default as the text of a launch argument (what --arg would be given)."""
    if isinstance(value, str):
        return value
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()


def _pieces(s: str, room: int) -> List[str]:
    """``s`` as string literals, each at most ``room`` characters (split after spaces)."""
    if len(repr(s)) <= room:
        return [repr(s)]
    out, cur = [], ''
    for word in re.findall(r'\S+\s*|\s+', s):
        if cur and len(repr(cur + word)) > room:
            out.append(repr(cur))
            cur = ''
        cur += word
    return out + [repr(cur)] if cur else out


class Writer:

    def __init__(self, graph: dict, name: str, comments: Dict[str, str]):
        self.graph = graph
        self.name = name
        self.comments = comments
        self.args = {str(k): v for k, v in (graph.get('args') or {}).items()}
        self.lines: List[str] = []
        self.cameras_from = None

    def emit(self, *lines: str):
        for line in lines:
            if len(line) > WIDTH:
                raise GenerateError(f'generated line longer than {WIDTH}: {line!r}')
            self.lines.append(line.rstrip())

    # ----------------------------------------------------------------------------------------
    # values

    def value(self, v, env: str, known) -> str:
        """Python source of a parameter value of the graph, after the launcher's substitution:
        exactly ``${k}`` keeps k's type, ``${k}`` inside a string formats it in."""
        if isinstance(v, str):
            whole = SUBST.fullmatch(v)
            if whole and whole.group(1) in known:
                return f'{env}[{whole.group(1)!r}]'
            keys = SUBST.findall(v)
            for k in keys:
                if k not in known:
                    raise GenerateError(f'unknown substitution ${{{k}}} in {v!r} '
                                        f'(known: {", ".join(known)})')
            if not keys:
                return repr(v)
            parts = SUBST.split(v)  # text, key, text, key, ..., text
            fmt = ''.join(p.replace('{', '{{').replace('}', '}}') if i % 2 == 0
                          else '{' + p + '}' for i, p in enumerate(parts))
            return f'{fmt!r}.format(**{env})'
        if isinstance(v, list):
            return '[' + ', '.join(self.value(x, env, known) for x in v) + ']'
        if isinstance(v, dict):
            return '{' + ', '.join(f'{k!r}: {self.value(x, env, known)}'
                                   for k, x in v.items()) + '}'
        return repr(v)

    # ----------------------------------------------------------------------------------------
    # the file

    def write(self) -> str:
        g, name = self.graph, self.name
        title = g.get('description') or name
        for k in BUILT_IN:
            if k in self.args:
                raise GenerateError(f'args: {k} is a launch argument of every generated file')
        self.emit(f'# Generated from graphs/{name}.yaml by ttcx_bringup.make_launch: do not edit;',
                  '# change the graph and regenerate (tests/test_launch_files.py fails when this '
                  'file',
                  '# differs from what the graph gives):',
                  f'#   python -m ttcx_bringup.make_launch graphs/{name}.yaml \\',
                  f'#       > ros_ws/src/ttcx_bringup/launch/{name}.launch.py')
        self.emit(f'"""The {name} graph for full ROS 2 installs.', '',
                  f'    ros2 launch ttcx_bringup {name}.launch.py [NAME:=VALUE ...]', '')
        about = (f'{title.rstrip(".")}. The same nodes and parameters as '
                 f'``./ttcx launch graphs/{name}.yaml`` starts with the script launcher.')
        self.emit(*textwrap.wrap(about, WIDTH), '"""', '')
        src = g.get('cameras_from')
        if src is not None:
            self.emit('import json', 'import os', 'import subprocess', 'import time', '',
                      'from ament_index_python.packages import get_package_prefix, '
                      'get_package_share_directory')
        else:
            self.emit('import os', 'import time', '',
                      'from ament_index_python.packages import get_package_share_directory')
        self.emit(
                  'from launch import LaunchDescription')
        actions = ['DeclareLaunchArgument', 'OpaqueFunction']
        if any(n.get('required') for n in g['nodes']):
            actions.append('Shutdown')
        self.emit(f'from launch.actions import {", ".join(sorted(actions))}',
                  'from launch_ros.actions import Node',
                  'from launch_ros.parameter_descriptions import ParameterValue',
                  'from ttcx_core.names import ros_token',
                  'import yaml', '')
        self.emit("# the graph's args and their defaults (a launch argument each)",
                  'DEFAULTS = {')
        for k, v in self.args.items():
            self.emit(f'    {k!r}: {v!r},')
        self.emit('}', f'CAMERAS = {[str(c) for c in g.get("cameras") or []]!r}', '', '')
        if src is not None:
            if not isinstance(src, dict) or not all(isinstance(src.get(k), str)
                                                    for k in ('package', 'executable')):
                raise GenerateError('cameras_from: a mapping with package, executable, args')
            self.cameras_from = src
        self.declarations()
        self.helpers()
        if self.cameras_from:
            self.cameras_helper()
        self.nodes()
        return '\n'.join(self.lines) + '\n'

    def declarations(self):
        self.emit('def generate_launch_description():', '    return LaunchDescription([')
        rows = [(k, _text(v), self.comments.get(k, k)) for k, v in self.args.items()]
        cams = ('comma-separated camera ids; per-camera nodes start one per camera'
                + ('; "" = the ids the scenario loader gives (cameras_from)'
                   if self.cameras_from else ''))
        rows += [('cameras', ','.join(str(c) for c in self.graph.get('cameras') or []), cams),
                 ('run_dir', '', 'run folder (${run_dir} of the graph: policy files, the '
                  'summary); "" = runs/launch-<time> under the working directory')]
        for k, default, text in rows:
            self.emit(f'        DeclareLaunchArgument({k!r}, default_value={default!r}, '
                      'description=(')
            pieces = _pieces(text, WIDTH - 12 - 3)
            for i, piece in enumerate(pieces):
                self.emit('            ' + piece + (')),' if i == len(pieces) - 1 else ''))
        self.emit('        OpaqueFunction(function=_nodes),', '    ])', '', '')

    def helpers(self):
        self.emit(
            'def _args(context):',
            '    """The graph\'s args from the launch arguments, typed as the script launcher '
            'types --arg."""',
            '    a = {}',
            '    for name, default in DEFAULTS.items():',
            '        text = context.launch_configurations[name]',
            '        value = text if isinstance(default, str) else yaml.safe_load(text) '
            "if text else ''",
            '        if isinstance(default, float) and type(value) is int:',
            '            value = float(value)',
            '        if type(value) is not type(default):',
            "            raise RuntimeError(f'{name}:={text}: {name} takes a "
            "{type(default).__name__}')",
            '        a[name] = value',
            "    run_dir = context.launch_configurations['run_dir'] or os.path.join(",
            "        'runs', time.strftime('launch-%Y%m%d-%H%M%S'))",
            "    a['run_dir'] = os.path.abspath(run_dir)",
            '    return a',
            '', '',
            'def _per_camera(text, cameras):',
            '    """The cameras a per_camera string names: "all", none ("") or comma-separated '
            'ids."""',
            '    text = str(text).strip()',
            "    if text == 'all':",
            '        return list(cameras)',
            "    ids = [c.strip() for c in text.split(',') if c.strip()]",
            '    bad = [c for c in ids if c not in cameras]',
            '    if bad:',
            '        raise RuntimeError(f\'{text!r} names cameras {", ".join(bad)} that the run '
            "does not have '",
            '                           f\'({", ".join(cameras)})\')',
            '    return ids',
            '', '',
            'def _config(package, name):',
            '    """A graph\'s params entry <package>/<file>: share/<package>/config/<file>."""',
            "    return os.path.join(get_package_share_directory(package), 'config', name)",
            '', '',
            'def _graph_file(path):',
            '    """Any other params entry: a path, relative to the installed graphs."""',
            "    return os.path.join(get_package_share_directory('ttcx_bringup'), "
            "'graphs', path)",
            '', '',
            'def _params(values):',
            '    """Strings stay strings (launch_ros would read a "1" as an integer)."""',
            '    return {k: ParameterValue(v, value_type=str) if isinstance(v, str) else v',
            '            for k, v in values.items()}',
            '', '')

    def cameras_helper(self):
        src = self.cameras_from
        pkg, exe = src['package'], src['executable']
        known = list(self.args) + ['run_dir']
        args = [self.value(x, 'a', known) for x in src.get('args') or []]
        self.emit(
            'def _cameras_from(a):',
            '    """(camera ids, shipped scenario?, the scenario\'s own args) that the',
            '    graph\'s cameras_from gives for these args."""',
            f'    pkg, name = {pkg!r}, {exe!r}',
            "    exe = os.path.join(get_package_prefix(pkg), 'lib', pkg, name)",
            '    args = [',
            *[f'        {x},' for x in args],
            '    ]',
            '    r = subprocess.run([exe] + [str(x) for x in args], capture_output=True, '
            'text=True)',
            '    if r.returncode != 0:',
            "        raise RuntimeError(f'{exe}: {r.stderr.strip()}')",
            '    answer = json.loads(r.stdout.strip().splitlines()[-1])',
            "    return ([str(c) for c in answer['cameras']], bool(answer.get('shipped', True)),",
            "            dict(answer.get('args') or {}))",
            '', '')

    def params_file(self, ref, env, known) -> str:
        if not isinstance(ref, str):
            raise GenerateError(f'params entry {ref!r}: expected a string')
        parts = Path(ref).parts
        if not SUBST.search(ref) and not Path(ref).is_absolute() and len(parts) == 2:
            return f'_config({parts[0]!r}, {parts[1]!r})'
        if Path(ref).is_absolute():
            return self.value(ref, env, known)
        return f'_graph_file({self.value(ref, env, known)})'

    def nodes(self):
        self.emit('def _nodes(context):',
                  '    a = _args(context)',
                  '    cameras = [c.strip() for c in context.launch_configurations'
                  "['cameras'].split(',')",
                  '               if c.strip()]')
        if self.cameras_from:
            self.emit('    found, shipped, own = _cameras_from(a)',
                      '    cameras = cameras or found')
            extra = self.cameras_from.get('user_scenario_args') or {}
            # as the launcher: a user's scenario gets these values, and those the scenario
            # answers (its time window), for the args not given (a launch file cannot tell
            # "given" from "left at the default": an arg at its default counts as not given)
            self.emit("    if not shipped:  # a user's scenario (user_scenario_args)",
                      '        own = {k: type(a[k])(v) for k, v in own.items() if k in DEFAULTS',
                      '               and isinstance(v, (int, float))',
                      '               and isinstance(DEFAULTS[k], (int, float))}',
                      f'        for k, v in dict({dict(extra)!r}, **own).items():',
                      '            if a[k] == DEFAULTS[k]:',
                      '                a[k] = v')
        if self.cameras_from or '${camera_ids}' in yaml.safe_dump(self.graph['nodes']):
            self.emit("    a['camera_ids'] = cameras")
        self.emit('    nodes = []')
        use_sim_time = bool(self.graph.get('use_sim_time', False))
        base = list(self.args) + ['run_dir', 'camera_ids']
        for i, raw in enumerate(self.graph['nodes']):
            where = f'nodes[{i}]'
            if not isinstance(raw, dict):
                raise GenerateError(f'{where}: expected a mapping')
            for key in raw:
                if key not in NODE_KEYS:
                    raise GenerateError(f'{where}: unknown key {key!r}')
            for key in ('name', 'package', 'executable'):
                if not isinstance(raw.get(key), str) or not raw[key]:
                    raise GenerateError(f'{where}.{key}: required string')
            each = raw.get('per_camera', False)
            indent = '    '
            env, known = 'a', base
            if each:
                indent, env, known = '        ', 'c', base + ['camera', 'camera_name']
                if each is True:
                    self.emit('    for camera in cameras:')
                elif isinstance(each, str):
                    self.emit(f'    for camera in _per_camera({self.value(each, "a", base)}, '
                              'cameras):')
                else:
                    raise GenerateError(f'{where}.per_camera: true, false or a string')
                self.emit('        c = dict(a, camera=camera, camera_name=ros_token(camera))')
            parameters = dict(raw.get('parameters') or {})
            if use_sim_time:
                parameters.setdefault('use_sim_time', True)
            files = [self.params_file(p, env, known) for p in raw.get('params') or []]
            self.emit(f'{indent}nodes.append(Node(',
                      f'{indent}    package={raw["package"]!r}, '
                      f'executable={raw["executable"]!r},',
                      f'{indent}    name={self.value(raw["name"], env, known)}, '
                      "output='screen',")
            if raw.get('args'):
                self.emit(f'{indent}    arguments=[str(x) for x in '
                          f'{self.value(list(raw["args"]), env, known)}],')
            if raw.get('required'):
                self.emit(f'{indent}    on_exit=Shutdown(),')
            if raw.get('nice'):  # ros2 launch starts nodes in its own session: nice suffices
                self.emit(f"{indent}    prefix='nice -n {int(raw['nice'])}',")
            if raw.get('respawn'):
                self.emit(f'{indent}    respawn=True, '
                          f'respawn_delay={float(raw.get("respawn_delay", RESPAWN_DELAY_S))!r},')
            self.emit(f'{indent}    parameters=[')
            for f in files:
                self.emit(f'{indent}        {f},')
            if parameters:
                self.emit(f'{indent}        _params({{')
                for k, v in parameters.items():
                    self.emit(f'{indent}            {k!r}: {self.value(v, env, known)},')
                self.emit(f'{indent}        }}),')
            self.emit(f'{indent}    ]))')
        self.emit('    return nodes')


def generate(path: Path) -> str:
    """The launch file of the graph file ``path`` (its text, deterministic)."""
    text = path.read_text()
    graph = yaml.safe_load(text)
    if not isinstance(graph, dict) or not isinstance(graph.get('nodes'), list):
        raise GenerateError(f'{path}: needs a top-level mapping with a "nodes" list')
    for key in graph:
        if key not in GRAPH_KEYS:
            raise GenerateError(f'{path}: unknown key {key!r}')
    for k in ('run_dir', 'camera_ids'):
        if k in (graph.get('args') or {}):
            raise GenerateError(f'{path}: args: {k} is built in')
    return Writer(graph, path.stem, arg_comments(text)).write()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m ttcx_bringup.make_launch',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('graph', type=Path, help='graph file (graphs/*.yaml)')
    ap.add_argument('-o', '--output', type=Path, help='write here instead of stdout')
    args = ap.parse_args(argv)
    try:
        out = generate(args.graph)
    except (GenerateError, OSError, yaml.YAMLError) as e:
        print(f'make_launch: {e}', file=sys.stderr)
        return 2
    if args.output:
        args.output.write_text(out)
    else:
        sys.stdout.write(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
