"""Evaluation of a recorded run (no rclpy): the experiment metrics from a bag.

The bag's ground truth, fused states, forecasts and observations are fed to the same
``ttcx_sim_bridge.monitor.RunSummary`` the monitor node fills live, so the ``trace.npz`` it writes
is the monitor's, array for array; the metrics are the experiments' own functions
(``ttcx_core.metrics.network_metrics`` / ``link_metrics``) on that trace.
Writes ``summary.json``, ``summary.png``, ``trace.npz``, ``eval.json`` and ``eval.md`` into the
output folder.
"""

import json
import math
from pathlib import Path
from typing import Dict, Tuple

import numpy as np

from . import bag

NEEDED = ('/ttcx/network', '/ttcx/ground_truth', '/ttcx/fused_state')
STATUS_OBSERVED = 0  # ttcx_msgs/LinkState.STATUS_OBSERVED


def summary_from_bag(reader: bag.BagReader):
    """(network, RunSummary) of a recorded run; BagError when a needed topic is missing."""
    from ttcx_sim_bridge.monitor import RunSummary
    from ttcx_core.ros.network_msgs import network_from_msg
    missing = [t for t in NEEDED if reader.info.topics.get(t, ('', 0))[1] == 0]
    if missing:
        raise bag.BagError(f'{reader.path}: no messages on {", ".join(missing)} (the '
                           'evaluation needs the network, the ground truth and the fused state)')
    net = summary = None
    for topic, _, raw, msgtype in reader.messages(
            list(NEEDED) + ['/ttcx/forecast', '/ttcx/observations']):
        msg = reader.decode(raw, msgtype)
        if topic == '/ttcx/network':
            if net is None:
                try:
                    net = network_from_msg(msg)
                except ValueError as e:
                    raise bag.BagError(f'bad network description in the bag: {e}') from e
                summary = RunSummary(link_ids=[lk.id for lk in msg.links], step_s=msg.step_s)
            continue
        if summary is None:
            continue
        if topic == '/ttcx/ground_truth':
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            summary.add_truth(msg.step, msg.volumes, stamp, msg.travel_times)
        elif topic == '/ttcx/fused_state':
            summary.add_fused(msg.step, msg.volumes,
                              [int(s) == STATUS_OBSERVED for s in msg.statuses],
                              msg.travel_times)
        elif topic == '/ttcx/forecast':
            n = len(msg.link_ids)
            if n and len(msg.volumes) >= n:
                summary.add_forecast(msg.step, msg.volumes[:n])
        elif topic == '/ttcx/observations':
            summary.add_orientation(msg.camera_id, msg.step, msg.orientation)
    if summary is None or not summary.steps():
        raise bag.BagError(f'{reader.path}: no step has both a ground truth and a fused state')
    return net, summary


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def evaluate(bag_path, out, warmup_steps: int = 60, store=None) -> Tuple[Dict, Path]:
    """The metrics of a recorded run; writes the files of the module docstring into ``out``."""
    from ttcx_core.metrics import link_metrics, network_metrics
    out = Path(out)
    with bag.BagReader(bag_path, store) as reader:
        net, summary = summary_from_bag(reader)
        info = reader.info
    summary.write(out, f'recorded run {Path(bag_path).name}')
    trace = summary.trace()
    steps = len(trace['steps'])
    warm = warmup_steps if warmup_steps < steps else 0
    result = {'bag': str(bag_path), 'steps': steps, 'warmup_steps': warm,
              'warmup_note': '' if warm == warmup_steps else
              f'the run has {steps} steps, not more than the {warmup_steps}-step warm-up: '
              'metrics over every step',
              'topics': {t: n for t, (_, n) in info.topics.items()},
              'network': network_metrics(net, trace, warm),
              'links': link_metrics(trace, warm)}
    result = _clean(result)
    (out / 'eval.json').write_text(json.dumps(result, indent=1))
    (out / 'eval.md').write_text(report(result))
    return result, out


def _pct(x) -> str:
    return 'n/a' if x is None else f'{100 * x:.1f} %'


def report(r: Dict) -> str:
    n = r['network']
    lines = [f'# Evaluation of {r["bag"]}', '',
             f'{r["steps"]} steps, metrics after a warm-up of {r["warmup_steps"]} steps'
             + (f' ({r["warmup_note"]})' if r['warmup_note'] else '') + '.', '',
             '| metric | value |', '| --- | --- |',
             f'| captured share of the network volume | {_pct(n["captured"])} |',
             f'| oracle bound (best joint action each step) | {_pct(n["oracle_bound"])} |',
             f'| best fixed joint action | {_pct(n["best_fixed"])} |',
             f'| FusionMAPE on 5-min means | {_pct(n["fusion_mape_5min"])} |',
             f'| minute-noise floor of FusionMAPE | {_pct(n["fusion_floor"])} |',
             f'| regret / sqrt(2TK ln K) | {n["regret_normalized"]} |', '',
             '| hour | steps | ObsMAPE | FusionMAPE | network volume [veh/h] |',
             '| --- | --- | --- | --- | --- |']
    for h in n['hourly']:
        lines.append(f'| {h["hour"]:.2f} | {h["steps"]} | {_pct(h["obs_mape"])} | '
                     f'{_pct(h["fusion_mape"])} | {h["network_volume"]:.0f} |')
    lines += ['', '| link | forecast MAE [veh/h] | reconstruction MAE [veh/h] |',
              '| --- | --- | --- |']
    for lid, m in r['links'].items():
        f = 'n/a' if m['forecast_mae'] is None else f'{m["forecast_mae"]:.1f}'
        lines.append(f'| {lid} | {f} | {m["reconstruction_mae"]:.1f} |')
    return '\n'.join(lines) + '\n'
