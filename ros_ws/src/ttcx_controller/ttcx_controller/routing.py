"""Route planning on link travel times (pure Python): the fastest path between two nodes, and a
trip that re-plans at every node it reaches (the paper's route-level experiment).

The planner runs Dijkstra on the network's links (boundary nodes other than the origin and the
destination are never passed through; a link with a non-finite travel time, e.g. a closed one
in the ground truth, is impassable). Ties break on node ids, so a plan is reproducible.

A ``Trip`` is stepped with the link state of each control step: a vehicle that reaches a node
during the next step is routed on the latest state and moves along the first link of its plan in
that link's true travel time (the estimate when no truth is given). A vehicle facing an
impassable first link waits at the node for a step and re-plans.
"""

from dataclasses import dataclass, field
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
        return '-'.join(self.node_ids) if self.reachable else 'unreachable'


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

    def plan(self, origin: str, destination: str, travel_times: Sequence[float]) -> Route:
        why = self.check(origin, destination)
        if why:
            raise ValueError(why)
        tt = np.asarray(travel_times, dtype=np.float64)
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
                w = tt[i]
                if not math.isfinite(w) or w < 0:
                    continue
                c = cost + w
                if c < best.get(v, math.inf):
                    best[v] = c
                    prev[v] = (u, i)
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
                     tuple(float(tt[i]) for i in links))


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
                 truth: Optional[Sequence[float]] = None) -> List[Leg]:
        """The link state of ``step`` (known at ``end_s``): route every node the vehicle reaches
        before the next state. :return: the new legs (one recommendation each)."""
        new = []
        moving_tt = np.asarray(truth if truth is not None else estimate, dtype=np.float64)
        while not self.done and self.at_s < end_s + self.step_s:
            at = self.at_s
            if self.node == self.destination:
                self.arrived_s = self.at_s
                break
            route = self.planner.plan(self.node, self.destination, estimate)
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
          truth: np.ndarray) -> Trip:
    """Run a trip through recorded per-step states (arrays [steps, links])."""
    trip = Trip(planner, origin, destination, start_s, step_s)
    for j, end_s in enumerate(end_times):
        if end_s + step_s <= start_s:
            continue
        trip.on_state(j, end_s, estimates[j], truth[j])
        if trip.done:
            break
    return trip
