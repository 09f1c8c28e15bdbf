"""Run metrics of a trace (``trace.npz``: every per-step array of a run, the same whether it ran
in-process or through the graph): pure functions on numpy arrays, no rclpy.

Metrics per hour k, the paper's Eq. obs-maemape and fu-maemape (L1 norms over links, averaged
over the hour's steps; s the true volumes, a the joint action, s^c = s * a, s^f the fused state):

- ObsMAE = mean ||s^c - s||_1 (volume the cameras missed), ObsMAPE = mean ||s^c - s||_1 / ||s||_1
  (1 - ObsMAPE is the captured share);
- FusionMAE = mean ||s^f - s||_1, FusionMAPE = mean ||s^f - s||_1 / ||s||_1
  (links with no estimate yet count as 0);
- FusionMAPE on 5-minute means: the same on the means of s^f and s over each 5-step block of
  the hour (what a traffic centre's 5-minute view shows; one minute's count of a link is mostly
  Poisson noise, which no estimate of an unobserved link can predict).

Beyond the hour: captured share against the oracle's (best joint action per step) and the best
fixed joint action's, regret (:func:`regret`, normalised by sqrt(2 T K ln K)), FusionMAPE on
5-minute means and its minute-noise floor (:func:`network_metrics`); per-link forecasting and
reconstruction MAE (:func:`link_metrics`, the paper's Eq. fore-re-mae).
"""

import itertools
import math
from typing import Dict, List, Sequence

import numpy as np

from .network import coverage, orientation_masks


def hourly_rows(trace: Dict[str, np.ndarray]) -> List[Dict]:
    """The hourly metrics (module docstring) of a trace (``RunSummary.trace()`` / trace.npz)."""
    step_s = float(trace['step_s'])
    per_hour = max(1, int(round(3600 / step_s)))
    rows = []
    for h0 in range(0, len(trace['steps']), per_hour):
        sl = slice(h0, h0 + per_hour)
        s, f, a = trace['truth'][sl], trace['fused'][sl], trace['observed'][sl]
        total = s.sum(axis=1)
        ok = total > 0
        missed = (s * ~a).sum(axis=1)  # ||s^c - s||_1
        ferr = np.abs(np.nan_to_num(f, nan=0.0) - s).sum(axis=1)  # ||s^f - s||_1
        k = max(1, min(5, len(s)))  # an hour shorter than a block (long steps): one block
        s5, f5 = block_mean(s, k), block_mean(np.nan_to_num(f, nan=0.0), k)
        tot5 = s5.sum(axis=1)
        ferr5 = np.abs(f5 - s5).sum(axis=1)[tot5 > 0] / tot5[tot5 > 0]
        rows.append({
            'hour': float(trace['start_s']) / 3600 + h0 * step_s / 3600,
            'steps': int(len(s)),
            'obs_mae': _mean(missed), 'obs_mape': _mean(missed[ok] / total[ok]),
            'fusion_mae': _mean(ferr), 'fusion_mape': _mean(ferr[ok] / total[ok]),
            'fusion_mape_5min': _mean(ferr5),
            'network_volume': float(total.mean())})
    return rows


def _mean(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    return float(x.mean()) if x.size else float('nan')


def trace_differences(a: Dict[str, np.ndarray], b: Dict[str, np.ndarray]) -> List[str]:
    """Keys of two traces that differ (floats to 1e-9, NaN equal to NaN); [] = the same run."""
    bad = sorted(set(a) ^ set(b))
    for k in sorted(set(a) & set(b)):
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.shape != y.shape:
            bad.append(f'{k} (shape {x.shape} vs {y.shape})')
        elif x.dtype.kind == 'f':
            if not np.allclose(x, y, rtol=1e-9, atol=1e-9, equal_nan=True):
                bad.append(k)
        elif not np.array_equal(x, y):
            bad.append(k)
    return bad


def uncovered_share(cover: np.ndarray, w: np.ndarray) -> np.ndarray:
    """L(a; w) for each row of ``cover`` ([..., links] bool)."""
    total = float(w.sum())
    if total <= 0:
        return np.zeros(cover.shape[:-1])
    return 1.0 - (cover.astype(np.float64) @ w) / total


class JointActions:
    """Every joint action of the network's cameras (the product of their orientations) as
    coverage masks, for the hindsight oracle and regret (|A| = prod |A^i|)."""

    def __init__(self, net, limit: int = 200_000):
        self.cameras = [c.camera_id for c in net.cameras]
        sizes = [c.num_orientations for c in net.cameras]
        self.size = int(np.prod(sizes))
        if self.size > limit:
            raise ValueError(f'{self.size} joint actions: too many to enumerate (limit {limit})')
        per = [orientation_masks(net, c) for c in self.cameras]
        self.combos = np.array(list(itertools.product(*[range(s) for s in sizes])), dtype=int)
        self.masks = np.zeros((self.size, len(net.links)), dtype=bool)
        for j, m in enumerate(per):
            self.masks |= m[self.combos[:, j]]

    def best(self, w: np.ndarray) -> Dict[str, int]:
        """The joint action covering the most weight (first one on ties)."""
        j = int(np.argmax(self.masks.astype(np.float64) @ w))
        return {c: int(self.combos[j, i]) for i, c in enumerate(self.cameras)}

    def losses(self, w: np.ndarray) -> np.ndarray:
        return uncovered_share(self.masks, w)


def regret(joint: JointActions, weights: Sequence[np.ndarray],
           covers: Sequence[np.ndarray]) -> Dict[str, float]:
    """Cumulative loss of the played joint actions against the best fixed joint action in
    hindsight (true weights per step), and normalised by sqrt(2 T K ln K) (K = |A|)."""
    w = np.asarray(weights, dtype=np.float64)
    c = np.asarray(covers, dtype=bool)
    if len(w) == 0:
        return {'regret': float('nan'), 'normalized': float('nan'), 'steps': 0}
    played = sum(float(uncovered_share(ci[None], wi)[0]) for ci, wi in zip(c, w))
    fixed = np.zeros(joint.size)
    for wi in w:
        fixed += joint.losses(wi)
    best = float(fixed.min())
    t, k = len(w), joint.size
    bound = float(np.sqrt(2.0 * t * k * np.log(k))) if k > 1 else 1.0
    return {'regret': played - best, 'normalized': (played - best) / bound, 'steps': t,
            'played_loss': played, 'best_fixed_loss': best}


def covers_from_trace(net, trace: Dict[str, np.ndarray]) -> np.ndarray:
    """[steps, links] bool: the joint action (commanded orientations) of each step."""
    ids = [c.camera_id for c in net.cameras]
    out = np.zeros((len(trace['steps']), len(net.links)), dtype=bool)
    for j in range(len(trace['steps'])):
        acts = {cid: int(trace[f'orientation_{cid}'][j]) for cid in ids
                if f'orientation_{cid}' in trace and trace[f'orientation_{cid}'][j] >= 0}
        out[j] = coverage(net, acts)
    return out


def block_mean(x: np.ndarray, k: int) -> np.ndarray:
    """[steps, links] -> [steps // k, links] means of consecutive k-step blocks."""
    m = (len(x) // k) * k
    return x[:m].reshape(-1, k, x.shape[1]).mean(axis=1)


def network_metrics(net, trace: Dict, warmup: int, block: int = 5) -> Dict:
    """Hourly rows plus, after the warm-up: the captured share, the oracle's (best joint action
    per step), the smoothed oracle's (best joint action per 5-minute block on the block's true
    mean) and the best fixed joint action's, regret, FusionMAPE on 5-minute means, and the
    minute-noise floor of FusionMAPE (unobserved links filled with their true 5-minute mean:
    what even a perfect 5-minute forecast could not beat at minute resolution)."""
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
    # the smoothed oracle: the best joint action per 5-minute block on the block's true mean,
    # held for the block, scored on each minute's truth -- what a policy that knew the expected
    # traffic perfectly (but not each minute's random arrivals) could capture
    m5 = (len(truth) // block) * block
    smooth = []
    for b in range(0, m5, block):
        j = int(np.argmax(joint.masks.astype(np.float64) @ truth[b:b + block].mean(axis=0)))
        for t in range(b, b + block):
            if ok[t]:
                smooth.append((truth[t] * joint.masks[j]).sum() / total[t])
    reg = regret(joint, truth, covers_from_trace(net, trace)[post])
    s5, f5 = block_mean(truth, block), block_mean(fused, block)
    ok5 = s5.sum(axis=1) > 0
    mape5 = np.abs(f5 - s5).sum(axis=1)[ok5] / s5.sum(axis=1)[ok5]
    mean5 = np.repeat(s5, block, axis=0)
    m = len(mean5)
    floor_state = np.where(obs[:m], truth[:m], mean5)
    floor = np.abs(floor_state - truth[:m]).sum(axis=1)[ok[:m]] / total[:m][ok[:m]]
    # how often the cameras move: orientation changes per camera-hour, and the share of
    # camera-hours spent on one orientation only (a policy that never leaves an orientation)
    per_hour = max(1, int(round(3600 / float(trace['step_s']))))
    moves, settled = [], []
    for c in net.cameras:
        o = np.asarray(trace.get(f'orientation_{c.camera_id}', []))[warmup:]
        for h in range(0, len(o) - per_hour + 1, per_hour):
            hour = o[h:h + per_hour]
            hour = hour[hour >= 0]
            if len(hour):
                moves.append(int((np.diff(hour) != 0).sum()))
                settled.append(len(set(hour.tolist())) == 1)
    return {'hourly': rows, 'captured': float(captured.mean()),
            'moves_per_hour': float(np.mean(moves)) if moves else math.nan,
            'settled_hours': float(np.mean(settled)) if settled else math.nan,
            'oracle_bound': float(best.mean()),
            'oracle_smooth': float(np.mean(smooth)) if smooth else math.nan,
            'best_fixed': 1.0 - reg['best_fixed_loss'] / max(reg['steps'], 1),
            'regret': reg['regret'], 'regret_normalized': reg['normalized'],
            'fusion_mape_5min': float(mape5.mean()), 'fusion_floor': float(floor.mean())}


def link_metrics(trace: Dict, warmup: int) -> Dict[str, Dict[str, float]]:
    """Per link after the warm-up: the MAE of the one-step forecast and of the fused state
    (reconstruction) against the truth [veh/h]."""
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
