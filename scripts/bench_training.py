#!/usr/bin/env python3
"""STGP training speed (a benchmark, not a test): one training step (forward, backward, Adam)
at batch 32, K = 12, d_model 64, 8 heads, 2 layers (the paper's model) on a 207-link graph,
today's model (``stgp.py`` at a git revision, default the one before issue 15's work) against
the current one, alternating step by step in one process so load on the machine hits both
alike; medians. Both are seeded identically; the script also checks they compute the same loss
with dropout off (the new graph convolution is the same formula, reordered; the dropout masks
come from another random stream since the tenth session).

    nice ./ttcx run python scripts/bench_training.py [--rev 70dbf2d] [--steps 5] [--links 207]
        [--malloc default|every-block]

``--malloc`` is process-wide (both codes get it): the allocator's gain is the ratio of two
runs, one with each, alternated.

The graph is T-GCN's Los-loop adjacency (``data/los/los_adj.csv``, see docs) when present,
else a random directed graph with the same number of links and ~13 neighbours per link.
"""

import argparse
import importlib.util
import json
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
STGP_PATH = 'ros_ws/src/ttcx_predictor/ttcx_predictor/stgp.py'


def load_old(rev: str):
    src = subprocess.run(['git', '-C', str(ROOT), 'show', f'{rev}:{STGP_PATH}'], check=True,
                         capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / 'stgp_old.py'
    path.write_text(src)
    spec = importlib.util.spec_from_file_location('stgp_old', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def adjacency(links: int):
    los = ROOT / 'data/los/los_adj.csv'
    if los.is_file() and links == 207:
        from ttcx_predictor.data import read_adjacency
        return read_adjacency(los, [str(i) for i in range(207)]), 'Los-loop (T-GCN)'
    rng = np.random.default_rng(0)
    a = (rng.random((links, links)) < 13 / links).astype(int)
    np.fill_diagonal(a, 0)
    return a.tolist(), 'random'


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rev', default='70dbf2d')
    ap.add_argument('--steps', type=int, default=5)
    ap.add_argument('--links', type=int, default=207)
    ap.add_argument('--batch', type=int, default=32)
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--out', type=Path, default=ROOT / 'runs/bench/training.json')
    ap.add_argument('--malloc', choices=('default', 'every-block'), default='default',
                    help="glibc's malloc as it is, or train's setting (keep_freed_memory("
                         "every_block=True)); process-wide, so both codes get it: compare "
                         'two runs')
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    if a.malloc == 'every-block':
        from ttcx_predictor.forecaster import keep_freed_memory
        keep_freed_memory(every_block=True)
    from ttcx_predictor import stgp as new_mod
    old_mod = load_old(a.rev)
    adj, graph = adjacency(a.links)
    models, opts = {}, {}
    for name, mod in (('today', old_mod), ('new', new_mod)):
        torch.manual_seed(0)
        models[name] = mod.STGP(adj).train()
        opts[name] = torch.optim.Adam(models[name].parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(1)
    b, k, n = a.batch, 12, a.links
    batch = (torch.randn(b, k, n, 2, generator=g), torch.randn(b, k, 2, generator=g),
             torch.randn(b, k, n, 1, generator=g), torch.randn(b, k, 2, generator=g))
    target = torch.randn(b, k, n, generator=g)
    times = {'today': [], 'new': []}
    # the same formula: with dropout off (eval) both give the same loss on the same weights
    losses = {}
    with torch.no_grad():
        for name in ('today', 'new'):
            losses[name] = torch.mean((models[name].eval()(*batch) - target) ** 2).item()
            models[name].train()
    same = bool(np.isclose(losses['today'], losses['new'], rtol=1e-5))
    for i in range(a.steps + 1):
        for name in ('today', 'new'):
            torch.manual_seed(100 + i)  # the same random stream for both
            t0 = time.perf_counter()
            loss = torch.mean((models[name](*batch) - target) ** 2)
            opts[name].zero_grad()
            loss.backward()
            opts[name].step()
            dt = time.perf_counter() - t0
            if i:  # the first step warms up
                times[name].append(dt)
    res = {'graph': graph, 'links': n, 'batch': b, 'threads': a.threads, 'steps': a.steps,
           'today_rev': a.rev, 'malloc': a.malloc,
           'today_step_s_median': round(statistics.median(times['today']), 3),
           'new_step_s_median': round(statistics.median(times['new']), 3),
           'eval_losses_equal': same}
    res['speedup'] = round(res['today_step_s_median'] / res['new_step_s_median'], 2)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
