"""Training data for STGP (pure Python + numpy, no rclpy): simulated days from the bridge's
dataset generator, or a generic per-link time-series table with an adjacency list.

Pipeline: per-minute link volumes -> ``agg_min``-minute means (paper: 5) -> per-link min-max
normalisation to [-1, 1] fitted on the training days -> sliding windows of K steps in, K out,
split 6:2:2 by day -> camera-like observation masks drawn per sample (the inputs of the live
predictor are fused partial observations, so the model must learn to impute).
"""

from dataclasses import dataclass
import json
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np


@dataclass
class Series:
    """Per-link volume series of several days. ``volumes``: [days, steps, links] veh/h."""

    link_ids: List[str]
    adjacency: List[List[int]]
    volumes: np.ndarray
    step_min: float  # minutes per step
    start_min: float  # minute of day of step 0
    fingerprint: str = ''
    orientations: Optional[List[List[List[str]]]] = None  # per camera, per orientation: links
    network: Optional[Dict] = None

    def aggregate(self, agg_min: int) -> 'Series':
        """Means over ``agg_min``-minute blocks (volumes stay in veh/h)."""
        k = int(round(agg_min / self.step_min))
        if k <= 1:
            return self
        days, steps, links = self.volumes.shape
        steps -= steps % k
        v = self.volumes[:, :steps].reshape(days, steps // k, k, links).mean(axis=2)
        return Series(self.link_ids, self.adjacency, v, self.step_min * k, self.start_min,
                      self.fingerprint, self.orientations, self.network)


def adjacency_from_links(link_ids: Sequence[str], links: Sequence[Dict]) -> List[List[int]]:
    """Link (i, j) feeds link (j, k): the paper's link adjacency."""
    ends = [(lk['from_node'], lk['to_node']) for lk in links]
    n = len(ends)
    return [[int(p != q and ends[p][1] == ends[q][0]) for q in range(n)] for p in range(n)]


def load_sim_dataset(folder: Path, days: Optional[Sequence[int]] = None) -> Series:
    """The bridge's Parquet days (``python -m ttcx_sim_bridge.dataset``)."""
    from ttcx_sim_bridge.dataset import read_day
    files = sorted(Path(folder).glob('day_*.parquet'))
    if days is not None:
        files = [f for f in files if int(f.stem.split('_')[1]) in set(days)]
    if not files:
        raise FileNotFoundError(f'{folder}: no day_*.parquet files (generate them with '
                                'python -m ttcx_sim_bridge.dataset)')
    vols, net, fp = [], None, None
    for f in files:
        meta, cols = read_day(f)
        n = json.loads(meta['ttcx.network'])
        if fp is None:
            net, fp = n, n['fingerprint']
            start = float(cols['minute'][0, 0]) - 1.0
        elif n['fingerprint'] != fp:
            raise ValueError(f'{f}: made for another network than {files[0].name}')
        vols.append(cols['volume_vph'])
    steps = min(v.shape[0] for v in vols)
    link_ids = [lk['id'] for lk in net['links']]
    return Series(link_ids, adjacency_from_links(link_ids, net['links']),
                  np.stack([v[:steps] for v in vols]).astype(np.float64), 1.0, start, fp,
                  [c['orientations'] for c in net.get('cameras', [])], net)


def load_generic(table: Path, adjacency: Path, step_min: float = 5.0) -> Series:
    """A generic dataset: ``table`` (CSV or Parquet) with columns ``day``, ``step``, ``link``,
    ``value`` (one row per day, step and link; ``step`` counts from midnight in steps of
    ``step_min`` minutes) and ``adjacency`` (CSV/text ``from_link,to_link`` pairs: traffic on
    from_link flows into to_link). See README, "Bring your own network"."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    t = pq.read_table(table) if str(table).endswith('.parquet') else pacsv.read_csv(table)
    missing = {'day', 'step', 'link', 'value'} - set(t.column_names)
    if missing:
        raise ValueError(f'{table}: missing columns {sorted(missing)}')
    day = t.column('day').to_numpy()
    step = t.column('step').to_numpy()
    link = [str(x) for x in t.column('link').to_pylist()]
    value = t.column('value').to_numpy().astype(np.float64)
    link_ids = sorted(set(link))
    li = {lk: i for i, lk in enumerate(link_ids)}
    days = sorted(set(day.tolist()))
    di = {d: i for i, d in enumerate(days)}
    s0 = int(step.min())
    v = np.full((len(days), int(step.max()) - s0 + 1, len(link_ids)), np.nan)
    v[[di[d] for d in day.tolist()], step - s0, [li[x] for x in link]] = value
    if np.isnan(v).any():
        raise ValueError(f'{table}: {int(np.isnan(v).sum())} (day, step, link) cells are missing')
    adj = [[0] * len(link_ids) for _ in link_ids]
    for no, line in enumerate(Path(adjacency).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith('#') or line.lower().startswith('from'):
            continue
        parts = [p.strip() for p in line.split(',')]
        if len(parts) != 2 or parts[0] not in li or parts[1] not in li:
            raise ValueError(f'{adjacency}:{no}: expected "from_link,to_link" of known links')
        adj[li[parts[0]]][li[parts[1]]] = 1
    return Series(link_ids, adj, v, step_min, s0 * step_min)


@dataclass
class Normalizer:
    """Per-link min-max to [-1, 1] (the paper's normalisation)."""

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def fit(cls, volumes: np.ndarray) -> 'Normalizer':
        flat = volumes.reshape(-1, volumes.shape[-1])
        lo, hi = flat.min(axis=0), flat.max(axis=0)
        return cls(lo, np.where(hi > lo, hi, lo + 1.0))

    def encode(self, v):
        return 2.0 * (v - self.lo) / (self.hi - self.lo) - 1.0

    def decode(self, z):
        return (np.asarray(z) + 1.0) / 2.0 * (self.hi - self.lo) + self.lo

    def to_dict(self):
        return {'lo': self.lo.tolist(), 'hi': self.hi.tolist()}

    @classmethod
    def from_dict(cls, d):
        return cls(np.asarray(d['lo'], dtype=np.float64), np.asarray(d['hi'], dtype=np.float64))


def split_days(n_days: int, ratios=(6, 2, 2)) -> Tuple[List[int], List[int], List[int]]:
    """Chronological 6:2:2 split by day (at least one day for training)."""
    if n_days < 3:
        return list(range(n_days)), list(range(n_days)), list(range(n_days))
    total = sum(ratios)
    n_train = max(1, int(round(n_days * ratios[0] / total)))
    n_val = max(1, int(round(n_days * ratios[1] / total)))
    n_train = min(n_train, n_days - 2)
    return (list(range(n_train)), list(range(n_train, n_train + n_val)),
            list(range(n_train + n_val, n_days)))


def time_features(minute_of_day: np.ndarray) -> np.ndarray:
    a = 2 * np.pi * np.asarray(minute_of_day, dtype=np.float64) / 1440.0
    return np.stack([np.sin(a), np.cos(a)], axis=-1)


def camera_mask(orientations: Optional[List[List[List[str]]]], link_ids: Sequence[str],
                steps: int, rng: np.random.Generator, p_full: float = 0.1) -> np.ndarray:
    """[steps, links] observed mask: every camera holds one random orientation per step (what
    the live graph sees); with probability ``p_full`` everything is observed; without cameras,
    a random 30-70 % of links per step."""
    n = len(link_ids)
    if rng.random() < p_full:
        return np.ones((steps, n), dtype=bool)
    mask = np.zeros((steps, n), dtype=bool)
    if not orientations:
        return rng.random((steps, n)) < rng.uniform(0.3, 0.7)
    idx = {lk: i for i, lk in enumerate(link_ids)}
    for cam in orientations:
        picks = rng.integers(len(cam), size=steps)
        for t, k in enumerate(picks):
            mask[t, [idx[lk] for lk in cam[k] if lk in idx]] = True
    return mask


def windows(z: np.ndarray, start_min: float, step_min: float, horizon: int):
    """All (x, y) windows of one normalised day. :param z: [steps, links]
    :return: list of (t0, x [K, n], y [K, n], x_time [K, 2], y_time [K, 2])"""
    out = []
    minutes = start_min + step_min * (np.arange(z.shape[0]) + 1)
    tf = time_features(minutes)
    for t in range(horizon, z.shape[0] - horizon + 1):
        out.append((t, z[t - horizon:t], z[t:t + horizon], tf[t - horizon:t],
                    tf[t:t + horizon]))
    return out
