"""Train STGP from the bridge's simulated days (or a generic table) and write one checkpoint.

    ./ttcx run python -m ttcx_predictor.train --data data/flatbush --out models/flatbush.pt

The checkpoint holds the weights, the model configuration, the per-link normalisation, and the
network it was trained for (link ids, adjacency, topology fingerprint), so the live predictor can
refuse a model made for another network. Training is seeded (torch, numpy, masks), shows a
progress bar, and stops early when the validation loss has not improved for ``--patience``
epochs (the best epoch's weights are kept).
"""

import argparse
import json
import pickle
from pathlib import Path
import sys
import time
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch

from .data import add_data_arguments, camera_mask, load_from_arguments, Normalizer, Series
from .data import persistence_fill, split_days, split_series, series_split_steps
from .data import windows as day_windows
from .stgp import STGP

FORMAT = 2  # 2: plain data only (loaded with weights_only=True); 1 is read too


def build_windows(series: Series, days: List[int], norm: Normalizer, horizon: int):
    xs, ys, xts, yts = [], [], [], []
    for d in days:
        z = norm.encode(series.volumes[d])
        for _, x, y, xt, yt in day_windows(z, series.start_min, series.step_min, horizon):
            xs.append(x)
            ys.append(y)
            xts.append(xt)
            yts.append(yt)
    if not xs:
        raise ValueError(f'no window of {horizon} steps in and out fits in the days {days}')
    return (np.stack(xs), np.stack(ys), np.stack(xts), np.stack(yts))


def speed_normalizer(series: Series, days: List[int]) -> Normalizer:
    """Speeds to [-1, 1] per link: 0 m/s -> -1, the link's highest speed on the training days
    -> 1 (its speed limit when it never had a vehicle), so a standing queue and free flow are
    the ends of the range on every link whatever its limit."""
    if series.speeds is None:
        raise ValueError('the speed head needs speeds: the simulated days carry them '
                         '(--data); the generic tables do not')
    sp = series.speeds[days].reshape(-1, series.speeds.shape[-1])
    known = np.isfinite(sp)
    top = np.where(known, sp, -np.inf).max(axis=0)
    try:
        _, limits = series.lengths_and_limits()
    except ValueError:
        limits = np.ones(sp.shape[1])
    hi = np.where(np.isfinite(top) & (top > 0.5), top, limits)
    return Normalizer(np.zeros_like(hi), hi)


def build_speed_windows(series: Series, days: List[int], snorm: Normalizer, horizon: int):
    """(x [w, K, n], y [w, K, n]) normalised speeds (NaN: unknown) of the windows that
    ``build_windows`` makes from the same days, in the same order."""
    xs, ys = [], []
    for d in days:
        z = snorm.encode(series.speeds[d])
        for _, x, y, _, _ in day_windows(z, series.start_min, series.step_min, horizon):
            xs.append(x)
            ys.append(y)
    return np.stack(xs), np.stack(ys)


def speed_inputs(sx: np.ndarray, mask: np.ndarray, fused: bool) -> Tuple[np.ndarray, np.ndarray]:
    """The speed input features: (values, known) [b, K, n]: a speed is known where the camera
    mask saw the link and it had vehicles; elsewhere 0, or with ``fused`` the last known speed
    of the window (what the live fused state holds)."""
    known = mask & np.isfinite(sx)
    vals = persistence_fill(np.nan_to_num(sx), known, np.zeros(sx.shape[2])) if fused else \
        np.where(known, sx, 0.0)
    return vals, known


def make_batch(x, y, xt, yt, series: Series, rng: np.random.Generator, masked: bool = True,
               inputs: Optional[Dict] = None, speed=None):
    """Tensors for one batch: inputs carry camera-style masks (unobserved values are 0 with
    mask 0, or with ``inputs['fused']`` the last fused value, as the live predictor feeds back
    the fused state), targets are the full truth. ``inputs['minutes_per_step']`` > 1 draws the
    masks per control step and ORs them per model step (what the live predictor sees).
    ``speed`` = (sx, sy) normalised speed windows (NaN unknown): the inputs get the speed and
    its mask as features 3 and 4, and the speed target and its known-mask are returned too."""
    inputs = inputs or {}
    masked = masked and bool(inputs.get('masked', True))  # 'masked': False trains unmasked
    b, k, n = x.shape
    mps = int(inputs.get('minutes_per_step', 1))
    mask = np.stack([camera_mask(series.orientations, series.link_ids, k, rng,
                                 minutes_per_step=mps)
                     for _ in range(b)]) if masked else np.ones((b, k, n), dtype=bool)
    vals = persistence_fill(x, mask, np.zeros(n)) if inputs.get('fused') else \
        np.where(mask, x, 0.0)
    feats = [vals, mask.astype(np.float64)]
    if speed is not None:
        svals, sknown = speed_inputs(speed[0], mask, bool(inputs.get('fused')))
        feats += [svals, sknown.astype(np.float64)]
    xin = np.stack(feats, axis=-1)
    y_in = np.concatenate([xin[:, -1:, :, :1], y[:, :-1, :, None]], axis=1)
    t = lambda a: torch.as_tensor(a, dtype=torch.float32)  # noqa: E731
    if speed is None:
        return t(xin), t(xt), t(y_in), t(yt), t(y)
    sy = speed[1]
    return (t(xin), t(xt), t(y_in), t(yt), t(y), t(np.nan_to_num(sy)),
            t(np.isfinite(sy).astype(np.float64)))


LOSSES = ('mse', 'mae', 'huber')
HUBER_DELTA = 0.1  # on the normalised [-1, 1] scale: the error where the square turns linear


def _error(diff: torch.Tensor, loss: str, delta: float = HUBER_DELTA) -> torch.Tensor:
    if loss == 'mse':
        return diff.square()
    if loss == 'mae':
        return diff.abs()
    # Huber: half the square below delta, linear above (continuous slope): torch's own
    return torch.nn.functional.huber_loss(diff, torch.zeros_like(diff), reduction='none',
                                          delta=delta)


def check_loss(loss: str, delta: float = HUBER_DELTA):
    if loss not in LOSSES:
        raise ValueError(f'loss {loss!r}: one of {", ".join(LOSSES)}')
    if loss == 'huber' and not delta > 0:
        raise ValueError(f'huber delta {delta}: must be > 0')


def batch_loss(model, batch, loss: str = 'mse',
               delta: float = HUBER_DELTA) -> Tuple[torch.Tensor, float]:
    """The mean squared (``loss`` 'mse'), absolute ('mae') or Huber ('huber', turning linear at
    ``delta``) error of the volumes, plus with the speed head that of the speeds over the cells
    whose speed is known (no vehicle, no speed: masked out). :return: (loss, speed part)"""
    check_loss(loss, delta)
    out = model(*batch[:4])
    if len(batch) == 5:
        return torch.mean(_error(out - batch[4], loss, delta)), 0.0
    vol = torch.mean(_error(out[..., 0] - batch[4], loss, delta))
    known = batch[6]
    sp = torch.sum(known * _error(out[..., 1] - batch[5], loss, delta)) / \
        known.sum().clamp(min=1.0)
    return vol + sp, float(sp.detach())


def evaluate(model, data, series, rng, batch: int, inputs: Optional[Dict] = None,
             speed=None, loss: str = 'mse', delta: float = HUBER_DELTA) -> float:
    model.eval()
    x, y, xt, yt = data
    losses = []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            sl = slice(i, i + batch)
            b = make_batch(x[sl], y[sl], xt[sl], yt[sl], series, rng, inputs=inputs,
                           speed=None if speed is None else (speed[0][sl], speed[1][sl]))
            losses.append(batch_loss(model, b, loss, delta)[0].item() * len(b[0]))
    return sum(losses) / len(x)


def train(series: Series, out: Path, epochs: int = 30, patience: int = 5, batch: int = 32,
          lr: float = 1e-3, seed: int = 0, horizon: int = 12, d_model: int = 64, heads: int = 8,
          layers: int = 2, max_windows: Optional[int] = None, progress: bool = True,
          source: str = '', split=(6, 2, 2), directions: int = 1,
          spatial_attention: bool = False, inputs: Optional[Dict] = None,
          speed_head: bool = False, series_split: Optional[Tuple[float, ...]] = None,
          max_minutes: Optional[float] = None, loss: str = 'mse',
          huber_delta: float = HUBER_DELTA) -> Dict:
    """Train STGP on ``series`` and write the checkpoint ``out``. ``inputs``: how the inputs are
    made, stored in the checkpoint for the live forecaster: ``fused`` (feed the fused state, not
    zeros, where unobserved) and ``minutes_per_step`` (masks drawn per control step).
    ``speed_head``: also forecast link speeds (``series.speeds`` needed; the loss adds the
    speed MSE over known cells; the checkpoint stores ``speed_norm``). ``inputs['masked']``
    False: every link observed in every training window (no camera masks). ``series_split``:
    (train, val, test) fractions of the whole series instead of the day split (T-GCN's
    protocol; ``data.split_series``), stored in the checkpoint for ``evaluate``.
    ``max_minutes``: stop after the first epoch that ends past this wall-clock budget (the best
    epoch's weights are kept and the checkpoint says ``stopped: time budget``). ``loss``:
    'mse' (the default), 'mae' or 'huber' (square below ``huber_delta``, linear above), the
    error trained on and early-stopped on; the history's keys name it (``train_mse`` /
    ``val_mse``, ``train_mae`` / ``val_mae``, ``train_huber`` / ``val_huber``)."""
    inputs = {'fused': False, 'minutes_per_step': 1, **(inputs or {})}
    check_loss(loss, huber_delta)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    split_info = None
    if series_split is not None:
        if speed_head:
            raise ValueError('the speed head is trained on simulated days: split them by day')
        tr, va, _ = split_series(series, series_split)
        split_info = {'fractions': [float(f) for f in series_split],
                      'steps': series_split_steps(series, series_split),
                      'total_steps': int(series.volumes.shape[0] * series.volumes.shape[1])}
        tr_days = va_days = te_days = [0]
        norm = Normalizer.fit(tr.volumes)
        train_data = build_windows(tr, [0], norm, horizon)
        val_data = build_windows(va, [0], norm, horizon)
    else:
        tr_days, va_days, te_days = split_days(series.volumes.shape[0], tuple(split))
        norm = Normalizer.fit(series.volumes[tr_days])
        train_data = build_windows(series, tr_days, norm, horizon)
        val_data = build_windows(series, va_days, norm, horizon)
    snorm = speed_normalizer(series, tr_days) if speed_head else None
    train_sp = build_speed_windows(series, tr_days, snorm, horizon) if speed_head else None
    val_sp = build_speed_windows(series, va_days, snorm, horizon) if speed_head else None
    if max_windows and len(train_data[0]) > max_windows:
        pick = np.sort(rng.choice(len(train_data[0]), max_windows, replace=False))
        train_data = tuple(a[pick] for a in train_data)
        train_sp = None if train_sp is None else tuple(a[pick] for a in train_sp)
    extra = dict(in_features=4, speed_head=True) if speed_head else {}
    model = STGP(series.adjacency, horizon=horizon, d_model=d_model, heads=heads, layers=layers,
                 directions=directions, spatial_attention=spatial_attention, **extra)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    best, best_state, stale, history, stopped = float('inf'), None, 0, [], 'epochs'
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=epochs, unit='epoch', desc='training STGP')
    t0 = time.monotonic()
    for epoch in range(epochs):
        model.train()
        order = rng.permutation(len(train_data[0]))
        te = time.monotonic()
        total, total_sp = 0.0, 0.0
        for i in range(0, len(order), batch):
            idx = order[i:i + batch]
            b = make_batch(*(a[idx] for a in train_data), series, rng, inputs=inputs,
                           speed=None if train_sp is None else tuple(a[idx] for a in train_sp))
            err, sp = batch_loss(model, b, loss, huber_delta)
            opt.zero_grad()
            err.backward()
            opt.step()
            total += err.item() * len(idx)
            total_sp += sp * len(idx)
        val = evaluate(model, val_data, series, np.random.default_rng(seed + 1), batch, inputs,
                       val_sp, loss, huber_delta)
        history.append({'epoch': epoch + 1, f'train_{loss}': total / len(order),
                        f'val_{loss}': val, 'epoch_s': time.monotonic() - te})
        if speed_head:
            history[-1][f'train_speed_{loss}'] = total_sp / len(order)
        if bar:
            bar.set_postfix(train=f'{total / len(order):.4f}', val=f'{val:.4f}')
            bar.update(1)
        if val < best - 1e-6:
            best, stale = val, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
            if stale >= patience:
                stopped = 'early stop'
                break
        if max_minutes is not None and time.monotonic() - t0 > 60.0 * max_minutes and \
                epoch + 1 < epochs:
            stopped = 'time budget'
            break
    if bar:
        bar.close()
    model.load_state_dict(best_state)
    ckpt = {'format': FORMAT, 'model': 'stgp', 'state_dict': model.state_dict(),
            'config': model.config, 'link_ids': list(series.link_ids),
            'adjacency': series.adjacency, 'fingerprint': series.fingerprint,
            'norm': norm.to_dict(), 'step_min': series.step_min,
            'orientations': series.orientations, 'inputs': inputs,
            'trained': {'seed': seed, 'epochs': len(history), f'best_val_{loss}': best,
                        'loss': loss,
                        **({'huber_delta': huber_delta} if loss == 'huber' else {}),
                        'history': history, 'days': {'train': tr_days, 'val': va_days,
                                                     'test': te_days},
                        'source': source, 'wall_s': time.monotonic() - t0,
                        'stopped': stopped}}
    if speed_head:
        ckpt['speed_norm'] = snorm.to_dict()
    if split_info:
        ckpt['trained']['series_split'] = split_info
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, out)
    return ckpt


CKPT_KEYS = {'format': int, 'model': str, 'state_dict': dict, 'config': dict, 'link_ids': list,
             'adjacency': list, 'fingerprint': str, 'norm': dict, 'step_min': (int, float)}


def read_checkpoint(path: Path) -> Dict:
    """The checkpoint dict, read with ``torch.load(weights_only=True)``: only tensors and plain
    types (dict, list, str, numbers) are unpickled, so a file holding pickled code or other
    objects is refused (ValueError naming the file) before anything in it runs."""
    try:
        ckpt = torch.load(path, map_location='cpu', weights_only=True)
    except pickle.UnpicklingError as e:
        msg = str(e)
        if 'global' in msg.lower() or 'reduce' in msg.lower():  # a class or a callable
            first = next((ln.strip() for ln in msg.splitlines()
                          if 'global' in ln.lower() or 'reduce' in ln.lower()), '')
            raise ValueError(f'{path}: refused: the file holds pickled code or objects other '
                             'than tensors and plain types (TTC-X loads checkpoints with '
                             f'weights_only=True): {first}') from None
        lines = msg.splitlines() or ['']
        why = next((ln for ln in lines if 'Unsupported' in ln), lines[0]).strip()
        raise ValueError(f'{path}: not a readable checkpoint: {why}') from None
    except (OSError, RuntimeError, EOFError, ValueError) as e:
        raise ValueError(f'{path}: not a readable checkpoint: {e}') from None
    if not isinstance(ckpt, dict) or ckpt.get('model') != 'stgp':
        raise ValueError(f'{path}: not a TTC-X STGP checkpoint')
    for key, typ in CKPT_KEYS.items():
        if not isinstance(ckpt.get(key), typ):
            raise ValueError(f'{path}: checkpoint key {key!r} missing or not {typ}')
    if ckpt['format'] not in (1, FORMAT):
        raise ValueError(f'{path}: checkpoint format {ckpt["format"]}, this version reads 1 and '
                         f'{FORMAT}')
    unknown = set(ckpt['config']) - set(STGP.CONFIG_KEYS)
    if unknown:
        raise ValueError(f'{path}: unknown model configuration {sorted(unknown)}')
    n = len(ckpt['link_ids'])
    if len(ckpt['adjacency']) != n or any(len(r) != n for r in ckpt['adjacency']) or \
            any(len(ckpt['norm'].get(k, ())) != n for k in ('lo', 'hi')):
        raise ValueError(f'{path}: adjacency / normalisation sizes do not match its {n} links')
    if 'speed_head' in ckpt['config'] and not isinstance(ckpt['config']['speed_head'], bool):
        raise ValueError(f'{path}: configuration speed_head must be true or false')
    if ckpt['config'].get('speed_head'):
        sn = ckpt.get('speed_norm')
        if not isinstance(sn, dict) or any(
                not isinstance(sn.get(k), list) or len(sn[k]) != n for k in ('lo', 'hi')):
            raise ValueError(f'{path}: a speed-head checkpoint needs speed_norm with lo and hi '
                             f'for each of its {n} links')
        hi, lo = np.asarray(sn['hi'], dtype=float), np.asarray(sn['lo'], dtype=float)
        if not (np.isfinite(hi).all() and np.isfinite(lo).all() and (hi > lo).all()):
            raise ValueError(f'{path}: speed_norm: hi must be finite and above lo on every link')
    return ckpt


def load_checkpoint(path: Path, link_ids: Optional[List[str]] = None,
                    fingerprint: str = '') -> Tuple[STGP, Dict]:
    """:return: (model in eval mode, checkpoint dict). Raises ValueError naming a mismatch with
    the running network (its link ids, or its topology fingerprint), or a file that is not a
    plain-data STGP checkpoint (see ``read_checkpoint``)."""
    ckpt = read_checkpoint(path)
    if fingerprint and ckpt.get('fingerprint') and ckpt['fingerprint'] != fingerprint:
        raise ValueError(f'{path}: trained for network fingerprint {ckpt["fingerprint"][:12]}, '
                         f'the running network is {fingerprint[:12]}')
    if link_ids is not None and list(link_ids) != ckpt['link_ids']:
        extra = sorted(set(ckpt['link_ids']) - set(link_ids))
        missing = sorted(set(link_ids) - set(ckpt['link_ids']))
        raise ValueError(f'{path}: trained for other links (model only: {extra[:5]}, network '
                         f'only: {missing[:5]}, or another order)')
    try:
        model = STGP(ckpt['adjacency'], **ckpt['config'])
        model.load_state_dict(ckpt['state_dict'])
    except (TypeError, ValueError, RuntimeError) as e:
        raise ValueError(f'{path}: weights do not fit the model it describes: '
                         f'{str(e).splitlines()[0]}') from None
    return model.eval(), ckpt


def main(argv=None, tune_malloc: bool = False) -> int:
    """The command line. ``tune_malloc`` (set when run as a program, ``python -m``): glibc's
    malloc serves every block from its heap (``keep_freed_memory(every_block=True)``) unless
    ``--default-malloc``; called from other code (tests) the process is left as it is."""
    ap = argparse.ArgumentParser(description='Train STGP and write a checkpoint.')
    add_data_arguments(ap)
    ap.add_argument('--out', type=Path, required=True)
    ap.add_argument('--agg-min', type=int, default=5, help='minutes per model step (paper: 5)')
    ap.add_argument('--horizon', type=int, default=12, help='K steps in and out (paper: 12)')
    ap.add_argument('--epochs', type=int, default=30)
    ap.add_argument('--patience', type=int, default=5)
    ap.add_argument('--batch', type=int, default=32)
    ap.add_argument('--lr', type=float, default=1e-3)
    ap.add_argument('--d-model', type=int, default=64)
    ap.add_argument('--heads', type=int, default=8)
    ap.add_argument('--layers', type=int, default=2)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--directions', type=int, default=1, choices=(1, 2),
                    help='graph convolution: 1 = downstream A (paper), 2 = both directions')
    ap.add_argument('--spatial-attention', action='store_true', help='attention over links')
    ap.add_argument('--fused-input', action='store_true',
                    help='unobserved inputs carry the last fused value (live: the forecast)')
    ap.add_argument('--mask-minutes', type=int, default=1,
                    help='control steps per model step the masks are drawn over (live: 5)')
    ap.add_argument('--speed-head', action='store_true',
                    help='a second head forecasting link speeds (simulated days: --data)')
    ap.add_argument('--split', default='6,2,2', help='train:val:test days (paper: 6,2,2)')
    ap.add_argument('--split-series', help='train,val,test fractions of the whole series, '
                    'chronological, not by day (T-GCN: 0.8 train, 0.2 test; e.g. 0.7,0.1,0.2)')
    ap.add_argument('--no-input-masks', action='store_true',
                    help='train on fully observed inputs (no camera masks; loop detectors)')
    ap.add_argument('--max-windows', type=int, help='subsample training windows (quick runs)')
    ap.add_argument('--max-minutes', type=float,
                    help='wall-clock budget: stop after the epoch that ends past it')
    ap.add_argument('--loss', default='mse', choices=LOSSES,
                    help='error trained and early-stopped on: mse (default), mae (what '
                         'DCRNN and Graph WaveNet train on) or huber (between the two)')
    ap.add_argument('--huber-delta', type=float, default=HUBER_DELTA,
                    help='--loss huber: the error, on the [-1, 1] scale the data are trained '
                         f'on, above which it counts linearly (default {HUBER_DELTA})')
    ap.add_argument('--threads', type=int, default=0, help='torch threads (0: torch default)')
    ap.add_argument('--no-progress', action='store_true')
    ap.add_argument('--default-malloc', action='store_true',
                    help="leave glibc's malloc as it is (default: every block from the heap, "
                         'freed memory kept: no page faults a step)')
    a = ap.parse_args(argv)
    if a.threads:
        torch.set_num_threads(a.threads)
    if tune_malloc and not a.default_malloc:  # a process of its own: run as a program
        from .forecaster import keep_freed_memory
        keep_freed_memory(every_block=True)
    try:
        split = tuple(int(x) for x in a.split.split(','))
        if len(split) != 3 or min(split) < 0 or split[0] < 1:
            raise ValueError
    except ValueError:
        ap.error(f'--split {a.split!r}: three day ratios train,val,test (e.g. 6,2,2)')
    if a.max_minutes is not None and not a.max_minutes >= 0:
        ap.error(f'--max-minutes {a.max_minutes}: a wall-clock budget of 0 minutes or more')
    series_split = None
    if a.split_series:
        try:
            series_split = tuple(float(x) for x in a.split_series.split(','))
        except ValueError:
            ap.error(f'--split-series {a.split_series!r}: three fractions train,val,test '
                     '(e.g. 0.7,0.1,0.2)')
    try:
        series = load_from_arguments(a)
    except (FileNotFoundError, ValueError) as e:
        print(f'train: {e}', file=sys.stderr)
        return 2
    series = series.aggregate(a.agg_min)
    if a.speed_head and series.speeds is None:
        print('train: --speed-head needs speeds: only the simulated days (--data) carry them',
              file=sys.stderr)
        return 2
    inputs = {'fused': a.fused_input, 'minutes_per_step': a.mask_minutes}
    if a.no_input_masks:
        inputs['masked'] = False
    try:
        ckpt = train(series, a.out, a.epochs, a.patience, a.batch, a.lr, a.seed, a.horizon,
                     a.d_model, a.heads, a.layers, a.max_windows, not a.no_progress,
                     str(a.data or a.table or a.matrix or a.npz), split, a.directions,
                     a.spatial_attention, inputs, a.speed_head, series_split, a.max_minutes,
                     a.loss, a.huber_delta)
    except ValueError as e:
        print(f'train: {e}', file=sys.stderr)
        return 2
    t = ckpt['trained']
    print(json.dumps({'out': str(a.out), 'epochs': t['epochs'], 'stopped': t['stopped'],
                      'loss': a.loss, f'best_val_{a.loss}': t[f'best_val_{a.loss}'],
                      'median_epoch_s': float(np.median([h['epoch_s'] for h in t['history']])),
                      'size_kb': round(a.out.stat().st_size / 1024)}))
    return 0


if __name__ == '__main__':
    sys.exit(main(tune_malloc=True))
