"""Fusion of partial observations with a forecast, and observation validation (no rclpy).

The paper's fused state is s^f = s^c + s_hat * (1 - a): the observed value where a camera covers
the link (a = 1), the forecast elsewhere.
"""

from collections import Counter
from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from ttcx_core.validate import observation_values_cause

OBSERVED, PREDICTED, FUSED, UNKNOWN = 0, 1, 2, 3  # LinkState.STATUS_* values


def fuse(observed: np.ndarray, mask: np.ndarray, forecast: np.ndarray) -> Tuple[np.ndarray,
                                                                               np.ndarray]:
    """s^f = s^c + s_hat * (1 - a).

    :param observed: [links] observed values s^c (anything where ``mask`` is 0)
    :param mask: [links] joint action a (1 = observed this step)
    :param forecast: [links] forecast s_hat; NaN where nothing is known
    :return: (fused [links], statuses [links] of OBSERVED / PREDICTED / UNKNOWN)
    """
    a = np.asarray(mask, dtype=bool)
    sc = np.where(a, np.asarray(observed, dtype=np.float64), 0.0)
    fused = sc + np.where(a, 0.0, np.asarray(forecast, dtype=np.float64))
    status = np.where(a, OBSERVED, np.where(np.isfinite(fused), PREDICTED, UNKNOWN))
    return fused, status.astype(np.uint8)


class PersistenceForecaster:
    """The persistence baseline: every future step equals the last known value of the link."""

    name = 'persistence'

    def __init__(self, num_links: int):
        self.last = np.full(num_links, np.nan)
        self.history_steps = 0

    def update(self, fused: np.ndarray, observed=None, minute=None, speeds=None) -> None:
        self.last = np.where(np.isfinite(fused), fused, self.last)
        self.history_steps += 1

    def forecast(self, horizon: int) -> np.ndarray:
        """:return: [horizon, links] forecast volumes."""
        return np.tile(self.last, (horizon, 1))


@dataclass
class Observation:
    """One validated observation, as plain types."""

    camera_id: str
    step: int
    slewing: bool
    volumes: Dict[int, float]  # link index -> veh/h
    speeds: Dict[int, float]  # link index -> m/s (NaN allowed: no vehicle seen)


class ObservationValidator:
    """Rejects malformed observations before they enter the history (the check is
    ``ttcx_core.validate.observation_values_cause``); counts rejections by cause."""

    def __init__(self, link_ids: Sequence[str]):
        self.index = {lid: i for i, lid in enumerate(link_ids)}
        self.rejected = Counter()

    def check(self, camera_id: str, step: int, slewing: bool, link_ids: Sequence[str],
              volumes: Sequence[float], speeds: Sequence[float],
              counts: Sequence[int]) -> Tuple[Optional[Observation], Optional[str]]:
        """:return: (observation, None) when valid, else (None, cause)."""
        cause = self._cause(link_ids, volumes, speeds, counts)
        if cause is not None:
            self.rejected[cause] += 1
            return None, cause
        return Observation(camera_id, step, slewing,
                           {self.index[lid]: float(v) for lid, v in zip(link_ids, volumes)},
                           {self.index[lid]: float(s) for lid, s in zip(link_ids, speeds)}), None

    def _cause(self, link_ids, volumes, speeds, counts) -> Optional[str]:
        return observation_values_cause(link_ids, volumes, speeds, counts, self.index) or None


def joint_observation(num_links: int, observations: Mapping[str, Observation]):
    """Combine the step's observations: :return: (values [links], mask [links])."""
    values = np.zeros(num_links)
    mask = np.zeros(num_links, dtype=bool)
    for _, obs in sorted(observations.items()):  # camera order: the same result however
        if obs.slewing:                            # the observations arrived
            continue
        for i, v in obs.volumes.items():
            values[i] = v
            mask[i] = True
    return values, mask


class StepAssembler:
    """Groups observations by control step and says when a step is complete: every expected
    camera reported, or a later step started (the missing cameras are unobserved then), or
    ``timeout_s`` passed since the step's first observation. Steps close in order."""

    def __init__(self, cameras: Sequence[str], timeout_s: float = 2.0):
        self.cameras = set(cameras)
        self.timeout_s = timeout_s
        self.open: Dict[int, Dict[str, Observation]] = {}
        self.first_seen: Dict[int, float] = {}
        self.next_step = 0  # steps below this are closed; late observations for them are dropped
        self.late = 0

    def add(self, obs: Observation, now: float):
        """:return: [(step, observations)] of the steps this observation completed."""
        if obs.step < self.next_step:
            self.late += 1
            return []
        self.open.setdefault(obs.step, {})[obs.camera_id] = obs
        self.first_seen.setdefault(obs.step, now)
        done = []
        for step in sorted(self.open):
            complete = self.cameras <= set(self.open[step])
            later = any(s > step for s in self.open)
            if complete or later:
                done.append(self._close(step))
            else:
                break
        return done

    def expire(self, now: float):
        """:return: the steps whose timeout passed (in order)."""
        done = []
        for step in sorted(self.open):
            if now - self.first_seen[step] >= self.timeout_s:
                done.append(self._close(step))
            else:
                break
        return done

    def _close(self, step: int):
        obs = self.open.pop(step)
        self.first_seen.pop(step, None)
        self.next_step = step + 1
        return step, obs


class SpeedFusion:
    """Fused speeds and travel times: the observed speed where a camera saw vehicles this step;
    elsewhere the forecast speed for this block when one is given, else the last observed speed,
    the speed limit before any; travel time = length / speed (speeds floored at ``min_speed``
    so a standing queue gives a long, finite time). A link whose last observed speed is below
    ``min_speed`` (a closed road or a standing queue as a camera saw it) keeps it until a camera
    sees it moving: a forecast does not reopen it."""

    def __init__(self, lengths_m: Sequence[float], speed_limits: Sequence[float],
                 min_speed: float = 0.5):
        self.lengths = np.asarray(lengths_m, dtype=np.float64)
        self.last = np.asarray(speed_limits, dtype=np.float64).copy()
        self.min_speed = min_speed
        self.measured = np.full(len(self.lengths), np.nan)  # this step's measured speeds

    def update(self, observations: Mapping[str, Observation],
               forecast: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
        """:param forecast: [links] forecast speeds m/s for this step's block (NaN: none)
        :return: (speeds [links] m/s, travel times [links] s) for this step; ``measured`` holds
        the speeds the cameras measured this step (NaN elsewhere)."""
        self.measured = np.full(len(self.lengths), np.nan)
        for _, obs in sorted(observations.items()):
            if obs.slewing:
                continue
            for i, v in obs.speeds.items():
                if np.isfinite(v):
                    self.last[i] = v
                    self.measured[i] = v
        speeds = self.last.copy()
        if forecast is not None:
            fc = np.asarray(forecast, dtype=np.float64)
            use = ~np.isfinite(self.measured) & np.isfinite(fc) & (self.last >= self.min_speed)
            speeds[use] = fc[use]
        return speeds, self.lengths / np.maximum(speeds, self.min_speed)

    def travel_times(self, speeds: np.ndarray) -> np.ndarray:
        """length / speed with the ``min_speed`` floor (any shape ending in [links])."""
        return self.lengths / np.maximum(np.asarray(speeds, dtype=np.float64), self.min_speed)
