"""Build a SUMO network from a TTC-X network description, with SUMO's own netconvert.

Pure Python (no rclpy). One SUMO edge per TTC-X link, with the link id as the edge id (so
``LinkSpec.sumo_edges == [link.id]``); intersections become traffic-light junctions, boundary
nodes are where vehicles enter and leave. The plain XML (``.nod.xml``, ``.edg.xml``) is written
beside the generated ``.net.xml`` so that a user can edit or inspect what netconvert was given.

    python -m ttcx_sim_bridge.sumo_scenario flatbush \
        --out ros_ws/src/ttcx_sim_bridge/scenarios/flatbush
"""

import argparse
import os
from pathlib import Path
import subprocess
import sys
from typing import Dict, Optional
from xml.sax.saxutils import quoteattr

from ttcx_core.network import load_network, Network, resolve_scenario


def sumo_binary(name: str) -> str:
    """Path of a SUMO program (netconvert, sumo, duarouter) from the eclipse-sumo wheel."""
    try:
        import sumo
        path = os.path.join(sumo.SUMO_HOME, 'bin', name)
        if os.path.exists(path):
            return path
    except ImportError:
        pass
    from shutil import which
    found = which(name)
    if not found:
        raise FileNotFoundError(f'SUMO program {name!r} not found (pip install eclipse-sumo)')
    return found


def plain_xml(net: Network) -> Dict[str, str]:
    """:return: {'nod': nodes XML, 'edg': edges XML} in SUMO's plain format."""
    nodes = ['<nodes>']
    for n in net.nodes:
        kind = 'traffic_light' if n.kind == 'intersection' else 'priority'
        nodes.append(f'    <node id={quoteattr(n.id)} x="{n.x:.2f}" y="{n.y:.2f}" '
                     f'type="{kind}"/>')
    nodes.append('</nodes>')
    edges = ['<edges>']
    for lk in net.links:
        edges.append(f'    <edge id={quoteattr(lk.id)} from={quoteattr(lk.from_node)} '
                     f'to={quoteattr(lk.to_node)} numLanes="{lk.lanes}" '
                     f'speed="{lk.speed_limit:.3f}" length="{lk.length_m:.2f}" '
                     f'priority="{2 if lk.lanes >= 3 else 1}"/>')
    edges.append('</edges>')
    return {'nod': '\n'.join(nodes) + '\n', 'edg': '\n'.join(edges) + '\n'}


def build_net(net: Network, out_dir: Path) -> Path:
    """Write the plain XML and run netconvert; :return: the ``.net.xml`` path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    xml = plain_xml(net)
    nod, edg = out_dir / f'{net.name}.nod.xml', out_dir / f'{net.name}.edg.xml'
    nod.write_text(xml['nod'])
    edg.write_text(xml['edg'])
    out = out_dir / f'{net.name}.net.xml'
    cmd = [sumo_binary('netconvert'), '--node-files', str(nod), '--edge-files', str(edg),
           '--output-file', str(out), '--no-turnarounds', 'true', '--tls.default-type', 'actuated',
           '--junctions.corner-detail', '0', '--no-internal-links', 'false',
           '--output.street-names', 'false', '--offset.disable-normalization', 'true',
           '--no-warnings', 'true']
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f'netconvert failed ({r.returncode}):\n{r.stderr[-2000:]}')
    return out


def shipped_net_file(name_or_path: str) -> Optional[Path]:
    """The ``<name>.net.xml`` shipped beside a scenario's network.yaml, or None (then the twin
    builds one in its work folder)."""
    yaml_path = resolve_scenario(name_or_path)
    path = yaml_path.parent / f'{load_network(str(yaml_path)).name}.net.xml'
    return path if path.is_file() else None


def main(argv=None):
    ap = argparse.ArgumentParser(description="Build a scenario's SUMO network with netconvert.")
    ap.add_argument('scenario', help='shipped scenario name or network YAML path')
    ap.add_argument('--out', type=Path, help='output folder (default: beside network.yaml)')
    a = ap.parse_args(argv)
    path = resolve_scenario(a.scenario)
    net = load_network(str(path))
    out = build_net(net, a.out or path.parent)
    print(f'{out} ({len(net.links)} edges, {len(net.nodes)} junctions)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
