"""Controller benchmarks (not timed tests): PiCOL's per-camera update cost, a 100-camera grid's
whole decision step, and the observation-to-all-tilt-commands latency of the lockstep graph
across processes.

    ./ttcx run python scripts/bench_controller.py [--graph-minutes 120] [--skip-graph]

Reports medians / p99 over many repetitions; writes runs/bench-controller.json.
"""

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def timed(fn, reps: int):
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return np.array(out)


def cew_update(reps: int):
    """One Flatbush camera: decide() with feedback = loss vector, CEW/EXP3 update, draw."""
    from ttcx_controller.baselines import camera_rng
    from ttcx_controller.picol import Feedback, NetworkLoss, PiCOL
    from ttcx_core.network import orientation_masks
    from ttcx_core.network import load_network
    net = load_network('flatbush')
    pol = PiCOL(orientation_masks(net, '1'), NetworkLoss(), camera_rng(0, '1'), epsilon=0.3,
                warmup_steps=1)
    rng = np.random.default_rng(0)
    n = len(net.links)
    feeds = [Feedback(t, rng.random(n) * 500, rng.random(n) * 60, rng.random(n) < 0.4)
             for t in range(256)]
    step = iter(range(10 ** 9))

    def one():
        t = next(step)
        pol.decide(t + 1, feeds[t % 256])
    for _ in range(200):
        one()
    return timed(one, reps)


def grid_step(n_grid: int, reps: int):
    """Every camera of an n x n grid (a camera at every junction) decides one step."""
    from ttcx_controller.baselines import camera_rng
    from ttcx_controller.picol import Feedback, NetworkLoss, PiCOL
    from ttcx_core.network import coverage, orientation_masks
    from ttcx_sim_bridge.grid import make_grid
    from ttcx_sim_bridge.sumo_import import load_scenario
    with tempfile.TemporaryDirectory() as tmp:
        cfg = make_grid(n_grid, Path(tmp), end_s=60.0, period=10.0, cameras='all')
        net, _, _ = load_scenario(str(cfg), 60.0, str(Path(tmp) / 'cameras.yaml'))
    cams = [c.camera_id for c in net.cameras]
    masks = {c: orientation_masks(net, c) for c in cams}
    pols = {c: PiCOL(masks[c], NetworkLoss(), camera_rng(0, c), warmup_steps=1) for c in cams}
    rng = np.random.default_rng(0)
    n = len(net.links)
    vol = rng.random(n) * 500
    acts = {c: 0 for c in cams}

    def one():
        # each camera's "others" mask is its own work in the distributed system; here all of
        # them run in one process, so this is 100 cameras' work in sequence
        full = coverage(net, acts)
        for c in cams:
            others = full & ~masks[c][acts[c]]
            acts[c] = pols[c].decide(2, Feedback(1, vol, vol, others))[0]
    for _ in range(5):
        one()
    return timed(one, reps), len(cams), n


def graph_latency(minutes: float, model: str = 'flatbush_stgp'):
    """Lockstep Flatbush graph with PiCOL and STGP: the bridge reports, per step, the wall time
    from publishing the observations to holding every camera's SetTilt for the next step."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
               str(ROOT / 'graphs/flatbush.yaml'), '--arg', 'begin_min=420.0',
               '--arg', f'end_min={420.0 + minutes}', '--arg', f'model={model}',
               '--log-dir', tmp]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    m = re.search(r'latency p50 ([\d.]+) ms, p95 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms '
                  r'over (\d+) steps', r.stdout)
    if r.returncode != 0 or not m:
        raise RuntimeError(f'graph run failed ({r.returncode}):\n{r.stdout[-3000:]}')
    return dict(zip(('p50_ms', 'p95_ms', 'p99_ms', 'max_ms', 'steps'),
                    [float(x) for x in m.groups()]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--reps', type=int, default=20000)
    ap.add_argument('--grid', type=int, default=10, help='grid size (n x n cameras)')
    ap.add_argument('--graph-minutes', type=float, default=120.0)
    ap.add_argument('--skip-graph', action='store_true')
    a = ap.parse_args(argv)
    res = {}
    t = cew_update(a.reps) * 1e6
    res['cew_update_us'] = {'median': float(np.median(t)), 'p99': float(np.percentile(t, 99))}
    print(f'PiCOL decide (CEW update + EXP3 mix + draw), one Flatbush camera: median '
          f'{np.median(t):.1f} us, p99 {np.percentile(t, 99):.1f} us (goal <= 50 us)')
    t, ncam, nlinks = grid_step(a.grid, max(50, a.reps // 200))
    t *= 1e3
    res['grid_step_ms'] = {'cameras': ncam, 'links': nlinks, 'median': float(np.median(t)),
                           'p99': float(np.percentile(t, 99))}
    print(f'{ncam} cameras on a {a.grid}x{a.grid} grid ({nlinks} links), one decision step for '
          f'all, in one process: median {np.median(t):.2f} ms, p99 {np.percentile(t, 99):.2f} '
          'ms (goal <= 5 ms)')
    for model, label in (('flatbush_stgp', 'STGP'), ('', 'persistence')):
        if a.skip_graph:
            break
        g = graph_latency(a.graph_minutes, model)
        res[f'graph_latency_{label}'] = g
        print(f'observation -> all 6 SetTilt commands, lockstep graph ({label} predictor + 6 '
              f'PiCOL controllers, separate processes, DDS): p50 {g["p50_ms"]:.1f} ms, p95 '
              f'{g["p95_ms"]:.1f} ms, p99 '
              f'{g["p99_ms"]:.1f} ms, max {g["max_ms"]:.1f} ms over {g["steps"]:.0f} steps '
              '(goal p99 <= 20 ms)')
    out = ROOT / 'runs' / 'bench-controller.json'
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
