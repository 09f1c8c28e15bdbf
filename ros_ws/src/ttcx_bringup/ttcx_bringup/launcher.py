#!/usr/bin/env python3
"""ttcx_launch: start a described TTC-X node graph as separate OS processes over DDS.

    python -m ttcx_bringup.launcher GRAPH [options]    (./ttcx launch, scripts/ttcx_launch.py)

The PyPI ROS 2 wheels have no ``ros2 launch``; this is the launcher for such machines
(``*.launch.py`` files serve full ROS installs). A graph file (``graphs/*.yaml``) names the nodes,
the cameras, parameters files and the scenario; every node runs as its own process, its output is
streamed with a ``[node]`` prefix (and kept per node under ``--log-dir``), SIGINT/SIGTERM are
forwarded for a clean shutdown, and a node that dies unexpectedly either is respawned
(``--respawn`` or ``respawn: true``) or takes the graph down with a non-zero exit.

Each run is isolated: its own ROS_DOMAIN_ID (a free one is picked unless ``--domain-id`` or
ROS_DOMAIN_ID is given) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the environment says
otherwise.

Exit status: 0 clean; 1 a node died unexpectedly (or a required node failed); 2 bad graph or
arguments, or DDS-Security asked for (ROS_SECURITY_ENABLE=true) where the DDS has none (nothing
was started). With security enabled every node runs in the enclave ``/ttcx/<node name>``.

Graph file::

    name: flatbush
    args:                         # ${name} in node names/parameters; override: --arg name=value;
                                  #   ${run_dir} (the run folder) is built in
      scenario: flatbush          #   (a value that is exactly "${name}" keeps the arg's type)
      seed: 0
    cameras: ["1", "2"]           # ${camera} for per_camera nodes; --cameras / --num-cameras
                                  #   ${camera_name}: the id as it may appear in ROS names
                                  #   (node and topic names: ttcx_core.names.ros_token)
    use_sim_time: false
    nodes:
      - name: network             # node name (also its process and log prefix)
        package: ttcx_core
        executable: network_node
        params: [ttcx_core/network.yaml]  # <package>/<file> = share/<package>/config/<file>,
                                                # or a path (relative to the graph file)
        parameters: {scenario: "${scenario}"}
        required: false           # true: when this node exits, the graph shuts down (with
                                  # respawn: only when it exits 0 or its respawns run out)
        respawn: false            # true: restart it when it dies
        respawn_delay: 0.25       # seconds before the first respawn, doubled for each next one
        nice: 0                   # 1-19: below the other nodes when the CPU is short (an
                                  # observer: monitor, dashboard); --no-nice ignores it
      - name: controller_${camera_name}
        per_camera: true          # one instance per camera; or a string of comma-separated
        ...                       #   camera ids, e.g. "${vision}" ("all"; "" = no instance)
"""

import argparse
import fnmatch
import json
from dataclasses import dataclass, field
import os
from pathlib import Path
import random
import re
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional

from ttcx_core.names import ENV_EXECUTOR, ENV_EXIT_NOTE, ENV_TEARDOWN_GRACE_S, ros_token
from ttcx_core.security import security_problem
import yaml

OK_SHUTDOWN_CODES = {0, -signal.SIGINT, 130, -signal.SIGTERM, 143}
NODE_KEYS = {'name', 'package', 'executable', 'params', 'parameters', 'per_camera', 'required',
             'respawn', 'respawn_delay', 'args', 'nice'}
GRAPH_KEYS = {'name', 'description', 'args', 'cameras', 'cameras_from', 'use_sim_time', 'nodes'}
BUILT_IN_ARGS = ('run_dir', 'camera_ids')  # the run folder; the run's camera ids (a list)
CAMERAS_FROM_KEYS = {'package', 'executable', 'args', 'user_scenario_args'}


RESPAWN_DELAY_S = 0.25  # default wait before a node's first respawn [s]
RESPAWN_DELAY_MAX_S = 30.0


def lower_priority(pid: int, nice: int) -> str:
    """Run process ``pid`` at ``nice`` (0-19) below the others. Each node starts in its own
    session, and with the kernel's autogroup scheduling (``/proc/sys/kernel/sched_autogroup_
    enabled``) a session is its own group: CPU time is shared between groups first, so a
    process's own nice value changes nothing against the other nodes; the group's nice
    (``/proc/<pid>/autogroup``) does, for all its threads. The process's nice is set too, for
    kernels without autogroup (threads started later inherit it; a node just spawned is normally
    still importing, with none yet). Raising a nice value needs no privilege. :return: '' or
    what failed."""
    problems = []
    try:
        with open(f'/proc/{pid}/autogroup', 'w') as f:
            f.write(str(nice))
    except FileNotFoundError:
        pass  # no autogroup scheduling: the process's nice is what counts
    except OSError as e:
        problems.append(f'autogroup: {e}')
    try:
        os.setpriority(os.PRIO_PROCESS, pid, nice)
    except OSError as e:
        problems.append(f'setpriority: {e}')
    return '; '.join(problems)


def respawn_delay(first_s: float, respawn: int) -> float:
    """Seconds before respawn number ``respawn`` (1-based): ``first_s``, doubled for each
    further respawn of the same node (a node that keeps crashing backs off), at most
    ``RESPAWN_DELAY_MAX_S``."""
    return min(RESPAWN_DELAY_MAX_S, max(0.0, first_s) * 2.0 ** (respawn - 1))


class GraphError(Exception):
    """The graph or the arguments are wrong; nothing has been started."""


@dataclass
class NodeSpec:
    name: str
    package: str
    executable: str
    command: List[str]
    params_files: List[Path]
    parameters: Dict[str, object]
    required: bool = False
    respawn: bool = False
    respawn_delay: float = RESPAWN_DELAY_S
    template: str = ''  # a per-camera node: its graph name (controller_${camera_name})
    members: List['NodeSpec'] = field(default_factory=list)  # a node group: its nodes
    group_executor: str = 'events'  # a node group's executor: events | single
    nice: int = 0  # 0-19: its scheduling priority below the others' (lower_priority)


@dataclass
class Proc:
    spec: NodeSpec
    popen: Optional[subprocess.Popen] = None
    respawns: int = 0
    started: float = 0.0
    reader: Optional[threading.Thread] = None
    done: bool = False
    exit_codes: List[int] = field(default_factory=list)
    restart_at: Optional[float] = None  # monotonic time of a scheduled respawn


# ---------------------------------------------------------------------------------------------
# graph file -> node specs (all checks happen here, before anything starts)

def _subst(value, env: Dict[str, object]):
    """Replace ${key} in strings. A value that is exactly one ${key} takes that key's own type
    (``seed: "${seed}"`` stays an integer, ``camera_id: "${camera}"`` a string)."""
    if isinstance(value, str):
        whole = re.fullmatch(r'\$\{(\w+)\}', value)
        if whole and whole.group(1) in env:
            return env[whole.group(1)]
        def rep(m):
            key = m.group(1)
            if key not in env:
                raise GraphError(f'unknown substitution ${{{key}}} (known: {", ".join(env)})')
            return str(env[key])
        return re.sub(r'\$\{(\w+)\}', rep, value)
    if isinstance(value, list):
        return [_subst(v, env) for v in value]
    if isinstance(value, dict):
        return {k: _subst(v, env) for k, v in value.items()}
    return value


def per_camera(value, cameras: List[str], env: Dict, where: str) -> List[str]:
    """The cameras a node is instantiated for: all of them (``true``), none (``false``/``""``),
    or the ids of a comma-separated string after substitution (``"all"`` = every camera)."""
    if isinstance(value, bool):
        return list(cameras) if value else []
    if not isinstance(value, str):
        raise GraphError(f'{where}: true, false or a comma-separated string of camera ids')
    text = str(_subst(value, env)).strip()
    if text == 'all':
        return list(cameras)
    ids = [c.strip() for c in text.split(',') if c.strip()]
    bad = [c for c in ids if c not in cameras]
    if bad:
        raise GraphError(f'{where}: {value!r} names cameras {", ".join(bad)} that the run does '
                         f'not have ({", ".join(cameras)})')
    return ids


def find_executable(package: str, executable: str) -> Path:
    try:
        from ament_index_python.packages import get_package_prefix, PackageNotFoundError
    except ImportError as e:  # pragma: no cover - only outside the TTC-X environment
        raise GraphError('ament_index_python not importable: run from the TTC-X environment '
                         '(. scripts/env.sh or ./ttcx launch)') from e
    try:
        prefix = Path(get_package_prefix(package))
    except (PackageNotFoundError, ValueError):
        raise GraphError(f'package {package!r} not found in AMENT_PREFIX_PATH '
                         '(is the workspace built? run scripts/setup.sh)') from None
    exe = prefix / 'lib' / package / executable
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        have = sorted(p.name for p in (prefix / 'lib' / package).glob('*')) \
            if (prefix / 'lib' / package).is_dir() else []
        raise GraphError(f'package {package!r} has no executable {executable!r} '
                         f'(it has: {", ".join(have) or "none"})')
    return exe


def resolve_params_file(ref: str, graph_dir: Path) -> Path:
    p = Path(ref).expanduser()
    candidates = [p if p.is_absolute() else graph_dir / p, Path.cwd() / p]
    if not p.is_absolute() and len(p.parts) == 2:
        try:
            from ament_index_python.packages import get_package_share_directory
            share = Path(get_package_share_directory(p.parts[0]))
            candidates.append(share / 'config' / p.parts[1])
        except (ImportError, LookupError, ValueError):
            pass
    for c in candidates:
        if c.is_file():
            try:
                yaml.safe_load(c.read_text())
            except yaml.YAMLError as e:
                raise GraphError(f'parameters file {c} is not valid YAML: {e}') from None
            return c.resolve()
    raise GraphError(f'parameters file {ref!r} not found (looked at: '
                     f'{", ".join(str(c) for c in candidates)})')


def cameras_from(spec, env: Dict, where: str):
    """The camera ids a graph's ``cameras_from`` command prints (JSON ``{"cameras": [...],
    "shipped": bool, "args": {...}}``): the bridge's own scenario loader, asked before any node
    starts; its refusal (exit 2, the reason on stderr) is the graph's. ``args``: defaults the
    scenario itself gives (a .sumocfg's time window as ``begin_min`` / ``end_min``).
    :return: (ids, shipped, args)"""
    if not isinstance(spec, dict) or set(spec) - CAMERAS_FROM_KEYS or \
            not all(isinstance(spec.get(k), str) and spec[k] for k in ('package', 'executable')):
        raise GraphError(f'{where}: a mapping with package, executable and args (a list)')
    exe = find_executable(spec['package'], spec['executable'])
    cmd = [str(exe)] + [str(a) for a in _subst(list(spec.get('args') or []), env)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                           stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise GraphError(f'{where}: {shlex.join(cmd)} did not answer within 300 s') from None
    if r.returncode != 0:
        why = (r.stderr.strip().splitlines() or [f'exit code {r.returncode}'])[-1]
        raise GraphError(f'{why} (asked by {where}: {shlex.join(cmd)})')
    try:
        answer = json.loads(r.stdout.strip().splitlines()[-1])
        ids = [str(c) for c in answer['cameras']]
        args = dict(answer.get('args') or {})
    except (ValueError, KeyError, IndexError, TypeError):
        raise GraphError(f'{where}: {shlex.join(cmd)} printed no {{"cameras": [...]}} '
                         f'line: {r.stdout[-300:]!r}') from None
    return ids, bool(answer.get('shipped', True)), args


def graph_cameras(graph: dict, args, env: Dict, path: Path, given=()) -> List[str]:
    """The run's cameras: the graph's list or what ``cameras_from`` answers for these args;
    ``--cameras`` narrows them (ids the scenario has), ``--num-cameras`` keeps the first N.
    A scenario that is not a shipped one (a user's .sumocfg) gives the args not in ``given``
    the values of ``cameras_from.user_scenario_args`` (e.g. no shipped forecaster for it) and
    those the scenario itself answers (its time window), where the graph has such an arg."""
    src = graph.get('cameras_from')
    if src is not None:
        cameras, shipped, own = cameras_from(src, env, f'{path}: cameras_from')
        extra = src.get('user_scenario_args') or {}
        if not isinstance(extra, dict) or set(extra) - set(env):
            raise GraphError(f'{path}: cameras_from.user_scenario_args: a mapping of the '
                             "graph's args")
        if not shipped:
            own = {k: type(env[k])(v) for k, v in own.items() if k in env
                   and isinstance(v, (int, float)) and isinstance(env[k], (int, float))}
            for k, v in dict(extra, **own).items():
                if k not in given and env[k] != v:
                    why = ('its own time window' if k in own else 'not a shipped scenario')
                    shown = f'{v:g}' if isinstance(v, float) else repr(v)
                    print(f'[ttcx_launch] {env.get("scenario", "the scenario")}: {why}: '
                          f'{k}={shown} (--arg {k}=... to choose)', flush=True)
                    env[k] = v
    else:
        cameras = [str(c) for c in graph.get('cameras') or []]
    if args.cameras:
        wanted = [c.strip() for c in args.cameras.split(',') if c.strip()]
        if graph.get('cameras_from') is not None:
            bad = [c for c in wanted if c not in cameras]
            if bad:
                raise GraphError(f'--cameras: {", ".join(bad)} not among the scenario\'s '
                                 f'cameras ({", ".join(cameras)})')
        cameras = wanted
    if args.num_cameras is not None:
        if not 0 <= args.num_cameras <= len(cameras):
            raise GraphError(f'--num-cameras {args.num_cameras}: the graph has '
                             f'{len(cameras)} cameras ({", ".join(cameras)})')
        cameras = cameras[:args.num_cameras]
    return cameras


def load_graph(path: Path, args, run_dir: Optional[Path] = None) -> List[NodeSpec]:
    if not path.is_file():
        raise GraphError(f'graph file {path} not found')
    try:
        graph = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise GraphError(f'graph file {path} is not valid YAML: {e}') from None
    if not isinstance(graph, dict) or not isinstance(graph.get('nodes'), list):
        raise GraphError(f'{path}: needs a top-level mapping with a "nodes" list')
    for key in graph:
        if key not in GRAPH_KEYS:
            raise GraphError(f'{path}: unknown key {key!r} '
                             f'(known: {", ".join(sorted(GRAPH_KEYS))})')
    env = graph.get('args') or {}
    if not isinstance(env, dict):
        raise GraphError(f'{path}: args must be a mapping of name -> default value')
    env = {str(k): v for k, v in env.items()}
    for k in BUILT_IN_ARGS:
        if k in env:
            raise GraphError(f'{path}: args: {k} is built in; use another name')
    overrides = list(args.arg or [])
    if args.scenario is not None:
        overrides.append(f'scenario={args.scenario}')
    if args.seed is not None:
        overrides.append(f'seed={args.seed}')
    for item in overrides:
        key, sep, value = item.partition('=')
        if not sep or key not in env:
            raise GraphError(f"--arg {item!r}: expected NAME=VALUE with NAME one of the graph's "
                             f'args ({", ".join(env) or "none"})')
        new = yaml.safe_load(value) if value else ''
        if isinstance(env[key], str):
            new = value  # a string arg stays a string
        elif isinstance(env[key], float) and isinstance(new, int) and not isinstance(new, bool):
            new = float(new)
        elif type(new) is not type(env[key]):
            raise GraphError(f'--arg {item!r}: {key} takes a {type(env[key]).__name__}')
        env[key] = new
    env['run_dir'] = str(run_dir or Path.cwd())
    cameras = graph_cameras(graph, args, env, path,
                            {item.partition('=')[0] for item in overrides})
    env['camera_ids'] = list(cameras)
    use_sim_time = bool(graph.get('use_sim_time', False))
    specs: List[NodeSpec] = []
    for i, raw in enumerate(graph['nodes']):
        where = f'{path}: nodes[{i}]'
        if not isinstance(raw, dict):
            raise GraphError(f'{where}: expected a mapping')
        for key in raw:
            if key not in NODE_KEYS:
                raise GraphError(f'{where}: unknown key {key!r} '
                                 f'(known: {", ".join(sorted(NODE_KEYS))})')
        for key in ('name', 'package', 'executable'):
            if not isinstance(raw.get(key), str) or not raw[key]:
                raise GraphError(f'{where}.{key}: required string')
        nice = raw.get('nice', 0)
        if isinstance(nice, bool) or not isinstance(nice, int) or not 0 <= nice <= 19:
            raise GraphError(f'{where}.nice: {nice!r} is not an integer from 0 to 19')
        if getattr(args, 'no_nice', False):
            nice = 0
        instances = [{'camera': c, 'camera_name': ros_token(c)}
                     for c in per_camera(raw.get('per_camera', False), cameras, env,
                                         f'{where}.per_camera')]
        if not raw.get('per_camera'):
            instances = [{}]
        for inst in instances:
            e = dict(env, **inst)
            name = _subst(raw['name'], e)
            if not re.fullmatch(r'[A-Za-z][A-Za-z0-9_]*', name):
                hint = (' (a camera id in a node name: write ${camera_name}, the id as a ROS '
                        'name)') if '${camera}' in raw['name'] else ''
                raise GraphError(f'{where}.name: {name!r} is not a valid ROS node name{hint}')
            exe = find_executable(raw['package'], raw['executable'])
            params = [resolve_params_file(_subst(p, e), path.parent)
                      for p in raw.get('params', [])]
            parameters = _subst(dict(raw.get('parameters') or {}), e)
            if use_sim_time:
                parameters.setdefault('use_sim_time', True)
            extra = [str(a) for a in _subst(list(raw.get('args') or []), e)]
            specs.append(NodeSpec(name=name, package=raw['package'],
                                  executable=raw['executable'], command=[str(exe)] + extra,
                                  params_files=params, parameters=parameters,
                                  required=bool(raw.get('required', False)),
                                  respawn=bool(raw.get('respawn', False)) or args.respawn,
                                  respawn_delay=float(raw.get('respawn_delay',
                                                              RESPAWN_DELAY_S)),
                                  template=raw['name'] if raw.get('per_camera') else '',
                                  nice=nice))
    names = [s.name for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise GraphError(f'{path}: duplicate node names: {", ".join(dup)}')
    by_name = {s.name: s for s in specs}

    def known(name, flag):
        if name not in by_name:
            raise GraphError(f'{flag}: unknown node {name!r} (nodes: {", ".join(names)})')
        return by_name[name]

    def matching(pattern, flag):  # every node a pattern (controller_*) matches, at least one
        hit = [sp for sp in specs if fnmatch.fnmatchcase(sp.name, pattern)]
        if not hit:
            raise GraphError(f'{flag}: no node matches {pattern!r} (nodes: {", ".join(names)})')
        return hit

    for item in args.params_file or []:
        node, sep, file = item.partition('=')
        if not sep:
            raise GraphError(f'--params-file {item!r}: expected NODE=PATH')
        known(node, '--params-file').params_files.append(resolve_params_file(file, Path.cwd()))
    for item in args.set or []:
        m = re.fullmatch(r'([A-Za-z*][A-Za-z0-9_*]*)\.([A-Za-z_][\w.]*)=(.*)', item)
        if not m:
            raise GraphError(f'--set {item!r}: expected NODE.PARAM=VALUE')
        hit = matching(m.group(1), '--set') if '*' in m.group(1) else [known(m.group(1), '--set')]
        for spec in hit:
            value = yaml.safe_load(m.group(3)) if m.group(3) else ''
            old = spec.parameters.get(m.group(2))
            if isinstance(old, str) and not isinstance(value, str):
                value = m.group(3)  # keep the graph's type: camera_id "1" stays a string
            spec.parameters[m.group(2)] = value
    for item in getattr(args, 'nice', None) or []:  # after --no-nice: it asks for these
        nodes, sep, value = item.rpartition('=')
        if not sep or not nodes or not re.fullmatch(r'\d{1,2}', value) or int(value) > 19:
            raise GraphError(f'--nice {item!r}: expected NODE[,NODE...]=N with N from 0 to 19')
        for pattern in (n.strip() for n in nodes.split(',') if n.strip()):
            for spec in matching(pattern, '--nice'):
                spec.nice = int(value)
    if args.only:
        keep = [known(n.strip(), '--only') for n in args.only.split(',') if n.strip()]
        specs = [s for s in specs if s in keep]
    return specs


def group_specs(specs: List[NodeSpec], groups: List[str],
                executor: str = 'single') -> List[NodeSpec]:
    """``--group controller`` (or ``controller:25``): the per-camera nodes of the graph's
    ``controller_${camera_name}`` run as one process (or one per 25 cameras) with one executor,
    ``ttcx_bringup``'s ``node_group``; every member keeps its name and parameters.
    ``executor``: single, or events (rclpy's experimental EventsExecutor, see node_group)."""
    for item in groups or []:
        base, _, size = item.partition(':')
        template = f'{base}_${{camera_name}}'
        members = [s for s in specs if s.template in (template, f'{base}_${{camera}}')]
        if not members:
            have = sorted({re.sub(r'_\$\{camera(_name)?\}$', '', s.template)
                           for s in specs if s.template})
            raise GraphError(f'--group {item!r}: no per-camera node {template!r} in the run '
                             f'(per-camera nodes: {", ".join(have) or "none"})')
        try:
            n = int(size) if size else len(members)
            if n < 1:
                raise ValueError
        except ValueError:
            raise GraphError(f'--group {item!r}: expected NAME or NAME:CAMERAS_PER_PROCESS '
                             '(an integer >= 1)') from None
        exe = find_executable('ttcx_bringup', 'node_group')
        chunks = [members[i:i + n] for i in range(0, len(members), n)]
        first = specs.index(members[0])
        rest = [s for s in specs if s not in members]
        made = []
        for k, chunk in enumerate(chunks):
            name = f'{base}_group' if len(chunks) == 1 else f'{base}_group_{k + 1}'
            made.append(NodeSpec(name=name, package='ttcx_bringup', executable='node_group',
                                 command=[str(exe)], params_files=[], parameters={},
                                 required=any(m.required for m in chunk),
                                 respawn=any(m.respawn for m in chunk),
                                 respawn_delay=max(m.respawn_delay for m in chunk),
                                 members=chunk, group_executor=executor,
                                 nice=min(m.nice for m in chunk)))
        before = len([s for s in specs[:first] if s not in members])
        specs = rest[:before] + made + rest[before:]
    names = [s.name for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise GraphError(f'--group: node names taken twice: {", ".join(dup)}')
    return specs


# ---------------------------------------------------------------------------------------------
# running

def domain_is_free(domain: int) -> bool:
    """True when no DDS participant on this host holds the domain's discovery ports."""
    for port in (7400 + 250 * domain, 7410 + 250 * domain):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(('', port))
        except OSError:
            return False
        finally:
            s.close()
    return True


def pick_domain() -> int:
    candidates = list(range(1, 101))
    random.Random(os.getpid() ^ time.time_ns()).shuffle(candidates)
    for d in candidates:
        if domain_is_free(d):
            return d
    raise GraphError('no free ROS_DOMAIN_ID in 1..100; pass --domain-id')


class Launcher:

    def __init__(self, specs: List[NodeSpec], env: Dict[str, str], run_dir: Path,
                 max_respawns: int, sigint_timeout: float, color: bool):
        self.procs = [Proc(s) for s in specs]
        self.env = env
        self.run_dir = run_dir
        self.max_respawns = max_respawns
        self.sigint_timeout = sigint_timeout
        self.teardown_grace_s = teardown_grace(sigint_timeout)
        self.color = color
        self.lock = threading.Lock()
        self.stop_reason: Optional[str] = None
        self.failed = False

    def say(self, text: str):
        with self.lock:
            print(f'[ttcx_launch] {text}', flush=True)

    def _params_file(self, spec: NodeSpec) -> Path:
        f = self.run_dir / 'params' / f'{spec.name}.yaml'
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(yaml.safe_dump({spec.name: {'ros__parameters': spec.parameters}}))
        return f

    def command(self, spec: NodeSpec) -> List[str]:
        if spec.members:  # a node group: one process, its members' own arguments in a file
            f = self.run_dir / 'params' / f'{spec.name}.members.yaml'
            f.parent.mkdir(parents=True, exist_ok=True)
            members = []
            for m in spec.members:
                ros_args = self.command(m)[len(m.command) + 1:]
                if '--enclave' in ros_args:  # an enclave is the process's, not a node's
                    i = ros_args.index('--enclave')
                    del ros_args[i:i + 2]
                members.append({'name': m.name, 'package': m.package,
                                'executable': m.executable, 'ros_args': ros_args})
            f.write_text(yaml.safe_dump({'members': members,
                                         'executor': spec.group_executor}))
            cmd = list(spec.command) + [str(f)]
            if self.env.get('ROS_SECURITY_ENABLE', '').lower() == 'true':
                cmd += ['--ros-args', '--enclave', f'/ttcx/{spec.name}']
            return cmd
        cmd = list(spec.command) + ['--ros-args', '-r', f'__node:={spec.name}']
        for f in spec.params_files:
            cmd += ['--params-file', str(f)]
        if spec.parameters:
            cmd += ['--params-file', str(self._params_file(spec))]
        if self.env.get('ROS_SECURITY_ENABLE', '').lower() == 'true':
            cmd += ['--enclave', f'/ttcx/{spec.name}']  # docker/sros2_keystore.sh makes them
        return cmd

    def start(self, proc: Proc):
        cmd = self.command(proc.spec)
        log = open(self.run_dir / 'logs' / f'{proc.spec.name}.log', 'ab')
        note = self.run_dir / 'logs' / f'{proc.spec.name}.exit'
        note.unlink(missing_ok=True)
        env = dict(self.env, TTCX_RESPAWN_COUNT=str(proc.respawns),  # for its /diagnostics
                   **{ENV_EXIT_NOTE: str(note)})  # the exit code it meant (ros_io's watchdog)
        proc.popen = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      start_new_session=True)
        proc.started = time.monotonic()
        if proc.spec.nice:
            problem = lower_priority(proc.popen.pid, proc.spec.nice)
            if problem:
                self.say(f'{proc.spec.name}: nice {proc.spec.nice} not applied ({problem})')
        proc.reader = threading.Thread(target=self._pump, args=(proc, proc.popen, log),
                                       daemon=True)
        proc.reader.start()
        self.say(f'started {proc.spec.name} (pid {proc.popen.pid}): {shlex.join(cmd)}')

    def _pump(self, proc: Proc, popen: subprocess.Popen, log):
        idx = self.procs.index(proc)
        prefix = f'[{proc.spec.name}] '
        if self.color:
            prefix = f'\033[{31 + idx % 6}m{prefix}\033[0m'
        with log:
            for line in iter(popen.stdout.readline, b''):
                log.write(line)
                log.flush()
                with self.lock:
                    sys.stdout.write(prefix + line.decode(errors='replace'))
                    sys.stdout.flush()

    def exit_code(self, p: Proc) -> Optional[int]:
        """The exit status of ``p``; for a node ended by its teardown watchdog (SIGALRM, see
        ``ttcx_core.ros.ros_io.arm_teardown_watchdog``) the code it meant to exit with (its
        exit note; none: it was stopping on our request, 0), said as a warning."""
        code = p.popen.returncode
        if code != -signal.SIGALRM:
            return code
        note = self.run_dir / 'logs' / f'{p.spec.name}.exit'
        try:
            meant = int(note.read_text().strip())
        except (OSError, ValueError):
            meant = 0
        self.say(f'WARNING: {p.spec.name} was still tearing down {self.teardown_grace_s:g} s '
                 f'after it stopped and its teardown watchdog ended it (meant: exit code '
                 f'{meant}); the stacks of its threads are in logs/{p.spec.name}.log')
        return meant

    def request_stop(self, reason: str):
        if self.stop_reason is None:
            self.stop_reason = reason

    def run(self, duration: Optional[float]) -> int:
        for p in self.procs:
            self.start(p)
        deadline = time.monotonic() + duration if duration else None
        while self.stop_reason is None:
            time.sleep(0.05)
            if deadline and time.monotonic() >= deadline:
                self.request_stop(f'--duration {duration} s reached')
            for p in self.procs:
                if p.restart_at is not None:  # a respawn is due: the loop never sleeps it
                    if time.monotonic() >= p.restart_at and self.stop_reason is None:
                        p.restart_at = None
                        self.start(p)
                    continue
                if p.done or p.popen.poll() is None:
                    continue
                p.reader.join(timeout=2)
                code = self.exit_code(p)
                p.exit_codes.append(code)
                what = describe_exit(code)
                if p.spec.required and not (code != 0 and p.spec.respawn
                                            and p.respawns < self.max_respawns):
                    self.say(f'{p.spec.name} {what}; it is required: shutting the graph down')
                    if code != 0:
                        self.failed = True
                    p.done = True
                    self.request_stop(f'required node {p.spec.name} exited')
                elif code == 0:
                    self.say(f'{p.spec.name} finished ({what})')
                    p.done = True
                elif p.spec.respawn and p.respawns < self.max_respawns:
                    p.respawns += 1
                    delay = respawn_delay(p.spec.respawn_delay, p.respawns)
                    self.say(f'{p.spec.name} died unexpectedly ({what}); respawn '
                             f'{p.respawns}/{self.max_respawns} in {delay:g} s')
                    p.restart_at = time.monotonic() + delay
                else:
                    self.say(f'ERROR: {p.spec.name} died unexpectedly ({what}); '
                             'shutting the graph down')
                    self.failed = True
                    p.done = True
                    self.request_stop(f'{p.spec.name} died')
            if all(p.done for p in self.procs):
                self.request_stop('every node has exited')
        self.say(f'shutting down: {self.stop_reason}')
        self.shutdown()
        return 1 if self.failed else 0

    def shutdown(self):
        alive = [p for p in self.procs if p.popen and p.popen.poll() is None]
        for sig, wait in ((signal.SIGINT, self.sigint_timeout), (signal.SIGTERM, 5.0),
                          (signal.SIGKILL, 5.0)):
            for p in alive:
                try:
                    os.killpg(p.popen.pid, sig)
                except ProcessLookupError:
                    pass
            end = time.monotonic() + wait
            while time.monotonic() < end and any(p.popen.poll() is None for p in alive):
                time.sleep(0.05)
            left = [p for p in alive if p.popen.poll() is None]
            if left and sig != signal.SIGKILL:
                self.say(f'{", ".join(p.spec.name for p in left)} ignored '
                         f'{signal.Signals(sig).name} for {wait} s; escalating')
            alive = left
            if not alive:
                break
        for p in self.procs:
            if p.reader:
                p.reader.join(timeout=2)
            if p.popen and not p.done:
                code = self.exit_code(p)
                p.exit_codes.append(code)
                p.done = True
                if code not in OK_SHUTDOWN_CODES:
                    self.say(f'ERROR: {p.spec.name} did not shut down cleanly '
                             f'({describe_exit(code)})')
                    self.failed = True
        summary = ', '.join(f'{p.spec.name}='
                            f'{describe_exit(p.exit_codes[-1]) if p.exit_codes else "?"}'
                            + (f' (respawned {p.respawns}x)' if p.respawns else '')
                            for p in self.procs)
        self.say(f'stopped: {summary}')


def teardown_grace(sigint_timeout: float) -> float:
    """The seconds a node has from its stop to its exit (ros_io's teardown watchdog): just under
    the SIGINT timeout, so that the watchdog, not SIGTERM, ends a stuck teardown."""
    return max(1.0, sigint_timeout - 2.0)


def describe_exit(code: Optional[int]) -> str:
    if code is None:
        return 'running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}'


def fastdds_profile() -> str:
    """The Fast DDS participant defaults of TTC-X (config/fastdds.xml: a 0.5 s discovery
    announcement period, so that a respawned node is found by every peer within ~0.5 s), or ""
    where it is not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory('ttcx_bringup')) / 'config' / 'fastdds.xml'
    except (ImportError, LookupError, ValueError):
        return ''
    return str(path) if path.is_file() else ''


def build_env(args) -> Dict[str, str]:
    env = dict(os.environ)
    if args.domain_id is not None:
        domain = args.domain_id
    elif env.get('ROS_DOMAIN_ID', '').strip():
        domain = int(env['ROS_DOMAIN_ID'])
    else:
        domain = pick_domain()
    if not 0 <= domain <= 232:
        raise GraphError(f'ROS_DOMAIN_ID {domain} out of range 0..232')
    env['ROS_DOMAIN_ID'] = str(domain)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    profile = fastdds_profile()
    if profile and not env.get('FASTRTPS_DEFAULT_PROFILES_FILE'):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    env['PYTHONUNBUFFERED'] = '1'
    env[ENV_TEARDOWN_GRACE_S] = f'{teardown_grace(args.sigint_timeout):g}'
    env[ENV_EXECUTOR] = getattr(args, 'executor', 'events')
    env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    # one id per launch: a respawned controller resumes its policy file only within its run
    env['TTCX_RUN_ID'] = f'{time.strftime("%Y%m%d-%H%M%S")}-{os.getpid()}'
    problem = security_problem(env)
    if problem:
        raise GraphError(problem)
    return env


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ttcx launch', description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('graph', type=Path, help='graph file (graphs/*.yaml)')
    ap.add_argument('--cameras', help="comma-separated camera ids (default: the graph's)")
    ap.add_argument('--num-cameras', type=int, help="only the first N of the graph's cameras")
    ap.add_argument('--arg', action='append', metavar='NAME=VALUE',
                    help="override one of the graph's args (repeatable)")
    ap.add_argument('--scenario', help='shortcut for --arg scenario=...')
    ap.add_argument('--seed', type=int, help='shortcut for --arg seed=...')
    ap.add_argument('--params-file', action='append', metavar='NODE=PATH',
                    help='extra parameters file for one node (repeatable)')
    ap.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE',
                    help='set one parameter of one node, or of every node a pattern matches '
                         '(controller_*.peer_timeout_s=30; repeatable)')
    ap.add_argument('--only', metavar='NAME,...', help='start only these nodes')
    ap.add_argument('--group', action='append', metavar='NAME[:N]',
                    help='run the per-camera nodes NAME_<camera> (e.g. controller) in one '
                         'process with one executor, or one process per N cameras '
                         '(repeatable)')
    ap.add_argument('--executor', choices=('events', 'single'), default='events',
                    help="every process's executor: events (default: rclpy's EventsExecutor "
                         'where all its nodes allow it; a 100-camera group ~10x faster than '
                         'single) or single (the single-threaded executor everywhere)')
    ap.add_argument('--group-executor', choices=('events', 'single'),
                    help="the node groups' executor only (default: --executor's)")
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: ROS_DOMAIN_ID or a '
                                                  'free one)')
    ap.add_argument('--respawn', action='store_true', help='respawn every node that dies')
    ap.add_argument('--no-nice', action='store_true',
                    help="ignore the graph's nice keys: every node at the launcher's priority")
    ap.add_argument('--nice', action='append', metavar='NODE[,NODE...]=N',
                    help='run these nodes (names or patterns, controller_*) at nice N (0-19), '
                         "whatever the graph's key says, e.g. monitor,route_planner,dashboard=10")
    ap.add_argument('--max-respawns', type=int, default=5, help='per node (default 5)')
    ap.add_argument('--duration', type=float, help='stop cleanly after this many seconds')
    ap.add_argument('--sigint-timeout', type=float, default=10.0,
                    help='seconds a node gets to exit after SIGINT before SIGTERM (default 10)')
    ap.add_argument('--log-dir', type=Path, help='run folder for logs and generated params '
                                                 '(default runs/launch-<time>)')
    ap.add_argument('--dry-run', action='store_true', help='check the graph, print, start nothing')
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    run_dir = (args.log_dir or Path('runs') / time.strftime('launch-%Y%m%d-%H%M%S')).resolve()
    try:
        specs = group_specs(load_graph(args.graph.resolve(), args, run_dir), args.group,
                            args.group_executor or args.executor)
        if not specs:
            raise GraphError('the graph has no nodes to start')
        env = build_env(args)
    except GraphError as e:
        print(f'[ttcx_launch] ERROR: {e}', file=sys.stderr, flush=True)
        return 2
    (run_dir / 'logs').mkdir(parents=True, exist_ok=True)
    launcher = Launcher(specs, env, run_dir, args.max_respawns, args.sigint_timeout,
                        color=sys.stdout.isatty())
    if args.dry_run:
        for s in specs:  # as a shell would start it (the launcher lowers the priority itself)
            print(shlex.join((['nice', '-n', str(s.nice)] if s.nice else [])
                             + launcher.command(s)))
        return 0
    launcher.say(f'graph {args.graph} : {len(specs)} nodes, ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}, '
                 f'discovery {env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}, logs in {run_dir}')

    def on_signal(signum, _frame):
        launcher.request_stop(f'{signal.Signals(signum).name} received')

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return launcher.run(args.duration)


if __name__ == '__main__':
    sys.exit(main())
