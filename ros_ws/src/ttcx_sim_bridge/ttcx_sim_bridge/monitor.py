"""Run summary of a simulated run (pure Python + numpy + matplotlib, no rclpy): what the cameras
captured, how far the fused state was from the truth, where camera 1 looked.

Fed step by step (by ``monitor_node`` or an in-process experiment) with the ground truth, the
fused state, the forecasts and the cameras' orientations; ``write()`` leaves ``summary.json``,
``summary.png`` and ``trace.npz`` (every per-step array, what the experiments' metrics are
computed from: the same file whether the run was in-process or through the graph) in the run
folder.

The hourly metrics (ObsMAE / ObsMAPE / FusionMAE / FusionMAPE) are ``ttcx_core.metrics``.
"""

from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import pickle
import struct
from typing import Dict, List, Optional, Sequence, Tuple
import zlib

import numpy as np
from ttcx_core.metrics import hourly_rows

STATE_FORMAT = 'ttcx-monitor-state/2'
FRAME_HEAD = '<II'  # a journal frame: payload length, CRC-32, then the payload
HEAD_SIZE = struct.calcsize(FRAME_HEAD)
STATE_FIELDS = ('truth', 'fused', 'observed', 'orientations', 'truth_tt', 'fused_tt',
                'forecasts')


def _read_frames(raw: bytes) -> Tuple[List[bytes], int]:
    """The whole frames of a journal, in order, and the offset after the last of them (a
    frame cut short, or anything after it, is left out)."""
    frames, at = [], 0
    while at + HEAD_SIZE <= len(raw):
        size, crc = struct.unpack_from(FRAME_HEAD, raw, at)
        blob = raw[at + HEAD_SIZE:at + HEAD_SIZE + size]
        if not size or len(blob) != size or zlib.crc32(blob) != crc:
            break  # no frame is empty (zeros after a crash are no frame either)
        frames.append(blob)
        at += HEAD_SIZE + size
    return frames, at


@dataclass
class RunSummary:
    link_ids: Sequence[str]
    step_s: float
    truth: Dict[int, np.ndarray] = field(default_factory=dict)  # step -> [links] veh/h
    fused: Dict[int, np.ndarray] = field(default_factory=dict)
    observed: Dict[int, np.ndarray] = field(default_factory=dict)  # step -> [links] bool
    orientations: Dict[str, Dict[int, int]] = field(default_factory=dict)  # camera -> step -> k
    start_s: Optional[float] = None  # simulation time at the start of the first step
    truth_tt: Dict[int, np.ndarray] = field(default_factory=dict)  # step -> [links] s
    fused_tt: Dict[int, np.ndarray] = field(default_factory=dict)
    forecasts: Dict[int, np.ndarray] = field(default_factory=dict)  # step made -> [links] next
    # the checkpoint journal: what was added since the last save, the file and its good end
    _dirty: Dict[str, set] = field(default_factory=dict, repr=False)
    _journal: Optional[Path] = field(default=None, repr=False)
    _journal_end: int = field(default=0, repr=False)

    def add_truth(self, step: int, volumes, time_s: float, travel_times=None):
        self.truth[step] = np.asarray(volumes, dtype=np.float64)
        self._mark('truth', step)
        if travel_times is not None:
            self.truth_tt[step] = np.asarray(travel_times, dtype=np.float64)
            self._mark('truth_tt', step)
        if self.start_s is None or step == 0:
            self.start_s = time_s - (step + 1) * self.step_s

    def add_fused(self, step: int, volumes, observed_mask, travel_times=None):
        self.fused[step] = np.asarray(volumes, dtype=np.float64)
        self.observed[step] = np.asarray(observed_mask, dtype=bool)
        self._mark('fused', step)
        self._mark('observed', step)
        if travel_times is not None:
            self.fused_tt[step] = np.asarray(travel_times, dtype=np.float64)
            self._mark('fused_tt', step)

    def add_forecast(self, step: int, next_volumes):
        """The first step of the forecast made at ``step`` (used by the fusion after it)."""
        self.forecasts[step] = np.asarray(next_volumes, dtype=np.float64)
        self._mark('forecasts', step)

    def predicted(self, step: int) -> np.ndarray:
        """s_hat_t: the latest forecast made before ``step`` (NaN before the first)."""
        made = [k for k in self.forecasts if k < step]
        if not made:
            return np.full(len(self.link_ids), np.nan)
        return self.forecasts[max(made)]

    def trace(self) -> Dict[str, np.ndarray]:
        """Every per-step array over ``steps()`` (missing travel times: NaN, orientations: -1)."""
        steps = self.steps()
        n = len(self.link_ids)
        nan = np.full(n, np.nan)
        out = {'steps': np.array(steps, dtype=np.int64),
               'link_ids': np.array(self.link_ids, dtype=str),
               'step_s': np.float64(self.step_s), 'start_s': np.float64(self.start_s or 0.0),
               'truth': np.array([self.truth[t] for t in steps]).reshape(-1, n),
               'fused': np.array([self.fused[t] for t in steps]).reshape(-1, n),
               'observed': np.array([self.observed[t] for t in steps]).reshape(-1, n),
               'truth_tt': np.array([self.truth_tt.get(t, nan) for t in steps]).reshape(-1, n),
               'fused_tt': np.array([self.fused_tt.get(t, nan) for t in steps]).reshape(-1, n),
               'predicted': np.array([self.predicted(t) for t in steps]).reshape(-1, n)}
        for cam, ks in sorted(self.orientations.items()):
            out[f'orientation_{cam}'] = np.array([ks.get(t, -1) for t in steps], dtype=np.int64)
        return out

    def _mark(self, name: str, key):
        self._dirty.setdefault(name, set()).add(key)

    def _frame(self, everything: bool) -> Dict:
        """What a journal frame holds: every field (the first frame) or only what was added
        since the last save (``_dirty``)."""
        if everything:
            return {k: dict(getattr(self, k)) if k != 'orientations' else
                    {c: dict(ks) for c, ks in self.orientations.items()} for k in STATE_FIELDS}
        out = {}
        for k in STATE_FIELDS:
            keys = self._dirty.get(k, ())
            if k == 'orientations':
                part = {}
                for cam, step in keys:
                    part.setdefault(cam, {})[step] = self.orientations[cam][step]
            else:
                mine = getattr(self, k)
                part = {key: mine[key] for key in keys}
            if part:
                out[k] = part
        return out

    def save_state(self, path: Path, run_id: str):
        """Everything recorded so far, for a respawned monitor of the same run. A journal: the
        first save (or the first after a state of another run was refused) writes the whole
        record to a new file (atomic rename), each later one appends only what was added since
        (a frame with its length and CRC-32), so a save costs what it adds, not the whole day
        again. A frame cut short by a kill is dropped when read, and cut off before the next
        append."""
        path = Path(path)
        data = pickle.dumps({'start_s': self.start_s, **self._frame(self._journal != path)},
                            protocol=pickle.HIGHEST_PROTOCOL)
        frame = struct.pack(FRAME_HEAD, len(data), zlib.crc32(data)) + data
        if self._journal != path:
            head = json.dumps({'format': STATE_FORMAT, 'run_id': run_id,
                               'link_ids': list(self.link_ids), 'step_s': self.step_s}).encode()
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(path.name + '.tmp')
            with open(tmp, 'wb') as f:
                f.write(struct.pack(FRAME_HEAD, len(head), zlib.crc32(head)) + head + frame)
            os.replace(tmp, path)
            self._journal, self._journal_end = path, len(head) + 2 * HEAD_SIZE + len(data)
        else:
            try:
                with open(path, 'r+b') as f:
                    f.truncate(self._journal_end)  # a frame cut short before: gone
                    f.seek(self._journal_end)
                    f.write(frame)
            except OSError:
                self._journal = None  # the next save writes the whole record again
                raise
            self._journal_end += len(frame)
        self._dirty = {}

    def load_state(self, path: Path, run_id: str) -> str:
        """Merge what ``save_state`` left for this run and network into this summary (what is
        already here wins; of the journal's frames, the later). Later saves append to that
        file. :return: '' or why nothing was loaded."""
        path = Path(path)
        if not path.is_file():
            return 'no saved state'
        try:
            raw = path.read_bytes()
            frames, end = _read_frames(raw)
            if not frames:
                return f'not a {STATE_FORMAT} file'
            head = json.loads(frames[0])
            if not isinstance(head, dict) or head.get('format') != STATE_FORMAT:
                return f'not a {STATE_FORMAT} file'
            if not run_id or head.get('run_id') != run_id:
                return f'written by another run ({head.get("run_id")!r})'
            if list(head['link_ids']) != list(self.link_ids) or head['step_s'] != self.step_s:
                return 'written for another network'
            saved = {k: {} for k in STATE_FIELDS}
            start_s = None
            for blob in frames[1:]:
                data = pickle.loads(blob)
                start_s = data['start_s'] if data.get('start_s') is not None else start_s
                for k in STATE_FIELDS:
                    if k == 'orientations':
                        for cam, ks in data.get(k, {}).items():
                            saved[k].setdefault(cam, {}).update(ks)
                    else:
                        saved[k].update(data.get(k, {}))
        except (OSError, EOFError, ValueError, pickle.UnpicklingError, KeyError, TypeError,
                AttributeError) as e:
            return f'unreadable: {type(e).__name__}: {e}'
        for k in STATE_FIELDS:
            mine = getattr(self, k)
            if k == 'orientations':
                for cam, ks in saved[k].items():
                    mine[cam] = {**ks, **mine.get(cam, {})}
            else:
                setattr(self, k, {**saved[k], **mine})
        if self.start_s is None:
            self.start_s = start_s
        self._journal, self._journal_end = path, end  # what this monitor adds is appended
        return ''

    def add_orientation(self, camera_id: str, step: int, orientation: int):
        self.orientations.setdefault(camera_id, {})[step] = int(orientation)
        self._mark('orientations', (camera_id, step))

    def steps(self) -> List[int]:
        return sorted(set(self.truth) & set(self.fused))

    def hourly(self) -> List[Dict]:
        return hourly_rows(self.trace()) if self.steps() else []

    def write(self, folder: Path, title: str = '') -> Dict:
        folder.mkdir(parents=True, exist_ok=True)
        rows = self.hourly()
        summary = {'title': title, 'steps': len(self.steps()), 'step_s': self.step_s,
                   'links': list(self.link_ids), 'hourly': rows}
        (folder / 'summary.json').write_text(json.dumps(summary, indent=1))
        np.savez_compressed(folder / 'trace.npz', **self.trace())
        if rows:
            self.plot(folder / 'summary.png', rows, title)
        return summary

    def plot(self, path: Path, rows: List[Dict], title: str):
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        hours = np.array([r['hour'] for r in rows]) + 0.5  # bars at the hour's middle
        steps = self.steps()
        t = [(self.start_s or 0.0) / 3600 + (k + 0.5) * self.step_s / 3600 for k in steps]
        fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
        ax[0].plot(t, [self.truth[k].sum() for k in steps], color='tab:green', lw=0.8,
                   label='truth')
        ax[0].plot(t, [np.nan_to_num(self.fused[k]).sum() for k in steps], color='tab:orange',
                   lw=0.8, label='fused estimate')
        ax[0].set_ylabel('network volume\n(sum of links, veh/h)')
        ax[0].legend(loc='upper right', fontsize=8)
        w = 0.38
        ax[1].bar(hours - w / 2, [100 * r['obs_mape'] for r in rows], w,
                  label='ObsMAPE (volume the cameras missed)')
        ax[1].bar(hours + w / 2, [100 * r['fusion_mape'] for r in rows], w, label='FusionMAPE')
        ax[1].set_ylabel('% of network volume')
        ax[1].legend(loc='upper right', fontsize=8)
        cam = sorted(self.orientations)[0] if self.orientations else None
        if cam is not None:
            ks = sorted(self.orientations[cam])
            tk = [(self.start_s or 0.0) / 3600 + k * self.step_s / 3600 for k in ks]
            ax[2].step(tk, [self.orientations[cam][k] for k in ks], where='post')
            ax[2].set_ylabel(f'camera {cam}\norientation')
            ax[2].set_yticks(sorted(set(self.orientations[cam].values())))
        ax[2].set_xlabel('hour of day')
        fig.suptitle(title or 'TTC-X run')
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
