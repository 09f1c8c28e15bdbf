"""Any SUMO scenario as a TTC-X network: read a ``.sumocfg`` (net + routes), derive nodes and
links from the SUMO network, and place cameras from a YAML file or automatically (pure Python).

- nodes: the net's junctions (internal ones excluded); a junction with one neighbour or of type
  ``dead_end`` is a boundary node;
- links: the net's normal edges, id ``"<from>-<to>"`` (``#2``, ``#3``... for parallel edges),
  each mapped to its SUMO edge (``Link.sumo_edges``);
- cameras: ``cameras_file`` (the ``cameras:`` format of ``scenarios/flatbush/network.yaml``), or
  the ``k`` junctions with the highest degree (``placement="degree"``) or the most routed traffic
  (``placement="busiest"``: vehicles whose explicit routes enter the junction); each camera gets
  one orientation per neighbouring junction, covering the links to and from it.
"""

from collections import Counter, defaultdict
from pathlib import Path
from typing import Dict, List, Optional, Tuple
import xml.etree.ElementTree as ET

from ttcx_core.network import Camera, Link, Network, NetworkError, Node, Orientation
import yaml


def sumocfg_files(cfg: Path) -> Tuple[Path, List[Path]]:
    """:return: (net file, route files) named by a .sumocfg, resolved against its folder."""
    try:
        root = ET.parse(cfg).getroot()
    except (OSError, ET.ParseError) as e:
        raise NetworkError(f'{cfg}: cannot read the SUMO configuration: {e}') from e
    inp = root.find('input')
    if inp is None or inp.find('net-file') is None:
        raise NetworkError(f'{cfg}: <input><net-file value=.../></input> missing')
    net = cfg.parent / inp.find('net-file').get('value')
    routes = []
    rf = inp.find('route-files')
    if rf is not None and rf.get('value'):
        routes = [cfg.parent / r.strip() for r in rf.get('value').split(',') if r.strip()]
    for f in [net] + routes:
        if not f.is_file():
            raise NetworkError(f'{cfg}: {f} not found')
    return net, routes


def read_sumo_net(net_file: Path):
    """:return: (junctions {id: (type, x, y)},
        edges [(edge id, from, to, lanes, speed, length)])"""
    junctions, edges = {}, []
    try:
        for _, el in ET.iterparse(str(net_file)):
            if el.tag == 'junction' and el.get('type') != 'internal':
                junctions[el.get('id')] = (el.get('type'), float(el.get('x')),
                                           float(el.get('y')))
            elif el.tag == 'edge' and el.get('function') not in ('internal', 'crossing',
                                                                 'walkingarea'):
                lanes = el.findall('lane')
                if lanes:
                    edges.append((el.get('id'), el.get('from'), el.get('to'), len(lanes),
                                  float(lanes[0].get('speed')), float(lanes[0].get('length'))))
    except (OSError, ET.ParseError) as e:
        raise NetworkError(f'{net_file}: cannot read the SUMO network: {e}') from e
    return junctions, edges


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
        for _, el in ET.iterparse(str(rf)):
            if el.tag == 'route' and el.get('edges'):
                for e in el.get('edges').split():
                    use[e] += 1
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
                      for lid, lk in by_id.items() if '#' not in lid},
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
        raise NetworkError(f'{net_file}: no normal edges')
    nb = neighbours(links)
    nodes = [Node(id=j, kind='boundary' if t == 'dead_end' or len(nb[j]) <= 1 else
                  'intersection', x=x, y=y)
             for j, (t, x, y) in junctions.items() if j in nb]
    if cameras_file:
        cameras = cameras_from_yaml(cameras_file, links)
    elif auto_cameras > 0:
        inner = [n.id for n in nodes if n.kind == 'intersection']
        if placement == 'degree':
            score = {j: len(nb[j]) for j in inner}
        elif placement == 'busiest':
            use = route_traffic(route_files)
            if not use:
                raise NetworkError(f'{cfg}: placement "busiest" needs explicit routes in the '
                                   'route files (e.g. from duarouter); use "degree"')
            score = {j: sum(use[lk.sumo_edges[0]] for lk in links if lk.to_node == j)
                     for j in inner}
        else:
            raise NetworkError(f'placement must be degree or busiest, not {placement!r}')
        chosen = sorted(inner, key=lambda j: (-score[j], j))[:auto_cameras]
        cameras = [auto_camera(j, links, nb, slew_time_s, min_dwell_s) for j in sorted(chosen)]
    else:
        cameras = []
    return Network(name=name or cfg.stem, step_s=step_s, nodes=tuple(nodes), links=tuple(links),
                   cameras=tuple(cameras))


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
