"""PiCOL: predictive correlated online learning for pan-tilt cameras (pure Python + numpy).

Each camera i keeps a policy pi^i over its orientations and, after every step t, applies the
paper's correlated exponential weight with EXP3 exploration (Eq. co-ew, exp3)::

    pi_{t+1}(a) = (1 - eps) * pi_t(a) exp(-gamma L(a, a_t^-i; s^f_t)) / Z + eps / |A^i|

where a_t^-i is what the other cameras covered at step t and s^f_t the fused state. All three
tasks' losses are "the share of a weight vector w_t the joint action leaves uncovered"::

    L(a; w) = sum_l w_l (1 - a_l) / sum_l w_l

- network (maximum flow capture): w = fused volumes (Eq. network-loss);
- link (change-point detection): w = |delta|, the relative change of the fused volume from the
  previous step (Eq. link-loss);
- route: w = fused travel times on the links of the origin-destination subgraph G_od. The paper
  writes <a, s> with a the chosen path; for a camera's action that would reward watching short,
  empty links, so we weight the candidate paths' links by their travel time instead: cameras are
  pushed to keep the slow (uncertain, incident-prone) links of the trip observed.

``LookAhead`` (beyond the paper; the paper's PiCOL stays the faithful baseline) keeps the same
correlated exponential weights but scores each orientation by what it will capture or reveal at
t + 1: the loss weights come from each link's *expected* state at t + 1 — for a link observed
now, a running mean of its counts (one minute's count is Poisson noise: ±2 vehicles of 5), for
one not observed, the forecast it was fused with (the predictor's forecast for the block that
holds t + 1 in four steps of five) — times (1 + bonus * staleness), staleness growing from 0
when the link was seen this step to 1 after ``STALE_STEPS`` unobserved steps: the value of
looking at a link whose estimate is oldest, hence least certain.

Policies decide step t + 1 from the feedback of step t. The first ``warmup_steps`` steps are
uniformly random (the paper's one-hour warm-up); every draw comes from the camera's own seeded
generator. ``forget`` > 0 (beyond the paper) discounts old log-weights so a policy can recover
an orientation it had written off when traffic changes; 0 is the faithful PiCOL.
"""

from dataclasses import dataclass
import itertools
from typing import Dict, Optional, Tuple

import numpy as np
from ttcx_core.metrics import uncovered_share

TASKS = ('network', 'route', 'link')


@dataclass
class Feedback:
    """What a camera's controller knows after step ``step``."""

    step: int
    volumes: np.ndarray  # [links] fused volumes, veh/h
    travel_times: np.ndarray  # [links] fused travel times, s
    others: np.ndarray  # [links] bool: covered by the other cameras at this step
    observed: Optional[np.ndarray] = None  # [links] bool: measured at this step (None: unknown)


# -- losses ----------------------------------------------------------------------------------

class NetworkLoss:
    name = 'network'

    def weights(self, fb: Feedback) -> np.ndarray:
        return np.nan_to_num(np.asarray(fb.volumes, dtype=np.float64), nan=0.0).clip(min=0.0)

    def state_dict(self) -> Dict:
        return {}

    def load_state_dict(self, state: Dict) -> None:
        pass


class LinkLoss:
    """w = |s_t - s_{t-1}| / max(s_{t-1}, floor): the relative change (floor keeps it finite on
    a link that was empty)."""

    name = 'link'

    def __init__(self, floor: float = 60.0):
        self.floor = floor
        self.prev: Optional[np.ndarray] = None

    def weights(self, fb: Feedback) -> np.ndarray:
        s = np.nan_to_num(np.asarray(fb.volumes, dtype=np.float64), nan=0.0).clip(min=0.0)
        prev, self.prev = self.prev, s
        if prev is None:
            return np.zeros_like(s)
        return np.abs(s - prev) / np.maximum(prev, self.floor)

    def state_dict(self) -> Dict:
        return {'prev': None if self.prev is None else self.prev.tolist()}

    def load_state_dict(self, state: Dict) -> None:
        prev = state.get('prev')
        self.prev = None if prev is None else np.asarray(prev, dtype=np.float64)


class RouteLoss:
    """w = fused travel time on the links of G_od (0 elsewhere)."""

    name = 'route'

    def __init__(self, od_mask: np.ndarray):
        self.od = np.asarray(od_mask, dtype=bool)

    def weights(self, fb: Feedback) -> np.ndarray:
        tt = np.asarray(fb.travel_times, dtype=np.float64)
        return np.where(self.od & np.isfinite(tt), tt, 0.0).clip(min=0.0)

    def state_dict(self) -> Dict:
        return {}

    def load_state_dict(self, state: Dict) -> None:
        pass


def od_subgraph(net, origin: str, destination: str, max_paths: int = 100_000) -> np.ndarray:
    """[links] bool: the links of G_od, the smallest subgraph holding every simple o-d path
    (boundary nodes other than o and d are ends, not ways through). Enumerated with networkx;
    past ``max_paths`` paths (large networks) it keeps the links found so far plus every link
    between nodes reachable from o and reaching d, a superset."""
    import networkx as nx
    kinds = {n.id: n.kind for n in net.nodes}
    for n in (origin, destination):
        if n not in kinds:
            raise ValueError(f'unknown node {n!r}')
    g = nx.DiGraph()
    for lk in net.links:
        if all(x in (origin, destination) or kinds[x] != 'boundary'
               for x in (lk.from_node, lk.to_node)):
            g.add_edge(lk.from_node, lk.to_node)
    if origin not in g or destination not in g or not nx.has_path(g, origin, destination):
        raise ValueError(f'no path from node {origin} to node {destination}')
    on = set()
    paths = nx.all_simple_edge_paths(g, origin, destination)
    for path in itertools.islice(paths, max_paths):
        on.update(path)
    if next(paths, None) is not None:  # too many paths: a superset by reachability
        fwd = nx.descendants(g, origin) | {origin}
        bwd = nx.ancestors(g, destination) | {destination}
        on.update((u, v) for u, v in g.edges if u in fwd and v in bwd)
    return np.array([(lk.from_node, lk.to_node) in on for lk in net.links])


def make_loss(task: str, net=None, origin: str = '', destination: str = ''):
    if task == 'network':
        return NetworkLoss()
    if task == 'link':
        return LinkLoss()
    if task == 'route':
        if net is None or not origin or not destination:
            raise ValueError('task route needs the network, an origin and a destination node')
        return RouteLoss(od_subgraph(net, origin, destination))
    raise ValueError(f'unknown task {task!r}; known: {", ".join(TASKS)}')


def draw(rng: np.random.Generator, probs: np.ndarray) -> int:
    """One orientation from ``probs`` (one uniform draw)."""
    c = np.cumsum(probs)
    return int(min(np.searchsorted(c, rng.random() * c[-1], side='right'), len(probs) - 1))


# -- the PiCOL policy -----------------------------------------------------------------------

class PiCOL:
    """One camera's PiCOL controller (correlated exponential weights + EXP3 exploration)."""

    name = 'picol'
    needs_others = True

    def __init__(self, masks: np.ndarray, loss, rng: np.random.Generator, gamma: float = 1.0,
                 epsilon: float = 0.0, warmup_steps: int = 60, forget: float = 0.0):
        if not (gamma > 0 and 0 <= epsilon <= 1 and 0 <= forget < 1 and warmup_steps >= 1):
            raise ValueError('need gamma > 0, 0 <= epsilon <= 1, 0 <= forget < 1, '
                             'warmup_steps >= 1')
        self.masks = np.asarray(masks, dtype=bool)
        self.k = len(self.masks)
        self.loss = loss
        self.rng = rng
        self.gamma, self.epsilon, self.forget = float(gamma), float(epsilon), float(forget)
        self.warmup_steps = int(warmup_steps)
        self.log_pi = np.full(self.k, -np.log(self.k))
        self.last_losses = np.zeros(self.k)
        self.updates = 0

    @property
    def probabilities(self) -> np.ndarray:
        return np.exp(self.log_pi)

    def update(self, w: np.ndarray, others: np.ndarray) -> None:
        """pi_{t+1} from pi_t and the step's weights (Eq. exp3), in the log domain so that a
        policy that has converged never underflows."""
        losses = uncovered_share(self.masks | others, w)
        lp = (1.0 - self.forget) * self.log_pi - self.gamma * losses
        lp -= _logsumexp(lp)
        if self.epsilon > 0:
            lp = np.log((1.0 - self.epsilon) * np.exp(lp) + self.epsilon / self.k)
        self.log_pi = lp
        self.last_losses = losses
        self.updates += 1

    def weights(self, fb: Feedback) -> np.ndarray:
        """The loss weights of a step's feedback (called every step: the link loss tracks the
        previous state)."""
        return self.loss.weights(fb)

    def decide(self, step: int, fb: Optional[Feedback]) -> Tuple[int, np.ndarray]:
        """The orientation for ``step`` from the feedback of step - 1 (None: none yet)."""
        if fb is not None:
            w = self.weights(fb)
            if step >= self.warmup_steps:
                self.update(w, np.asarray(fb.others, dtype=bool))
        if step < self.warmup_steps:
            return int(self.rng.integers(self.k)), np.full(self.k, 1.0 / self.k)
        p = self.probabilities
        p = p / p.sum()
        return draw(self.rng, p), p

    def state_dict(self) -> Dict:
        return {'log_pi': self.log_pi.tolist(), 'updates': self.updates,
                'rng': self.rng.bit_generator.state, 'loss': self.loss.state_dict()}

    def load_state_dict(self, state: Dict) -> None:
        log_pi = np.asarray(state['log_pi'], dtype=np.float64)
        if log_pi.shape != (self.k,) or not np.all(np.isfinite(log_pi) | (log_pi == -np.inf)):
            raise ValueError(f'log_pi must be {self.k} finite numbers')
        if abs(np.exp(log_pi).sum() - 1.0) > 1e-6:
            raise ValueError('policy probabilities do not sum to 1')
        self.rng.bit_generator.state = state['rng']
        self.loss.load_state_dict(state.get('loss', {}))
        self.log_pi = log_pi
        self.updates = int(state.get('updates', 0))


class LookAhead(PiCOL):
    """PiCOL on the expected state of the next step, with a bonus for stale links (module
    docstring). ``bonus`` 0: pure expected capture; ``smooth``: weight of the newest count in
    an observed link's running mean."""

    name = 'lookahead'
    STALE_STEPS = 20  # a round-robin tour of four orientations held five steps each

    def __init__(self, masks: np.ndarray, loss, rng: np.random.Generator, gamma: float = 1.0,
                 epsilon: float = 0.0, warmup_steps: int = 60, forget: float = 0.0,
                 bonus: float = 0.0, smooth: float = 0.3):
        super().__init__(masks, loss, rng, gamma, epsilon, warmup_steps, forget)
        if not (bonus >= 0 and 0 < smooth <= 1):
            raise ValueError('need bonus >= 0 and 0 < smooth <= 1')
        self.bonus, self.smooth = float(bonus), float(smooth)
        self.est: Optional[np.ndarray] = None  # [links] expected volume at the next step
        self.age: Optional[np.ndarray] = None  # [links] steps since last observed

    def expected(self, fb: Feedback) -> Feedback:
        """The feedback with each link's expected next-step volume in place of this step's."""
        s = np.nan_to_num(np.asarray(fb.volumes, dtype=np.float64), nan=0.0).clip(min=0.0)
        seen = np.ones(len(s), dtype=bool) if fb.observed is None else \
            np.asarray(fb.observed, dtype=bool)
        if self.est is None:
            self.est, self.age = s.copy(), np.where(seen, 0, self.STALE_STEPS).astype(np.int64)
        else:
            self.est = np.where(seen, (1.0 - self.smooth) * self.est + self.smooth * s, s)
            self.age = np.where(seen, 0, np.minimum(self.age + 1, self.STALE_STEPS))
        return Feedback(fb.step, self.est.copy(), fb.travel_times, fb.others, fb.observed)

    def weights(self, fb: Feedback) -> np.ndarray:
        w = self.loss.weights(self.expected(fb))
        return w * (1.0 + self.bonus * self.age / self.STALE_STEPS)

    def state_dict(self) -> Dict:
        state = super().state_dict()
        state['expected'] = None if self.est is None else self.est.tolist()
        state['age'] = None if self.age is None else self.age.tolist()
        return state

    def load_state_dict(self, state: Dict) -> None:
        est, age = state.get('expected'), state.get('age')
        if (est is None) != (age is None):
            raise ValueError('expected and age must both be given or both be null')
        if est is not None:
            est = np.asarray(est, dtype=np.float64)
            age = np.asarray(age, dtype=np.int64)
            n = len(self.masks[0])
            if est.shape != (n,) or age.shape != (n,) or not np.all(np.isfinite(est)) or \
                    np.any(age < 0):
                raise ValueError(f'expected and age must be {n} finite numbers (age >= 0)')
        super().load_state_dict(state)
        self.est, self.age = est, age


class Greedy:
    """Best response on the fused state: the orientation with the least loss given what the
    others covered at the last step (ties: lowest index). Deterministic; no exploration."""

    name = 'greedy'
    needs_others = True

    def __init__(self, masks: np.ndarray, loss, rng: np.random.Generator, initial: int = 0):
        self.masks = np.asarray(masks, dtype=bool)
        self.loss = loss
        self.rng = rng
        self.current = initial

    def decide(self, step: int, fb: Optional[Feedback]) -> Tuple[int, np.ndarray]:
        if fb is not None:
            losses = uncovered_share(self.masks | np.asarray(fb.others, dtype=bool),
                                     self.loss.weights(fb))
            self.current = int(np.argmin(losses))
        p = np.zeros(len(self.masks))
        p[self.current] = 1.0
        return self.current, p

    def state_dict(self) -> Dict:
        return {'current': self.current, 'rng': self.rng.bit_generator.state,
                'loss': self.loss.state_dict()}

    def load_state_dict(self, state: Dict) -> None:
        cur = int(state['current'])
        if not 0 <= cur < len(self.masks):
            raise ValueError(f'current orientation {cur} out of range')
        self.current = cur
        self.rng.bit_generator.state = state['rng']
        self.loss.load_state_dict(state.get('loss', {}))


def _logsumexp(x: np.ndarray) -> float:
    m = float(np.max(x))
    return m + float(np.log(np.exp(x - m).sum()))
