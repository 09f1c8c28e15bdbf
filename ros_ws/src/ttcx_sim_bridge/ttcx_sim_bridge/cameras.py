"""Simulated pan-tilt cameras and lane-closure schedules (pure Python, no rclpy).

A camera holds one orientation at a time. A move takes ``slew_time_s`` during which it observes
nothing; moves closer than ``min_dwell_s`` to the previous accepted one are rejected. The "ideal
detector" reports the exact entry counts of the covered links over the seconds the camera was
not slewing.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ttcx_core.network import Camera, Network
from ttcx_core.tilt import check_tilt_request, OK, TiltResult, TOO_SOON, UNKNOWN_CAMERA


@dataclass
class CameraStatus:
    spec: Camera
    orientation: int = 0
    slew_until_s: float = -math.inf  # simulation time the current move ends
    last_move_s: float = -math.inf
    probabilities: Tuple[float, ...] = ()
    moves: int = 0

    def slewing(self, now_s: float) -> bool:
        return now_s < self.slew_until_s


@dataclass(frozen=True)
class CameraObservationData:
    camera_id: str
    orientation: int
    slewing: bool  # True: nothing observed this step
    interval_s: float  # seconds actually observed
    link_ids: Tuple[str, ...]
    volumes: Tuple[float, ...]  # veh/h over the observed seconds
    speeds: Tuple[float, ...]
    counts: Tuple[int, ...]


class SimCameras:
    """Every simulated PTC of a network."""

    def __init__(self, net: Network, initial: Optional[Dict[str, int]] = None):
        self.net = net
        self.index = net.link_index()
        self.cams: Dict[str, CameraStatus] = {c.camera_id: CameraStatus(c) for c in net.cameras}
        for cid, k in (initial or {}).items():
            self.cams[cid].orientation = int(k)

    def set_tilt(self, camera_id: str, orientation: int, now_s: float,
                 probabilities: Sequence[float] = ()) -> TiltResult:
        cam = self.cams.get(camera_id)
        if cam is None:
            return TiltResult(UNKNOWN_CAMERA, f'unknown camera {camera_id!r} (cameras: '
                                              f'{", ".join(self.cams)})')
        refused, probs = check_tilt_request(camera_id, orientation, cam.spec.num_orientations,
                                            probabilities)
        if refused is not None:
            return refused
        links = cam.spec.orientations[orientation].link_ids
        if orientation == cam.orientation:
            cam.probabilities = probs or cam.probabilities
            return TiltResult(OK, 'already there', 0.0, links)
        if now_s - cam.last_move_s < cam.spec.min_dwell_s:
            return TiltResult(TOO_SOON, f'camera {camera_id} moved {now_s - cam.last_move_s:.1f}'
                                        f' s ago; minimum dwell is {cam.spec.min_dwell_s} s')
        cam.orientation = orientation
        cam.slew_until_s = now_s + cam.spec.slew_time_s
        cam.last_move_s = now_s
        cam.probabilities = probs
        cam.moves += 1
        return TiltResult(OK, '', cam.spec.slew_time_s, links)

    def observe(self, camera_id: str, step_start_s: float, sim_step_s: float,
                entered: np.ndarray, speeds: np.ndarray) -> CameraObservationData:
        """Ideal detector: exact counts of the covered links over the non-slewing seconds.

        :param entered: [substeps, links] entries per simulation step of the control step
        :param speeds: [links] the step's space-mean speeds
        """
        cam = self.cams[camera_id]
        links = cam.spec.orientations[cam.orientation].link_ids
        n_sub = entered.shape[0]
        t = step_start_s + (np.arange(n_sub) + 1) * sim_step_s  # end of each sim step
        seen = t > cam.slew_until_s
        observed_s = float(seen.sum() * sim_step_s)
        if observed_s <= 0:
            return CameraObservationData(camera_id, cam.orientation, True, 0.0, (), (), (), ())
        idx = [self.index[lid] for lid in links]
        counts = entered[seen][:, idx].sum(axis=0)
        return CameraObservationData(
            camera_id, cam.orientation, False, observed_s, tuple(links),
            tuple(float(c * 3600.0 / observed_s) for c in counts),
            tuple(float(speeds[i]) for i in idx), tuple(int(c) for c in counts))

    def state_dict(self) -> Dict:
        """Orientation, slew, dwell, probabilities and move count of every camera (snapshot)."""
        return {cid: {'orientation': c.orientation, 'slew_until_s': c.slew_until_s,
                      'last_move_s': c.last_move_s, 'probabilities': list(c.probabilities),
                      'moves': c.moves} for cid, c in self.cams.items()}

    def load_state_dict(self, state: Dict):
        for cid, st in state.items():
            c = self.cams[cid]
            c.orientation, c.slew_until_s = int(st['orientation']), float(st['slew_until_s'])
            c.last_move_s, c.moves = float(st['last_move_s']), int(st['moves'])
            c.probabilities = tuple(st['probabilities'])

    def covered(self) -> List[str]:
        out = []
        for cam in self.cams.values():
            out += cam.spec.orientations[cam.orientation].link_ids
        return sorted(set(out))


@dataclass(order=True)
class Closure:
    start_s: float
    link_id: str = field(compare=False)
    lanes: Tuple[int, ...] = field(default=(), compare=False)  # () = every lane
    duration_s: float = field(default=3600.0, compare=False)
    incident_id: str = field(default='', compare=False)

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


class ClosureSchedule:
    """Closures to apply and lift as simulation time passes."""

    def __init__(self, net: Network):
        self.net = net
        self.lanes = {lk.id: lk.lanes for lk in net.links}
        self.pending: List[Closure] = []
        self.active: List[Closure] = []
        self.done: List[Closure] = []
        self._n = 0

    def add(self, closure: Closure) -> Closure:
        """Validate and schedule; raises ValueError naming the problem (nothing changes then)."""
        if closure.link_id not in self.lanes:
            raise ValueError(f'unknown link {closure.link_id!r}')
        total = self.lanes[closure.link_id]
        bad = [x for x in closure.lanes if not 0 <= x < total]
        if bad:
            raise ValueError(f'link {closure.link_id} has lanes 0..{total - 1}; got {bad}')
        if not (math.isfinite(closure.start_s) and closure.start_s >= 0):
            raise ValueError('start_s must be a finite time >= 0')
        if not (math.isfinite(closure.duration_s) and closure.duration_s > 0):
            raise ValueError('duration_s must be > 0')
        self._n += 1
        if not closure.incident_id:
            closure.incident_id = f'incident-{self._n}'
        self.pending.append(closure)
        self.pending.sort()
        return closure

    def due(self, now_s: float) -> Tuple[List[Closure], List[Closure]]:
        """:return: (closures to start now, closures to lift now)."""
        start = [c for c in self.pending if c.start_s <= now_s]
        self.pending = [c for c in self.pending if c.start_s > now_s]
        lift = [c for c in self.active if c.end_s <= now_s]
        self.active = [c for c in self.active if c.end_s > now_s] + start
        self.done += lift
        return start, lift

    def state_dict(self) -> Dict:
        """Pending, active and done closures and the id counter (snapshot)."""
        as_t = lambda cs: [(c.start_s, c.link_id, tuple(c.lanes), c.duration_s,  # noqa: E731
                            c.incident_id) for c in cs]
        return {'pending': as_t(self.pending), 'active': as_t(self.active),
                'done': as_t(self.done), 'n': self._n}

    def load_state_dict(self, state: Dict):
        for k in ('pending', 'active', 'done'):
            setattr(self, k, [Closure(*t) for t in state[k]])
        self._n = int(state['n'])

    def apply(self, sim) -> Tuple[List[Tuple[Closure, List[int]]], List[Closure]]:
        """Lift and start what is due at the twin's current time (before its next step).

        :return: ([(closure started, lanes closed)], [closures lifted])
        """
        start, lift = self.due(sim.time_s)
        for c in lift:
            sim.reopen(c.link_id, c.lanes)
        return [(c, sim.close_lanes(c.link_id, c.lanes)) for c in start], lift


def closures_from_yaml(data, where: str = 'incidents') -> List[Closure]:
    """Closures from a scenario file's ``incidents:`` list (validated by ClosureSchedule.add)::

        incidents:
          - {link: "2-1", lanes: [], start_min: 300, duration_min: 120}
    """
    if data is None:
        return []
    if not isinstance(data, list):
        raise ValueError(f'{where}: expected a list of {{link, lanes, start_min, duration_min}}')
    out = []
    for i, item in enumerate(data):
        key = f'{where}[{i}]'
        if not isinstance(item, dict):
            raise ValueError(f'{key}: expected a mapping')
        unknown = set(item) - {'link', 'lanes', 'start_min', 'duration_min', 'id'}
        if unknown:
            raise ValueError(f'{key}: unknown keys {sorted(unknown)}')
        for k in ('link', 'start_min', 'duration_min'):
            if k not in item:
                raise ValueError(f'{key}.{k}: missing')
        lanes = item.get('lanes') or []
        if not isinstance(lanes, list) or not all(isinstance(x, int) for x in lanes):
            raise ValueError(f'{key}.lanes: expected a list of lane indices')
        try:
            start, dur = float(item['start_min']) * 60.0, float(item['duration_min']) * 60.0
        except (TypeError, ValueError):
            raise ValueError(f'{key}: start_min and duration_min must be numbers') from None
        out.append(Closure(start_s=start, link_id=str(item['link']), lanes=tuple(lanes),
                           duration_s=dur, incident_id=str(item.get('id', ''))))
    return out


def camera_list(value, known: Sequence[str]) -> List[str]:
    """Camera ids from a parameter: a list of ids, or one string of comma-separated ids, or
    ``"all"``; ``""`` (or ``[""]``) is none. Raises ValueError naming unknown ids."""
    if isinstance(value, str):
        value = list(known) if value.strip() == 'all' else value.split(',')
    ids = [str(v).strip() for v in (value or []) if str(v).strip()]
    bad = [c for c in ids if c not in known]
    if bad:
        raise ValueError(f'unknown camera ids {bad} (cameras: {", ".join(known)})')
    return list(dict.fromkeys(ids))
