"""A controller's policy on disk (pure Python): written after every decision, read back after a
restart so the camera resumes where it was (weights, generator state, next step).

Two slots, written in turn (by the parity of the step): ``policy_<id>.json`` and
``policy_<id>.json.1``. Each is one header line (format, CRC-32 and length of the payload) and
the payload, a JSON object, overwritten in place. A write cut short by a kill leaves a slot whose
checksum fails, and the other slot, one step older, is read instead: nothing is ever half-read.
In place, not a new file renamed over the old: on ext4 each such rename costs a forced
write-out (``auto_da_alloc``), 0.2 ms at the median and 2.5-3.5 ms at the p99 on this machine,
six of them in every step of the decision path; writing in place takes a few microseconds. Like
the rename, it survives a killed process, not a power loss (nothing is fsynced).

A file for another camera, network, policy, task or run (``run_id``: the launcher's
``TTCX_RUN_ID``, so a respawn resumes but a new launch into the same folder does not), or one
that does not parse, is refused with the reason; the caller then starts fresh and keeps running.
"""

import json
import os
from pathlib import Path
from typing import Dict, List, Optional, Tuple
import zlib

FORMAT = 'ttcx-policy/2'


def _identity(meta: Dict) -> Dict:
    return {k: meta.get(k, '') for k in ('camera_id', 'fingerprint', 'policy', 'task', 'run_id')}


def slots(path: Path) -> List[Path]:
    """The two files of ``path``: even steps, odd steps."""
    path = Path(path)
    return [path, path.with_name(path.name + '.1')]


def write_record(path: Path, data: Dict) -> None:
    """``data`` into ``path`` in place: header line, then the JSON payload."""
    payload = json.dumps(data).encode()
    blob = f'{FORMAT} {zlib.crc32(payload):08x} {len(payload)}\n'.encode() + payload
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
    except FileNotFoundError:  # the first write into a new folder: made here, not every step
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        view = memoryview(blob)
        while view:
            view = view[os.write(fd, view):]
        os.ftruncate(fd, len(blob))  # a shorter record than the last: no stale tail
    finally:
        os.close(fd)


def read_record(path: Path) -> Dict:
    """The payload of a slot; ``ValueError`` naming what is wrong (a cut write: the checksum)."""
    raw = Path(path).read_bytes()
    head, sep, payload = raw.partition(b'\n')
    fields = head.decode(errors='replace').split()
    if not sep or len(fields) != 3 or fields[0] != FORMAT:
        raise ValueError(f'not a {FORMAT} file')
    try:
        crc, size = int(fields[1], 16), int(fields[2])
    except ValueError:
        raise ValueError(f'bad {FORMAT} header {head[:60]!r}') from None
    if len(payload) != size or zlib.crc32(payload) != crc:
        raise ValueError('checksum or length mismatch (a write cut short)')
    data = json.loads(payload)
    if not isinstance(data, dict):
        raise ValueError('the payload is not an object')
    return data


def save(path: Path, meta: Dict, step: int, policy, last: Optional[Dict] = None) -> None:
    """:param last: the decision just taken (``orientation``, ``probabilities``) for step
        ``step - 1``: a controller killed before its command went out sends it again."""
    data = dict(_identity(meta), step=int(step), state=policy.state_dict())
    if last is not None:
        data['last'] = last
    write_record(slots(path)[int(step) % 2], data)


def _newest(path: Path, meta: Dict) -> Tuple[Optional[Dict], str]:
    """The valid slot with the highest step for this identity, or (None, why not)."""
    best, why = None, 'no policy file yet'
    for slot in slots(path):
        if not slot.is_file():
            continue
        try:
            data = read_record(slot)
            want = _identity(meta)
            diff = {k: data.get(k) for k in want if data.get(k) != want[k]}
            if diff:
                raise ValueError(f'written for a different {", ".join(sorted(diff))} ({diff})')
            step = int(data['step'])
            if step < 0:
                raise ValueError(f'negative step {step}')
        except (OSError, ValueError, KeyError, TypeError) as e:
            if best is None:
                why = f'{slot.name}: ' + (str(e) if str(e).startswith('written for')
                                          else f'unreadable: {type(e).__name__}: {e}')
            continue
        if best is None or step > int(best['step']):
            best = data
    return best, why


def load(path: Path, meta: Dict, policy) -> Tuple[Optional[int], str]:
    """Restore ``policy`` from the newest valid slot of ``path``.
    :return: (next step, '') or (None, reason)."""
    data, why = _newest(path, meta)
    if data is None:
        return None, why
    try:
        policy.load_state_dict(data['state'])
    except (ValueError, KeyError, TypeError) as e:
        return None, f'unreadable: {type(e).__name__}: {e}'
    return int(data['step']), ''


def last_decision(path: Path, meta: Dict) -> Optional[Dict]:
    """The ``last`` decision saved with the newest policy (call after a successful ``load``)."""
    data, _ = _newest(path, meta)
    last = data.get('last') if data is not None else None
    return last if isinstance(last, dict) and 'orientation' in last else None
