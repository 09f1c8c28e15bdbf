"""Camera policies on one interface (pure Python, no rclpy): the baselines here, PiCOL and greedy
in ``picol``; ``make_policy`` builds any of them.

A policy owns its camera's random generator (``numpy.random.Generator``, injected), so a run is
reproducible from its seed. ``decide(step, feedback)`` returns the orientation index for that
step and the probability of every orientation under the policy at that step; ``feedback`` is
what was learnt at step - 1 (``picol.Feedback``, None before the first step); the baselines
ignore it. ``state_dict()`` / ``load_state_dict()`` persist a policy (the controller node resumes
from them after a restart).
"""

from dataclasses import dataclass
from typing import Tuple
import zlib

import numpy as np

POLICIES = ('picol', 'static', 'round_robin', 'uniform', 'greedy', 'lookahead')
LEARNING = ('picol', 'greedy', 'lookahead')  # the policies that need masks and a task loss


def camera_rng(seed: int, camera_id: str) -> np.random.Generator:
    """The camera's own generator: one seed for the run, a distinct stream per camera."""
    return np.random.default_rng([int(seed), zlib.crc32(camera_id.encode())])


@dataclass(frozen=True)
class PolicyConfig:
    """What a baseline needs to know about its camera."""

    num_orientations: int
    static_orientation: int = 0  # for 'static'
    dwell_steps: int = 5  # for 'round_robin': steps held before moving to the next orientation
    gamma: float = 1.0  # picol: learning rate (paper: 1)
    epsilon: float = 0.0  # picol: exploration (paper: 0 network, 0.3 route and link)
    warmup_steps: int = 60  # picol: uniformly random steps first (paper: one hour)
    forget: float = 0.0  # picol: discount of old log-weights (0 = the paper's PiCOL)
    bonus: float = 0.0  # lookahead: weight of a link's staleness (0 = expected capture only)

    def __post_init__(self):
        if self.num_orientations < 1:
            raise ValueError(f'num_orientations must be >= 1, got {self.num_orientations}')
        if not 0 <= self.static_orientation < self.num_orientations:
            raise ValueError(f'static_orientation {self.static_orientation} out of range '
                             f'0..{self.num_orientations - 1}')
        if self.dwell_steps < 1:
            raise ValueError(f'dwell_steps must be >= 1, got {self.dwell_steps}')
        if not self.gamma > 0:
            raise ValueError(f'gamma must be > 0, got {self.gamma}')
        if not 0 <= self.epsilon <= 1:
            raise ValueError(f'epsilon must be in [0, 1], got {self.epsilon}')
        if not 0 <= self.forget < 1:
            raise ValueError(f'forget must be in [0, 1), got {self.forget}')
        if self.warmup_steps < 1:
            raise ValueError(f'warmup_steps must be >= 1, got {self.warmup_steps}')
        if not self.bonus >= 0:
            raise ValueError(f'bonus must be >= 0, got {self.bonus}')


class _Stateless:
    """Baselines keep nothing but their generator."""

    needs_others = False

    def state_dict(self):
        rng = getattr(self, 'rng', None)
        return {'rng': rng.bit_generator.state} if rng is not None else {}

    def load_state_dict(self, state):
        if getattr(self, 'rng', None) is not None and 'rng' in state:
            self.rng.bit_generator.state = state['rng']


class StaticPolicy(_Stateless):
    """A fixed orientation: what most traffic centres run today."""

    name = 'static'

    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        self.config = config

    def decide(self, step: int, feedback=None) -> Tuple[int, np.ndarray]:
        p = np.zeros(self.config.num_orientations)
        p[self.config.static_orientation] = 1.0
        return self.config.static_orientation, p


class RoundRobinPolicy(_Stateless):
    """A patrol tour: each orientation in turn for ``dwell_steps`` steps (commercial PTZ tours)."""

    name = 'round_robin'

    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        self.config = config

    def decide(self, step: int, feedback=None) -> Tuple[int, np.ndarray]:
        k = (step // self.config.dwell_steps) % self.config.num_orientations
        p = np.zeros(self.config.num_orientations)
        p[k] = 1.0
        return int(k), p


class UniformPolicy(_Stateless):
    """An orientation drawn uniformly at random each step (the paper's warm-up policy)."""

    name = 'uniform'

    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng

    def decide(self, step: int, feedback=None) -> Tuple[int, np.ndarray]:
        n = self.config.num_orientations
        p = np.full(n, 1.0 / n)
        return int(self.rng.integers(n)), p


_CLASSES = {c.name: c for c in (StaticPolicy, RoundRobinPolicy, UniformPolicy)}


def make_policy(name: str, config: PolicyConfig, rng: np.random.Generator, masks=None,
                loss=None):
    """Any policy by name. ``picol`` and ``greedy`` also need the camera's orientation masks
    (``picol.orientation_masks``) and a task loss (``picol.make_loss``); so does ``lookahead``."""
    from .picol import Greedy, LookAhead, PiCOL
    if name in LEARNING:
        if masks is None or loss is None:
            raise ValueError(f'policy {name} needs the orientation masks and a task loss')
        if name == 'greedy':
            return Greedy(masks, loss, rng, config.static_orientation)
        if name == 'lookahead':
            return LookAhead(masks, loss, rng, config.gamma, config.epsilon,
                             config.warmup_steps, config.forget, config.bonus)
        return PiCOL(masks, loss, rng, config.gamma, config.epsilon, config.warmup_steps,
                     config.forget)
    try:
        cls = _CLASSES[name]
    except KeyError:
        raise ValueError(f'unknown policy {name!r}; known: {", ".join(POLICIES)}') from None
    return cls(config, rng)
