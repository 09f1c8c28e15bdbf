"""Generate an N x N grid scenario for scale tests, with SUMO's netgenerate and randomTrips.

    python -m ttcx_sim_bridge.grid --n 10 --out /tmp/grid10 --cameras all
    then: sumo_bridge --ros-args -p scenario:=/tmp/grid10/grid10.sumocfg \
          -p cameras_file:=/tmp/grid10/cameras.yaml

Writes ``grid<N>.net.xml`` (signalised junctions, ``--length`` m blocks, ``--lanes`` lanes),
``grid<N>.rou.xml`` (random trips routed by duarouter through randomTrips, seeded),
``grid<N>.sumocfg`` and ``cameras.yaml`` (cameras at the chosen junctions, one orientation per
neighbouring junction).
"""

import argparse
import os
from pathlib import Path
import subprocess
import sys
from typing import List, Optional

import yaml

from .sumo_import import auto_camera, network_from_sumocfg, neighbours
from .sumo_scenario import sumo_binary


def random_trips_script() -> str:
    import sumo
    return os.path.join(sumo.SUMO_HOME, 'tools', 'randomTrips.py')


def make_grid(n: int, out: Path, length: float = 200.0, lanes: int = 2, seed: int = 0,
              period: float = 2.0, end_s: float = 3600.0, cameras: str = 'all',
              slew_time_s: float = 3.0, lefthand: bool = False) -> Path:
    """:return: the .sumocfg path. ``cameras``: "all", "inner" or comma-separated junction ids;
    ``lefthand``: traffic keeps left (netgenerate's ``--lefthand``)."""
    if n < 2:
        raise ValueError('a grid needs n >= 2')
    out.mkdir(parents=True, exist_ok=True)
    name = f'grid{n}'
    net = out / f'{name}.net.xml'
    run([sumo_binary('netgenerate'), '--grid', '--grid.number', str(n),
         '--grid.length', str(length), '--default.lanenumber', str(lanes),
         '--default-junction-type', 'traffic_light', '--no-turnarounds', 'true',
         '--tls.default-type', 'static', '--output-file', str(net), '--no-warnings', 'true']
        + (['--lefthand', 'true'] if lefthand else []))
    routes = out / f'{name}.rou.xml'
    run([sys.executable, random_trips_script(), '-n', str(net), '-r', str(routes),
         '-o', str(out / f'{name}.trips.xml'), '--seed', str(seed), '--begin', '0',
         '--end', str(end_s), '--period', str(period), '--fringe-factor', '10',
         '--min-distance', str(2 * length), '--validate'], cwd=out)
    cfg = out / f'{name}.sumocfg'
    cfg.write_text(f'<configuration>\n  <input>\n    <net-file value="{net.name}"/>\n'
                   f'    <route-files value="{routes.name}"/>\n  </input>\n'
                   f'  <time>\n    <begin value="0"/>\n    <end value="{end_s:.0f}"/>\n'
                   '  </time>\n</configuration>\n')
    full = network_from_sumocfg(cfg)
    nb = neighbours(list(full.links))
    if cameras == 'all':
        chosen = [nd.id for nd in full.nodes]
    elif cameras == 'inner':
        chosen = [nd.id for nd in full.nodes if len(nb[nd.id]) >= 4]
    else:
        chosen = [c.strip() for c in cameras.split(',') if c.strip()]
        unknown = [c for c in chosen if c not in nb]
        if unknown:
            raise ValueError(f'--cameras: {unknown} are not junctions of the grid')
    cams = {}
    for j in sorted(chosen):
        cam = auto_camera(j, list(full.links), nb, slew_time_s, 0.0)
        cams[j] = {'node': j, 'slew_time_s': slew_time_s,
                   'orientations': [{'name': o.name, 'links': list(o.link_ids)}
                                    for o in cam.orientations]}
    (out / 'cameras.yaml').write_text(yaml.safe_dump({'cameras': cams}, sort_keys=False))
    return cfg


def run(cmd: List[str], cwd: Optional[Path] = None):
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        raise RuntimeError(f'{Path(cmd[0]).name} failed ({r.returncode}):\n{r.stderr[-2000:]}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description='Generate an N x N grid SUMO scenario with cameras.')
    ap.add_argument('--n', type=int, default=5, help='junctions per side')
    ap.add_argument('--out', type=Path, required=True)
    ap.add_argument('--length', type=float, default=200.0, help='block length [m]')
    ap.add_argument('--lanes', type=int, default=2)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--period', type=float, default=2.0, help='seconds between trips')
    ap.add_argument('--end', type=float, default=3600.0, help='demand end [s]')
    ap.add_argument('--cameras', default='all', help='all | inner | comma-separated ids')
    ap.add_argument('--lefthand', action='store_true', help='traffic keeps left')
    a = ap.parse_args(argv)
    cfg = make_grid(a.n, a.out, a.length, a.lanes, a.seed, a.period, a.end, a.cameras,
                    lefthand=a.lefthand)
    net = network_from_sumocfg(cfg, cameras_file=a.out / 'cameras.yaml')
    print(f'{cfg}: {len(net.nodes)} junctions, {len(net.links)} links, '
          f'{len(net.cameras)} cameras ({a.out / "cameras.yaml"})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
