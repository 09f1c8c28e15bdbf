#!/usr/bin/env python3
"""Observation-to-tilt latency of the graph on one host and split over two hosts (two network
namespaces joined by a veth pair, tests/helpers/netns.py; needs root and ``ip netns``).

    python scripts/bench_hosts.py [--runs 3] [--steps 12] [--vision] [--json FILE]

Each run does, in turn: the graph on this host alone (LOCALHOST discovery, Fast DDS defaults:
shared memory + UDP), the same on this host with Fast DDS on UDPv4 only, and the graph split
over the namespaces as tests/test_several_hosts.py splits it (centre: twin, predictor, monitor,
route planner, controllers 4-6; roadside: controllers 1-3, with ``--vision`` also camera 1's
detector on the twin's rendered frames, which then cross the network), once with
``ROS_STATIC_PEERS`` and once with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (UDPv4 only). The
latency is the bridge's "observation-to-all-tilt latency" (wall time from publishing a step's
observations to the last controller's SetTilt for the next step; its ``done:`` line), p50 and
p95 of each run; the table gives the medians over the runs and the ratio of each p50 to the
one-host p50 of the same runs. Every run must end clean (no lockstep timeout) with the one-host
trace (else exit 1; with ``--vision`` a different trace is only reported: the vision path is not
reproducible run to run, docs/several_hosts.md).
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
sys.path.insert(0, str(ROOT / 'tests'))

from helpers import netns  # noqa: E402
from ttcx_bringup.launcher import pick_domain  # noqa: E402

DONE = re.compile(r'done: (\d+) steps in ([\d.]+) s wall;.*lockstep timeouts (\d+).*'
                  r'observation-to-all-tilt latency p50 ([\d.]+) ms, p95 ([\d.]+) ms')
SETUPS = ('one host', 'one host, UDPv4 only', 'two namespaces, static peers',
          'two namespaces, SUBNET')


def child_env(**extra):
    env = dict(os.environ, PYTHONUNBUFFERED='1', RCUTILS_LOGGING_BUFFERED_STREAM='0')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('FASTDDS_BUILTIN_TRANSPORTS', None)
    env.update(extra)
    return env


def parse(text: str, what: str) -> dict:
    m = DONE.search(text)
    if not m:
        raise RuntimeError(f'{what}: no "done:" line with a latency:\n{text[-4000:]}')
    if int(m.group(3)):
        raise RuntimeError(f'{what}: {m.group(3)} lockstep timeouts: not a clean run')
    return {'steps': int(m.group(1)), 'wall_s': float(m.group(2)),
            'p50_ms': float(m.group(4)), 'p95_ms': float(m.group(5))}


def one_host(folder: Path, steps: int, vision: bool, **env) -> tuple:
    proc = subprocess.run(netns.launch_command(pick_domain(), steps, vision)
                          + ['--log-dir', str(folder)], env=child_env(**env),
                          capture_output=True, text=True, timeout=600)
    text = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise RuntimeError(f'one-host run exited {proc.returncode}:\n{text[-4000:]}')
    return parse(text, 'one host'), folder / 'trace.npz'


def split(pair, folder: Path, steps: int, mode: str, vision: bool) -> tuple:
    run = netns.run_split(pair, netns.launch_command(pick_domain(), steps, vision), child_env(),
                          mode, folder, vision=vision, timeout=600)
    if run.centre_rc != 0 or run.roadside_rc != 0:
        raise RuntimeError(f'split run ({mode}) failed:\n{run.text()}')
    res = parse(run.centre_out, mode)
    res['veth_mb'] = {ns[-1]: round(b / 1e6, 1) for ns, b in run.rx_bytes.items()}
    return res, run.run_dir / 'trace.npz'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='runs of every set-up (default 3)')
    ap.add_argument('--steps', type=int, default=12, help='simulated minutes per run')
    ap.add_argument('--vision', action='store_true',
                    help='camera 1 by its detector (in the roadside namespace when split)')
    ap.add_argument('--json', type=Path, help='write every run and the table here')
    args = ap.parse_args(argv)
    why = netns.unavailable()
    if why:
        print(f'bench_hosts: two network namespaces cannot be made here: {why}', file=sys.stderr)
        return 2
    import numpy as np
    from ttcx_core.metrics import trace_differences
    results = {s: [] for s in SETUPS}
    bad = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='bench_hosts_') as tmp:
        for i in range(args.runs):
            base = Path(tmp) / f'run{i}'
            got = {}
            v = args.vision
            got[SETUPS[0]] = one_host(base / 'one', args.steps, v)
            got[SETUPS[1]] = one_host(base / 'udp', args.steps, v,
                                      FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
            with netns.HostPair() as pair:
                got[SETUPS[2]] = split(pair, base / 'static', args.steps, 'static_peers', v)
                got[SETUPS[3]] = split(pair, base / 'subnet', args.steps, 'subnet', v)
            ref = dict(np.load(got[SETUPS[0]][1]))
            for s in SETUPS:
                res, trace = got[s]
                diff = trace_differences(ref, dict(np.load(trace)))
                res['same_trace'] = not diff
                if diff:
                    bad.append(f'run {i}, {s}: trace differs from one host: {diff[:3]}')
                results[s].append(res)
                print(f'run {i + 1}/{args.runs} {s:30s} p50 {res["p50_ms"]:7.1f} ms, '
                      f'p95 {res["p95_ms"]:7.1f} ms, {res["wall_s"]:5.1f} s wall'
                      + (f', veth rx {res["veth_mb"]} MB' if 'veth_mb' in res else ''),
                      flush=True)
    ref_p50 = statistics.median(r['p50_ms'] for r in results[SETUPS[0]])
    table = []
    print(f'\n{args.runs} runs of {args.steps} steps each'
          f'{" (camera 1 by vision)" if args.vision else ""}, {time.monotonic() - t0:.0f} s; '
          'medians:')
    print('| set-up | p50 ms | p95 ms | ratio of p50 to one host | wall s |')
    print('|---|---|---|---|---|')
    for s in SETUPS:
        p50 = statistics.median(r['p50_ms'] for r in results[s])
        p95 = statistics.median(r['p95_ms'] for r in results[s])
        wall = statistics.median(r['wall_s'] for r in results[s])
        table.append({'setup': s, 'p50_ms': p50, 'p95_ms': p95, 'ratio': p50 / ref_p50,
                      'wall_s': wall})
        print(f'| {s} | {p50:.0f} | {p95:.0f} | {p50 / ref_p50:.2f} | {wall:.1f} |')
    if args.json:
        args.json.write_text(json.dumps({'runs': results, 'table': table}, indent=1))
    for b in bad:
        print(f'{"WARNING" if args.vision else "ERROR"}: {b}', file=sys.stderr)
    return 1 if bad and not args.vision else 0


if __name__ == '__main__':
    sys.exit(main())
