"""The paper's three experiments, each with PiCOL and its baselines over several seeds:

    python -m ttcx_controller.experiments network --seeds 20 --out runs/exp-network
    python -m ttcx_controller.experiments route   --seeds 20 --out runs/exp-route
    python -m ttcx_controller.experiments link    --seeds 20 --out runs/exp-link

Each run (seed x variant) is executed **in-process** (``episode.run_episode``, the default) or,
with ``--graph``, **through the node graph in lockstep over DDS** (``graphs/flatbush.yaml`` via
the script launcher); either way it leaves a ``trace.npz`` and the metrics are computed from it,
so the two are comparable number for number (``tests/test_experiments.py`` checks they are
equal). The hindsight oracle needs the true state of the step it decides and only runs
in-process. Results: ``results.md`` and ``results.csv`` (mean +- std over seeds) and PNG
figures in ``--out``; every run's trace under ``--out/runs/``.

- network: hourly ObsMAPE / ObsMAE / FusionMAPE / FusionMAE (paper Eq. obs-maemape,
  fu-maemape), captured share against the oracle's, regret against the best fixed joint action
  (normalised by sqrt(2 T K ln K)), for PiCOL-Net (epsilon 0, gamma 1), PiCOL tuned (gamma 20,
  forgetting 0.01), greedy, static, round-robin, uniform and the oracle;
- route: trips from ``--origin`` to ``--destination`` leaving every minute from
  ``--trip-start`` (paper: 12 -> 8 from minute 290) with a full closure (paper: 3-1, ten minutes
  later), re-planned at every node on the predictor-only, PiCOL (route task, epsilon 0.3) and
  true travel times; route and ETA at each node (paper table route-time);
- link: per-link forecasting and reconstruction MAE (paper Eq. fore-re-mae) for PiCOL-0,
  PiCOL-3 (link task, epsilon 0 / 0.3) and predictor-only, with a full closure of 2-1 at minute
  300 for two hours (paper table link-mae), forecast lines and camera 1's coverage.
"""

import argparse
import csv
from dataclasses import replace
import math
import multiprocessing
from pathlib import Path
import subprocess
import sys
from typing import Dict, List, Sequence, Tuple

import numpy as np

from .episode import EpisodeSpec, incidents_arg, record_day, run_episode

def repo_root() -> Path:
    """The checkout holding scripts/ttcx_launch.py and graphs/ (for --graph)."""
    for p in [Path(__file__).resolve(), Path.cwd().resolve()]:
        for d in [p, *p.parents]:
            if (d / 'scripts' / 'ttcx_launch.py').is_file() and (d / 'graphs').is_dir():
                return d
    raise RuntimeError('--graph needs the TTC-X checkout (scripts/ttcx_launch.py): run it '
                       'from there')


# -- variants per experiment -------------------------------------------------------------------

def network_variants(base: EpisodeSpec) -> Dict[str, EpisodeSpec]:
    return {
        'picol': replace(base, policy='picol', task='network', epsilon=0.0),
        # beyond the paper: a learning rate sized to the loss differences (a few per cent of
        # the network volume per step) and light forgetting for changing traffic
        'picol_tuned': replace(base, policy='picol', task='network', epsilon=0.0, gamma=20.0,
                               forget=0.01),
        'greedy': replace(base, policy='greedy', task='network'),
        'static': replace(base, policy='static'),
        'round_robin': replace(base, policy='round_robin'),
        'uniform': replace(base, policy='uniform'),
        'oracle': replace(base, policy='oracle', task='network'),
    }


def route_variants(base: EpisodeSpec) -> Dict[str, EpisodeSpec]:
    return {
        'picol': replace(base, policy='picol', task='route', epsilon=0.3),
        'predictor_only': replace(base, policy='round_robin', blind_after=base.warmup_steps),
    }


def link_variants(base: EpisodeSpec) -> Dict[str, EpisodeSpec]:
    return {
        'picol_0': replace(base, policy='picol', task='link', epsilon=0.0),
        'picol_3': replace(base, policy='picol', task='link', epsilon=0.3),
        'predictor_only': replace(base, policy='round_robin', blind_after=base.warmup_steps),
    }


VARIANTS = {'network': network_variants, 'route': route_variants, 'link': link_variants}


# -- running ---------------------------------------------------------------------------------

def graph_args(spec: EpisodeSpec, incidents_file: str) -> List[str]:
    """The launcher arguments that run ``spec`` through graphs/flatbush.yaml."""
    args = {'scenario': spec.scenario, 'seed': spec.seed, 'begin_min': float(spec.begin_min),
            'end_min': float(spec.end_min), 'model': spec.model,
            'forecast_every': spec.forecast_every, 'blind_after': spec.blind_after,
            'policy': spec.policy, 'task': spec.task, 'epsilon': float(spec.epsilon),
            'gamma': float(spec.gamma), 'forget': float(spec.forget),
            'warmup_steps': spec.warmup_steps, 'origin': spec.origin,
            'destination': spec.destination, 'incidents_file': incidents_file}
    out = []
    for k, v in args.items():
        out += ['--arg', f'{k}={v}']  # the launcher keeps a string arg a string
    return out


def run_in_graph(spec: EpisodeSpec, folder: Path, timeout_s: float = 1800.0) -> Dict:
    """Launch the lockstep graph for ``spec``; :return: the monitor's trace."""
    if spec.meso or spec.peak_inflow != EpisodeSpec.peak_inflow:
        raise ValueError('--graph runs the bridge defaults: no --meso / --peak-inflow')
    folder.mkdir(parents=True, exist_ok=True)
    inc = ''
    if spec.incidents:
        f = folder / 'incidents.yaml'
        f.write_text('incidents:\n' + ''.join(
            f'  - {{link: "{c.link_id}", lanes: {list(c.lanes)}, start_min: {c.start_s / 60}, '
            f'duration_min: {c.duration_s / 60}}}\n' for c in spec.incidents))
        inc = str(f)
    root = repo_root()
    launcher = root / 'scripts' / 'ttcx_launch.py'
    graph = root / 'graphs' / 'flatbush.yaml'
    cmd = [sys.executable, str(launcher), str(graph), *graph_args(spec, inc),
           '--log-dir', str(folder)]
    with open(folder / 'launch.log', 'w') as log:
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT,
                            timeout=timeout_s).returncode
    if rc != 0 or not (folder / 'trace.npz').is_file():
        raise RuntimeError(f'graph run failed (exit {rc}); see {folder / "launch.log"}')
    return dict(np.load(folder / 'trace.npz'))


def _run_seed(job) -> Dict[str, Dict]:
    """Every variant of one seed: :return: {variant: trace}."""
    experiment, base, names, out, graph, reuse = job
    variants = {k: v for k, v in VARIANTS[experiment](base).items() if k in names}
    day = None
    traces = {}
    for name, spec in variants.items():
        folder = out / 'runs' / f'seed{spec.seed:03d}' / name
        if reuse and (folder / 'trace.npz').is_file():
            traces[name] = dict(np.load(folder / 'trace.npz'))
            continue
        if graph and spec.policy != 'oracle':
            traces[name] = run_in_graph(spec, folder)
        else:
            if day is None:
                day = record_day(spec)
            summary = run_episode(day, spec)
            folder.mkdir(parents=True, exist_ok=True)
            trace = summary.trace()
            np.savez_compressed(folder / 'trace.npz', **trace)
            traces[name] = trace
        print(f'  seed {spec.seed} {name}: done', flush=True)
    return traces


def run_all(experiment: str, base: EpisodeSpec, seeds: Sequence[int], names: Sequence[str],
            out: Path, graph: bool = False, workers: int = 1,
            reuse: bool = False) -> Dict[int, Dict[str, Dict]]:
    jobs = [(experiment, replace(base, seed=s), names, out, graph, reuse) for s in seeds]
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    results = {}
    if workers > 1 and len(jobs) > 1 and not graph:
        # spawn: libsumo is one simulation per process, torch threads are set per process
        with multiprocessing.get_context('spawn').Pool(workers) as pool:
            it = pool.imap(_run_seed, jobs)
            for s, traces in zip(seeds, tqdm(it, total=len(jobs), desc=experiment,
                                             unit='seed') if tqdm else it):
                results[s] = traces
    else:
        for s, job in zip(seeds, tqdm(jobs, desc=experiment, unit='seed') if tqdm else jobs):
            results[s] = _run_seed(job)
    return results


# -- metrics -----------------------------------------------------------------------------------

def ms(values) -> Tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def fmt(m: float, s: float, scale: float = 1.0, digits: int = 1) -> str:
    if not np.isfinite(m):
        return 'n/a'
    return f'{m * scale:.{digits}f} ± {s * scale:.{digits}f}'


def _block_mean(x: np.ndarray, k: int) -> np.ndarray:
    """[steps, links] -> [steps // k, links] means of consecutive k-step blocks."""
    m = (len(x) // k) * k
    return x[:m].reshape(-1, k, x.shape[1]).mean(axis=1)


def network_metrics(net, trace: Dict, warmup: int, block: int = 5) -> Dict:
    """Hourly rows plus, after the warm-up: the captured share, the oracle's (best joint action
    per step) and the best fixed joint action's, regret, FusionMAPE on 5-minute means, and the
    minute-noise floor of FusionMAPE (unobserved links filled with their true 5-minute mean:
    what even a perfect 5-minute forecast could not beat at minute resolution)."""
    from ttcx_sim_bridge.monitor import hourly_rows

    from .episode import covers_from_trace
    from .picol import JointActions, regret
    rows = hourly_rows(trace)
    post = slice(warmup, None)
    truth = trace['truth'][post]
    obs = trace['observed'][post]
    fused = np.nan_to_num(trace['fused'][post], nan=0.0)
    total = truth.sum(axis=1)
    ok = total > 0
    captured = (truth * obs).sum(axis=1)[ok] / total[ok]
    joint = JointActions(net)
    best = np.array([1.0 - joint.losses(w).min() for w in truth[ok]])
    reg = regret(joint, truth, covers_from_trace(net, trace)[post])
    s5, f5 = _block_mean(truth, block), _block_mean(fused, block)
    ok5 = s5.sum(axis=1) > 0
    mape5 = np.abs(f5 - s5).sum(axis=1)[ok5] / s5.sum(axis=1)[ok5]
    mean5 = np.repeat(s5, block, axis=0)
    m = len(mean5)
    floor_state = np.where(obs[:m], truth[:m], mean5)
    floor = np.abs(floor_state - truth[:m]).sum(axis=1)[ok[:m]] / total[:m][ok[:m]]
    return {'hourly': rows, 'captured': float(captured.mean()),
            'oracle_bound': float(best.mean()),
            'best_fixed': 1.0 - reg['best_fixed_loss'] / max(reg['steps'], 1),
            'regret': reg['regret'], 'regret_normalized': reg['normalized'],
            'fusion_mape_5min': float(mape5.mean()), 'fusion_floor': float(floor.mean())}


def link_metrics(trace: Dict, warmup: int) -> Dict[str, Dict[str, float]]:
    post = slice(warmup, None)
    s = trace['truth'][post]
    pred = trace['predicted'][post]
    fused = np.nan_to_num(trace['fused'][post], nan=0.0)
    out = {}
    for j, lid in enumerate(trace['link_ids']):
        p = pred[:, j]
        ok = np.isfinite(p)
        out[str(lid)] = {'forecast_mae': float(np.abs(p[ok] - s[ok, j]).mean()) if ok.any()
                         else math.nan,
                         'reconstruction_mae': float(np.abs(fused[:, j] - s[:, j]).mean())}
    return out


# -- reports -----------------------------------------------------------------------------------

def _write_csv(path: Path, header: List[str], rows: List[List]):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def report_network(net, results, out: Path, base: EpisodeSpec) -> str:
    warm = base.warmup_steps
    names = list(next(iter(results.values())))
    per = {n: [network_metrics(net, results[s][n], warm) for s in results] for n in names}
    hours = [r['hour'] for r in per[names[0]][0]['hourly']]
    lines = [f'# Network level: maximum flow capture ({len(results)} seeds: '
             f'{", ".join(map(str, results))}; minutes {base.begin_min:.0f}-{base.end_min:.0f}, '
             f'warm-up {warm} steps)', '',
             '## Whole run after the warm-up', '',
             "| policy | captured share | share of the oracle's capture | mean ObsMAPE | "
             'mean FusionMAPE | FusionMAPE on 5-min means | FusionMAPE minute-noise floor | '
             'regret / sqrt(2TK ln K) |', '|---|---|---|---|---|---|---|---|']
    csv_rows = []
    oracle_cap = [m['oracle_bound'] for m in per[names[0]]]
    h0 = int(math.ceil(warm / 60))
    for n in names:
        cap = [m['captured'] for m in per[n]]
        ratio = [c / o if o > 0 else math.nan for c, o in zip(cap, oracle_cap)]
        obs = [np.mean([r['obs_mape'] for r in m['hourly'][h0:]]) for m in per[n]]
        fu = [np.mean([r['fusion_mape'] for r in m['hourly'][h0:]]) for m in per[n]]
        lines.append(f'| {n} | {fmt(*ms(cap), 100)} % | {fmt(*ms(ratio), 100)} % | '
                     f'{fmt(*ms(obs), 100)} % | {fmt(*ms(fu), 100)} % | '
                     f'{fmt(*ms([m["fusion_mape_5min"] for m in per[n]]), 100)} % | '
                     f'{fmt(*ms([m["fusion_floor"] for m in per[n]]), 100)} % | '
                     f'{fmt(*ms([m["regret_normalized"] for m in per[n]]), 1, 3)} |')
        for hi, h in enumerate(hours):
            vals = {k: ms([m['hourly'][hi][k] for m in per[n]])
                    for k in ('obs_mape', 'obs_mae', 'fusion_mape', 'fusion_mae',
                              'network_volume')}
            csv_rows.append([n, h] + [x for k in vals for x in vals[k]])
    fixed = ms([m['best_fixed'] for m in per[names[0]]])
    lines += ['', f'References (truth in hindsight): the oracle (best joint action every step) '
              f'captures {fmt(*ms(oracle_cap), 100)} %, the best fixed joint action '
              f'{fmt(*fixed, 100)} %. Hours before {h0} are the warm-up (uniform random).']
    worst = {n: max(ms([m['hourly'][hi]['obs_mape'] for m in per[n]])[0]
                    for hi in range(h0, len(hours))) if len(hours) > h0 else math.nan
             for n in names}
    lines += ['', 'Worst hour after the warm-up, mean ObsMAPE: ' + ', '.join(
        f'{n} {100 * v:.1f} %' for n, v in worst.items()) + '.']
    lines += ['', '## Per hour (mean ± std over seeds)', '']
    for n in names:
        lines += [f'### {n}', '', '| hour | ObsMAPE % | ObsMAE veh/h | FusionMAPE % | '
                  'FusionMAE veh/h | network volume veh/h |', '|---|---|---|---|---|---|']
        for hi, h in enumerate(hours):
            v = {k: ms([m['hourly'][hi][k] for m in per[n]])
                 for k in ('obs_mape', 'obs_mae', 'fusion_mape', 'fusion_mae',
                           'network_volume')}
            lines.append(f'| {h:.0f} | {fmt(*v["obs_mape"], 100)} | {fmt(*v["obs_mae"], 1, 0)}'
                         f' | {fmt(*v["fusion_mape"], 100)} | {fmt(*v["fusion_mae"], 1, 0)} | '
                         f'{fmt(*v["network_volume"], 1, 0)} |')
        lines.append('')
    _write_csv(out / 'results.csv', ['policy', 'hour', 'obs_mape', 'obs_mape_std', 'obs_mae',
                                     'obs_mae_std', 'fusion_mape', 'fusion_mape_std',
                                     'fusion_mae', 'fusion_mae_std', 'network_volume',
                                     'network_volume_std'], csv_rows)
    _plot_network(per, hours, out / 'network_hourly.png')
    return '\n'.join(lines)


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _plot_network(per, hours, path: Path):
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(11, 10), sharex=True)
    x = np.array(hours) + 0.5
    names = list(per)
    w = 0.8 / len(names)
    for i, n in enumerate(names):
        for a, key in ((ax[0], 'obs_mape'), (ax[1], 'fusion_mape')):
            m = [ms([p['hourly'][hi][key] for p in per[n]]) for hi in range(len(hours))]
            a.bar(x - 0.4 + (i + 0.5) * w, [100 * v[0] for v in m], w,
                  yerr=[100 * v[1] for v in m], label=n, capsize=1)
    vol = [ms([p['hourly'][hi]['network_volume'] for p in per[names[0]]])
           for hi in range(len(hours))]
    ax[2].bar(x, [v[0] for v in vol], 0.8, yerr=[v[1] for v in vol], color='tab:gray')
    ax[0].set_ylabel('ObsMAPE % (volume missed)')
    ax[1].set_ylabel('FusionMAPE %')
    ax[2].set_ylabel('network volume veh/h')
    ax[2].set_xlabel('hour of day')
    ax[0].legend(ncol=len(names), fontsize=7, loc='lower center', bbox_to_anchor=(0.5, 1.0))
    fig.suptitle('Network level: hourly ObsMAPE and FusionMAPE (mean ± std over seeds)',
                 y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def report_link(net, results, out: Path, base: EpisodeSpec) -> str:
    names = list(next(iter(results.values())))
    per = {n: [link_metrics(results[s][n], base.warmup_steps) for s in results] for n in names}
    links = list(net.link_ids)
    closures = ', '.join(f'{c.link_id} at minute {c.start_s / 60:.0f} for '
                         f'{c.duration_s / 60:.0f} min' for c in base.incidents) or 'none'
    lines = [f'# Link level: forecasting and reconstruction MAE, veh/h ({len(results)} seeds; '
             f'closures: {closures}; after the {base.warmup_steps}-step warm-up)', '']
    csv_rows = []
    for task in ('forecast_mae', 'reconstruction_mae'):
        lines += [f'## {task.replace("_mae", "").capitalize()}', '',
                  '| link | ' + ' | '.join(names) + ' |', '|---' * (len(names) + 1) + '|']
        for lid in links:
            vals = {n: ms([m[lid][task] for m in per[n]]) for n in names}
            best = min(names, key=lambda n: vals[n][0] if np.isfinite(vals[n][0]) else 1e18)
            cells = [('**' + fmt(*vals[n]) + '**') if n == best else fmt(*vals[n])
                     for n in names]
            lines.append(f'| {lid} | ' + ' | '.join(cells) + ' |')
            csv_rows += [[task, lid, n, *vals[n]] for n in names]
        lines.append('')
    if 'picol_3' in names and 'predictor_only' in names:
        better = [lid for lid in links
                  if ms([m[lid]['reconstruction_mae'] for m in per['picol_3']])[0]
                  < ms([m[lid]['reconstruction_mae'] for m in per['predictor_only']])[0]]
        lines += [f'PiCOL-3 reconstruction MAE below predictor-only on {len(better)} of '
                  f'{len(links)} links.', '']
    _write_csv(out / 'results.csv', ['task', 'link', 'variant', 'mae', 'mae_std'], csv_rows)
    seed0 = next(iter(results))
    _plot_link(results[seed0], base, out)
    return '\n'.join(lines)


def _plot_link(traces: Dict[str, Dict], base: EpisodeSpec, out: Path):
    plt = _plt()
    any_tr = next(iter(traces.values()))
    links = [str(x) for x in any_tr['link_ids']]
    show = [lk for lk in ('2-1', '1-2', '4-2', '2-4', '3-1', '1-8') if lk in links][:6]
    t = (float(any_tr['start_s']) + (any_tr['steps'] + 0.5) * float(any_tr['step_s'])) / 3600
    for key, fname, label in (('predicted', 'link_forecast.png', 'forecast'),
                              ('fused', 'link_reconstruction.png', 'reconstruction')):
        fig, axes = plt.subplots(len(show), 1, figsize=(11, 2.2 * len(show)), sharex=True)
        for ax, lk in zip(np.atleast_1d(axes), show):
            j = links.index(lk)
            ax.plot(t, any_tr['truth'][:, j], color='tab:green', lw=0.7, label='truth')
            for name, tr in traces.items():
                ax.plot(t, tr[key][:, j], lw=0.8, label=name)
            ax.axvline(t[0] + base.warmup_steps * float(any_tr['step_s']) / 3600, ls='--',
                       color='k', lw=0.6)
            ax.set_ylabel(f'{lk}\nveh/h')
        np.atleast_1d(axes)[0].legend(ncol=4, fontsize=8)
        np.atleast_1d(axes)[-1].set_xlabel('hour of day')
        fig.suptitle(f'Link {label}, first seed (dashed: end of the warm-up)')
        fig.tight_layout()
        fig.savefig(out / fname, dpi=80)
        plt.close(fig)
    name = 'picol_3' if 'picol_3' in traces else next(iter(traces))
    tr = traces[name]
    if 'orientation_1' in tr:
        from ttcx_core.network import load_network
        net = load_network(base.scenario)
        cam = net.camera('1')
        cam_links = [lid for o in cam.orientations for lid in o.link_ids]
        fig, axes = plt.subplots(len(cam_links), 1, figsize=(11, 1.8 * len(cam_links)),
                                 sharex=True)
        for ax, lk in zip(axes, cam_links):
            j = links.index(lk)
            covered = np.array([lk in cam.orientations[k].link_ids if k >= 0 else False
                                for k in tr['orientation_1']])
            top = max(float(tr['truth'][:, j].max()), 1.0)
            ax.bar(t, np.where(covered, top, 0.0), width=float(tr['step_s']) / 3600,
                   color='lightblue', label='camera 1 covers it')
            ax.plot(t, tr['truth'][:, j], color='tab:green', lw=0.7, label='truth')
            ax.set_ylabel(f'{lk}\nveh/h')
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel('hour of day')
        fig.suptitle(f'Coverage at node 1 under {name}')
        fig.tight_layout()
        fig.savefig(out / 'coverage_node1.png', dpi=80)
        plt.close(fig)


def trips_for(net, trace: Dict, estimate: np.ndarray, origin: str, destination: str,
              departures_min: Sequence[float]):
    from .routing import drive, RoutePlanner
    planner = RoutePlanner(net)
    ends = float(trace['start_s']) + (trace['steps'] + 1) * float(trace['step_s'])
    return [drive(planner, origin, destination, 60.0 * d, float(trace['step_s']), ends,
                  estimate, trace['truth_tt']) for d in departures_min]


def route_metrics(net, traces: Dict[str, Dict], base: EpisodeSpec, departures) -> Dict:
    from .routing import RoutePlanner
    planner = RoutePlanner(net)
    truth_tr = traces['picol']
    sources = {'predictor_only': traces['predictor_only']['fused_tt'],
               'picol': traces['picol']['fused_tt'], 'truth': truth_tr['truth_tt']}
    ends = float(truth_tr['start_s']) + (truth_tr['steps'] + 1) * float(truth_tr['step_s'])
    out = {}
    closure = base.incidents[0] if base.incidents else None
    for name, est in sources.items():
        trips = trips_for(net, truth_tr, est, base.origin, base.destination, departures)
        legs = []
        for trip in trips:
            for leg in trip.legs:
                j = min(leg.step, len(ends) - 1)
                ideal = planner.plan(leg.node, base.destination, truth_tr['truth_tt'][j])
                legs.append({'after': closure is not None and leg.at_s >= closure.start_s,
                             'correct': leg.route.node_ids == ideal.node_ids,
                             'eta_err': abs(leg.route.eta_s - ideal.eta_s) / ideal.eta_s
                             if ideal.reachable and ideal.eta_s > 0 else math.nan})
        after = [x for x in legs if x['after']]
        out[name] = {'trips': trips,
                     'correct_after': float(np.mean([x['correct'] for x in after]))
                     if after else math.nan,
                     'eta_err': float(np.nanmean([x['eta_err'] for x in legs])),
                     'arrived': float(np.mean([t.done for t in trips])),
                     'travel_s': float(np.mean([t.arrived_s - t.start_s for t in trips
                                                if t.done])) if any(t.done for t in trips)
                     else math.nan}
        if closure is not None:
            out[name]['replan_lag'] = replan_lag(net, truth_tr, est, base, closure)
    return out


def replan_lag(net, trace, est, base, closure):
    """Steps from the closure becoming visible (first step a camera observes the closed link) to
    the first plan from the origin that avoids it; None when the plan before the closure did
    not use the link (nothing to re-plan) or it never became visible."""
    from .routing import RoutePlanner
    planner = RoutePlanner(net)
    j = list(net.link_ids).index(closure.link_id)
    steps_end = float(trace['start_s']) + (trace['steps'] + 1) * float(trace['step_s'])
    c = int(np.searchsorted(steps_end, closure.start_s, side='right'))
    if c == 0 or c >= len(steps_end):
        return None
    before = planner.plan(base.origin, base.destination, est[c - 1])
    if closure.link_id not in before.link_ids:
        return None
    seen = np.nonzero(trace['observed'][c:, j])[0]
    if not len(seen):
        return None
    v = c + int(seen[0])
    for k in range(v, len(steps_end)):
        if closure.link_id not in planner.plan(base.origin, base.destination, est[k]).link_ids:
            return k - v
    return math.inf


def report_route(net, results, out: Path, base: EpisodeSpec, departures) -> str:
    per = {s: route_metrics(net, tr, base, departures) for s, tr in results.items()}
    names = ['predictor_only', 'picol', 'truth']
    clos = base.incidents[0] if base.incidents else None
    lines = [f'# Route level: {base.origin} -> {base.destination}, trips leaving every minute '
             f'{departures[0]:.0f}-{departures[-1]:.0f} ({len(results)} seeds)'
             + (f'; full closure of {clos.link_id} at minute {clos.start_s / 60:.0f}'
                if clos else ''), '',
             '| method | correct route at nodes after the closure | ETA error vs true-time '
             'plan | trips that arrived in the window | their trip time s | re-plan lag, steps '
             'after the closure is seen |', '|---|---|---|---|---|---|']
    for n in names:
        lag = [per[s][n].get('replan_lag') for s in per]
        lag_txt = ('not on the route before the closure' if all(x is None for x in lag)
                   else fmt(*ms([x for x in lag if x is not None]), 1, 1))
        lines.append(f'| {n} | {fmt(*ms([per[s][n]["correct_after"] for s in per]), 100)} % | '
                     f'{fmt(*ms([per[s][n]["eta_err"] for s in per]), 100, 2)} % | '
                     f'{fmt(*ms([per[s][n]["arrived"] for s in per]), 100)} % | '
                     f'{fmt(*ms([per[s][n]["travel_s"] for s in per]), 1, 1)} | {lag_txt} |')
    seed0 = next(iter(per))
    lines += ['', f'## Re-planning at each node (seed {seed0})', '']
    csv_rows = []
    for d_i, d in enumerate(departures):
        if d_i not in (0, len(departures) // 2, len(departures) - 1) and \
                not (clos and abs(d - clos.start_s / 60) < 0.5):
            continue
        lines += [f'Trip leaving at minute {d:.0f}:', '',
                  '| ' + ' | '.join(f'{n} route | {n} ETA' for n in names) + ' |',
                  '|---' * (2 * len(names)) + '|']
        tables = [per[seed0][n]['trips'][d_i].table() for n in names]
        for r in range(max(len(t) for t in tables)):
            cells = []
            for t in tables:
                if r < len(t):
                    cells += [f'{t[r]["route"]} (min {t[r]["at_min"]:.2f})',
                              f'{t[r]["eta_s"]:.1f} s']
                else:
                    cells += ['', '']
            lines.append('| ' + ' | '.join(cells) + ' |')
        lines.append('')
    for s in per:
        for n in names:
            for d, trip in zip(departures, per[s][n]['trips']):
                for row in trip.table():
                    csv_rows.append([s, n, d, row['node'], row['at_min'], row['route'],
                                     row['eta_s'], row['actual_s']])
    _write_csv(out / 'results.csv', ['seed', 'method', 'departure_min', 'node', 'at_min',
                                     'route', 'eta_s', 'actual_s'], csv_rows)
    _plot_route(net, per[seed0], names, departures, clos, out / 'route.png')
    return '\n'.join(lines)


def _plot_route(net, per, names, departures, clos, path: Path):
    plt = _plt()
    pos = {n.id: (n.x, n.y) for n in net.nodes}
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 6))
    d_i = min(range(len(departures)), key=lambda i: abs(departures[i] - (
        clos.start_s / 60 if clos else departures[0])))
    for ax, n in zip(axes, names):
        for lk in net.links:
            (x0, y0), (x1, y1) = pos[lk.from_node], pos[lk.to_node]
            ax.plot([x0, x1], [y0, y1], color='0.85', lw=3, zorder=1)
        if clos:
            lk = next(x for x in net.links if x.id == clos.link_id)
            (x0, y0), (x1, y1) = pos[lk.from_node], pos[lk.to_node]
            ax.plot([x0, x1], [y0, y1], color='red', lw=4, zorder=2, label='closed')
        legs = per[n]['trips'][d_i].legs
        for i, leg in enumerate(legs):
            shade = 0.3 + 0.7 * (i + 1) / max(len(legs), 1)
            for lid in leg.route.link_ids:
                lk = next(x for x in net.links if x.id == lid)
                (x0, y0), (x1, y1) = pos[lk.from_node], pos[lk.to_node]
                ax.annotate('', (x1, y1), (x0, y0), zorder=3,
                            arrowprops=dict(arrowstyle='->', color=(0.4, 0.1, 0.6, shade),
                                            lw=min(1.5 + i * 0.4, 4.0)))
        for nid, (x, y) in pos.items():
            ax.text(x, y, nid, ha='center', va='center', fontsize=8, zorder=4,
                    bbox=dict(boxstyle='circle', fc='white', ec='0.5'))
        ax.set_title(f'{n} (trip leaving minute {departures[d_i]:.0f})')
        ax.set_aspect('equal')
        ax.axis('off')
    fig.suptitle('Routes recommended at each node (darker = later)')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


# -- command line ------------------------------------------------------------------------------

def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='python -m ttcx_controller.experiments',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('experiment', choices=sorted(VARIANTS))
    ap.add_argument('--seeds', type=int, default=20, help='seeds 0..N-1 (paper: 20)')
    ap.add_argument('--first-seed', type=int, default=0)
    ap.add_argument('--out', type=Path, default=None, help='results folder')
    ap.add_argument('--graph', action='store_true',
                    help='run each variant through the node graph in lockstep (DDS)')
    ap.add_argument('--workers', type=int, default=1, help='in-process: seeds in parallel')
    ap.add_argument('--reuse', action='store_true',
                    help='keep the traces already in --out/runs (resume an interrupted run, or '
                         're-report); only missing runs are executed')
    ap.add_argument('--variants', default='', help='comma-separated subset of the variants')
    ap.add_argument('--begin-min', dest='begin_min', type=float, default=None)
    ap.add_argument('--end-min', dest='end_min', type=float, default=None)
    ap.add_argument('--warmup-steps', dest='warmup_steps', type=int, default=60)
    ap.add_argument('--model', default='flatbush_stgp',
                    help='predictor model ("" = persistence)')
    ap.add_argument('--forecast-every', dest='forecast_every', type=int, default=5)
    ap.add_argument('--closure', action='append', default=None,
                    help='LINK@START_MIN+DURATION_MIN (route default 3-1@300+120, link '
                         'default 2-1@300+120); "none" for no closure')
    ap.add_argument('--origin', default='12')
    ap.add_argument('--destination', default='8')
    ap.add_argument('--trip-start', type=float, default=290.0)
    ap.add_argument('--trips', type=int, default=30, help='route: trips, one per minute')
    return ap.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    exp = a.experiment
    closure = a.closure if a.closure is not None else \
        {'network': [], 'route': ['3-1@300+120'], 'link': ['2-1@300+120']}[exp]
    closure = [c for c in closure if c != 'none']
    try:
        incidents = incidents_arg(closure)
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    begin = a.begin_min if a.begin_min is not None else 0.0
    end = a.end_min if a.end_min is not None else \
        (a.trip_start + a.trips + 20.0 if exp == 'route' else 1440.0)
    base = EpisodeSpec(begin_min=begin, end_min=end, model=a.model,
                       forecast_every=a.forecast_every, warmup_steps=a.warmup_steps,
                       incidents=incidents, origin=a.origin if exp == 'route' else '',
                       destination=a.destination if exp == 'route' else '')
    names = list(VARIANTS[exp](base))
    if a.variants:
        names = [n for n in a.variants.split(',') if n]
        unknown = [n for n in names if n not in VARIANTS[exp](base)]
        if unknown:
            print(f'error: unknown variants {unknown}; known: {list(VARIANTS[exp](base))}',
                  file=sys.stderr)
            return 2
    if exp == 'route' and set(names) != {'picol', 'predictor_only'}:
        print('error: route needs both variants', file=sys.stderr)
        return 2
    out = (a.out or Path('runs') / f'exp-{exp}').resolve()
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    from ttcx_core.network import load_network
    net = load_network(base.scenario)
    results = run_all(exp, base, seeds, names, out, a.graph, a.workers, a.reuse)
    if exp == 'network':
        text = report_network(net, results, out, base)
    elif exp == 'link':
        text = report_link(net, results, out, base)
    else:
        departures = [a.trip_start + i for i in range(a.trips)]
        text = report_route(net, results, out, base, departures)
    how = 'through the node graph (lockstep, DDS)' if a.graph else 'in-process'
    cmd = ' '.join(argv if argv is not None else sys.argv[1:])
    text += f'\n\nRun {how}: `python -m ttcx_controller.experiments {cmd}`\n'
    (out / 'results.md').write_text(text)
    print(text)
    print(f'wrote {out}/results.md, results.csv and figures')
    return 0


if __name__ == '__main__':
    sys.exit(main())
