"""Forecast accuracy of STGP against baselines, in one run on the same test days.

    ./ttcx run python -m ttcx_predictor.evaluate --data data/flatbush \
        --model ros_ws/src/ttcx_predictor/models/flatbush_stgp.pt --out runs/eval

Models: STGP (the checkpoint), persistence (last observed value of each link in the input
window), historical average by time of day (mean of the training days at that step), and a
learned non-graph model (an MLP shared by all links that sees only its own link's window:
what STGP adds with the graph and attention). Reported: MAE, RMSE [veh/h] and MAPE (links with
true volume >= 50 veh/h) at 5, 15, 30 and 60 min ahead, with every link observed, and under
camera-style masks (each of the 6 cameras holds one random orientation per step). Also T-GCN's
accuracy 1 - ||Y - Y_hat||_F / ||Y||_F and its "HA" baseline (the window mean rolled forward);
``--pooled`` adds T-GCN's convention of scoring all steps up to a horizon together. Writes
``eval.md``, ``eval.csv`` and ``eval.png``.

A checkpoint with the speed head (``train --speed-head``) is also scored on speeds [m/s] and
travel times [s] (length / max(speed, 0.5 m/s), as the fused state computes them), over the
cells whose true speed is known (vehicles on the link), against persistence (the last speed
observed in the window: what the fused state uses without the head) and the historical average
(the head also "as fused": where the link was last seen below 0.5 m/s its last speed is kept):
MAE, RMSE and MAPE (speeds: true speed >= 1 m/s; travel times: every known cell) in the same
settings; ``eval_speed.png``.
"""

import argparse
import csv
import json
from pathlib import Path
import sys
from typing import Dict, Optional

import numpy as np
import torch
from torch import nn

from .data import add_data_arguments, camera_mask, load_from_arguments, load_sim_dataset
from .data import Normalizer, persistence_fill, Series, split_series
from .train import build_speed_windows, build_windows, load_checkpoint, speed_inputs

HORIZONS_MIN = (5, 15, 30, 60)
SPLITS = ('test', 'validation')


class LinkMLP(nn.Module):
    """Non-graph baseline: [own K values, own K mask, time] -> K future values, shared weights."""

    def __init__(self, k: int, hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(2 * k + 2, hidden), nn.GELU(),
                                 nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, k))

    def forward(self, z, mask, tod):
        """:param z, mask: [b, K, n]; :param tod: [b, 2] -> [b, K, n]"""
        b, k, n = z.shape
        feats = torch.cat([z.permute(0, 2, 1), mask.permute(0, 2, 1),
                           tod[:, None, :].expand(b, n, 2)], -1)
        return self.net(feats).permute(0, 2, 1)


def masked_inputs(x, series, rng, masked, minutes_per_step: int = 1):
    b, k, n = x.shape
    m = np.stack([camera_mask(series.orientations, series.link_ids, k, rng, p_full=0.0,
                              minutes_per_step=minutes_per_step)
                  for _ in range(b)]) if masked else np.ones((b, k, n), dtype=bool)
    return np.where(m, x, 0.0), m


def train_mlp(series, train_data, seed, epochs=15, batch=64, masked_share=0.9):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    x, y, xt, _ = train_data
    model = LinkMLP(x.shape[1])
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(epochs):
        for i in rng.permutation(len(x) // batch + 1):
            sl = slice(i * batch, (i + 1) * batch)
            if not len(x[sl]):
                continue
            z, m = masked_inputs(x[sl], series, rng, masked=rng.random() < masked_share)
            pred = model(torch.as_tensor(z, dtype=torch.float32),
                         torch.as_tensor(m, dtype=torch.float32),
                         torch.as_tensor(xt[sl][:, -1], dtype=torch.float32))
            loss = torch.mean((pred - torch.as_tensor(y[sl], dtype=torch.float32)) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    return model.eval()


SPEED_MAPE_MIN = 1.0  # m/s: speed MAPE over cells at least this fast (a queue's 0 m/s: no ratio)
MIN_SPEED = 0.5  # m/s: the fused state's floor for travel times (fusion.SpeedFusion)


def metrics(pred: np.ndarray, truth: np.ndarray, mape_min: float = 50.0) -> Dict[str, float]:
    """MAE, RMSE, MAPE (over the cells whose truth is >= ``mape_min``) and T-GCN's accuracy
    1 - ||truth - pred||_F / ||truth||_F (over all known cells; 1 is a perfect forecast, NaN
    when every true value is 0); cells whose truth is NaN (an unknown speed) are left out.
    Shapes must match and at least one cell must be known (ValueError otherwise)."""
    pred, truth = np.asarray(pred, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    if pred.shape != truth.shape:
        raise ValueError(f'metrics: prediction shape {pred.shape} != truth shape {truth.shape}')
    known = np.isfinite(truth)
    if not known.any():
        raise ValueError('metrics: no known true value to score')
    pred, truth = pred[known], truth[known]
    if not np.isfinite(pred).all():
        raise ValueError('metrics: the prediction holds NaN/Inf where the truth is known')
    err = pred - truth
    big = truth >= mape_min
    norm = float(np.linalg.norm(truth))
    return {'mae': float(np.abs(err).mean()), 'rmse': float(np.sqrt((err ** 2).mean())),
            'mape': float((np.abs(err[big]) / truth[big]).mean()) if big.any() else float('nan'),
            'acc': 1.0 - float(np.linalg.norm(err)) / norm if norm > 0 else float('nan')}


def window_mean_forecast(z: np.ndarray, k: int) -> np.ndarray:
    """T-GCN's "HA" baseline (its ``baselines.py``): step j is the mean of the last K values
    of the window extended by the forecasts of steps 1..j-1. :param z: [b, K, n] -> [b, k, n]"""
    seq = list(np.moveaxis(z, 1, 0))
    width = z.shape[1]
    out = []
    for _ in range(k):
        p = np.mean(seq[-width:], axis=0)
        out.append(p)
        seq.append(p)
    return np.stack(out, axis=1)


def score(preds: Dict[str, np.ndarray], truth: np.ndarray, horizons, step_min: float, k: int,
          mape_min: float, pooled: bool = False) -> Dict:
    """{model: {horizon_min: metrics}} at step h of each window, or with ``pooled`` over all
    steps 1..h (T-GCN's convention: its "30 min" scores the 6 predicted steps together)."""
    out = {}
    for name, p in preds.items():
        out[name] = {}
        for h in horizons:
            j = int(h / step_min)
            if not 1 <= j <= k:
                continue
            sl = slice(0, j) if pooled else slice(j - 1, j)
            out[name][h] = metrics(np.maximum(p[:, sl], 0), truth[:, sl], mape_min)
    return out


def run(data, model_path: Path, out: Path, seed: int = 0, mape_min: float = 50.0,
        horizons=HORIZONS_MIN, days: Optional[Dict] = None, pooled: bool = False,
        fully_observed_only: bool = False, split: str = 'test') -> Dict:
    """:param data: a folder of simulated days, or a loaded ``Series`` (any reader in
    ``data.py``), at any step the checkpoint's step is a multiple of; ``days``: {'train': [...],
    'test': [...]} instead of the checkpoint's own split (to compare checkpoints trained on
    other days on the same test days). A checkpoint trained with a series split
    (``train --split-series``) is scored on the same test piece of the series, its historical
    average by time of day over the training piece. ``pooled``: also score every setting
    with T-GCN's convention (all steps up to each horizon together; keys ``<setting>, steps
    1..h pooled``). ``fully_observed_only``: skip the camera-masked settings. ``split``:
    'test' (the default), or 'validation' to score the checkpoint's own validation days or
    piece instead (what early stopping saw, never the test data: to choose between
    checkpoints, e.g. a loss's parameter, without looking at the test split)."""
    if split not in SPLITS:
        raise ValueError(f'split {split!r}: one of {", ".join(SPLITS)}')
    model, ckpt = load_checkpoint(model_path)
    series = data if isinstance(data, Series) else load_sim_dataset(data)
    series = series.aggregate(int(round(ckpt['step_min'])))
    if series.fingerprint != ckpt['fingerprint'] or series.link_ids != ckpt['link_ids']:
        raise ValueError(f'the data are for another network (fingerprint or links) than '
                         f'{model_path}')
    if abs(series.step_min - ckpt['step_min']) > 1e-9:
        raise ValueError(f'the data are at {series.step_min} min per step, {model_path} at '
                         f'{ckpt["step_min"]}')
    norm = Normalizer.from_dict(ckpt['norm'])
    k = model.horizon
    series_split = ckpt['trained'].get('series_split')
    if series_split:  # T-GCN-style: pieces of the joined series, HA per 5-minute slot of the day
        total = series.volumes.shape[0] * series.volumes.shape[1]
        if total != series_split.get('total_steps'):
            raise ValueError(f'{model_path} was trained on a series of '
                             f'{series_split.get("total_steps")} steps split by fraction; '
                             f'these data have {total}')
        full = series
        pieces = split_series(series, series_split['fractions'])  # train, validation, test
        scored = 1 if split == 'validation' else 2  # which piece's windows are scored
        tr_piece, piece = pieces[0], pieces[scored]
        series, days, test_days = piece, {'train': [0], 'test': [0]}, [0]
        test = build_windows(piece, [0], norm, k)
        train_data = build_windows(tr_piece, [0], norm, k)
        per_day = full.volumes.shape[1]
        t0 = series_split['steps'][0][0]
        slot_of = (t0 + np.arange(tr_piece.volumes.shape[1])) % per_day
        hist = np.stack([tr_piece.volumes[0, slot_of == s].mean(axis=0)
                         for s in range(per_day)])  # [slots of the day, links]
        c0 = series_split['steps'][scored][0]
        starts = [(c0 + t) % per_day for t in range(k, piece.volumes.shape[1] - k + 1)]
        hist = np.concatenate([hist, hist[:k]])  # a window may run past midnight
        train_mean = tr_piece.volumes[0].mean(axis=0)
    else:
        days = days or ckpt['trained']['days']
        key = 'val' if split == 'validation' else 'test'
        test_days = [d for d in days.get(key, []) if d < series.volumes.shape[0]]
        if not test_days and split == 'validation':  # no fallback to other days here
            raise ValueError(f'{model_path}: its validation days {days.get(key, [])} are not '
                             f'in these data ({series.volumes.shape[0]} days)')
        test_days = test_days or list(range(series.volumes.shape[0]))
        test = build_windows(series, test_days, norm, k)
        train_data = build_windows(series, days['train'], norm, k)
        # historical average by time of day over the training days
        hist = series.volumes[days['train']].mean(axis=0)  # [steps, links]
        starts = [t for d in test_days for t in range(k, series.volumes.shape[1] - k + 1)]
        train_mean = series.volumes[days['train']].mean(axis=(0, 1))
    inputs_masked = bool((ckpt.get('inputs') or {}).get('masked', True))
    mlp = train_mlp(series, train_data, seed, masked_share=0.9 if inputs_masked else 0.0)
    x, y, xt, yt = test
    truth = norm.decode(y)
    step_min = series.step_min
    results = {}
    speed = None
    if ckpt['config'].get('speed_head'):
        if series.speeds is None:
            raise ValueError(f'{model_path} forecasts speeds: the data must carry them (--data)')
        snorm = Normalizer.from_dict(ckpt['speed_norm'])
        sx, sy = build_speed_windows(series, test_days, snorm, k)
        lengths, _ = series.lengths_and_limits()
        train_sp = series.speeds[days['train']]
        import warnings
        with warnings.catch_warnings():  # a link without vehicles on some step: NaN, kept
            warnings.simplefilter('ignore', RuntimeWarning)
            mean_sp = np.nanmean(train_sp.reshape(-1, train_sp.shape[-1]), axis=0)
            hist_sp = np.nanmean(train_sp, axis=0)  # [steps, links]
        mean_sp = np.where(np.isfinite(mean_sp), mean_sp, snorm.hi)
        hist_sp = np.where(np.isfinite(hist_sp), hist_sp, mean_sp)
        speed = {'x': sx, 'truth': snorm.decode(sy), 'norm': snorm, 'lengths': lengths,
                 'fallback': snorm.encode(mean_sp),
                 'ha': np.stack([hist_sp[t:t + k] for t in starts])}
    settings = [('fully observed', False, 1), ('camera-masked', True, 1)]
    if fully_observed_only:  # loop detectors: every sensor reports
        settings = settings[:1]
    elif series.orientations:  # what the live predictor sees: orientations per control step
        settings.append(('camera-masked, per-minute orientations', True,
                         int(round(series.step_min))))
    fused_input = bool((ckpt.get('inputs') or {}).get('fused', False))
    for key, masked, mps in settings:
        rng = np.random.default_rng(seed + 7)
        z, m = masked_inputs(x, series, rng, masked, mps)
        preds = {}
        zin = persistence_fill(x, m, np.zeros(x.shape[2])) if fused_input else z
        feats = [zin, m.astype(np.float64)]
        if speed is not None:
            svals, sknown = speed_inputs(speed['x'], m, fused_input)
            feats += [svals, sknown.astype(np.float64)]
        with torch.no_grad():
            xin = torch.as_tensor(np.stack(feats, -1), dtype=torch.float32)
            tt = lambda a: torch.as_tensor(a, dtype=torch.float32)  # noqa: E731
            out_stgp = np.concatenate([model.predict(xin[i:i + 64], tt(xt[i:i + 64]),
                                                     tt(yt[i:i + 64])).numpy()
                                       for i in range(0, len(x), 64)])
            if speed is not None:
                out_speed, out_stgp = out_stgp[..., 1], out_stgp[..., 0]
            preds['stgp'] = norm.decode(out_stgp)
            preds['mlp (no graph)'] = norm.decode(mlp(tt(z), tt(m), tt(xt[:, -1])).numpy())
        last = np.zeros_like(z[:, 0])
        seen = np.zeros_like(last, dtype=bool)
        for t in range(k):  # last observed value in the window; the training mean otherwise
            last = np.where(m[:, t], z[:, t], last)
            seen |= m[:, t]
        fallback = norm.encode(train_mean)
        last = np.where(seen, last, fallback)
        preds['persistence'] = norm.decode(np.repeat(last[:, None], k, axis=1))
        preds['historical average'] = np.stack([hist[s:s + k] for s in starts])
        preds['window mean (T-GCN HA)'] = norm.decode(
            window_mean_forecast(persistence_fill(x, m, fallback), k))
        results[key] = score(preds, truth, horizons, step_min, k, mape_min)
        if pooled:
            results[f'{key}, steps 1..h pooled'] = score(preds, truth, horizons, step_min, k,
                                                         mape_min, pooled=True)
        if speed is not None:
            sp_preds = speed_predictions(speed, out_speed, m, k)
            for unit, f, mmin in (('speed [m/s]', lambda v: v, SPEED_MAPE_MIN),
                                  ('travel time [s]', lambda v: speed['lengths'] / np.maximum(
                                      v, MIN_SPEED), 0.0)):
                truth_u = f(speed['truth'])
                results[f'{unit}, {key}'] = {
                    name: {h: metrics(f(p[:, int(h / step_min) - 1]),
                                      truth_u[:, int(h / step_min) - 1], mmin)
                           for h in horizons if 1 <= int(h / step_min) <= k}
                    for name, p in sp_preds.items()}
    write(out, results, {'test_days': test_days, 'windows': len(x), 'model': str(model_path),
                         'split': split})
    return results


def speed_predictions(speed: Dict, out_speed: np.ndarray, m: np.ndarray, k: int) -> Dict:
    """m/s [windows, K, links] of the speed head, persistence (the last speed the mask ``m``
    saw in the window; the training mean before any) and the historical average."""
    snorm, sx = speed['norm'], speed['x']
    known = m & np.isfinite(sx)
    last = np.broadcast_to(speed['fallback'], sx[:, 0].shape).copy()
    for t in range(k):
        last = np.where(known[:, t], sx[:, t], last)
    head = np.maximum(snorm.decode(out_speed), 0.0)
    pers = np.maximum(snorm.decode(np.repeat(last[:, None], k, axis=1)), 0.0)
    # as the fused state uses it: a link last seen standing (below the travel-time floor: a
    # queue or a closed road) keeps that speed, the forecast does not reopen it
    standing = (pers < MIN_SPEED) & known.any(axis=1)[:, None]
    return {'stgp (speed head)': head,
            'stgp (speed head, as fused)': np.where(standing, pers, head),
            'persistence (last observed)': pers,
            'historical average': speed['ha']}


def write(out: Path, results: Dict, info: Dict):
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for setting, models in results.items():
        for name, by_h in models.items():
            for h, m in by_h.items():
                rows.append({'setting': setting, 'model': name, 'horizon_min': h, **m})
    with open(out / 'eval.csv', 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [f'# STGP vs baselines ({info["windows"]} {info.get("split", "test")} windows, '
             f'days {info["test_days"]})', '']
    for setting, models in results.items():
        hs = list(next(iter(models.values())))
        lines += [f'## {setting}', '', '| model | ' + ' | '.join(
            f'{h} min MAE / RMSE / MAPE / acc' for h in hs) + ' |',
            '| --- |' + ' --- |' * len(hs)]
        d = 2 if setting.startswith('speed') else 1  # m/s: two decimals
        for name, by_h in models.items():
            lines.append(f'| {name} | ' + ' | '.join(
                f'{m["mae"]:.{d}f} / {m["rmse"]:.{d}f} / {100 * m["mape"]:.1f} % / '
                f'{m["acc"]:.3f}' for m in by_h.values()) + ' |')
        lines.append('')
    (out / 'eval.md').write_text('\n'.join(lines))
    (out / 'eval.json').write_text(json.dumps({'info': info, 'results': results}, indent=1))
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    speedy = ('speed', 'travel time')
    for name, part in (('eval.png', {s: m for s, m in results.items()
                                      if not s.startswith(speedy)}),
                       ('eval_speed.png', {s: m for s, m in results.items()
                                           if s.startswith(speedy)})):
        if not part:
            continue
        fig, axes = plt.subplots(1, len(part), figsize=(5.5 * len(part), 4),
                                 sharey=name == 'eval.png', squeeze=False)
        axes = axes[0]
        for ax, (setting, models) in zip(axes, part.items()):
            for model, by_h in models.items():
                ax.plot(list(by_h), [m['mae'] for m in by_h.values()], marker='o', label=model)
            ax.set_title(setting, fontsize=9)
            ax.set_xlabel('minutes ahead')
        axes[0].set_ylabel('MAE')
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / name, dpi=90)
        plt.close(fig)


def main(argv=None, tune_malloc: bool = False) -> int:
    """The command line; ``tune_malloc`` as for ``train.main`` (run as a program)."""
    ap = argparse.ArgumentParser(
        description='STGP vs baselines on the test days (or the validation days).')
    add_data_arguments(ap)
    ap.add_argument('--model', type=Path, required=True)
    ap.add_argument('--out', type=Path, default=Path('runs/eval'))
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--mape-min', type=float, default=50.0,
                    help='MAPE over truth >= this (veh/h: 50; speeds: e.g. 1)')
    ap.add_argument('--horizons', default=','.join(map(str, HORIZONS_MIN)),
                    help='minutes ahead to report')
    ap.add_argument('--pooled', action='store_true',
                    help="also score all steps up to each horizon together (T-GCN's metrics)")
    ap.add_argument('--fully-observed-only', action='store_true',
                    help='skip the camera-masked settings (loop detectors see every sensor)')
    ap.add_argument('--split', choices=SPLITS, default='test',
                    help="the split scored: test (default), or the checkpoint's validation "
                         'days or piece (to choose between checkpoints without the test data)')
    ap.add_argument('--threads', type=int, default=0, help='torch threads (0: torch default)')
    ap.add_argument('--default-malloc', action='store_true',
                    help="leave glibc's malloc as it is (default: every block from the heap)")
    a = ap.parse_args(argv)
    if tune_malloc and not a.default_malloc:  # a process of its own: run as a program
        from .forecaster import keep_freed_memory
        keep_freed_memory(every_block=True)
    if a.threads:
        torch.set_num_threads(a.threads)
    try:
        horizons = tuple(int(h) for h in a.horizons.split(','))
        if not horizons or min(horizons) <= 0:
            raise ValueError
    except ValueError:
        ap.error(f'--horizons {a.horizons!r}: positive whole minutes, e.g. 15,30,60')
    try:
        series = load_from_arguments(a)
        res = run(series, a.model, a.out, a.seed, a.mape_min, horizons, pooled=a.pooled,
                  fully_observed_only=a.fully_observed_only, split=a.split)
    except (FileNotFoundError, ValueError) as e:
        print(f'evaluate: {e}', file=sys.stderr)
        return 2
    print((a.out / 'eval.md').read_text())
    return 0 if res else 1


if __name__ == '__main__':
    sys.exit(main(tune_malloc=True))
