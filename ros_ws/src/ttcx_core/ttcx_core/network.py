"""The road network TTC-X runs on: nodes, directed links, cameras and their orientations.

Pure Python (no rclpy). A network is scenario *data*: it is loaded from a YAML file
(``scenarios/<name>/network.yaml``), validated with errors that name the offending key, and
handed to every core (simulator, predictor, controllers) as a frozen :class:`Network`.
"""

from dataclasses import dataclass
import hashlib
import json
import math
from pathlib import Path
import re
from typing import Dict, List, Mapping, Sequence, Tuple

import numpy as np
import yaml

NODE_KINDS = ('intersection', 'boundary')


SCENARIO_RESOURCE = 'ttcx_scenarios'  # ament index resource type of packages shipping scenarios


def scenario_dirs() -> List[Path]:
    """The folders of shipped scenarios: ``share/<package>/scenarios`` of every package that
    registers the ament index resource type ``ttcx_scenarios`` (``ttcx_sim_bridge`` does).

    The one data lookup of ttcx_core (docs/architecture.md): the base finds scenario data
    through the ament index, never by importing the package that ships it."""
    try:
        from ament_index_python.resources import get_resources
        found = get_resources(SCENARIO_RESOURCE)
    except (ImportError, LookupError, ValueError, EnvironmentError):
        return []
    out = [Path(prefix) / 'share' / pkg / 'scenarios' for pkg, prefix in sorted(found.items())]
    return [d for d in out if d.is_dir()]


class NetworkError(ValueError):
    """A network description is invalid; the message names the offending key."""


@dataclass(frozen=True)
class Node:
    id: str
    kind: str  # one of NODE_KINDS
    x: float  # metres, east
    y: float  # metres, north


@dataclass(frozen=True)
class Link:
    id: str  # "from-to"
    from_node: str
    to_node: str
    length_m: float
    lanes: int
    speed_limit: float  # m/s
    sumo_edges: Tuple[str, ...] = ()


@dataclass(frozen=True)
class Orientation:
    index: int
    name: str
    link_ids: Tuple[str, ...]


@dataclass(frozen=True)
class Camera:
    camera_id: str
    node_id: str
    orientations: Tuple[Orientation, ...]
    slew_time_s: float
    min_dwell_s: float

    @property
    def num_orientations(self) -> int:
        return len(self.orientations)


@dataclass(frozen=True)
class Network:
    """A validated network. ``links`` order is the link order of every per-link array."""

    name: str
    step_s: float
    nodes: Tuple[Node, ...]
    links: Tuple[Link, ...]
    cameras: Tuple[Camera, ...]
    #: traffic keeps left (SUMO's ``<net lefthand="true">``: the UK, India, Japan, Australia...);
    #: where each direction is drawn, not the topology (the fingerprint leaves it out)
    lefthand: bool = False

    def __post_init__(self):
        validate(self)

    @property
    def link_ids(self) -> Tuple[str, ...]:
        return tuple(link.id for link in self.links)

    def link_index(self) -> Dict[str, int]:
        return {link.id: i for i, link in enumerate(self.links)}

    def camera(self, camera_id: str) -> Camera:
        for cam in self.cameras:
            if cam.camera_id == camera_id:
                return cam
        raise KeyError(f'unknown camera {camera_id!r}; cameras: '
                       f'{", ".join(c.camera_id for c in self.cameras)}')

    def fingerprint(self) -> str:
        """Sha256 of the topology (nodes, links, orientations): what a trained model depends on."""
        topo = {
            'nodes': sorted(n.id for n in self.nodes),
            'links': [[link.id, link.from_node, link.to_node] for link in self.links],
            'cameras': [[c.camera_id, c.node_id, [list(o.link_ids) for o in c.orientations]]
                        for c in self.cameras],
        }
        return hashlib.sha256(json.dumps(topo, sort_keys=True).encode()).hexdigest()

    def link_adjacency(self) -> List[List[int]]:
        """Link-to-link adjacency (the paper's STGP graph): A[p][q] = 1 when link p = (i, j)
        feeds link q = (j, k). No self-loops; the model adds them (A + I)."""
        n = len(self.links)
        adj = [[0] * n for _ in range(n)]
        for p, lp in enumerate(self.links):
            for q, lq in enumerate(self.links):
                if p != q and lp.to_node == lq.from_node:
                    adj[p][q] = 1
        return adj


def validate(net: Network) -> None:
    """Raise :class:`NetworkError` unless ``net`` is consistent."""
    if not net.name:
        raise NetworkError('name: must be a non-empty string')
    if not (isinstance(net.step_s, (int, float)) and math.isfinite(net.step_s) and net.step_s > 0):
        raise NetworkError(f'step_s: must be a positive number of seconds, got {net.step_s!r}')
    node_ids = set()
    for n in net.nodes:
        if n.id in node_ids:
            raise NetworkError(f'nodes.{n.id}: duplicate node id')
        if n.kind not in NODE_KINDS:
            raise NetworkError(f'nodes.{n.id}.kind: {n.kind!r} is not one of {NODE_KINDS}')
        if not all(math.isfinite(v) for v in (n.x, n.y)):
            raise NetworkError(f'nodes.{n.id}: x and y must be finite numbers')
        node_ids.add(n.id)
    link_ids = set()
    for link in net.links:
        key = f'links.{link.id}'
        if link.id in link_ids:
            raise NetworkError(f'{key}: duplicate link id')
        base = f'{link.from_node}-{link.to_node}'
        if link.id != base and not re.fullmatch(re.escape(base) + r'#\d+', link.id):
            raise NetworkError(f'{key}: id must be "from-to" ({link.from_node}-{link.to_node}), '
                               'with "#k" for the k-th parallel link')
        for end in (link.from_node, link.to_node):
            if end not in node_ids:
                raise NetworkError(f'{key}: node {end!r} is not a node of the network')
        if link.from_node == link.to_node:
            raise NetworkError(f'{key}: a link cannot start and end at the same node')
        if not (math.isfinite(link.length_m) and link.length_m > 0):
            raise NetworkError(f'{key}.length_m: must be > 0, got {link.length_m!r}')
        if not (isinstance(link.lanes, int) and link.lanes >= 1):
            raise NetworkError(f'{key}.lanes: must be an integer >= 1, got {link.lanes!r}')
        if not (math.isfinite(link.speed_limit) and link.speed_limit > 0):
            raise NetworkError(f'{key}.speed_limit: must be > 0 m/s, got {link.speed_limit!r}')
        link_ids.add(link.id)
    cam_ids = set()
    for cam in net.cameras:
        key = f'cameras.{cam.camera_id}'
        if cam.camera_id in cam_ids:
            raise NetworkError(f'{key}: duplicate camera id')
        cam_ids.add(cam.camera_id)
        if cam.node_id not in node_ids:
            raise NetworkError(f'{key}.node: {cam.node_id!r} is not a node of the network')
        if not cam.orientations:
            raise NetworkError(f'{key}.orientations: a camera needs at least one orientation')
        for name in ('slew_time_s', 'min_dwell_s'):
            v = getattr(cam, name)
            if not (math.isfinite(v) and v >= 0):
                raise NetworkError(f'{key}.{name}: must be >= 0 seconds, got {v!r}')
        for i, o in enumerate(cam.orientations):
            okey = f'{key}.orientations[{i}]'
            if o.index != i:
                raise NetworkError(f'{okey}: index {o.index} out of order')
            if not o.link_ids:
                raise NetworkError(f'{okey}.links: an orientation must cover at least one link')
            for j, lid in enumerate(o.link_ids):
                if lid not in link_ids:
                    raise NetworkError(f'{okey}.links[{j}]: {lid!r} is not a link of the network')
                link = next(x for x in net.links if x.id == lid)
                if cam.node_id not in (link.from_node, link.to_node):
                    raise NetworkError(f'{okey}.links[{j}]: link {lid} does not touch node '
                                       f'{cam.node_id}, where the camera is mounted')


def _need(mapping: Mapping, key: str, where: str):
    if not isinstance(mapping, Mapping):
        raise NetworkError(f'{where}: expected a mapping, got {type(mapping).__name__}')
    if key not in mapping:
        raise NetworkError(f'{where}.{key}: missing')
    return mapping[key]


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NetworkError(f'{where}: expected a number, got {value!r}')
    return float(value)


def link_ends(lid: str, node_ids, where: str = '') -> Tuple[str, str]:
    """(from, to) of a link id ``"from-to"`` (``"from-to#k"``: the k-th parallel link) whose node
    ids may themselves hold ``-`` or ``#`` (SUMO's ``cluster_1_2_#2more``, OSM's ``-4711``): the
    one split at a ``-`` whose two sides are nodes of ``node_ids``; none or several is an error
    naming the id."""
    where = where or f'links.{lid}'
    found = []
    for i, ch in enumerate(lid):
        if ch != '-':
            continue
        a, rest = lid[:i], lid[i + 1:]
        if a not in node_ids:
            continue
        m = re.fullmatch(r'(.+)#\d+', rest)
        for b in {rest} | ({m.group(1)} if m else set()):
            if b in node_ids:
                found.append((a, b))
    if len(found) > 1:
        raise NetworkError(f'{where}: ambiguous link id: it reads as '
                           + ' or '.join(f'{a!r} -> {b!r}' for a, b in found))
    parts = lid.split('-')
    if not found and len(parts) == 2 and all(parts):  # plain ids: name the end that is missing
        for end in (parts[0], re.sub(r'#\d+$', '', parts[1])):
            if end not in node_ids:
                raise NetworkError(f'{where}: node {end!r} is not a node of the network')
    if not found:
        raise NetworkError(f'{where}: link ids are "from-to" ids of two nodes of the network, '
                           'e.g. "1-2" ("1-2#2" for a second parallel link)')
    return found[0]


def network_from_dict(data: Mapping, source: str = '<dict>') -> Network:
    """Build a validated :class:`Network` from the YAML structure documented in
    ``scenarios/flatbush/network.yaml``."""
    if not isinstance(data, Mapping):
        raise NetworkError(f'{source}: the top level must be a mapping')
    known = {'name', 'step_s', 'speed_limit', 'nodes', 'links', 'cameras', 'lefthand'}
    for key in data:
        if key not in known:
            raise NetworkError(f'{key}: unknown key (known: {", ".join(sorted(known))})')
    default_limit = _number(data.get('speed_limit', 11.176), 'speed_limit')
    raw_nodes = _need(data, 'nodes', source)
    if not isinstance(raw_nodes, Mapping) or not raw_nodes:
        raise NetworkError('nodes: expected a non-empty mapping of node id -> {kind, x, y}')
    nodes = []
    for nid, spec in raw_nodes.items():
        where = f'nodes.{nid}'
        nodes.append(Node(id=str(nid), kind=str(_need(spec, 'kind', where)),
                          x=_number(_need(spec, 'x', where), where + '.x'),
                          y=_number(_need(spec, 'y', where), where + '.y')))
    pos = {n.id: (n.x, n.y) for n in nodes}
    raw_links = _need(data, 'links', source)
    if not isinstance(raw_links, Mapping) or not raw_links:
        raise NetworkError('links: expected a non-empty mapping of "from-to" -> {lanes, ...}')
    links = []
    for lid, spec in raw_links.items():
        lid = str(lid)
        where = f'links.{lid}'
        spec = spec or {}
        if not isinstance(spec, Mapping):
            raise NetworkError(f'{where}: expected a mapping')
        a, b = link_ends(lid, pos, where)
        if 'length_m' in spec:
            length = _number(spec['length_m'], where + '.length_m')
        else:
            length = math.dist(pos[a], pos[b])
        lanes = spec.get('lanes', 1)
        if isinstance(lanes, bool) or not isinstance(lanes, int):
            raise NetworkError(f'{where}.lanes: expected an integer, got {lanes!r}')
        edges = spec.get('sumo_edges', [])
        if not isinstance(edges, Sequence) or isinstance(edges, str):
            raise NetworkError(f'{where}.sumo_edges: expected a list of SUMO edge ids')
        links.append(Link(id=lid, from_node=a, to_node=b, length_m=length, lanes=lanes,
                          speed_limit=_number(spec.get('speed_limit', default_limit),
                                              where + '.speed_limit'),
                          sumo_edges=tuple(str(e) for e in edges)))
    cameras = []
    raw_cams = data.get('cameras') or {}
    if not isinstance(raw_cams, Mapping):
        raise NetworkError('cameras: expected a mapping of camera id -> {node, orientations}')
    for cid, spec in raw_cams.items():
        where = f'cameras.{cid}'
        raw_or = _need(spec, 'orientations', where)
        if not isinstance(raw_or, Sequence) or isinstance(raw_or, str):
            raise NetworkError(f'{where}.orientations: expected a list')
        orientations = []
        for i, o in enumerate(raw_or):
            owhere = f'{where}.orientations[{i}]'
            lks = _need(o, 'links', owhere)
            if not isinstance(lks, Sequence) or isinstance(lks, str):
                raise NetworkError(f'{owhere}.links: expected a list of link ids')
            orientations.append(Orientation(index=i, name=str(o.get('name', f'orientation {i}')),
                                            link_ids=tuple(str(x) for x in lks)))
        cameras.append(Camera(camera_id=str(cid), node_id=str(_need(spec, 'node', where)),
                              orientations=tuple(orientations),
                              slew_time_s=_number(spec.get('slew_time_s', 0.0),
                                                  where + '.slew_time_s'),
                              min_dwell_s=_number(spec.get('min_dwell_s', 0.0),
                                                  where + '.min_dwell_s')))
    lefthand = data.get('lefthand', False)
    if not isinstance(lefthand, bool):
        raise NetworkError(f'lefthand: expected true or false, got {lefthand!r}')
    return Network(name=str(data.get('name', source)),
                   step_s=_number(data.get('step_s', 60.0), 'step_s'),
                   nodes=tuple(nodes), links=tuple(links), cameras=tuple(cameras),
                   lefthand=lefthand)


def resolve_scenario(name_or_path: str) -> Path:
    """A scenario name (``flatbush``) or a path to a network YAML file or its folder."""
    p = Path(name_or_path).expanduser()
    if p.is_dir():
        p = p / 'network.yaml'
    if p.is_file():
        return p
    dirs = scenario_dirs()
    for d in dirs:
        shipped = d / name_or_path / 'network.yaml'
        if shipped.is_file():
            return shipped
    names = sorted({s.name for d in dirs for s in d.iterdir() if (s / 'network.yaml').is_file()})
    raise NetworkError(f'scenario {name_or_path!r}: no such file, and not a shipped scenario '
                       f'(shipped: {", ".join(names) or "none"})')


def load_network(name_or_path: str) -> Network:
    """Load and validate a network YAML file (or a shipped scenario by name)."""
    path = resolve_scenario(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise NetworkError(f'{path}: not valid YAML: {e}') from e
    try:
        return network_from_dict(data, source=str(path))
    except NetworkError as e:
        raise NetworkError(f'{path}: {e}') from e


def orientation_masks(net, camera_id: str) -> np.ndarray:
    """[orientations, links] bool: the links each orientation of the camera covers."""
    index = net.link_index()
    cam = net.camera(camera_id)
    masks = np.zeros((cam.num_orientations, len(net.links)), dtype=bool)
    for k, o in enumerate(cam.orientations):
        masks[k, [index[lid] for lid in o.link_ids]] = True
    return masks


def coverage(net, orientations: Mapping[str, int], exclude: str = '') -> np.ndarray:
    """[links] bool: the OR of what the cameras in ``orientations`` cover (minus ``exclude``)."""
    index = net.link_index()
    out = np.zeros(len(net.links), dtype=bool)
    for cam in net.cameras:
        k = orientations.get(cam.camera_id)
        if cam.camera_id == exclude or k is None:
            continue
        for lid in cam.orientations[k].link_ids:
            out[index[lid]] = True
    return out
