"""Baseline camera policies on the common policy interface (pure Python, no rclpy).

A policy owns its camera's random generator (``numpy.random.Generator``, injected), so a run is
reproducible from its seed. ``decide(step)`` returns the orientation index for that step and the
probability of every orientation under the policy at that step.
"""

from dataclasses import dataclass
from typing import Tuple

import numpy as np

POLICIES = ('static', 'round_robin', 'uniform')


@dataclass(frozen=True)
class PolicyConfig:
    """What a baseline needs to know about its camera."""

    num_orientations: int
    static_orientation: int = 0  # for 'static'
    dwell_steps: int = 5  # for 'round_robin': steps held before moving to the next orientation

    def __post_init__(self):
        if self.num_orientations < 1:
            raise ValueError(f'num_orientations must be >= 1, got {self.num_orientations}')
        if not 0 <= self.static_orientation < self.num_orientations:
            raise ValueError(f'static_orientation {self.static_orientation} out of range '
                             f'0..{self.num_orientations - 1}')
        if self.dwell_steps < 1:
            raise ValueError(f'dwell_steps must be >= 1, got {self.dwell_steps}')


class StaticPolicy:
    """A fixed orientation: what most traffic centres run today."""

    name = 'static'

    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        self.config = config

    def decide(self, step: int) -> Tuple[int, np.ndarray]:
        p = np.zeros(self.config.num_orientations)
        p[self.config.static_orientation] = 1.0
        return self.config.static_orientation, p


class RoundRobinPolicy:
    """A patrol tour: each orientation in turn for ``dwell_steps`` steps (commercial PTZ tours)."""

    name = 'round_robin'

    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        self.config = config

    def decide(self, step: int) -> Tuple[int, np.ndarray]:
        k = (step // self.config.dwell_steps) % self.config.num_orientations
        p = np.zeros(self.config.num_orientations)
        p[k] = 1.0
        return int(k), p


class UniformPolicy:
    """An orientation drawn uniformly at random each step (the paper's warm-up policy)."""

    name = 'uniform'

    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng

    def decide(self, step: int) -> Tuple[int, np.ndarray]:
        n = self.config.num_orientations
        p = np.full(n, 1.0 / n)
        return int(self.rng.integers(n)), p


_CLASSES = {c.name: c for c in (StaticPolicy, RoundRobinPolicy, UniformPolicy)}


def make_policy(name: str, config: PolicyConfig, rng: np.random.Generator):
    try:
        cls = _CLASSES[name]
    except KeyError:
        raise ValueError(f'unknown policy {name!r}; known: {", ".join(POLICIES)}') from None
    return cls(config, rng)
