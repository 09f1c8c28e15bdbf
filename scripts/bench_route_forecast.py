#!/usr/bin/env python3
"""Route-level check of the speed forecast (a benchmark, not a test): trips between every pair of
boundary nodes, leaving at the start of every 5-minute block of the test days, each on a route
fixed at departure and driven on the simulator's true per-minute travel times (a closed link:
the vehicle waits a minute and tries again). Planners, on the same camera-masked inputs:

- ``persistence``: Dijkstra on the last observed speeds (today's fused state without the head),
- ``head, now``: Dijkstra on the speed head's forecast for the block under way (as the fused
  state uses it: a link last seen standing keeps its last speed),
- ``head, time-dependent``: time-dependent Dijkstra on the head's K-block forecast
  (``routing.TravelTimeProfile``),
- ``oracle``: time-dependent Dijkstra on the true per-minute travel times (the bound).

    ./ttcx run python scripts/bench_route_forecast.py --data data/flatbush_tt_mix \
        --model ros_ws/src/ttcx_predictor/models/flatbush_stgp_tt.pt --out runs/route_forecast
"""

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np
import torch

from ttcx_controller.routing import RoutePlanner, TravelTimeProfile
from ttcx_core.network import load_network
from ttcx_predictor.data import camera_mask, load_sim_dataset, Normalizer, persistence_fill
from ttcx_predictor.train import build_speed_windows, build_windows, load_checkpoint
from ttcx_predictor.train import speed_inputs
from ttcx_sim_bridge.dataset import read_day

MIN_SPEED = 0.5  # m/s, the fused state's floor


def drive(route_links, dep_s, tt_true, start_s, index):
    """Actual trip time [s] on the true per-minute travel times ``tt_true`` [minutes, links]."""
    t = dep_s
    for lid in route_links:
        i = index[lid]
        for _ in range(600):  # a closure of up to 10 h: wait a minute at a time
            m = min(int((t - start_s) // 60), len(tt_true) - 1)
            w = tt_true[m, i]
            if math.isfinite(w):
                t += w
                break
            t += 60.0
    return t - dep_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--data', type=Path, required=True)
    ap.add_argument('--model', type=Path, required=True)
    ap.add_argument('--out', type=Path, default=Path('runs/route_forecast'))
    ap.add_argument('--seed', type=int, default=0)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    model, ck = load_checkpoint(a.model)
    if not ck['config'].get('speed_head'):
        print(f'{a.model}: no speed head', file=sys.stderr)
        return 2
    series = load_sim_dataset(a.data)
    s5 = series.aggregate(int(round(ck['step_min'])))
    net = load_network('flatbush')
    if s5.fingerprint != ck['fingerprint'] or net.fingerprint() != ck['fingerprint']:
        print('the data / model are not for the Flatbush network', file=sys.stderr)
        return 2
    k, per = model.horizon, int(round(s5.step_min))
    norm, snorm = Normalizer.from_dict(ck['norm']), Normalizer.from_dict(ck['speed_norm'])
    lengths, _ = s5.lengths_and_limits()
    train_sp = s5.speeds[ck['trained']['days']['train']]
    mean_sp = np.nanmean(train_sp.reshape(-1, train_sp.shape[-1]), axis=0)
    fused = bool((ck.get('inputs') or {}).get('fused'))
    planner = RoutePlanner(net)
    index = net.link_index()
    ends = [n.id for n in net.nodes if n.kind == 'boundary']
    ods = [(o, d) for o in ends for d in ends if o != d]
    files = {int(f.stem.split('_')[1]): f for f in sorted(Path(a.data).glob('day_*.parquet'))}
    rng = np.random.default_rng(a.seed)
    rows = []
    test_days = [d for d in ck['trained']['days']['test'] if d < s5.volumes.shape[0]]
    for d in test_days:
        _, cols = read_day(files[sorted(files)[d]])
        tt_true = cols['travel_time_s'].astype(np.float64)  # [minutes, links], inf: closed
        x, _, xt, yt = build_windows(s5, [d], norm, k)
        sx, _ = build_speed_windows(s5, [d], snorm, k)
        m = np.stack([camera_mask(s5.orientations, s5.link_ids, k, rng, p_full=0.0)
                      for _ in range(len(x))])
        zin = persistence_fill(x, m, np.zeros(x.shape[2])) if fused else np.where(m, x, 0.0)
        sv, sk = speed_inputs(sx, m, fused)
        xin = torch.as_tensor(np.stack([zin, m, sv, sk], -1), dtype=torch.float32)
        tt = lambda v: torch.as_tensor(v, dtype=torch.float32)  # noqa: E731
        out = model.predict(xin, tt(xt), tt(yt)).numpy()[..., 1]
        fc_speed = np.maximum(snorm.decode(out), 0.0)  # [windows, K, links]
        for w in range(len(x)):
            t0 = k + w  # the window's first forecast block
            dep_s = 60.0 * (s5.start_min + t0 * per)
            last = mean_sp.copy()
            for j in range(k):
                seen = sk[w, j] > 0
                last = np.where(seen, snorm.decode(sx[w, j]), last)
            tt_pers = lengths / np.maximum(last, MIN_SPEED)
            # as the fused state: a link last seen standing (closed, a queue) keeps that speed
            standing = (last < MIN_SPEED) & (sk[w].max(axis=0) > 0)
            tt_fc = lengths / np.maximum(np.where(standing, last, fc_speed[w]), MIN_SPEED)
            m0 = t0 * per
            oracle_fc = np.where(np.isfinite(tt_true[m0:m0 + 120]), tt_true[m0:m0 + 120], 1e6)
            plans = {
                'persistence': lambda o, dd: planner.plan(o, dd, tt_pers),
                'head, now': lambda o, dd: planner.plan(o, dd, tt_fc[0]),
                'head, time-dependent': lambda o, dd: planner.plan(
                    o, dd, tt_fc[0], TravelTimeProfile(tt_fc, 60.0 * per)),
                'oracle': lambda o, dd: planner.plan(o, dd, oracle_fc[0],
                                                     TravelTimeProfile(oracle_fc, 60.0)),
            }
            for o, dd in ods:
                row = {'day': d, 'dep_min': dep_s / 60.0, 'od': f'{o}-{dd}'}
                routes = {}
                for name, plan in plans.items():
                    r = plan(o, dd)
                    if not r.reachable:
                        break
                    routes[name] = r.link_ids
                    row[name] = drive(r.link_ids, dep_s, tt_true, 60.0 * s5.start_min, index)
                else:
                    row['routes_differ'] = len(set(routes.values())) > 1
                    rows.append(row)
    names = ['persistence', 'head, now', 'head, time-dependent', 'oracle']
    differ = [r for r in rows if r['routes_differ']]
    summary = {'trips': len(rows), 'trips_where_routes_differ': len(differ),
               'test_days': test_days, 'ods': len(ods),
               'mean_trip_s': {n: float(np.mean([r[n] for r in rows])) for n in names},
               'mean_trip_s_where_routes_differ': {
                   n: float(np.mean([r[n] for r in differ])) if differ else math.nan
                   for n in names},
               'mean_regret_vs_oracle_s': {
                   n: float(np.mean([r[n] - r['oracle'] for r in rows])) for n in names},
               'td_vs_persistence': {
                   'faster': int(sum(r['head, time-dependent'] < r['persistence'] - 1e-6
                                     for r in rows)),
                   'slower': int(sum(r['head, time-dependent'] > r['persistence'] + 1e-6
                                     for r in rows))}}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / 'route_forecast.json').write_text(json.dumps({'summary': summary, 'rows': rows},
                                                          indent=1))
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
