#!/usr/bin/env python3
"""SUMO bridge benchmarks (not tests), on the Flatbush twin:

1. wall time per simulated day, the twin core alone (``SumoSim``, in-process), micro and meso;
2. the twin's loop against a bare libsumo loop doing the same retrieval (the 19 edges' vehicle
   ids and mean speeds every 1-s step) over the same hour, same seed, alternated ``--repeats``
   times: median ratio (goal <= 1.3x), and SUMO's own vehicle updates per second;
3. a day through the node graph in lockstep (bridge + predictor + 6 controllers, separate
   processes over DDS), from the bridge's own "done" line (goal <= 3 min);
4. dataset generation: ``--dataset-days`` days with 2 worker processes -> days/hour;
5. the twin on glibc's malloc and on mimalloc (``ttcx_sim_bridge.allocator``, what the bridge
   preloads): the same ``--allocator-hours`` from 07:00 in fresh processes, alternated
   ``--repeats`` times: median wall and CPU seconds of each, their ratio, and whether the two
   gave the same vehicles (arrived, teleports).

    ./ttcx run python scripts/bench_sim.py [--quick] [--out runs/bench/sim.json]
    ./ttcx run python scripts/bench_sim.py --allocators-only --repeats 6 [--allocator-hours 3]

``--quick`` shortens everything (a 2-hour "day"), for a smoke run.
"""

import argparse
import json
import os
from pathlib import Path
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent


def twin_day(meso: bool, begin_s: float, end_s: float, seed: int = 0):
    from ttcx_core.network import load_network
    from ttcx_sim_bridge.sumo_scenario import shipped_net_file
    from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
    net = load_network('flatbush')
    sim = SumoSim(net, SimConfig(seed=seed, meso=meso, begin_s=begin_s, end_s=end_s),
                  net_file=shipped_net_file('flatbush'))
    sim.start()
    t0 = time.perf_counter()
    while not sim.finished:
        sim.advance()
    wall = time.perf_counter() - t0
    out = {'wall_s': round(wall, 2), 'sim_h': (end_s - begin_s) / 3600,
           'teleports': sim.total_teleports, 'arrived': sim.total_arrived}
    sim.close()
    return out


def bare_loop(cmd, edges, steps):
    """Plain libsumo: step, then read every edge's vehicle ids and mean speed."""
    import libsumo
    libsumo.start(cmd)
    updates = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        libsumo.simulationStep()
        for e in edges:
            libsumo.edge.getLastStepVehicleIDs(e)
            libsumo.edge.getLastStepMeanSpeed(e)
        updates += libsumo.vehicle.getIDCount()
    wall = time.perf_counter() - t0
    libsumo.close()
    return wall, updates


def ratio_case(kind: str, begin_s: float, hours: float, allocator: str = 'glibc'):
    """One timed run in a fresh process (libsumo: one simulation per process) on ``allocator``
    (glibc, or mimalloc as the bridge runs: ``ttcx_sim_bridge.allocator``). The twin's run also
    gives its CPU seconds, arrived and teleported vehicles, and whether mimalloc was mapped."""
    code = f"""
import json, resource, sys, time
import runpy
from ttcx_sim_bridge.allocator import reexec_on_mimalloc, running_on_mimalloc
reexec_on_mimalloc()
bare_loop = runpy.run_path({str(ROOT / 'scripts' / 'bench_sim.py')!r})['bare_loop']
from ttcx_core.network import load_network
from ttcx_sim_bridge.sumo_scenario import shipped_net_file
from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
net = load_network('flatbush')
sim = SumoSim(net, SimConfig(seed=0, begin_s={begin_s}, end_s={begin_s + hours * 3600}),
              net_file=shipped_net_file('flatbush'))
if {kind!r} == 'bare':
    sim.sumo = None
    wall, updates = bare_loop(sim.command(), sim.edges, int({hours * 3600}))
    print(json.dumps({{'wall_s': wall, 'vehicle_updates': updates}}))
else:
    sim.start()
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    while not sim.finished:
        sim.advance()
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({{'wall_s': wall,
                      'cpu_s': r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime,
                      'arrived': sim.total_arrived, 'teleports': sim.total_teleports,
                      'mimalloc': running_on_mimalloc()}}))
    sim.close()
"""
    env = {k: v for k, v in os.environ.items() if k != 'LD_PRELOAD'}
    env['TTCX_ALLOCATOR'] = allocator
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True,
                       env=env)
    return json.loads(r.stdout.strip().splitlines()[-1])


def allocators(hours: float, repeats: int):
    runs = {'glibc': [], 'mimalloc': []}
    for i in range(repeats):
        for choice in (('glibc', 'mimalloc') if i % 2 == 0 else ('mimalloc', 'glibc')):
            runs[choice].append(ratio_case('twin', 7 * 3600.0, hours, choice))
            print(f'  {choice}: {runs[choice][-1]}', flush=True)
    out = {'hours_from_07': hours, 'repeats': repeats}
    for choice, rs in runs.items():
        if any(r['mimalloc'] != (choice == 'mimalloc') for r in rs):
            raise SystemExit(f'{choice} runs did not run on {choice}: {rs}')
        out[choice] = {k: round(statistics.median(r[k] for r in rs), 2)
                       for k in ('wall_s', 'cpu_s')}
        out[choice]['wall_s_each'] = [round(r['wall_s'], 2) for r in rs]
    out['median_wall_ratio_mimalloc_to_glibc'] = round(statistics.median(
        m['wall_s'] / g['wall_s'] for m, g in zip(runs['mimalloc'], runs['glibc'])), 3)
    out['same_vehicles'] = len({(r['arrived'], r['teleports'])
                                for rs in runs.values() for r in rs}) == 1
    return out


def graph_day(begin_min: float, end_min: float):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
                            str(ROOT / 'graphs/flatbush.yaml'), '--arg', f'begin_min={begin_min}',
                            '--arg', f'end_min={end_min}', '--log-dir', tmp],
                           capture_output=True, text=True)
        total = time.monotonic() - t0
    if r.returncode != 0:
        raise SystemExit(f'graph run failed:\n{r.stdout[-3000:]}')
    m = re.search(r'done: (\d+) steps in ([\d.]+) s wall.*lockstep timeouts (\d+)', r.stdout)
    return {'steps': int(m.group(1)), 'bridge_wall_s': float(m.group(2)),
            'launch_to_exit_s': round(total, 1), 'lockstep_timeouts': int(m.group(3))}


def dataset_rate(days: int, begin_min: float, end_min: float):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        subprocess.run([sys.executable, '-m', 'ttcx_sim_bridge.dataset', '--out', tmp, '--days',
                        str(days), '--workers', '2', '--no-progress', '--begin-min',
                        str(begin_min), '--end-min', str(end_min)], check=True,
                       capture_output=True)
        wall = time.monotonic() - t0
    span_days = (end_min - begin_min) / 1440
    return {'days': days, 'day_fraction': span_days, 'wall_s': round(wall, 1),
            'days_per_hour': round(3600 * days * span_days / wall, 1)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--repeats', type=int, default=3)
    ap.add_argument('--dataset-days', type=int, default=4)
    ap.add_argument('--out', type=Path, default=ROOT / 'runs/bench/sim.json')
    ap.add_argument('--allocators-only', action='store_true',
                    help='only part 5: the twin on glibc against mimalloc')
    ap.add_argument('--allocator-hours', type=float, default=3.0)
    a = ap.parse_args()
    if a.allocators_only:
        res = {'machine': f'{os.cpu_count()} cores', 'scenario': 'flatbush',
               'allocators': allocators(a.allocator_hours, a.repeats)}
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(res, indent=2))
        print(json.dumps(res, indent=2))
        return
    from ttcx_bringup.launcher import pick_domain
    os.environ['ROS_DOMAIN_ID'] = str(pick_domain())
    begin, end = (7 * 3600.0, 9 * 3600.0) if a.quick else (0.0, 86400.0)
    res = {'machine': f'{os.cpu_count()} cores', 'scenario': 'flatbush'}
    res['twin_day_micro'] = twin_day(False, begin, end)
    res['twin_day_meso'] = twin_day(True, begin, end)
    print(json.dumps(res, indent=1), flush=True)
    twin, bare = [], []
    hours = 0.25 if a.quick else 1.0
    for _ in range(a.repeats):
        bare.append(ratio_case('bare', 8 * 3600.0, hours))
        twin.append(ratio_case('twin', 8 * 3600.0, hours))
    res['loop_vs_bare_libsumo'] = {
        'hours': hours, 'repeats': a.repeats,
        'twin_wall_s': [round(x['wall_s'], 2) for x in twin],
        'bare_wall_s': [round(x['wall_s'], 2) for x in bare],
        'median_ratio': round(statistics.median(t['wall_s'] / b['wall_s']
                                                for t, b in zip(twin, bare)), 3),
        'sumo_vehicle_updates_per_s': round(statistics.median(
            b['vehicle_updates'] / b['wall_s'] for b in bare))}
    print(json.dumps(res['loop_vs_bare_libsumo'], indent=1), flush=True)
    res['graph_day_lockstep'] = graph_day(begin / 60, end / 60)
    print(json.dumps(res['graph_day_lockstep'], indent=1), flush=True)
    res['dataset'] = dataset_rate(a.dataset_days if not a.quick else 2, begin / 60, end / 60)
    res['allocators'] = allocators(0.5 if a.quick else a.allocator_hours, a.repeats)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))


if __name__ == '__main__':
    main()
