"""Route planning on link travel times (pure Python): the fastest path between two nodes, and a
trip that re-plans at every node it reaches (the paper's route-level experiment).

The planner runs Dijkstra on the network's links (boundary nodes other than the origin and the
destination are never passed through; a link with a non-finite travel time, e.g. a closed one
in the ground truth, is impassable). Ties break on node ids, so a plan is reproducible.

Predictive planning (``plan`` with a ``TravelTimeProfile``): a time-dependent Dijkstra on the
predictor's K-step travel-time forecast; each link costs its predicted travel time in the
forecast block in which the vehicle will enter it (the fused state in the block under way, the
last forecast block beyond the horizon, the fused state where the forecast has no finite value).
Labels are earliest arrival times, so the plan is exact when a later entry never arrives
earlier (FIFO), which holds for block-wise travel times that change by less than a block length.

A ``Trip`` is stepped with the link state of each control step: a vehicle that reaches a node
during the next step is routed on the latest state and moves along the first link of its plan in
that link's true travel time (the estimate when no truth is given). A vehicle facing an
impassable first link waits at the node for a step and re-plans.
"""

from dataclasses import dataclass, field, replace
import heapq
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np


@dataclass(frozen=True)
class Route:
    origin: str
    destination: str
    reachable: bool
    node_ids: Tuple[str, ...] = ()
    link_ids: Tuple[str, ...] = ()
    link_travel_times: Tuple[float, ...] = ()

    @property
    def eta_s(self) -> float:
        return float(sum(self.link_travel_times)) if self.reachable else math.nan

    def text(self) -> str:
        """``12-6-4-2-1-8``; ``' > '`` between the nodes where an id holds a ``-`` itself (an
        OSM-made junction such as ``2084-A``), so the route reads back one way only."""
        if not self.reachable:
            return 'unreachable'
        return (' > ' if any('-' in n for n in self.node_ids) else '-').join(self.node_ids)


@dataclass(frozen=True)
class TravelTimeProfile:
    """Predicted travel times per forecast block: ``forecast`` [K, links] s, block k covering
    [k * block_s, (k + 1) * block_s) after the start of the block under way; ``elapsed_s`` of
    that block have passed now. Block 0 (under way) uses the fused (observed) travel times."""

    forecast: np.ndarray
    block_s: float
    elapsed_s: float = 0.0

    def __post_init__(self):
        fc = np.asarray(self.forecast, dtype=np.float64)
        if fc.ndim != 2 or fc.shape[0] < 1:
            raise ValueError(f'forecast must be [K >= 1, links], got {fc.shape}')
        if not (math.isfinite(self.block_s) and self.block_s > 0):
            raise ValueError(f'block_s must be > 0, got {self.block_s}')
        if not (math.isfinite(self.elapsed_s) and self.elapsed_s >= 0):
            raise ValueError(f'elapsed_s must be >= 0, got {self.elapsed_s}')
        object.__setattr__(self, 'forecast', fc)

    def block(self, after_s: float) -> int:
        """The forecast block a link entered ``after_s`` from now falls in."""
        return int((self.elapsed_s + after_s) // self.block_s)

    def cost(self, i: int, after_s: float, now: np.ndarray) -> float:
        """Travel time of link ``i`` entered ``after_s`` from now; ``now``: fused [links]."""
        b = self.block(after_s)
        if b <= 0:
            return float(now[i])
        w = float(self.forecast[min(b, len(self.forecast) - 1), i])
        return w if math.isfinite(w) and w >= 0 else float(now[i])


class RoutePlanner:

    def __init__(self, net):
        self.net = net
        self.nodes = {n.id: n for n in net.nodes}
        self.out: Dict[str, List[Tuple[int, str]]] = {}
        for i, lk in enumerate(net.links):
            self.out.setdefault(lk.from_node, []).append((i, lk.to_node))

    def check(self, origin: str, destination: str) -> str:
        """'' when both nodes exist, else why not."""
        for what, n in (('origin', origin), ('destination', destination)):
            if n not in self.nodes:
                return f'unknown {what} node {n!r} (nodes: {", ".join(sorted(self.nodes))})'
        return ''

    def plan(self, origin: str, destination: str, travel_times: Sequence[float],
             profile: Optional[TravelTimeProfile] = None) -> Route:
        """The fastest route on ``travel_times`` [links] (the fused state); with ``profile``,
        on the predicted travel time of each link when the vehicle enters it."""
        why = self.check(origin, destination)
        if why:
            raise ValueError(why)
        tt = np.asarray(travel_times, dtype=np.float64)
        if profile is not None and profile.forecast.shape[1] != len(tt):
            raise ValueError(f'forecast has {profile.forecast.shape[1]} links, the state '
                             f'{len(tt)}')
        used: Dict[int, float] = {}  # link -> the travel time its best label used
        best = {origin: 0.0}
        prev: Dict[str, Tuple[str, int]] = {}
        heap = [(0.0, origin)]
        done = set()
        while heap:
            cost, u = heapq.heappop(heap)
            if u in done:
                continue
            done.add(u)
            if u == destination:
                break
            if u != origin and self.nodes[u].kind == 'boundary':
                continue  # a boundary node is an end, not a way through
            for i, v in self.out.get(u, []):
                w = tt[i] if profile is None else profile.cost(i, cost, tt)
                if not math.isfinite(w) or w < 0:
                    continue
                c = cost + w
                if c < best.get(v, math.inf):
                    best[v] = c
                    prev[v] = (u, i)
                    used[i] = w
                    heapq.heappush(heap, (c, v))
        if destination not in done:
            return Route(origin, destination, False)
        nodes, links = [destination], []
        while nodes[-1] != origin:
            u, i = prev[nodes[-1]]
            nodes.append(u)
            links.append(i)
        nodes.reverse()
        links.reverse()
        return Route(origin, destination, True, tuple(nodes),
                     tuple(self.net.links[i].id for i in links),
                     tuple(float(used[i]) for i in links))


@dataclass
class Leg:
    step: int  # the control step whose state planned it
    node: str  # where the vehicle is
    at_s: float  # when it is there (simulation time)
    route: Route
    waited: bool = False  # the first link was impassable: the vehicle waits a step


@dataclass
class Trip:
    planner: RoutePlanner
    origin: str
    destination: str
    start_s: float  # simulation time the vehicle is at the origin
    step_s: float
    node: str = ''
    at_s: float = 0.0
    legs: List[Leg] = field(default_factory=list)
    arrived_s: Optional[float] = None

    def __post_init__(self):
        why = self.planner.check(self.origin, self.destination)
        if why:
            raise ValueError(why)
        self.node, self.at_s = self.origin, self.start_s
        self.index = self.planner.net.link_index()

    @property
    def done(self) -> bool:
        return self.arrived_s is not None

    def on_state(self, step: int, end_s: float, estimate: Sequence[float],
                 truth: Optional[Sequence[float]] = None,
                 profile: Optional[TravelTimeProfile] = None) -> List[Leg]:
        """The link state of ``step`` (known at ``end_s``): route every node the vehicle reaches
        before the next state; with ``profile`` (its ``elapsed_s`` at ``end_s``) on the predicted
        travel times at the time each link is reached. :return: the new legs."""
        new = []
        moving_tt = np.asarray(truth if truth is not None else estimate, dtype=np.float64)
        while not self.done and self.at_s < end_s + self.step_s:
            at = self.at_s
            if self.node == self.destination:
                self.arrived_s = self.at_s
                break
            here = None if profile is None else replace(
                profile, elapsed_s=max(0.0, profile.elapsed_s + at - end_s))
            route = self.planner.plan(self.node, self.destination, estimate, here)
            leg = Leg(step, self.node, at, route)
            new.append(leg)
            self.legs.append(leg)
            if not route.reachable:
                self.at_s = at + self.step_s  # nowhere to go now: ask again next step
                leg.waited = True
                break
            first = self.index[route.link_ids[0]]
            tt = moving_tt[first]
            if not math.isfinite(tt):
                self.at_s = at + self.step_s
                leg.waited = True
                break
            self.at_s = at + max(float(tt), 1e-3)
            self.node = self.planner.net.links[first].to_node
        if not self.done and self.node == self.destination:
            self.arrived_s = self.at_s
        return new

    def table(self) -> List[Dict]:
        """One row per leg: node, time, route, ETA, and the time the vehicle really took from
        there (when it arrived)."""
        rows = []
        for leg in self.legs:
            took = (self.arrived_s - leg.at_s) if self.done else math.nan
            rows.append({'node': leg.node, 'step': leg.step, 'at_min': leg.at_s / 60.0,
                         'route': leg.route.text(), 'eta_s': leg.route.eta_s,
                         'actual_s': took, 'waited': leg.waited})
        return rows


def drive(planner: RoutePlanner, origin: str, destination: str, start_s: float,
          step_s: float, end_times: Sequence[float], estimates: np.ndarray,
          truth: np.ndarray,
          profiles: Optional[Sequence[Optional[TravelTimeProfile]]] = None) -> Trip:
    """Run a trip through recorded per-step states (arrays [steps, links]); ``profiles``: per
    step the travel-time forecast in use (None: plan on the state alone)."""
    trip = Trip(planner, origin, destination, start_s, step_s)
    for j, end_s in enumerate(end_times):
        if end_s + step_s <= start_s:
            continue
        trip.on_state(j, end_s, estimates[j], truth[j],
                      None if profiles is None else profiles[j])
        if trip.done:
            break
    return trip
