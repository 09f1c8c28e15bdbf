"""What the dashboard shows, as one model fed by plain values (no rclpy): the network and its
drawing, the newest fused state, the cameras (state, orientation, covered links, policy
probabilities), the route, closures, the hourly ObsMAPE / FusionMAPE so far (when ground truth
is published), the observation-to-tilt latency, every node's ``/diagnostics`` level, the clock
and how long ago the last message came.

The node adapter (``dashboard_node``) checks each message at the boundary and calls the
``on_*`` methods with values in the network's link order; the HTTP server reads
:meth:`DashboardState.snapshot` (the JSON of ``/api/state``) and waits on
:meth:`DashboardState.wait_change`. Every method is thread-safe (one lock).
"""

from collections import deque
import math
import threading
import time
from typing import Dict, List, Optional, Sequence

from .layout import node_positions

STATUS_NAMES = ('observed', 'predicted', 'fused', 'unknown')  # LinkState.STATUS_*
CAMERA_STATES = ('READY', 'SLEWING', 'DOWN')  # CameraState.STATE_*
LEVELS = ('OK', 'WARN', 'ERROR', 'STALE')  # diagnostic_msgs/DiagnosticStatus levels


def _num(v, digits: int = 2):
    """A JSON number, or None for NaN / infinity (strict JSON has neither)."""
    v = float(v)
    return round(v, digits) if math.isfinite(v) else None


def network_json(net) -> Dict:
    """The drawing of a network (``ttcx_core.network.Network``): nodes with positions, links,
    cameras and their orientations."""
    pos, source = node_positions(net.nodes, net.links)
    return {
        'name': net.name, 'step_s': net.step_s, 'fingerprint': net.fingerprint(),
        'coordinates': source, 'lefthand': bool(net.lefthand),
        'nodes': [{'id': nd.id, 'kind': nd.kind, 'x': round(pos[nd.id][0], 2),
                   'y': round(pos[nd.id][1], 2)} for nd in net.nodes],
        'links': [{'id': lk.id, 'from': lk.from_node, 'to': lk.to_node,
                   'length_m': _num(lk.length_m, 1), 'lanes': lk.lanes,
                   'speed_limit': _num(lk.speed_limit, 2)} for lk in net.links],
        'cameras': [{'id': c.camera_id, 'node': c.node_id,
                     'orientations': [{'index': o.index, 'name': o.name,
                                       'links': list(o.link_ids)} for o in c.orientations]}
                    for c in net.cameras],
    }


class DashboardState:
    """The dashboard's model (module docstring).

    :param stale_after_s: no message for this long [s]: the page says so
    :param clock: the wall clock (``time.time``; tests pass their own)
    """

    def __init__(self, stale_after_s: float = 10.0, clock=time.time):
        self.lock = threading.Condition()
        self.clock = clock
        self.stale_after_s = float(stale_after_s)
        self.started = clock()
        self.version = 0  # rises with every change the page would show
        self.network_version = 0
        self.net = None
        self._net_json: Optional[Dict] = None
        self.index: Dict[str, int] = {}
        self.last_message = None  # wall time of the last message heard
        self.fused: Optional[Dict] = None
        self.fused_wall: Dict[int, float] = {}  # step -> wall time heard (the newest 100)
        self.truth: Dict[int, List[float]] = {}  # step -> volumes, until its fused state came
        self.fused_values: Dict[int, tuple] = {}  # step -> (volumes, observed), until truth came
        self.truth_step = None
        self.hours: Dict[int, Dict[str, float]] = {}  # hour -> sums for the hourly metrics
        self.cameras: Dict[str, Dict] = {}
        self.route: Optional[Dict] = None
        self.closures: Dict[str, Dict] = {}
        self.diagnostics: Dict[str, Dict] = {}
        self.sim_time_s = None
        self.obs_wall: Dict[int, float] = {}  # step -> last observation heard
        self.actions_for: Dict[int, set] = {}  # step -> cameras that decided
        self.latency_ms = deque(maxlen=200)  # observation of t -> every camera's action of t+1
        self.counts = {'fused_states': 0, 'ground_truth': 0, 'observations': 0, 'actions': 0,
                       'camera_states': 0, 'routes': 0, 'diagnostics': 0}

    # -- helpers -----------------------------------------------------------------------------
    def _changed(self):
        self.version += 1
        self.last_message = self.clock()
        self.lock.notify_all()

    def wait_change(self, version: int, timeout: float) -> int:
        """Block until the version passes ``version`` (or ``timeout`` s); the current version."""
        end = time.monotonic() + timeout
        with self.lock:
            while self.version <= version:
                left = end - time.monotonic()
                if left <= 0:
                    break
                self.lock.wait(left)
            return self.version

    def fused_step(self) -> Optional[int]:
        """The step of the newest fused state (None before the first)."""
        with self.lock:
            return None if self.fused is None else self.fused['step']

    def wait_fused(self, step: Optional[int], timeout: float) -> Optional[int]:
        """Block until the newest fused state's step is not ``step`` (or ``timeout`` s)."""
        end = time.monotonic() + timeout
        with self.lock:
            while (None if self.fused is None else self.fused['step']) == step:
                left = end - time.monotonic()
                if left <= 0:
                    break
                self.lock.wait(left)
            return None if self.fused is None else self.fused['step']

    def touch(self):
        """Something arrived that changes nothing shown (the 'no message for a while' notice
        goes)."""
        with self.lock:
            self.last_message = self.clock()

    # -- inputs ------------------------------------------------------------------------------
    def set_network(self, net) -> bool:
        """The network (a ``ttcx_core.network.Network``); a second one with the same
        fingerprint changes nothing. :return: True when it replaced what was drawn."""
        drawing = network_json(net)
        with self.lock:
            if self._net_json is not None and self._net_json['fingerprint'] == \
                    drawing['fingerprint']:
                return False
            self.net, self._net_json = net, drawing
            self.index = net.link_index()
            self.fused, self.route = None, None
            self.cameras = {c.camera_id: {'state': 'UNKNOWN', 'orientation': None,
                                          'links': [], 'probabilities': [], 'policy': '',
                                          'slew_remaining_s': 0.0, 'step': None}
                            for c in net.cameras}
            self.network_version += 1
            self._changed()
            return True

    def on_fused(self, step: int, volumes: Sequence[float], travel_times: Sequence[float],
                 statuses: Sequence[int], warmup: bool):
        """A fused state, its arrays in network link order."""
        with self.lock:
            now = self.clock()
            self.counts['fused_states'] += 1
            if self.fused is None or step >= self.fused['step']:
                self.fused = {
                    'step': int(step), 'warmup': bool(warmup),
                    'volumes': [_num(v, 1) for v in volumes],
                    'travel_times': [_num(v, 1) for v in travel_times],
                    'statuses': [STATUS_NAMES[int(s)] for s in statuses]}
            self.fused_wall[int(step)] = now
            while len(self.fused_wall) > 100:
                del self.fused_wall[min(self.fused_wall)]
            observed = [int(s) == 0 for s in statuses]
            self.fused_values[int(step)] = (list(volumes), observed)
            self._score(int(step))
            self._changed()

    def on_truth(self, step: int, volumes: Sequence[float], end_s: float, interval_s: float):
        """A ground-truth state (simulation), volumes in network link order; ``end_s``: its
        stamp (simulated end of the step) [s]."""
        with self.lock:
            self.counts['ground_truth'] += 1
            self.truth_step = int(step) if self.truth_step is None else max(self.truth_step,
                                                                            int(step))
            self.truth[int(step)] = (list(volumes), float(end_s) - float(interval_s))
            self._score(int(step))
            self._changed()

    def _score(self, step: int):
        """Both states of a step known: add it to its hour (``ttcx_core.metrics`` definitions:
        ObsMAPE = ||s - s^c||_1 / ||s||_1, FusionMAPE = ||s^f - s||_1 / ||s||_1, hour means)."""
        if step not in self.truth or step not in self.fused_values:
            return
        (s, start_s), (f, observed) = self.truth.pop(step), self.fused_values.pop(step)
        total = sum(s)
        if total <= 0:
            return
        missed = sum(v for v, a in zip(s, observed) if not a)
        ferr = sum(abs((fv if math.isfinite(fv) else 0.0) - sv) for fv, sv in zip(f, s))
        h = self.hours.setdefault(int(start_s // 3600), {'n': 0, 'obs': 0.0, 'fusion': 0.0})
        h['n'] += 1
        h['obs'] += missed / total
        h['fusion'] += ferr / total
        for old in [k for k in self.truth if k < step - 200]:
            del self.truth[old]
        for old in [k for k in self.fused_values if k < step - 200]:
            del self.fused_values[old]

    def on_observation(self, camera_id: str, step: int):
        with self.lock:
            self.counts['observations'] += 1
            self.obs_wall[int(step)] = self.clock()
            for old in [k for k in self.obs_wall if k < step - 50]:
                del self.obs_wall[old]
            self.last_message = self.clock()  # nothing drawn changes

    def on_action(self, camera_id: str, step: int, orientation: int,
                  probabilities: Sequence[float], policy: str):
        """A controller's decision (its probabilities and policy name)."""
        with self.lock:
            self.counts['actions'] += 1
            cam = self.cameras.get(camera_id)
            if cam is None:
                return
            if cam.get('step') is None or step >= cam['step']:
                cam['step'] = int(step)
                cam['policy'] = policy
                cam['probabilities'] = [_num(p, 3) for p in probabilities]
                if cam['orientation'] is None:  # no camera state yet: the decision
                    cam['orientation'] = int(orientation)
                    cam['links'] = list(self.net.camera(camera_id).orientations[
                        orientation].link_ids)
            done = self.actions_for.setdefault(int(step), set())
            done.add(camera_id)
            if len(done) == len(self.cameras) and step - 1 in self.obs_wall:
                self.latency_ms.append(1000.0 * (self.clock() - self.obs_wall[step - 1]))
            for old in [k for k in self.actions_for if k < step - 50]:
                del self.actions_for[old]
            self._changed()

    def on_camera_state(self, camera_id: str, state: int, orientation: int,
                        links: Sequence[str], probabilities: Sequence[float],
                        slew_remaining_s: float):
        """What a camera reports (READY / SLEWING / DOWN, where it points)."""
        with self.lock:
            self.counts['camera_states'] += 1
            cam = self.cameras.get(camera_id)
            if cam is None:
                return
            cam['state'] = CAMERA_STATES[int(state)]
            cam['orientation'] = int(orientation)
            cam['links'] = list(links)
            if len(probabilities):
                cam['probabilities'] = [_num(p, 3) for p in probabilities]
            cam['slew_remaining_s'] = _num(slew_remaining_s, 1)
            self._changed()

    def on_route(self, step: int, origin: str, destination: str, reachable: bool,
                 node_ids: Sequence[str], link_ids: Sequence[str], eta_s: float):
        with self.lock:
            self.counts['routes'] += 1
            self.route = {'step': int(step), 'origin': origin, 'destination': destination,
                          'reachable': bool(reachable), 'nodes': list(node_ids),
                          'links': list(link_ids), 'eta_s': _num(eta_s, 1)}
            self._changed()

    def on_diagnostic(self, name: str, level: int, message: str, values: Dict[str, str]):
        """One status of a ``/diagnostics`` array (``name``: 'ttcx <node>')."""
        with self.lock:
            self.counts['diagnostics'] += 1
            node = name[5:] if name.startswith('ttcx ') else name
            old = self.diagnostics.get(node)
            new = {'level': LEVELS[level] if 0 <= level < len(LEVELS) else str(level),
                   'message': message[:200], 'rejected_total': values.get('rejected_total')}
            self.diagnostics[node] = dict(new, wall=self.clock())
            if 'closures' in values:  # the bridge's active closures ("link@start-end;...")
                self._bridge_closures(values['closures'])
            if old is None or {k: old.get(k) for k in new} != new:
                self._changed()
            else:
                self.last_message = self.clock()

    def _bridge_closures(self, text: str):
        seen = set()
        for item in filter(None, text.split(';')):
            try:
                cid, link, start, end = item.split('|')
                source = self.closures.get(cid, {}).get('source', 'bridge')
                self.closures[cid] = {'incident_id': cid, 'link_id': link,
                                      'start_s': float(start), 'end_s': float(end),
                                      'source': source, 'scheduled': True}
                seen.add(cid)
            except ValueError:
                continue
        for cid in [c for c, v in self.closures.items() if v.get('scheduled')
                    and c not in seen]:  # lifted by the bridge
            del self.closures[cid]

    def add_closure(self, incident_id: str, link_id: str, start_s: float, duration_s: float):
        """A closure this dashboard's operator injected (accepted by the service)."""
        with self.lock:
            self.closures[incident_id] = {'incident_id': incident_id, 'link_id': link_id,
                                          'start_s': float(start_s),
                                          'end_s': float(start_s) + float(duration_s),
                                          'source': 'operator'}
            self._changed()

    def on_clock(self, sim_s: float):
        with self.lock:
            first = self.sim_time_s is None
            self.sim_time_s = float(sim_s)
            if first or int(sim_s) % 60 == 0:
                self._changed()
            else:
                self.last_message = self.clock()

    # -- what the operator may command -------------------------------------------------------
    def deciding_step(self) -> int:
        """The step a camera command belongs to: the one after the newest observed step (in
        lockstep the bridge refuses any other)."""
        with self.lock:
            steps = list(self.obs_wall) + ([self.truth_step] if self.truth_step is not None
                                           else [])
            return max(steps) + 1 if steps else 0

    # -- output ------------------------------------------------------------------------------
    def closure_list(self) -> List[Dict]:
        """The closures known, by start, each with ``active`` (at the simulated time)."""
        with self.lock:
            sim = self.sim_time_s
            return [dict(c, active=sim is not None and c['start_s'] <= sim < c['end_s'])
                    for c in sorted(self.closures.values(), key=lambda c: c['start_s'])]

    def network(self) -> Optional[Dict]:
        with self.lock:
            return self._net_json

    def snapshot(self, with_network: bool = True) -> Dict:
        """Everything the page shows (``/api/state``); ``with_network`` False leaves the
        drawing out (the page has it from its 'network' event)."""
        with self.lock:
            now = self.clock()
            age = None if self.last_message is None else now - self.last_message
            sim = self.sim_time_s
            closures = self.closure_list()
            lat = sorted(self.latency_ms)
            hourly = [{'hour': h, 'steps': v['n'], 'obs_mape': round(v['obs'] / v['n'], 4),
                       'fusion_mape': round(v['fusion'] / v['n'], 4)}
                      for h, v in sorted(self.hours.items()) if v['n']]
            out = {
                'version': self.version,
                'network_version': self.network_version,
                'waiting_for_network': None if self.net is not None else
                round(now - self.started, 1),
                'fused': self.fused,
                'fused_step': None if self.fused is None else self.fused['step'],
                'truth_step': self.truth_step,
                'cameras': self.cameras,
                'route': self.route,
                'closures': closures,
                'hourly': hourly,
                'latency_ms': {'last': _num(self.latency_ms[-1] if lat else float('nan'), 1),
                               'median': _num(lat[len(lat) // 2] if lat else float('nan'), 1),
                               'samples': len(lat)},
                'diagnostics': {k: {'level': v['level'] if now - v['wall'] <= 10.0
                                    else 'STALE', 'message': v['message'],
                                    'rejected_total': v['rejected_total'],
                                    'age_s': round(now - v['wall'], 1)}
                                for k, v in sorted(self.diagnostics.items())},
                'clock': {'sim_s': sim, 'wall': now},
                'last_message_age_s': None if age is None else round(age, 1),
                'stale': age is None or age > self.stale_after_s,
                'counts': dict(self.counts),
            }
            if with_network:
                out['network'] = self._net_json
            return out
