"""Generate simulated days for the predictor: one Parquet file per day (pure Python, no rclpy).

    python -m ttcx_sim_bridge.dataset --out data/flatbush --days 200 --workers 2
    python -m ttcx_sim_bridge.dataset --out data/flatbush --days 200      # resumes: done days kept

Each day runs the SUMO twin in its own process (libsumo allows one simulation per process) with
the day's seed, and with probability ``--closure-prob`` one random lane closure (1-5 h, as in the
paper). Format (``README.md`` of the package, "Datasets"):

``day_NNNNN.parquet``, one row per (minute, link), sorted by minute then link order:
  ``minute`` int32 (minutes after midnight at the *end* of the step), ``link`` string,
  ``volume_vph`` float64 (vehicles entering the link, veh/h), ``speed_mps`` float64 (space-mean,
  NaN when empty), ``travel_time_s`` float64 (+inf while fully closed), ``count`` int32 (vehicles
  entering in the step), ``closed_lanes`` int8 (lanes closed during the step).
  Schema metadata: ``ttcx.network`` (the network description as JSON), ``ttcx.day``,
  ``ttcx.seed``, ``ttcx.closures`` (JSON list), ``ttcx.config`` (JSON).
``dataset.json``: the network description, the generator settings and the list of finished days.

A user's ``.sumocfg`` as ``--scenario`` (with ``--auto-cameras N`` or ``--cameras-file``: the
cameras are part of the network a model is trained for, so give the graph the same): each day
runs the scenario's own net, signals and additional files on a day of its demand
(``scenario_days``: its routes repeated over the day and thinned by the daily profile when they
cover less than a day, said at the start); its outputs go to a temporary folder.

    python -m ttcx_sim_bridge.dataset --scenario city/run.sumocfg --auto-cameras 12 \
        --out data/city --days 20
"""

import argparse
from concurrent.futures import as_completed, ProcessPoolExecutor
from dataclasses import asdict
import json
import multiprocessing
import os
from pathlib import Path
import sys
import time
from typing import Dict, List, Optional

import numpy as np
from ttcx_core.network import load_network, Network

from .allocator import children_on_mimalloc
from .cameras import Closure, ClosureSchedule
from .demand import DemandConfig

FORMAT_VERSION = 1


def network_json(net: Network) -> Dict:
    return {'name': net.name, 'fingerprint': net.fingerprint(), 'step_s': net.step_s,
            'nodes': [asdict(n) for n in net.nodes],
            'links': [dict(asdict(lk), sumo_edges=list(lk.sumo_edges)) for lk in net.links],
            'cameras': [{'camera_id': c.camera_id, 'node_id': c.node_id,
                         'slew_time_s': c.slew_time_s, 'min_dwell_s': c.min_dwell_s,
                         'orientations': [list(o.link_ids) for o in c.orientations]}
                        for c in net.cameras]}


def day_seed(base_seed: int, day: int) -> int:
    return int(np.random.SeedSequence([int(base_seed), int(day)]).generate_state(1)[0])


def random_closures(net: Network, seed: int, prob: float, begin_s: float = 0.0,
                    end_s: float = 86400.0) -> List[Closure]:
    """At most one closure: a random link, all lanes or one, 1-5 h, starting between 5:00 and
    20:00 (on a shorter simulated span: in its first 60 %)."""
    rng = np.random.default_rng([seed, 0xC1])
    if prob <= 0 or rng.random() >= prob:
        return []
    link = net.links[int(rng.integers(len(net.links)))]
    lanes = () if link.lanes == 1 or rng.random() < 0.5 else (int(rng.integers(link.lanes)),)
    span = end_s - begin_s
    lo, hi = (5 * 60, 20 * 60) if span >= 16 * 3600 else \
        (int((begin_s + 0.1 * span) // 60), int((begin_s + 0.6 * span) // 60) + 1)
    start_min = float(rng.integers(lo, hi))
    return [Closure(start_s=start_min * 60.0, link_id=link.id, lanes=lanes,
                    duration_s=float(rng.integers(60, 301)) * 60.0, incident_id='closure-1')]


def simulate_day(*args) -> Dict:
    """Run one day and write its Parquet file atomically. Runs in a worker process; errors come
    back as a plain RuntimeError naming the day (libsumo's exceptions do not pickle)."""
    try:
        return _simulate_day(*args)
    except Exception as e:  # noqa: BLE001
        raise RuntimeError(f'day {args[1]}: {type(e).__name__}: {e}') from None


def scenario_network(scenario: str, step_s: float = 60.0, cameras: Optional[Dict] = None):
    """The network of a shipped scenario / network YAML, or of a .sumocfg with its cameras
    (``cameras``: cameras_file, auto_cameras, placement, as the bridge takes them)."""
    if scenario.endswith('.sumocfg'):
        from .sumo_import import load_scenario
        c = cameras or {}
        return load_scenario(scenario, step_s, c.get('cameras_file', ''),
                             int(c.get('auto_cameras', 0)), c.get('placement', 'degree'))[0]
    return load_network(scenario)


def _simulate_day(scenario: str, day: int, base_seed: int, out_dir: str, step_s: float,
                  meso: bool, closure_prob: float, peak_inflow: float, begin_s: float = 0.0,
                  end_s: float = 86400.0, cameras: Optional[Dict] = None) -> Dict:
    import tempfile

    import pyarrow as pa
    import pyarrow.parquet as pq

    from .sumo_scenario import shipped_net_file
    from .sumo_sim import SimConfig, SumoSim

    net = scenario_network(scenario, step_s, cameras)
    seed = day_seed(base_seed, day)
    closures = random_closures(net, seed, closure_prob, begin_s, end_s)
    schedule = ClosureSchedule(net)
    for c in closures:
        schedule.add(c)
    tmp = None
    if scenario.endswith('.sumocfg'):  # the scenario's own demand, made a day (scenario_days)
        from .scenario_days import day_routes
        from .sumo_import import sumocfg_files
        tmp = tempfile.TemporaryDirectory(prefix=f'ttcx-day{day}-')
        routes = Path(tmp.name) / 'day.rou.xml'
        day_routes(sumocfg_files(Path(scenario))[1], seed, routes, begin_s, end_s)
        config = SimConfig(seed=seed % (2 ** 31), step_s=step_s, meso=meso, begin_s=begin_s,
                           end_s=end_s, sumocfg=scenario, output_dir=str(Path(tmp.name) / 'out'))
        sim = SumoSim(net, config, routes_file=routes, work_dir=Path(tmp.name))
    else:
        config = SimConfig(seed=seed % (2 ** 31), step_s=step_s, meso=meso, begin_s=begin_s,
                           end_s=end_s, demand=DemandConfig(peak_inflow=peak_inflow))
        sim = SumoSim(net, config, net_file=shipped_net_file(scenario))
    sim.start()
    t0 = time.monotonic()
    n = len(net.links)
    rows = {k: [] for k in ('minute', 'volume_vph', 'speed_mps', 'travel_time_s', 'count',
                            'closed_lanes')}
    try:
        while not sim.finished:
            start, lift = schedule.due(sim.time_s)
            for c in lift:
                sim.reopen(c.link_id, c.lanes)
            for c in start:
                sim.close_lanes(c.link_id, c.lanes)
            m = sim.advance()
            rows['minute'].append(np.full(n, int(round(m.time_s / 60.0)), np.int32))
            rows['volume_vph'].append(m.volumes)
            rows['speed_mps'].append(m.speeds)
            rows['travel_time_s'].append(m.travel_times)
            rows['count'].append(m.entered.sum(axis=0).astype(np.int32))
            rows['closed_lanes'].append(np.array([len(sim.closed.get(lid, ()))
                                                  for lid in net.link_ids], np.int8))
    finally:
        teleports, arrived, unroutable = sim.total_teleports, sim.total_arrived, sim.unroutable
        sim.close()
        if tmp is not None:
            tmp.cleanup()
    steps = len(rows['minute'])
    table = pa.table({'minute': np.concatenate(rows['minute']),
                      'link': pa.array(list(net.link_ids) * steps).dictionary_encode(),
                      **{k: np.concatenate(v) for k, v in rows.items() if k != 'minute'}})
    meta = {'ttcx.format': str(FORMAT_VERSION), 'ttcx.network': json.dumps(network_json(net)),
            'ttcx.day': str(day), 'ttcx.seed': str(seed),
            'ttcx.closures': json.dumps([{'link': c.link_id, 'lanes': list(c.lanes),
                                          'start_min': c.start_s / 60, 'duration_min':
                                          c.duration_s / 60} for c in closures]),
            'ttcx.config': json.dumps({'step_s': step_s, 'meso': meso,
                                       'peak_inflow': peak_inflow, 'base_seed': base_seed,
                                       'teleports': teleports, 'arrived': arrived,
                                       'unroutable': unroutable})}
    table = table.replace_schema_metadata(meta)
    final = Path(out_dir) / f'day_{day:05d}.parquet'
    tmp = final.with_suffix('.parquet.tmp')
    pq.write_table(table, tmp)
    os.replace(tmp, final)
    return {'day': day, 'seed': seed, 'wall_s': time.monotonic() - t0, 'teleports': teleports,
            'closures': len(closures), 'rows': table.num_rows}


def day_is_complete(path: Path, links: int, steps: int) -> bool:
    """A finished day file: readable, with the expected row count (a crash leaves .tmp only)."""
    if not path.is_file():
        return False
    try:
        import pyarrow.parquet as pq
        return pq.ParquetFile(path).metadata.num_rows == links * steps
    except Exception:  # noqa: BLE001 - a truncated or foreign file is just "not done"
        return False


def read_day(path: Path):
    """:return: (metadata dict, {column: [steps, links] array}) of one day file."""
    import pyarrow.parquet as pq
    table = pq.read_table(path)
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    if 'ttcx.network' not in meta:
        raise ValueError(f'{path}: not a TTC-X day file (no ttcx.network metadata)')
    links = len(json.loads(meta['ttcx.network'])['links'])
    out = {}
    for col in ('volume_vph', 'speed_mps', 'travel_time_s', 'count', 'closed_lanes', 'minute'):
        out[col] = table.column(col).to_numpy().reshape(-1, links)
    return meta, out


def generate(scenario: str, out: Path, days: int, workers: int, seed: int, step_s: float,
             meso: bool, closure_prob: float, peak_inflow: float, progress: bool = True,
             first_day: int = 0, begin_s: float = 0.0, end_s: float = 86400.0,
             cameras: Optional[Dict] = None) -> List[Dict]:
    net = scenario_network(scenario, step_s, cameras)
    if scenario.endswith('.sumocfg'):
        from .scenario_days import route_span
        from .sumo_import import sumocfg_files
        span = route_span(sumocfg_files(Path(scenario))[1])
        if span.covers_day:
            print(f'{scenario}: its routes cover {span.span_s / 3600:.1f} h: used as they are')
        else:
            print(f'{scenario}: its routes cover {span.span_s / 60:.0f} min '
                  f'({span.movers} vehicles/trips/flows), less than a day: each day repeats '
                  'them, thinned by the daily profile (their demand = the peak hour), see '
                  'ttcx_sim_bridge.scenario_days', flush=True)
    out.mkdir(parents=True, exist_ok=True)
    steps = int(round((end_s - begin_s) / step_s))
    manifest_path = out / 'dataset.json'
    settings = {'scenario': scenario, 'seed': seed, 'step_s': step_s, 'meso': meso,
                'closure_prob': closure_prob, 'peak_inflow': peak_inflow,
                'begin_s': begin_s, 'end_s': end_s}
    if cameras:
        settings['cameras'] = dict(cameras)
    if manifest_path.is_file():
        old = json.loads(manifest_path.read_text())
        if old.get('settings') != settings or old.get('network', {}).get('fingerprint') != \
                net.fingerprint():
            raise SystemExit(f'{out} holds a dataset made with other settings or another '
                             f'network ({old.get("settings")}); use another --out')
    todo = [d for d in range(first_day, first_day + days)
            if not day_is_complete(out / f'day_{d:05d}.parquet', len(net.links), steps)]
    done = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=days, initial=days - len(todo), unit='day', desc='simulating days')
    ctx = multiprocessing.get_context('spawn')
    with children_on_mimalloc(), \
            ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx) as pool:
        futs = [pool.submit(simulate_day, scenario, d, seed, str(out), step_s, meso,
                            closure_prob, peak_inflow, begin_s, end_s, cameras) for d in todo]
        for f in as_completed(futs):
            done.append(f.result())
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    finished = sorted(int(p.stem.split('_')[1]) for p in out.glob('day_*.parquet'))
    manifest_path.write_text(json.dumps({'format': FORMAT_VERSION, 'settings': settings,
                                         'network': network_json(net), 'days': finished},
                                        indent=1))
    return done


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description='Simulate days of the SUMO twin into Parquet files '
                                             '(resumable: finished days are kept).')
    ap.add_argument('--scenario', default='flatbush')
    ap.add_argument('--out', type=Path, required=True, help='output folder')
    ap.add_argument('--days', type=int, default=10)
    ap.add_argument('--first-day', type=int, default=0, help='index of the first day')
    ap.add_argument('--workers', type=int, default=os.cpu_count() or 1,
                    help='parallel processes (one simulation each)')
    ap.add_argument('--seed', type=int, default=0, help='base seed; day d uses (seed, d)')
    ap.add_argument('--step-s', type=float, default=60.0, help='aggregation step [s]')
    ap.add_argument('--meso', action='store_true', help='mesoscopic SUMO (faster, coarser)')
    ap.add_argument('--closure-prob', type=float, default=0.2,
                    help='probability that a day has one random lane closure')
    ap.add_argument('--peak-inflow', type=float, default=DemandConfig.peak_inflow)
    ap.add_argument('--begin-min', type=float, default=0.0,
                    help='simulate each day from this minute (default: midnight)')
    ap.add_argument('--end-min', type=float, default=1440.0, help='... to this minute')
    ap.add_argument('--auto-cameras', type=int, default=0,
                    help='a .sumocfg: cameras placed automatically (as the bridge places them)')
    ap.add_argument('--cameras-file', default='', help='a .sumocfg: YAML with a cameras: mapping')
    ap.add_argument('--placement', default='degree',
                    help='--auto-cameras: degree | busiest | signals')
    ap.add_argument('--no-progress', action='store_true')
    a = ap.parse_args(argv)
    if a.days < 1 or not 0 <= a.closure_prob <= 1:
        ap.error('--days must be >= 1 and --closure-prob in [0, 1]')
    t0 = time.monotonic()
    cameras = None
    if a.scenario.endswith('.sumocfg'):
        cameras = {'cameras_file': a.cameras_file, 'auto_cameras': a.auto_cameras,
                   'placement': a.placement}
    from ttcx_core.network import NetworkError
    try:
        done = generate(a.scenario, a.out, a.days, a.workers, a.seed, a.step_s, a.meso,
                        a.closure_prob, a.peak_inflow, progress=not a.no_progress,
                        first_day=a.first_day, begin_s=60.0 * a.begin_min,
                        end_s=60.0 * a.end_min, cameras=cameras)
    except (NetworkError, ValueError) as e:
        print(f'dataset: {e}', file=sys.stderr)
        return 2
    wall = time.monotonic() - t0
    if done:
        print(f'{len(done)} day(s) simulated in {wall:.1f} s wall '
              f'({3600 * len(done) / wall:.1f} days/hour with {a.workers} worker(s)); '
              f'median {np.median([d["wall_s"] for d in done]):.1f} s per day')
    else:
        print(f'nothing to do: all {a.days} day(s) already in {a.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
