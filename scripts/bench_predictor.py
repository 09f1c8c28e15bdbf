#!/usr/bin/env python3
"""Predictor benchmarks (not tests): STGP latency at batch 1 on the CPU, p50/p99, for the
Flatbush network (19 links) and grid link graphs of ~100 and ~400 links, one forward pass and
the auto-regressive 12-step predict() (eager and TorchScript-traced, as the live
predictor runs it), with the persistence forecast timed in the same run as
the reference; torch on 1 thread (one predictor per core).

    ./ttcx run python scripts/bench_predictor.py [--n 200] [--rev REV] [--default-malloc]
        [--out runs/bench/predictor.json]
"""

import argparse
import json
import os
from pathlib import Path
import statistics
import sys
import time
import warnings

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent


def grid_link_adjacency(side: int):
    """Links of a side x side grid (both directions); A[p][q] = 1 when p = (i, j) feeds
    q = (j, k)."""
    nodes = [(r, c) for r in range(side) for c in range(side)]
    links = []
    for r, c in nodes:
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            if 0 <= r + dr < side and 0 <= c + dc < side:
                links.append(((r, c), (r + dr, c + dc)))
    n = len(links)
    return [[int(p != q and links[p][1] == links[q][0]) for q in range(n)] for p in range(n)]


def timeit(fn, n):
    """p50/p99 (ms) of n calls of ``fn`` after 10 warm-up calls."""
    return alternate({'fn': fn}, n, warmup=10)['fn']


def bench(adjacency, n):
    from ttcx_predictor.fusion import PersistenceForecaster
    from ttcx_predictor.stgp import STGP
    torch.manual_seed(0)
    links = len(adjacency)
    m = STGP(adjacency).eval()
    k = m.horizon
    x = torch.randn(1, k, links, 2)
    xt, yt = torch.randn(1, k, 2), torch.randn(1, k, 2)
    y_in = torch.randn(1, k, links, 1)
    p = PersistenceForecaster(links)
    p.update(np.random.rand(links))
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter('ignore')
        fwd = timeit(lambda: m(x, xt, y_in, yt), n)
        # one whole teacher-forced pass, traced; and one per decoder length, as predict() ran
        # before the fifth session (the whole model for every step, the encoder included)
        traced = [torch.jit.freeze(torch.jit.trace(m, (x, xt, y_in[:, :t], yt[:, :t])))
                  for t in range(1, k + 1)]
        fwd_fast = timeit(lambda: traced[-1](x, xt, y_in, yt), n)

        def predict_whole_model_every_step():
            last = y = x[:, -1:, :, :1]
            for s in range(k):
                out = traced[s](x, xt, y, yt[:, :s + 1])
                y = torch.cat([last, out[..., None]], dim=1)
            return out
        ar_old = timeit(predict_whole_model_every_step, max(20, n // 10))
        m.enable_fast_inference(batch=1)  # what the live predictor runs
        ar = timeit(lambda: m.predict(x, xt, yt), max(20, n // 10))
    pers = timeit(lambda: p.forecast(k), n)
    return {'links': links, 'forward_eager': fwd, 'forward_traced': fwd_fast,
            'predict_12_steps_traced': ar, 'predict_12_steps_whole_model_every_step': ar_old,
            'predict_speedup_p50': round(ar_old['p50_ms'] / ar['p50_ms'], 2),
            'persistence': pers,
            'forward_traced_over_persistence_p50': round(fwd_fast['p50_ms'] / pers['p50_ms'], 1)}


def alternate(fns, n, warmup=5):
    """Time the callables of ``fns`` (name -> fn) in turns, n rounds, so that load on the
    machine hits all alike; p50/p99 of each (ms)."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    ts = {k: [] for k in fns}
    for _ in range(n):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            ts[k].append((time.perf_counter() - t0) * 1000)
    out = {}
    for k, v in ts.items():
        v.sort()
        out[k] = {'p50_ms': round(statistics.median(v), 3),
                  'p99_ms': round(v[int(0.99 * (n - 1))], 3)}
    return out


def compare(old_mod, adjacency, n):
    """Today's ``stgp.py`` against ``old_mod``'s (the same weights, both traced as the live
    predictor runs them): one forward pass and the 12-step predict, alternating."""
    from ttcx_predictor.stgp import STGP
    torch.manual_seed(0)
    links = len(adjacency)
    new = STGP(adjacency).eval()
    old = old_mod.STGP(adjacency).eval()
    old.load_state_dict(new.state_dict())
    k = new.horizon
    x = torch.randn(1, k, links, 2)
    xt, yt = torch.randn(1, k, 2), torch.randn(1, k, 2)
    y_in = torch.randn(1, k, links, 1)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter('ignore')
        tr = {name: torch.jit.freeze(torch.jit.trace(m, (x, xt, y_in, yt)))
              for name, m in (('old', old), ('new', new))}
        fwd = alternate({name: (lambda t=t: t(x, xt, y_in, yt)) for name, t in tr.items()}, n)
        old.enable_fast_inference(batch=1)
        new.enable_fast_inference(batch=1)
        ar = alternate({'old': lambda: old.predict(x, xt, yt),
                        'new': lambda: new.predict(x, xt, yt)}, max(20, n // 10))
        same = bool(torch.allclose(old.predict(x, xt, yt), new.predict(x, xt, yt), atol=1e-5))
    return {'links': links, 'forward_traced': fwd, 'predict_12_steps_traced': ar,
            'forward_speedup_p50': round(fwd['old']['p50_ms'] / fwd['new']['p50_ms'], 2),
            'predict_speedup_p50': round(ar['old']['p50_ms'] / ar['new']['p50_ms'], 2),
            'same_forecast': same}


RESTART = """
import time
t0 = time.perf_counter()
from ttcx_core.network import load_network
from ttcx_predictor.core import make_forecaster
import numpy as np
net = load_network('flatbush')
f = make_forecaster(net, 'flatbush_stgp')
for t in range(5):
    f.update(np.full(len(net.links), 300.0), np.ones(len(net.links), bool), 421.0 + t)
f.forecast(12)
print(round(time.perf_counter() - t0, 2))
"""


def restart(repeats: int = 3):
    """Seconds from a fresh interpreter to the first 12-step STGP forecast of the shipped model:
    imports, loading, tracing (cold: empty trace cache) or loading the cached traced model
    (warm), one forecast; medians of ``repeats`` runs each."""
    import subprocess
    import tempfile
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, TTCX_CACHE_DIR=cache, OMP_NUM_THREADS='1')
        for label in ('cold', 'warm'):
            ts = []
            for _ in range(repeats):
                if label == 'cold':
                    subprocess.run(['rm', '-rf', cache + '/stgp'], check=True)
                t0 = time.perf_counter()
                subprocess.run([sys.executable, '-c', RESTART], env=env, check=True,
                               capture_output=True)
                ts.append(time.perf_counter() - t0)
            out[f'{label}_s_median'] = round(statistics.median(ts), 2)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--n', type=int, default=200)
    ap.add_argument('--restart-only', action='store_true',
                    help='only the respawn time to the first forecast (cold and warm cache)')
    ap.add_argument('--out', type=Path, default=ROOT / 'runs/bench/predictor.json')
    ap.add_argument('--rev', help="also time stgp.py at this git revision (the same weights), "
                    "alternating with today's in one process")
    ap.add_argument('--default-malloc', action='store_true',
                    help="leave glibc's malloc as it is (keep_freed_memory not called)")
    a = ap.parse_args()
    torch.set_num_threads(1)
    from ttcx_core.network import load_network
    from ttcx_predictor.forecaster import keep_freed_memory
    res = {'machine': f'{os.cpu_count()} cores, torch {torch.__version__}, 1 thread',
           'allocator_tuned': False if a.default_malloc else keep_freed_memory()}
    res['restart_to_first_forecast'] = restart()
    if a.restart_only:
        print(json.dumps(res, indent=2))
        return 0
    graphs = {'flatbush': (load_network('flatbush').link_adjacency(), a.n),
              'grid_6x6': (grid_link_adjacency(6), a.n // 2),  # 120 links
              'grid_10x10': (grid_link_adjacency(10), a.n // 4)}  # 360 links
    for name, (adj, n) in graphs.items():
        res[name] = bench(adj, n)
    if a.rev:
        from bench_training import load_old
        old_mod = load_old(a.rev)
        res['against_rev'] = {'rev': a.rev, **{name: compare(old_mod, adj, n)
                                               for name, (adj, n) in graphs.items()}}
    ckpt = ROOT / 'ros_ws/src/ttcx_predictor/models/flatbush_stgp.pt'
    if ckpt.is_file():
        h = torch.load(ckpt, weights_only=True)['trained']['history']
        res['training_epoch_s_median'] = round(statistics.median(e['epoch_s'] for e in h), 1)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))


if __name__ == '__main__':
    sys.exit(main())
