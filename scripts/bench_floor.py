#!/usr/bin/env python3
"""The compute floor of STGP on this machine (a benchmark, not a test): the matrix products of
one forward pass (batch 1) and one training step (batch 32, 207 links) counted by
``torch.utils.flop_counter``, this machine's best fp32 matrix product (4096 x 4096, 1 and 2
threads), and so the least time those products can take; plus dropout's mask drawn by
``F.dropout`` (``bernoulli_``) against ``stgp.Dropout`` (``torch.rand``) on a training-sized
tensor. Medians.

    ./ttcx run python scripts/bench_floor.py [--out runs/bench/floor.json]
"""

import argparse
import json
from pathlib import Path
import runpy
import statistics
import sys
import time

import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

ROOT = Path(__file__).resolve().parent.parent


def median_s(fn, n):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def gflop(fn) -> float:
    with FlopCounterMode(display=False) as fc:
        fn()
    return fc.get_total_flops() / 1e9


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, default=ROOT / 'runs/bench/floor.json')
    a = ap.parse_args()
    # the same graphs as the latency and training benchmarks (their helpers, not run as mains)
    grid_link_adjacency = runpy.run_path(str(ROOT / 'scripts/bench_predictor.py'))[
        'grid_link_adjacency']
    adjacency = runpy.run_path(str(ROOT / 'scripts/bench_training.py'))['adjacency']
    from ttcx_core.network import load_network
    from ttcx_predictor.stgp import Dropout, STGP
    rate = {}
    m1, m2 = torch.randn(4096, 4096), torch.randn(4096, 4096)
    for threads in (1, 2):
        torch.set_num_threads(threads)
        rate[threads] = 2 * 4096 ** 3 / median_s(lambda: m1 @ m2, 5) / 1e9
    res = {'matmul_gflop_s': {str(k): round(v, 1) for k, v in rate.items()}, 'forward': {}}
    graphs = (('flatbush', load_network('flatbush').link_adjacency()),
              ('grid_6x6', grid_link_adjacency(6)), ('grid_10x10', grid_link_adjacency(10)))
    for name, adj in graphs:
        torch.manual_seed(0)
        m, n = STGP(adj).eval(), len(adj)
        x, t, y = torch.randn(1, 12, n, 2), torch.randn(1, 12, 2), torch.randn(1, 12, n, 1)
        with torch.no_grad():
            g = gflop(lambda: m(x, t, y, t))
        res['forward'][name] = {'links': n, 'gflop': round(g, 3),
                                'floor_ms_1_thread': round(g / rate[1] * 1e3, 1)}
    torch.set_num_threads(2)
    adj, graph = adjacency(207)
    torch.manual_seed(0)
    m = STGP(adj).train()
    opt = torch.optim.Adam(m.parameters(), lr=1e-3)
    b, n = 32, len(adj)
    batch = (torch.randn(b, 12, n, 2), torch.randn(b, 12, 2), torch.randn(b, 12, n, 1),
             torch.randn(b, 12, 2))
    target = torch.randn(b, 12, n)

    def step():
        opt.zero_grad()
        torch.mean((m(*batch) - target) ** 2).backward()
        opt.step()
    step()
    g = gflop(step)
    res['training_step'] = {'graph': graph, 'links': n, 'batch': b, 'gflop': round(g, 1),
                            'floor_s_2_threads': round(g / rate[2], 2)}
    h = torch.randn(b, 12, n, 64)
    drop = Dropout(0.1).train()
    res['dropout_ms'] = {'F.dropout (bernoulli_)': round(median_s(
        lambda: F.dropout(h, 0.1, True), 11) * 1e3, 1),
        'stgp.Dropout (torch.rand)': round(median_s(lambda: drop(h), 11) * 1e3, 1)}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
