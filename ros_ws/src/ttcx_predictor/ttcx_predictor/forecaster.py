"""The live predictor's forecasters behind one interface (pure Python + torch, no rclpy).

``update(fused, observed, minute, speeds=None)`` is called once per control step with the fused
state [links] veh/h, the observed mask [links], the minute of day at the step's end and the
speeds the cameras measured this step [links] m/s (NaN: not seen, or no vehicle);
``forecast(horizon)`` returns [horizon, links] veh/h at the model's step (``step_min``) and, when
the checkpoint has the speed head, leaves [horizon, links] m/s in ``speed_forecast`` (else None);
``history_steps`` counts model steps of history.
"""

from pathlib import Path
from typing import List, Optional

import numpy as np
import torch

from .data import Normalizer, time_features
from .fusion import PersistenceForecaster


def resolve_model(name_or_path: str) -> Path:
    """A checkpoint path, or the name of one shipped in share/ttcx_predictor/models/
    (``flatbush_stgp`` or ``flatbush_stgp.pt``)."""
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    dirs = [Path(__file__).resolve().parent.parent / 'models']
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.insert(0, Path(get_package_share_directory('ttcx_predictor')) / 'models')
    except (ImportError, LookupError, ValueError):
        pass
    for d in dirs:
        for cand in (d / name_or_path, d / f'{name_or_path}.pt'):
            if cand.is_file():
                return cand
    shipped = sorted({f.stem for d in dirs if d.is_dir() for f in d.glob('*.pt')})
    raise ValueError(f'model {name_or_path!r}: no such file, and not a shipped model '
                     f'(shipped: {", ".join(shipped) or "none"})')


_LOADED = {}

MMAP_THRESHOLD = 32 << 20  # glibc's largest; above it allocations are always mapped
TRIM_THRESHOLD = 256 << 20
TRIM_THRESHOLD_ALL = (1 << 31) - 1  # the largest mallopt takes (an int)


def keep_freed_memory(every_block: bool = False) -> bool:
    """Tell glibc's malloc to serve blocks up to 32 MiB from its heap and keep up to 256 MiB of
    freed memory instead of returning it to the kernel (``mallopt`` M_MMAP_THRESHOLD,
    M_TRIM_THRESHOLD). Torch allocates every intermediate tensor afresh; by default a block over
    glibc's moving threshold is a new mapping whose pages fault in, zeroed, on first touch:
    on a 360-link graph one forward pass took 18,000 page faults and ~27 ms of kernel time
    (``scripts/bench_predictor.py``). A process-wide setting, for processes that run the model
    (the predictor, the benchmarks); a no-op (False) where there is no glibc.

    ``every_block``: training. Its blocks are larger than glibc lets any threshold be (a
    [32, 12, 207, 207] attention map is 66 MB): every block comes from the heap (M_MMAP_MAX
    0), which keeps up to 2 GiB freed (a training step at 207 links took ~350,000 page faults
    before, none after; docs/testing.md). The process's memory then stays at its peak."""
    import ctypes
    import ctypes.util
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6')
        m_trim_threshold, m_mmap_threshold, m_mmap_max = -1, -3, -4
        if every_block:
            return bool(libc.mallopt(m_mmap_max, 0)) and \
                bool(libc.mallopt(m_trim_threshold, TRIM_THRESHOLD_ALL))
        return bool(libc.mallopt(m_mmap_threshold, MMAP_THRESHOLD)) and \
            bool(libc.mallopt(m_trim_threshold, TRIM_THRESHOLD))
    except (OSError, AttributeError):
        return False


def trace_cache_dir() -> Path:
    """Where traced models are kept: ``$TTCX_CACHE_DIR`` or ``~/.cache/ttcx``."""
    import os
    return Path(os.environ.get('TTCX_CACHE_DIR') or Path.home() / '.cache' / 'ttcx') / 'stgp'


CACHE_KEEP = 20  # traced models kept (most recently written); older ones are removed


def _prune(root: Path, keep: int):
    import shutil
    folders = sorted((d for d in root.iterdir() if d.is_dir()), key=lambda d: d.stat().st_mtime,
                     reverse=True)
    for d in folders[keep:]:
        shutil.rmtree(d, ignore_errors=True)


def _file_hash(path: Path) -> str:
    import hashlib
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for chunk in iter(lambda: f.read(1 << 20), b''):
            h.update(chunk)
    return h.hexdigest()


def enable_fast_inference_cached(model, path: Path, batch: int = 1) -> str:
    """``model.enable_fast_inference`` with the traced, frozen modules kept on disk, keyed by
    the checkpoint's SHA-256, the model code's (``stgp.py``) and the torch version, so a
    respawned predictor loads them (about a second) instead of tracing again (many seconds). A
    cache that cannot be read or written is not an error: the model is traced as before.
    :return: 'loaded', 'traced+saved' or 'traced'.
    """
    import warnings
    # v4: the decoder step updates its state in place (v3 returned it; v1 traced whole forward
    # passes per decoder length); since v4 a change of stgp.py also makes a new key
    from . import stgp
    key = (f'{_file_hash(path)[:32]}-{_file_hash(Path(stgp.__file__))[:12]}'
           f'-torch{torch.__version__}-b{batch}-v4')
    folder = trace_cache_dir() / key
    keys = model.fast_keys(batch)
    files = [folder / f'{kk[0]}.pt' for kk in keys]
    if all(f.is_file() for f in files):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                fast = {kk: torch.jit.load(str(f), map_location='cpu')
                        for kk, f in zip(keys, files)}
            model.eval()
            model._fast = fast
            try:
                import os
                os.utime(folder)  # recently used: kept by the pruning
            except OSError:
                pass
            return 'loaded'
        except (RuntimeError, OSError):
            pass  # a damaged cache: trace again and overwrite it
    model.enable_fast_inference(batch=batch)
    try:
        import os
        import tempfile
        folder.mkdir(parents=True, exist_ok=True)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            for kk, f in zip(keys, files):
                fd, tmp = tempfile.mkstemp(dir=folder, suffix='.tmp')
                os.close(fd)
                torch.jit.save(model._fast[kk], tmp)
                os.replace(tmp, f)  # atomic: a concurrent reader sees a whole file or none
        _prune(folder.parent, keep=CACHE_KEEP)
        return 'traced+saved'
    except (OSError, RuntimeError):
        return 'traced'


def _load(path: str, link_ids, fingerprint: str):
    """Load and trace a checkpoint once per process (tracing takes seconds, so the traced model
    is also cached on disk; the traced model holds no run state, so in-process experiments
    share it between runs)."""
    key = (path, link_ids, fingerprint)
    if key not in _LOADED:
        from .train import load_checkpoint
        model, ckpt = load_checkpoint(Path(path), list(link_ids), fingerprint)
        ckpt = dict(ckpt, trace_cache=enable_fast_inference_cached(model, Path(path), 1))
        _LOADED[key] = (model, ckpt)
    return _LOADED[key]


class STGPForecaster:
    """STGP from a checkpoint. Control steps (e.g. 1 min) are averaged into model steps (e.g.
    5 min); a link counts as observed in a model step when a camera saw it in any of its control
    steps (its value is then the mean of what was seen). Until K model steps exist, the history
    is padded with its oldest step and ``warmup`` says so; before the first model step the
    forecast is persistence."""

    name = 'stgp'

    def __init__(self, checkpoint_path, link_ids: List[str], fingerprint: str = '',
                 control_step_min: float = 1.0, threads: int = 1):
        torch.set_num_threads(threads)
        keep_freed_memory()
        self.model, ckpt = _load(str(resolve_model(str(checkpoint_path))), tuple(link_ids),
                                 fingerprint)
        self.norm = Normalizer.from_dict(ckpt['norm'])
        # the checkpoint says how it was trained: fed the fused state where unobserved, or zeros
        self.fused_input = bool((ckpt.get('inputs') or {}).get('fused', False))
        self.has_speed = bool(ckpt['config'].get('speed_head', False))
        self.speed_norm = Normalizer.from_dict(ckpt['speed_norm']) if self.has_speed else None
        self.speed_forecast: Optional[np.ndarray] = None  # [K, links] m/s after forecast()
        self.horizon = self.model.horizon
        self.step_min = float(ckpt['step_min'])
        self.per_step = max(1, int(round(self.step_min / control_step_min)))
        n = len(link_ids)
        self._sum, self._seen, self._count = np.zeros(n), np.zeros(n), 0
        self._fsum, self._fcount = np.zeros(n), np.zeros(n)  # fused values (fused_input)
        self._ssum, self._sseen = np.zeros(n), np.zeros(n)  # measured speeds (speed head)
        self.speeds: List[np.ndarray] = []  # per model step: [links] m/s (NaN unknown)
        self.values: List[np.ndarray] = []  # per model step: [links] veh/h (0 where unseen)
        self.masks: List[np.ndarray] = []
        self.minutes: List[float] = []
        self.persistence = PersistenceForecaster(n)
        self.history_steps = 0
        # minute of day at which the first forecast step begins (the end of the last closed
        # model step); NaN before the first model step (persistence then)
        self.forecast_start_min = float('nan')

    @property
    def warmup(self) -> bool:
        return self.history_steps < self.horizon

    def update(self, fused: np.ndarray, observed: np.ndarray, minute: float,
               speeds: Optional[np.ndarray] = None):
        self.persistence.update(fused)
        if speeds is not None:
            sp = np.asarray(speeds, dtype=np.float64)
            known = np.isfinite(sp)
            self._ssum += np.where(known, sp, 0.0)
            self._sseen += known
        obs = np.asarray(observed, dtype=bool)
        self._sum += np.where(obs, np.nan_to_num(fused), 0.0)
        self._seen += obs
        known = np.isfinite(fused)
        self._fsum += np.where(known, fused, 0.0)
        self._fcount += known
        self._count += 1
        if self._count < self.per_step:
            return
        seen = self._seen > 0
        other = 0.0
        if self.fused_input:  # the fused state (the forecast) where no camera saw the link
            prev = self.values[-1] if self.values else np.zeros_like(self._sum)
            other = np.where(self._fcount > 0, self._fsum / np.maximum(self._fcount, 1), prev)
        self.values.append(np.where(seen, self._sum / np.maximum(self._seen, 1), other))
        self.masks.append(seen)
        self.minutes.append(float(minute))
        sp = np.where(self._sseen > 0, self._ssum / np.maximum(self._sseen, 1), np.nan)
        self.speeds.append(sp)
        self.values, self.masks, self.minutes, self.speeds = (
            self.values[-self.horizon:], self.masks[-self.horizon:],
            self.minutes[-self.horizon:], self.speeds[-self.horizon:])
        self._sum[:], self._seen[:], self._count = 0.0, 0.0, 0
        self._fsum[:], self._fcount[:] = 0.0, 0.0
        self._ssum[:], self._sseen[:] = 0.0, 0.0
        self.history_steps += 1

    def forecast(self, horizon: Optional[int] = None) -> np.ndarray:
        horizon = horizon or self.horizon
        self.speed_forecast = None
        if not self.values:
            self.forecast_start_min = float('nan')
            return self.persistence.forecast(horizon)
        k = self.horizon
        pad = k - len(self.values)
        vals = [self.values[0]] * pad + self.values
        masks = [self.masks[0]] * pad + self.masks
        mins = [self.minutes[0] - self.step_min * (pad - i) for i in range(pad)] + self.minutes
        z = self.norm.encode(np.array(vals))
        if not self.fused_input:
            z = np.where(np.array(masks), z, 0.0)
        feats = [z, np.array(masks, dtype=np.float64)]
        if self.has_speed:
            sp = np.array([self.speeds[0]] * pad + self.speeds)
            known = np.isfinite(sp)
            zs = self.speed_norm.encode(np.nan_to_num(sp))
            if self.fused_input:  # the last known speed where none was measured (as trained)
                from .data import persistence_fill
                zs = persistence_fill(zs[None], known[None], np.zeros(zs.shape[1]))[0]
            else:
                zs = np.where(known, zs, 0.0)
            feats += [zs, known.astype(np.float64)]
        x = np.stack(feats, axis=-1)[None]
        fut = mins[-1] + self.step_min * (np.arange(k) + 1)
        self.forecast_start_min = float(mins[-1])
        t = lambda a: torch.as_tensor(a, dtype=torch.float32)  # noqa: E731
        out = self.model.predict(t(x), t(time_features(np.array(mins)))[None],
                                 t(time_features(fut))[None])[0].numpy()
        if self.has_speed:
            self.speed_forecast = np.maximum(self.speed_norm.decode(out[..., 1]), 0.0)[:horizon]
            out = out[..., 0]
        vph = np.maximum(self.norm.decode(out), 0.0)
        return vph[:horizon]
