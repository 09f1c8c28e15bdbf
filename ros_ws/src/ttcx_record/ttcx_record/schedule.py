"""Replay timing (no rclpy): when each recorded message goes out, scaled by ``rate``, from
``start_offset_s`` into the bag, looping if asked.

Bag time t (receive time, ns) plays at wall offset ``(t - t_start) / rate`` after the start, with
``t_start = t_first + start_offset_s``. A loop restarts at the first played message after one
bag span (``(t_last - t_start) / rate``, at least ``min_loop_s``). Latched topics (the network
description) recorded before ``t_start`` are not skipped: their latest message goes out first
(the ``prelude``), so nodes started on a replayed day still get the network.
"""

from dataclasses import dataclass
import math
from typing import Iterator, List, Sequence, Tuple


@dataclass(frozen=True)
class ReplaySpec:
    rate: float = 1.0  # bag seconds per wall second
    start_offset_s: float = 0.0  # skip this much of the bag (bag seconds)
    loop: bool = False
    min_loop_s: float = 0.001  # wall seconds a loop takes at least (a one-message bag)

    def check(self):
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f'rate must be a finite number > 0, not {self.rate}')
        if not (math.isfinite(self.start_offset_s) and self.start_offset_s >= 0):
            raise ValueError(f'start_offset_s must be >= 0, not {self.start_offset_s}')


class ReplaySchedule:
    """:param stamps_ns: receive time of each message, in bag order (non-decreasing)
    :param topics: each message's topic
    :param latched: topics whose latest message before the start is published first
    """

    def __init__(self, stamps_ns: Sequence[int], topics: Sequence[str], spec: ReplaySpec,
                 latched: Sequence[str] = ()):
        spec.check()
        if len(stamps_ns) != len(topics):
            raise ValueError('one topic per stamp')
        if any(b < a for a, b in zip(stamps_ns, stamps_ns[1:])):
            raise ValueError('stamps must be in non-decreasing order (bag order)')
        self.spec = spec
        self.stamps = list(stamps_ns)
        if not self.stamps:
            self.t_start, self.played, self.prelude = 0, [], []
            self.span_wall_s = 0.0
            return
        self.t_start = self.stamps[0] + int(round(spec.start_offset_s * 1e9))
        if self.t_start > self.stamps[-1]:
            raise ValueError(f'start_offset_s {spec.start_offset_s} is past the end of the bag '
                             f'({(self.stamps[-1] - self.stamps[0]) / 1e9:.3f} s)')
        self.played = [i for i, t in enumerate(self.stamps) if t >= self.t_start]
        last_before = {}
        for i, (t, topic) in enumerate(zip(self.stamps, topics)):
            if t < self.t_start and topic in latched:
                last_before[topic] = i
        self.prelude = sorted(last_before.values())
        self.span_wall_s = max((self.stamps[-1] - self.t_start) / 1e9 / spec.rate,
                               spec.min_loop_s)

    def wall_offset(self, index: int, loop_no: int = 0) -> float:
        """Seconds after the start at which message ``index`` goes out in loop ``loop_no``."""
        return loop_no * self.span_wall_s + (self.stamps[index] - self.t_start) / 1e9 / \
            self.spec.rate

    def bag_time_ns(self, wall_elapsed_s: float) -> int:
        """The bag time being played ``wall_elapsed_s`` after the start (for a synthetic
        /clock), wrapped into the bag span when looping."""
        if self.spec.loop and self.span_wall_s > 0:
            wall_elapsed_s = math.fmod(wall_elapsed_s, self.span_wall_s)
        return self.t_start + int(round(wall_elapsed_s * self.spec.rate * 1e9))

    def events(self) -> Iterator[Tuple[float, int, int]]:
        """(wall offset [s], message index, loop number) in play order; endless when looping."""
        loop_no = 0
        while self.played:
            for i in self.played:
                yield self.wall_offset(i, loop_no), i, loop_no
            if not self.spec.loop:
                return
            loop_no += 1


def plan(stamps_ns: Sequence[int], topics: Sequence[str], spec: ReplaySpec,
         latched: Sequence[str] = (), loops: int = 1) -> List[Tuple[float, int]]:
    """The first ``loops`` passes of a schedule as (wall offset, index), prelude at 0."""
    s = ReplaySchedule(stamps_ns, topics, spec, latched)
    out = [(0.0, i) for i in s.prelude]
    for off, i, k in s.events():
        if k >= loops:
            break
        out.append((off, i))
    return out
