"""Any SUMO scenario as a TTC-X network: read a ``.sumocfg`` (net + routes), derive nodes and
links from the SUMO network, and place cameras from a YAML file or automatically (pure Python).

- nodes: the net's junctions (internal ones excluded); a junction with one neighbour or of type
  ``dead_end`` is a boundary node;
- links: the net's normal edges, id ``"<from>-<to>"`` (``#2``, ``#3``... for parallel edges),
  each mapped to its SUMO edge (``Link.sumo_edges``);
- cameras: ``cameras_file`` (the ``cameras:`` format of ``scenarios/flatbush/network.yaml``), or
  the ``k`` junctions with the highest degree (``placement="degree"``) or the most routed traffic
  (``placement="busiest"``: vehicles whose explicit routes enter the junction), or the
  signalised junctions (``placement="signals"``: SUMO type ``traffic_light*``, where cities
  mount their pan-tilt cameras) of highest degree; each camera gets one orientation per
  neighbouring junction, covering the links to and from it.
"""

from collections import Counter, defaultdict
import gzip
import math
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Tuple
import xml.etree.ElementTree as ET

from ttcx_core.network import Camera, Link, Network, NetworkError, Node, Orientation
import yaml


# -- SUMO's XML, plain or gzip-compressed -----------------------------------------------------
# SUMO reads any of its input files gzip-compressed (``city.net.xml.gz``, ``trips.rou.xml.gz``):
# it looks at the content, not the name, and so do these.
GZIP_MAGIC = b'\x1f\x8b'


def open_xml(path: Path):
    """A binary file object of a SUMO XML file, decompressed when it is gzip (by its first two
    bytes, as SUMO decides)."""
    f = open(path, 'rb')
    if f.read(2) == GZIP_MAGIC:
        f.close()
        return gzip.open(path, 'rb')
    f.seek(0)
    return f


def parse_xml(path: Path) -> ET.ElementTree:
    """``ET.parse`` of a plain or gzip-compressed SUMO file (errors: ``OSError`` for a truncated
    gzip, ``ET.ParseError`` for bad XML)."""
    with open_xml(path) as f:
        return ET.parse(f)


def iter_xml(path: Path) -> Iterator[ET.Element]:
    """The elements of a plain or gzip-compressed SUMO file as each one ends
    (``ET.iterparse``'s ``end`` events), without holding the whole file."""
    with open_xml(path) as f:
        for _, el in ET.iterparse(f):
            yield el


def plain_name(path: Path) -> str:
    """A file's name without ``.gz``: what a decompressed copy of it is called."""
    name = Path(path).name
    return name[:-3] if name.endswith('.gz') else name


def _cfg_root(cfg: Path):
    try:
        return parse_xml(cfg).getroot()
    except (OSError, EOFError, ET.ParseError) as e:
        raise NetworkError(f'{cfg}: cannot read the SUMO configuration: {e}') from e


def _file_list(inp, key: str, folder: Path) -> List[Path]:
    el = inp.find(key)
    if el is None or not el.get('value'):
        return []
    return [folder / r.strip() for r in el.get('value').split(',') if r.strip()]


def sumocfg_inputs(cfg: Path) -> Dict[str, List[Path]]:
    """:return: {'net-file': [net], 'route-files': [...], 'additional-files': [...]} named by a
    .sumocfg, resolved against its folder; every one must exist (the error names the first
    missing file and the option naming it)."""
    cfg = Path(cfg)
    if not cfg.is_file():
        raise NetworkError(f'{cfg}: SUMO configuration not found')
    inp = _cfg_root(cfg).find('input')
    if inp is None or inp.find('net-file') is None:
        raise NetworkError(f'{cfg}: <input><net-file value=.../></input> missing')
    files = {k: _file_list(inp, k, cfg.parent)
             for k in ('net-file', 'route-files', 'additional-files')}
    for key, paths in files.items():
        for f in paths:
            if not f.is_file():
                raise NetworkError(f'{cfg}: {key} {f} not found')
    return files


def sumocfg_options(cfg: Path) -> Dict[str, str]:
    """Every option a .sumocfg sets ({name: value}, sections flattened: ``time-to-teleport``,
    ``device.rerouting.period``, ...)."""
    return {opt.tag: opt.get('value', '') for section in _cfg_root(Path(cfg)) for opt in section
            if isinstance(opt.tag, str)}


def sumo_time_s(value: str) -> float:
    """A SUMO time value in seconds: ``"3600"``, ``"3600.5"`` or ``"[[d:]h:]m:s"``."""
    parts = value.strip().split(':')
    if not 1 <= len(parts) <= 4:
        raise ValueError(f'not a SUMO time: {value!r}')
    total = 0.0
    for part, unit in zip(reversed(parts), (1.0, 60.0, 3600.0, 86400.0)):
        total += float(part) * unit
    return total


def scenario_window_min(cfg: Path) -> Dict[str, float]:
    """The time window a .sumocfg simulates (``<time><begin/><end/>``), as the graph's
    ``begin_min`` / ``end_min`` (only those it sets); a window that cannot be read, or does not
    end after it begins, is an error naming the file."""
    opts = sumocfg_options(cfg)
    out = {}
    for key, arg in (('begin', 'begin_min'), ('end', 'end_min')):
        if opts.get(key):
            try:
                out[arg] = sumo_time_s(opts[key]) / 60.0
            except ValueError as e:
                raise NetworkError(f'{cfg}: <time><{key} value="{opts[key]}"/>: {e}') from e
    if out.get('end_min', math.inf) <= out.get('begin_min', 0.0) or out.get('begin_min', 0) < 0:
        raise NetworkError(f'{cfg}: <time>: the end must come after the begin (begin '
                           f'{opts.get("begin")}, end {opts.get("end")})')
    return out


def scenario_step_length_s(cfg: Path, step_s: float = 60.0) -> Optional[float]:
    """The SUMO step length a .sumocfg sets (``<step-length>``; None: it sets none, the twin's
    1 s applies); one that does not divide the control step ``step_s`` is an error naming the
    file (the twin reads its cameras per SUMO step, a whole number of them per control step)."""
    value = sumocfg_options(cfg).get('step-length')
    if not value:
        return None
    try:
        length = float(value)
    except ValueError:
        length = -1.0
    ratio = step_s / length if length > 0 else 0.0
    if length <= 0 or abs(ratio - round(ratio)) > 1e-9:
        raise NetworkError(f'{cfg}: <step-length value="{value}"/>: the control step of '
                           f'{step_s:g} s must be a whole number of SUMO steps (e.g. 1, 0.5, 0.1)')
    return length


def sumocfg_files(cfg: Path) -> Tuple[Path, List[Path]]:
    """:return: (net file, route files) named by a .sumocfg, resolved against its folder."""
    files = sumocfg_inputs(cfg)
    return files['net-file'][0], files['route-files']


# -- SUMO's outputs into the run folder, never the user's -------------------------------------
# file-valued options of sumo that write (sumo --save-template: the type FILE ones of the
# output, report and device sections); any other option ending in -output / .output too
_WRITING = {'netstate-dump', 'log', 'message-log', 'error-log', 'save-state.prefix',
            'save-state.files', 'save-configuration', 'save-template', 'save-schema'}
# additional-file elements whose "file" (or "output") attribute is an output
_OUTPUT_TAGS = {'e1Detector', 'inductionLoop', 'e2Detector', 'laneAreaDetector', 'e3Detector',
                'entryExitDetector', 'instantInductionLoop', 'edgeData', 'laneData',
                'edgeRelations', 'tazRelations', 'routeProbe', 'vTypeProbe', 'calibrator',
                'routeCalibrator', 'mesoCalibrator', 'multiEntryExitDetector'}


def _is_output_option(name: str) -> bool:
    return name in _WRITING or name.endswith('-output') or name.endswith('.output')


def redirect_outputs(cfg: Path, out_dir: Path) -> Tuple[List[str], Dict[str, str]]:
    """Command-line options that send every output a user's .sumocfg names (tripinfo, summary,
    logs, the detectors and edge data of its additional files, ...) into ``out_dir``;
    additional files that name outputs are rewritten into ``out_dir/inputs`` with those paths
    replaced (their other relative paths made absolute). The user's folder is never written.

    :return: (sumo options to append after ``-c cfg``, {original path: redirected path})
    """
    cfg = Path(cfg).resolve()
    out_dir = Path(out_dir).resolve()
    root = _cfg_root(cfg)
    opts: List[str] = []
    moved: Dict[str, str] = {}
    used = Counter()

    def target(value: str, base: Path) -> str:
        src = str((base / value).resolve())
        if src in moved:  # several detectors writing one file keep writing one file
            return moved[src]
        name = Path(value).name or 'output'
        used[name] += 1
        if used[name] > 1:
            stem, dot, ext = name.partition('.')
            name = f'{stem}_{used[name]}{dot}{ext}'
        moved[src] = str(out_dir / name)
        return moved[src]

    for section in root:
        for opt in section:
            value = opt.get('value')
            if value and _is_output_option(opt.tag):
                opts += [f'--{opt.tag}', target(value, cfg.parent)]
    if any(opt.tag in ('output-prefix', 'output-suffix') and opt.get('value')
           for section in root for opt in section):
        opts += ['--output-prefix', '', '--output-suffix', '']  # they would leave out_dir
    additional = sumocfg_inputs(cfg)['additional-files']
    if additional:
        rewritten = []
        for f in additional:
            try:
                tree = parse_xml(f)
            except (OSError, EOFError, ET.ParseError) as e:
                raise NetworkError(f'{cfg}: additional-files {f}: cannot read it: {e}') from e
            changed = False
            for el in tree.getroot().iter():
                for attr in ('file', 'output', 'href'):
                    value = el.get(attr)
                    if not value:
                        continue
                    if el.tag in _OUTPUT_TAGS and attr in ('file', 'output'):
                        el.set(attr, target(value, f.parent))
                        changed = True
                    elif not Path(value).is_absolute():
                        el.set(attr, str((f.parent / value).resolve()))
                        changed = True
            if changed:
                dest = out_dir / 'inputs' / plain_name(f)  # written uncompressed
                dest.parent.mkdir(parents=True, exist_ok=True)
                tree.write(dest, encoding='unicode')
                rewritten.append(str(dest))
            else:
                rewritten.append(str(f.resolve()))
        opts += ['--additional-files', ','.join(rewritten)]
    if moved:
        out_dir.mkdir(parents=True, exist_ok=True)
    return opts, moved


# vehicle classes of road traffic, the traffic a camera of the network counts: an edge none of
# whose lanes allows one of them (a footpath, a cycle track, tram or rail tracks, a pedestrian
# zone open to deliveries only) is not a link (SUMO's permission model: a lane's ``allow`` list,
# or every class but its ``disallow`` list, or every class)
ROAD_CLASSES = frozenset({'passenger', 'private', 'taxi', 'bus', 'coach', 'truck', 'trailer',
                          'evehicle', 'hov'})


def _lane_allows_road_traffic(lane) -> bool:
    allow, disallow = lane.get('allow'), lane.get('disallow')
    if allow is not None:
        classes = set(allow.split())
        return 'all' in classes or bool(classes & ROAD_CLASSES)
    if disallow is not None:
        classes = set(disallow.split())
        return 'all' not in classes and not ROAD_CLASSES <= classes
    return True


def read_sumo_net(net_file: Path):
    """:return: (junctions {id: (type, x, y)},
        edges [(edge id, from, to, lanes, speed, length)]) of the road edges: those with a lane
        that allows road traffic (:data:`ROAD_CLASSES`); ``lanes`` counts all of their lanes
        (a lane index of a closure is SUMO's)"""
    junctions, edges = {}, []
    try:
        for el in iter_xml(net_file):
            if el.tag == 'junction' and el.get('type') != 'internal':
                junctions[el.get('id')] = (el.get('type'), float(el.get('x')),
                                           float(el.get('y')))
            elif el.tag == 'edge' and el.get('function') not in ('internal', 'crossing',
                                                                 'walkingarea'):
                lanes = el.findall('lane')  # all of them: closures index SUMO's lanes
                if any(_lane_allows_road_traffic(lane) for lane in lanes):
                    edges.append((el.get('id'), el.get('from'), el.get('to'), len(lanes),
                                  float(lanes[0].get('speed')), float(lanes[0].get('length'))))
    except (OSError, EOFError, ET.ParseError) as e:
        raise NetworkError(f'{net_file}: cannot read the SUMO network: {e}') from e
    return junctions, edges


def net_is_lefthand(net_file: Path) -> bool:
    """SUMO's ``<net lefthand="true">`` (netconvert ``--lefthand``: traffic keeps left)."""
    try:
        with open_xml(net_file) as f:
            for _, el in ET.iterparse(f, events=('start',)):
                return el.tag == 'net' and el.get('lefthand', 'false').lower() in ('true', '1')
    except (OSError, EOFError, ET.ParseError) as e:
        raise NetworkError(f'{net_file}: cannot read the SUMO network: {e}') from e
    return False


def links_from_edges(edges) -> List[Link]:
    seen = Counter()
    links = []
    for eid, a, b, lanes, speed, length in edges:
        base = f'{a}-{b}'
        seen[base] += 1
        lid = base if seen[base] == 1 else f'{base}#{seen[base]}'
        links.append(Link(id=lid, from_node=a, to_node=b, length_m=max(length, 0.1), lanes=lanes,
                          speed_limit=speed, sumo_edges=(eid,)))
    return links


def neighbours(links: List[Link]) -> Dict[str, set]:
    nb = defaultdict(set)
    for lk in links:
        nb[lk.from_node].add(lk.to_node)
        nb[lk.to_node].add(lk.from_node)
    return nb


def auto_camera(node_id: str, links: List[Link], nb: Dict[str, set], slew_time_s: float,
                min_dwell_s: float) -> Camera:
    orientations = []
    for j in sorted(nb[node_id]):
        covered = tuple(lk.id for lk in links
                        if {lk.from_node, lk.to_node} == {node_id, j})
        orientations.append(Orientation(index=len(orientations), name=f'towards {j}',
                                        link_ids=covered))
    return Camera(camera_id=node_id, node_id=node_id, orientations=tuple(orientations),
                  slew_time_s=slew_time_s, min_dwell_s=min_dwell_s)


def route_traffic(route_files: List[Path]) -> Counter:
    """Vehicles per edge over the explicit routes of the route files."""
    use = Counter()
    for rf in route_files:
        try:
            for el in iter_xml(rf):
                if el.tag == 'route' and el.get('edges'):
                    for e in el.get('edges').split():
                        use[e] += 1
        except (OSError, EOFError, ET.ParseError) as e:
            raise NetworkError(f'{rf}: cannot read the route file: {e}') from e
    return use


def cameras_from_yaml(path: Path, links: List[Link]) -> List[Camera]:
    from ttcx_core.network import network_from_dict  # the same validation as shipped scenarios
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise NetworkError(f'{path}: {e}') from e
    if not isinstance(data, dict) or 'cameras' not in data:
        raise NetworkError(f'{path}: expected a top-level "cameras:" mapping')
    by_id = {lk.id: lk for lk in links}
    nodes = {lk.from_node for lk in links} | {lk.to_node for lk in links}
    stub = {'name': 'import', 'nodes': {n: {'kind': 'intersection', 'x': 0.0, 'y': 0.0}
                                        for n in nodes},
            'links': {lid: {'lanes': lk.lanes, 'length_m': lk.length_m}
                      for lid, lk in by_id.items()},
            'cameras': data['cameras']}
    try:
        return list(network_from_dict(stub, str(path)).cameras)
    except NetworkError as e:
        raise NetworkError(f'{path}: {e}') from e


def network_from_sumocfg(cfg: Path, name: Optional[str] = None, step_s: float = 60.0,
                         cameras_file: Optional[Path] = None, auto_cameras: int = 0,
                         placement: str = 'degree', slew_time_s: float = 3.0,
                         min_dwell_s: float = 0.0) -> Network:
    cfg = Path(cfg)
    net_file, route_files = sumocfg_files(cfg)
    junctions, edges = read_sumo_net(net_file)
    links = links_from_edges(edges)
    if not links:
        raise NetworkError(f'{net_file}: no road edges (an edge with a lane that allows cars, '
                           'buses or trucks: ROAD_CLASSES)')
    nb = neighbours(links)
    nodes = [Node(id=j, kind='boundary' if t == 'dead_end' or len(nb[j]) <= 1 else
                  'intersection', x=x, y=y)
             for j, (t, x, y) in junctions.items() if j in nb]
    if cameras_file:
        cameras = cameras_from_yaml(cameras_file, links)
    elif auto_cameras < 0:
        raise NetworkError(f'auto_cameras must be >= 0, not {auto_cameras}')
    elif auto_cameras > 0:
        inner = [n.id for n in nodes if n.kind == 'intersection']
        if not inner:
            raise NetworkError(
                f'{net_file}: no junction can hold a camera (a camera needs a junction that is '
                f'not a dead end, with at least two neighbouring junctions; the net has '
                f'{len(nodes)} junctions, all boundary nodes)')
        if placement == 'signals':
            inner = [j for j in inner if junctions[j][0].startswith('traffic_light')]
            if auto_cameras > len(inner):
                raise NetworkError(
                    f'auto_cameras {auto_cameras}: {net_file} has only {len(inner)} signalised '
                    f'junctions (type traffic_light) that can hold a camera; use placement '
                    f'"degree" to take unsignalised ones too')
        if auto_cameras > len(inner):
            raise NetworkError(
                f'auto_cameras {auto_cameras}: {net_file} has only {len(inner)} junctions that '
                f'can hold a camera (of {len(nodes)} junctions)')
        if placement in ('degree', 'signals'):
            score = {j: len(nb[j]) for j in inner}
        elif placement == 'busiest':
            use = route_traffic(route_files)
            if not use:
                raise NetworkError(f'{cfg}: placement "busiest" needs explicit routes in the '
                                   'route files (e.g. from duarouter); use "degree"')
            score = {j: sum(use[lk.sumo_edges[0]] for lk in links if lk.to_node == j)
                     for j in inner}
        else:
            raise NetworkError(f'placement must be degree, busiest or signals, not '
                               f'{placement!r}')
        chosen = sorted(inner, key=lambda j: (-score[j], j))[:auto_cameras]
        cameras = [auto_camera(j, links, nb, slew_time_s, min_dwell_s) for j in sorted(chosen)]
    else:
        cameras = []
    return Network(name=name or cfg.stem, step_s=step_s, nodes=tuple(nodes), links=tuple(links),
                   cameras=tuple(cameras), lefthand=net_is_lefthand(net_file))


def load_scenario(scenario: str, step_s: float = 60.0, cameras_file: str = '',
                  auto_cameras: int = 0, placement: str = 'degree'):
    """A shipped scenario name / network YAML, or a user's .sumocfg.

    :return: (network, sumocfg path or '', net file or None)
    """
    from dataclasses import replace

    from ttcx_core.network import load_network
    from .sumo_scenario import shipped_net_file
    if scenario.endswith('.sumocfg'):
        net = network_from_sumocfg(Path(scenario), step_s=step_s,
                                   cameras_file=Path(cameras_file) if cameras_file else None,
                                   auto_cameras=auto_cameras, placement=placement)
        return net, scenario, None
    net = load_network(scenario)
    if cameras_file:
        net = replace(net, cameras=tuple(cameras_from_yaml(Path(cameras_file), list(net.links))))
    return replace(net, step_s=step_s), '', shipped_net_file(scenario)


def main(argv=None) -> int:
    """``scenario_cameras SCENARIO [--auto-cameras N] ...``: the camera ids the bridge will have
    for these parameters, as JSON on stdout (the launcher asks this before it starts the
    per-camera nodes); bad input: the reason on stderr, exit 2."""
    import argparse
    import json
    import sys
    ap = argparse.ArgumentParser(prog='scenario_cameras', description=main.__doc__.split(';')[0])
    ap.add_argument('scenario', help='shipped scenario name, network YAML path, or a .sumocfg')
    ap.add_argument('--cameras-file', default='', help='YAML with a cameras: mapping')
    ap.add_argument('--auto-cameras', type=int, default=0,
                    help='.sumocfg without cameras file: place this many cameras')
    ap.add_argument('--placement', default='degree', help='degree | busiest | signals')
    a = ap.parse_args(argv)
    try:
        net, _, _ = load_scenario(a.scenario, cameras_file=a.cameras_file,
                                  auto_cameras=a.auto_cameras, placement=a.placement)
    except (NetworkError, OSError) as e:
        print(f'scenario {a.scenario}: {e}', file=sys.stderr)
        return 2
    if not net.cameras:
        print(f'scenario {a.scenario}: no cameras (a .sumocfg needs auto_cameras > 0 or a '
              'cameras_file)', file=sys.stderr)
        return 2
    user = a.scenario.endswith('.sumocfg')
    try:  # a user's scenario runs its own time window unless the user says otherwise
        window = scenario_window_min(Path(a.scenario)) if user else {}
        if user:
            scenario_step_length_s(Path(a.scenario), net.step_s)
    except NetworkError as e:
        print(f'scenario {a.scenario}: {e}', file=sys.stderr)
        return 2
    print(json.dumps({'scenario': a.scenario, 'shipped': not user,
                      'junctions': len(net.nodes),
                      'links': len(net.links),
                      'cameras': [c.camera_id for c in net.cameras],
                      'args': window}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
