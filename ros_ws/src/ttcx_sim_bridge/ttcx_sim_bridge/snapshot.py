"""The bridge's snapshots and tilt journal on disk (pure Python, no rclpy, no libsumo).

A snapshot of step S is the twin as it is just before it simulates step S (every decision for
step S applied): SUMO's own state file (written by a callback, ``SumoSim.save_state``) and a
pickle of what lives outside SUMO (the twin's counters and closed lanes, the simulated cameras,
the closure schedule, the lockstep's step and timeouts, the bridge's counters, the demand's
fingerprint). It is written into ``<root>/.step-<S>.tmp/``, the marker file ``COMPLETE`` last,
then renamed to ``<root>/step-<S>/``: a folder without its marker (a kill mid-write) is never
loaded. The last ``keep`` complete snapshots are kept.

The journal (``tilts.jsonl``) holds, per step taken, the camera commands applied before it, so a
resumed bridge re-simulates the steps between its snapshot and the kill with the same commands
(the controllers decided those steps already and do not decide them again). One JSON line per
step, appended before the step is simulated; a torn last line is ignored.

Who resumes: :func:`resume_decision` — only a respawn (``TTCX_RESPAWN_COUNT`` > 0) of the same
launch (``TTCX_RUN_ID``) with a snapshot of the same identity; a new launch into the same folder
starts the day afresh.
"""

import json
import os
from pathlib import Path
import pickle
import shutil
from typing import Callable, Dict, List, Optional, Tuple

FORMAT = 'ttcx-bridge-snapshot/1'
MARKER = 'COMPLETE'
SUMO_FILE = 'sumo_state.xml'
STATE_FILE = 'bridge.pkl'
JOURNAL = 'tilts.jsonl'


class SnapshotStore:
    """Snapshots under ``root`` (created on the first write)."""

    def __init__(self, root: Path, keep: int = 2):
        if keep < 1:
            raise ValueError('keep must be >= 1')
        self.root = Path(root)
        self.keep = keep

    def write(self, step: int, identity: Dict, state: Dict,
              save_sumo: Callable[[Path], None]) -> Path:
        """Write the snapshot of ``step`` atomically. :return: its folder."""
        self.root.mkdir(parents=True, exist_ok=True)
        name = f'step-{int(step):06d}'
        tmp, final = self.root / f'.{name}.tmp', self.root / name
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        save_sumo(tmp / SUMO_FILE)
        with open(tmp / STATE_FILE, 'wb') as f:
            pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
        (tmp / MARKER).write_text(json.dumps(dict(identity, format=FORMAT, step=int(step))))
        shutil.rmtree(final, ignore_errors=True)
        os.replace(tmp, final)
        for _, old in self.complete()[:-self.keep]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def complete(self) -> List[Tuple[int, Path]]:
        """(step, folder) of every complete snapshot, oldest first."""
        out = []
        if not self.root.is_dir():
            return out
        for d in self.root.glob('step-*'):
            marker = read_marker(d)
            if marker is not None:
                out.append((int(marker['step']), d))
        return sorted(out)

    def latest(self, identity: Dict) -> Tuple[Optional[Path], Optional[Dict], str]:
        """The newest complete snapshot written for ``identity``: (folder, state, '') or
        (None, None, why not)."""
        found = self.complete()
        if not found:
            return None, None, f'no complete snapshot in {self.root}'
        why = ''
        for step, d in reversed(found):
            marker = read_marker(d)
            diff = {k: marker.get(k) for k in identity if marker.get(k) != identity[k]}
            if diff:
                why = f'{d.name} was written for a different {", ".join(sorted(diff))}'
                continue
            try:
                with open(d / STATE_FILE, 'rb') as f:
                    state = pickle.load(f)
            except (OSError, EOFError, pickle.UnpicklingError) as e:
                why = f'{d.name}: unreadable: {type(e).__name__}: {e}'
                continue
            if (d / SUMO_FILE).is_file():
                return d, state, ''
            why = f'{d.name}: no {SUMO_FILE}'
        return None, None, why


def read_marker(folder: Path) -> Optional[Dict]:
    try:
        data = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get('format') != FORMAT or \
            not isinstance(data.get('step'), int):
        return None
    return data


def resume_decision(respawns: int, run_id: str, snapshot_every: int) -> str:
    """'' when a starting bridge should look for a snapshot, else why it starts afresh."""
    if snapshot_every <= 0:
        return 'snapshots are off (snapshot_every 0)'
    if respawns <= 0:
        return 'first start of this launch'
    if not run_id:
        return 'no TTCX_RUN_ID (not started by the launcher)'
    return ''


class Journal:
    """The per-step camera commands of one run (``run_id``) in ``root/tilts.jsonl``."""

    def __init__(self, root: Path, run_id: str):
        self.path = Path(root) / JOURNAL
        self.run_id = run_id

    def append(self, step: int, tilts: List[Dict]):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, 'a') as f:
            f.write(json.dumps({'run_id': self.run_id, 'step': int(step), 'tilts': tilts}) + '\n')
            f.flush()

    def read(self) -> Dict[int, List[Dict]]:
        """step -> the commands applied before it (this run's lines only; the first line of a
        step wins)."""
        out: Dict[int, List[Dict]] = {}
        try:
            lines = self.path.read_text().splitlines()
        except OSError:
            return out
        for line in lines:
            try:
                rec = json.loads(line)
            except ValueError:
                continue  # torn by a kill mid-write
            if isinstance(rec, dict) and rec.get('run_id') == self.run_id:
                out.setdefault(int(rec['step']), list(rec.get('tilts') or []))
        return out

    def reset(self):
        """A fresh start of the day: the old run's lines go."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
