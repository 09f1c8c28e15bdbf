"""A controller's policy on disk (pure Python): written atomically after every decision, read back
after a restart so the camera resumes where it was (weights, generator state, next step).

A file for another camera, network, policy, task or run (``run_id``: the launcher's
``TTCX_RUN_ID``, so a respawn resumes but a new launch into the same folder does not), or one
that does not parse, is refused with the reason; the caller then starts fresh and keeps running.
"""

import json
import os
from pathlib import Path
from typing import Dict, Optional, Tuple

FORMAT = 'ttcx-policy/1'


def _identity(meta: Dict) -> Dict:
    return {k: meta.get(k, '') for k in ('camera_id', 'fingerprint', 'policy', 'task', 'run_id')}


def save(path: Path, meta: Dict, step: int, policy, last: Optional[Dict] = None) -> None:
    """:param last: the decision just taken (``orientation``, ``probabilities``) for step
        ``step - 1``: a controller killed before its command went out sends it again."""
    data = dict(_identity(meta), format=FORMAT, step=int(step), state=policy.state_dict())
    if last is not None:
        data['last'] = last
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)  # a crash mid-write leaves the previous file whole


def load(path: Path, meta: Dict, policy) -> Tuple[Optional[int], str]:
    """Restore ``policy`` from ``path``. :return: (next step, '') or (None, reason)."""
    path = Path(path)
    if not path.is_file():
        return None, 'no policy file yet'
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or data.get('format') != FORMAT:
            return None, f'not a {FORMAT} file'
        want = _identity(meta)
        diff = {k: data.get(k) for k in want if data.get(k) != want[k]}
        if diff:
            return None, f'written for a different {", ".join(sorted(diff))} ({diff})'
        step = int(data['step'])
        if step < 0:
            return None, f'negative step {step}'
        policy.load_state_dict(data['state'])
    except (OSError, ValueError, KeyError, TypeError) as e:
        return None, f'unreadable: {type(e).__name__}: {e}'
    return step, ''


def last_decision(path: Path) -> Optional[Dict]:
    """The ``last`` decision saved with the policy (call after a successful ``load``)."""
    try:
        last = json.loads(Path(path).read_text()).get('last')
        return last if isinstance(last, dict) and 'orientation' in last else None
    except (OSError, ValueError, AttributeError):
        return None
