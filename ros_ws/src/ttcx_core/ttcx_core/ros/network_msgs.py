"""Conversions between :class:`~ttcx_core.network.Network` and ttcx_msgs messages.

No rclpy here: the generated message classes are plain Python.
"""

import numpy as np
from ttcx_msgs.msg import CameraSpec, LinkSpec, NetworkDescription, NodeSpec, OrientationSpec

from ..network import Camera, Link, Network, Node, Orientation

_KIND_TO_MSG = {'intersection': NodeSpec.KIND_INTERSECTION, 'boundary': NodeSpec.KIND_BOUNDARY}
_KIND_FROM_MSG = {v: k for k, v in _KIND_TO_MSG.items()}


def network_to_msg(net: Network) -> NetworkDescription:
    msg = NetworkDescription(name=net.name, fingerprint=net.fingerprint(),
                             step_s=float(net.step_s), lefthand=bool(net.lefthand))
    msg.nodes = [NodeSpec(id=n.id, kind=_KIND_TO_MSG[n.kind], x=n.x, y=n.y) for n in net.nodes]
    msg.links = [LinkSpec(id=lk.id, from_node=lk.from_node, to_node=lk.to_node,
                          length_m=lk.length_m, lanes=lk.lanes, speed_limit=lk.speed_limit,
                          sumo_edges=list(lk.sumo_edges)) for lk in net.links]
    msg.cameras = [CameraSpec(camera_id=c.camera_id, node_id=c.node_id,
                              slew_time_s=c.slew_time_s, min_dwell_s=c.min_dwell_s,
                              orientations=[OrientationSpec(index=o.index, name=o.name,
                                                            link_ids=list(o.link_ids))
                                            for o in c.orientations])
                   for c in net.cameras]
    return msg


def network_from_msg(msg: NetworkDescription) -> Network:
    """Rebuild (and re-validate) a network; raises NetworkError/ValueError on a bad message."""
    if msg.nodes and any(n.kind not in _KIND_FROM_MSG for n in msg.nodes):
        raise ValueError('NetworkDescription: a node has an unknown kind')
    net = Network(
        name=msg.name, step_s=msg.step_s,
        nodes=tuple(Node(id=n.id, kind=_KIND_FROM_MSG[n.kind], x=n.x, y=n.y) for n in msg.nodes),
        links=tuple(Link(id=lk.id, from_node=lk.from_node, to_node=lk.to_node,
                         length_m=lk.length_m, lanes=lk.lanes, speed_limit=lk.speed_limit,
                         sumo_edges=tuple(lk.sumo_edges)) for lk in msg.links),
        cameras=tuple(Camera(camera_id=c.camera_id, node_id=c.node_id,
                             slew_time_s=c.slew_time_s, min_dwell_s=c.min_dwell_s,
                             orientations=tuple(Orientation(index=o.index, name=o.name,
                                                            link_ids=tuple(o.link_ids))
                                                for o in c.orientations))
                      for c in msg.cameras),
        lefthand=bool(msg.lefthand))
    if msg.fingerprint and msg.fingerprint != net.fingerprint():
        raise ValueError('NetworkDescription: fingerprint does not match its content')
    return net


def in_network_order(link_ids, index, *columns):
    """Per-link message arrays (parallel to ``link_ids``) as numpy arrays in the network's link
    order (``index``: link id -> position); raises ValueError when the lengths or the set of
    links differ from the network."""
    n = len(link_ids)
    if any(len(c) != n for c in columns):
        raise ValueError('array length mismatch')
    if n != len(index) or set(link_ids) != set(index):
        unknown = sorted(set(link_ids) - set(index))
        raise ValueError(f'unknown links {unknown[:3]}' if unknown else 'links missing')
    order = [index[lid] for lid in link_ids]
    out = []
    for c in columns:
        a = np.empty(n)
        a[order] = c
        out.append(a)
    return out
