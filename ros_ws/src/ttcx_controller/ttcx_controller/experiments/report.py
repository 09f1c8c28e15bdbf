"""The experiments' reports: Markdown tables (mean +- std over seeds), ``results.csv`` and PNG
figures, from the runs' traces and the metrics of ``ttcx_core.metrics`` (and, for routes,
``routes``)."""

import csv
import math
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
from ttcx_core.metrics import link_metrics, network_metrics
from ttcx_core.network import load_network

from ..episode import EpisodeSpec
from .routes import route_metrics


def ms(values) -> Tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def fmt(m: float, s: float, scale: float = 1.0, digits: int = 1) -> str:
    if not np.isfinite(m):
        return 'n/a'
    return f'{m * scale:.{digits}f} ± {s * scale:.{digits}f}'


def pct(m: float, s: float, digits: int = 1) -> str:
    """A share as 'm ± s %' ('n/a' when there is none)."""
    text = fmt(m, s, 100, digits)
    return text if text == 'n/a' else f'{text} %'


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
             'regret / sqrt(2TK ln K) | moves per camera-hour | camera-hours on one '
             'orientation |', '|---|---|---|---|---|---|---|---|---|---|']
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
                     f'{fmt(*ms([m["regret_normalized"] for m in per[n]]), 1, 3)} | '
                     f'{fmt(*ms([m["moves_per_hour"] for m in per[n]]), 1, 1)} | '
                     f'{fmt(*ms([m["settled_hours"] for m in per[n]]), 100)} % |')
        for hi, h in enumerate(hours):
            vals = {k: ms([m['hourly'][hi][k] for m in per[n]])
                    for k in ('obs_mape', 'obs_mae', 'fusion_mape', 'fusion_mae',
                              'fusion_mape_5min', 'network_volume')}
            csv_rows.append([n, h] + [x for k in vals for x in vals[k]])
    fixed = ms([m['best_fixed'] for m in per[names[0]]])
    smooth = [m['oracle_smooth'] for m in per[names[0]]]
    lines += ['', f'References (truth in hindsight): the oracle (best joint action every step) '
              f'captures {fmt(*ms(oracle_cap), 100)} %; the smoothed oracle (best joint action '
              f'per 5-minute block on the true block mean: perfect knowledge of the expected '
              f"traffic, not of each minute's arrivals) {fmt(*ms(smooth), 100)} % "
              f'({fmt(*ms([a / b for a, b in zip(smooth, oracle_cap)]), 100)} % of the '
              f"oracle's); the best fixed joint action {fmt(*fixed, 100)} %. Hours before {h0} "
              'are the warm-up (uniform random).']
    worst = {n: max(ms([m['hourly'][hi]['obs_mape'] for m in per[n]])[0]
                    for hi in range(h0, len(hours))) if len(hours) > h0 else math.nan
             for n in names}
    worst5 = {n: max(ms([m['hourly'][hi]['fusion_mape_5min'] for m in per[n]])[0]
                     for hi in range(h0, len(hours))) if len(hours) > h0 else math.nan
              for n in names}
    lines += ['', 'Worst hour after the warm-up, mean ObsMAPE: ' + ', '.join(
        f'{n} {100 * v:.1f} %' for n, v in worst.items()) + '.',
        '', 'Worst hour after the warm-up, mean FusionMAPE on 5-minute means: ' + ', '.join(
            f'{n} {100 * v:.1f} %' for n, v in worst5.items()) + '.']
    lines += ['', '## Per hour (mean ± std over seeds)', '']
    for n in names:
        lines += [f'### {n}', '', '| hour | ObsMAPE % | ObsMAE veh/h | FusionMAPE % (minute) | '
                  'FusionMAPE % (5-min means) | FusionMAE veh/h | network volume veh/h |',
                  '|---|---|---|---|---|---|---|']
        for hi, h in enumerate(hours):
            v = {k: ms([m['hourly'][hi][k] for m in per[n]])
                 for k in ('obs_mape', 'obs_mae', 'fusion_mape', 'fusion_mape_5min',
                           'fusion_mae', 'network_volume')}
            lines.append(f'| {h:.0f} | {fmt(*v["obs_mape"], 100)} | {fmt(*v["obs_mae"], 1, 0)}'
                         f' | {fmt(*v["fusion_mape"], 100)} | {fmt(*v["fusion_mape_5min"], 100)}'
                         f' | {fmt(*v["fusion_mae"], 1, 0)} | {fmt(*v["network_volume"], 1, 0)} |')
        lines.append('')
    _write_csv(out / 'results.csv', ['policy', 'hour', 'obs_mape', 'obs_mape_std', 'obs_mae',
                                     'obs_mae_std', 'fusion_mape', 'fusion_mape_std',
                                     'fusion_mae', 'fusion_mae_std', 'fusion_mape_5min',
                                     'fusion_mape_5min_std', 'network_volume',
                                     'network_volume_std'], csv_rows)
    _plot_network(per, hours, out / 'network_hourly.png')
    return '\n'.join(lines)


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save_small(fig, path: Path, dpi: int = 70, colors: int = 64):
    """Save a PNG with a reduced palette (a day of noisy minute lines compresses badly in RGBA:
    ~400 KB; quantised to ``colors`` colours ~4x smaller, for docs/images)."""
    import io
    from PIL import Image
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format='png')
    buf.seek(0)
    with Image.open(buf) as im:
        im.convert('RGB').quantize(colors=colors).save(path, optimize=True)


def _plot_network(per, hours, path: Path):
    plt = _plt()
    fig, ax = plt.subplots(4, 1, figsize=(11, 12), sharex=True)
    x = np.array(hours) + 0.5
    names = list(per)
    w = 0.8 / len(names)
    for i, n in enumerate(names):
        for a, key in ((ax[0], 'obs_mape'), (ax[1], 'fusion_mape'),
                       (ax[2], 'fusion_mape_5min')):
            m = [ms([p['hourly'][hi][key] for p in per[n]]) for hi in range(len(hours))]
            a.bar(x - 0.4 + (i + 0.5) * w, [100 * v[0] for v in m], w,
                  yerr=[100 * v[1] for v in m], label=n, capsize=1)
    vol = [ms([p['hourly'][hi]['network_volume'] for p in per[names[0]]])
           for hi in range(len(hours))]
    ax[3].bar(x, [v[0] for v in vol], 0.8, yerr=[v[1] for v in vol], color='tab:gray')
    ax[0].set_ylabel('ObsMAPE % (volume missed)')
    ax[1].set_ylabel('FusionMAPE % (minute)')
    ax[2].set_ylabel('FusionMAPE % (5-min means)')
    ax[3].set_ylabel('network volume veh/h')
    ax[3].set_xlabel('hour of day')
    ax[0].legend(ncol=len(names), fontsize=7, loc='lower center', bbox_to_anchor=(0.5, 1.0))
    fig.suptitle('Network level: hourly ObsMAPE and FusionMAPE (mean ± std over seeds)',
                 y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


LINK_AVERAGING = (('after_warmup', 'after the warm-up (ours)'),
                  ('whole_day', "whole run, warm-up included (the paper's)"))


def link_below_baseline(per: Dict[str, List[Dict]], links, task: str = 'reconstruction_mae',
                        variant: str = 'picol_3', baseline: str = 'predictor_only') -> List[str]:
    """The links on which ``variant``'s mean ``task`` MAE over seeds is below ``baseline``'s."""
    return [lid for lid in links
            if ms([m[lid][task] for m in per[variant]])[0]
            < ms([m[lid][task] for m in per[baseline]])[0]]


def report_link(net, results, out: Path, base: EpisodeSpec) -> str:
    names = list(next(iter(results.values())))
    # ours: after the warm-up; the paper's (Eq. fore-re-mae): every step of the run
    per_avg = {'after_warmup': {n: [link_metrics(results[s][n], base.warmup_steps)
                                    for s in results] for n in names},
               'whole_day': {n: [link_metrics(results[s][n], 0) for s in results]
                             for n in names}}
    links = list(net.link_ids)
    closures = ', '.join(f'{c.link_id} at minute {c.start_s / 60:.0f} for '
                         f'{c.duration_s / 60:.0f} min' for c in base.incidents) or 'none'
    lines = [f'# Link level: forecasting and reconstruction MAE, veh/h ({len(results)} seeds: '
             f'{", ".join(map(str, results))}; minutes {base.begin_min:.0f}-'
             f'{base.end_min:.0f}; closures: {closures}; warm-up {base.warmup_steps} steps)', '',
             'Two averagings: after the warm-up (ours) and over the whole run, warm-up '
             "included (the paper's).", '']
    csv_rows = []
    summary = []
    for avg, title in LINK_AVERAGING:
        per = per_avg[avg]
        for task in ('forecast_mae', 'reconstruction_mae'):
            lines += [f'## {task.replace("_mae", "").capitalize()}, {title}', '',
                      '| link | ' + ' | '.join(names) + ' |', '|---' * (len(names) + 1) + '|']
            for lid in links:
                vals = {n: ms([m[lid][task] for m in per[n]]) for n in names}
                best = min(names,
                           key=lambda n: vals[n][0] if np.isfinite(vals[n][0]) else 1e18)
                cells = [('**' + fmt(*vals[n]) + '**') if n == best else fmt(*vals[n])
                         for n in names]
                lines.append(f'| {lid} | ' + ' | '.join(cells) + ' |')
                csv_rows += [[task, avg, lid, n, *vals[n]] for n in names]
            lines.append('')
        if 'picol_3' in names and 'predictor_only' in names:
            better = link_below_baseline(per, links)
            worse = [lid for lid in links if lid not in better]
            summary.append(f'PiCOL-3 reconstruction MAE below predictor-only, {title}: on '
                           f'{len(better)} of {len(links)} links'
                           + (f' (not on {", ".join(worse)})' if worse else '') + '.')
    lines += [s + '\n' for s in summary]
    _write_csv(out / 'results.csv', ['task', 'averaging', 'link', 'variant', 'mae', 'mae_std'],
               csv_rows)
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
            ax.plot(t, any_tr['truth'][:, j], color='k', lw=0.6, label='truth')
            for name, tr in traces.items():
                ax.plot(t, tr[key][:, j], lw=0.8, label=name)
            ax.axvline(t[0] + base.warmup_steps * float(any_tr['step_s']) / 3600, ls='--',
                       color='k', lw=0.6)
            ax.set_ylabel(f'{lk}\nveh/h')
        np.atleast_1d(axes)[0].legend(ncol=4, fontsize=8, loc='upper left')
        np.atleast_1d(axes)[-1].set_xlabel('hour of day')
        fig.suptitle(f'Link {label}, first seed (dashed: end of the warm-up)')
        fig.tight_layout()
        _save_small(fig, out / fname)
        plt.close(fig)
    name = 'picol_3' if 'picol_3' in traces else next(iter(traces))
    tr = traces[name]
    if 'orientation_1' in tr:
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
            ax.plot(t, tr['truth'][:, j], color='k', lw=0.6, label='truth')
            ax.set_ylabel(f'{lk}\nveh/h')
        axes[0].legend(fontsize=8, loc='upper left')
        axes[-1].set_xlabel('hour of day')
        fig.suptitle(f'Coverage at node 1 under {name}')
        fig.tight_layout()
        _save_small(fig, out / 'coverage_node1.png')
        plt.close(fig)


def report_route(net, results, out: Path, base: EpisodeSpec, departures) -> str:
    per = {s: route_metrics(net, tr, base, departures) for s, tr in results.items()}
    have = set(next(iter(results.values())))
    names = [n for n in ('predictor_only', 'picol', 'picol_0') if n in have] + ['truth']
    clos = base.incidents[0] if base.incidents else None
    lines = [f'# Route level: {base.origin} -> {base.destination}, trips leaving every minute '
             f'{departures[0]:.0f}-{departures[-1]:.0f} ({len(results)} seeds)'
             + (f'; full closure of {clos.link_id} at minute {clos.start_s / 60:.0f}'
                if clos else ''), '',
             '| method | correct route at nodes after the closure | the same, on states that '
             'showed the closure | steps until a camera saw the closure | ETA error vs true-time '
             'plan | ETA error vs the realised trip | trips that arrived in the window | their '
             'trip time s | re-plan lag, steps after the closure is seen |',
             '|---|---|---|---|---|---|---|---|---|']
    for n in names:
        lag = [per[s][n].get('replan_lag') for s in per]
        lag_txt = ('not on the route before the closure' if all(x is None for x in lag)
                   else fmt(*ms([x for x in lag if x is not None]), 1, 1))
        seen = [per[s][n].get('visible_lag') for s in per]
        seen_txt = ('never' if all(x is None for x in seen) else
                    f'{fmt(*ms([x for x in seen if x is not None]), 1, 1)} (max '
                    f'{max(x for x in seen if x is not None)}'
                    + (f'; never in {sum(x is None for x in seen)} seeds' if None in seen
                       else '') + ')')
        lines.append(f'| {n} | {fmt(*ms([per[s][n]["correct_after"] for s in per]), 100)} % | '
                     f'{pct(*ms([per[s][n]["correct_after_visible"] for s in per]))} | '
                     f'{seen_txt} | '
                     f'{fmt(*ms([per[s][n]["eta_err"] for s in per]), 100, 2)} % | '
                     f'{fmt(*ms([per[s][n]["eta_err_realised"] for s in per]), 100, 2)} % | '
                     f'{fmt(*ms([per[s][n]["arrived"] for s in per]), 100)} % | '
                     f'{fmt(*ms([per[s][n]["travel_s"] for s in per]), 1, 1)} | {lag_txt} |')
    if clos is not None:
        wrong = {n: (sum(per[s][n]['wrong_before_visible'] for s in per),
                     sum(per[s][n]['wrong_after_visible'] for s in per)) for n in names}
        lines += ['', 'Legs after the closure with another route than the plan on the true '
                  'travel times, planned before / after the state showed the closure: '
                  + ', '.join(f'{n} {b} / {a}' for n, (b, a) in wrong.items())
                  + ' (before it, the closed link looks open: no planner on that state can '
                  'avoid it).']
        stuck = sum(per[s]['truth']['no_route_legs'] for s in per)
        if stuck:
            lines += ['', f'Legs at a node with no route to {base.destination} on the true '
                      f'state (the vehicle waits for the closed link; not counted above): '
                      + ', '.join(f'{n} {sum(per[s][n]["no_route_legs"] for s in per)}'
                                  for n in names) + '.']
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
