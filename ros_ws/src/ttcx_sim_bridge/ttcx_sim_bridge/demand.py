"""Travel demand for a simulated day: a 24-hour time-of-day profile with AM and PM peaks, OD flows
between boundary nodes, and day-to-day variation drawn from a seed (pure Python + numpy).

The profile is a *network inflow* in veh/h (vehicles entering at all boundary nodes); vehicles
cross several links, so the network-wide sum of link volumes is a few times larger. Flows are
written as SUMO ``<flow>`` elements with exponential headways (``period="exp(rate)"``, random
from SUMO's own ``--seed``) and origin/destination *edges*, so SUMO routes every vehicle on the
current travel times and its rerouting device steers it around closures.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Tuple
from xml.sax.saxutils import quoteattr

import numpy as np
from ttcx_core.network import Network

# Share of the peak inflow in each hour 0..23: night trough (a downtown corridor never empties),
# AM peak at 8, midday plateau, PM peak at 17. Shaped after typical urban weekday counts; not
# calibrated to Flatbush data.
HOURLY_PROFILE = (0.45, 0.38, 0.34, 0.33, 0.36, 0.48, 0.66, 0.88, 1.00, 0.90, 0.76, 0.74,
                  0.77, 0.76, 0.78, 0.86, 0.96, 1.00, 0.93, 0.80, 0.68, 0.60, 0.54, 0.49)


@dataclass(frozen=True)
class DemandConfig:
    peak_inflow: float = 2400.0  # veh/h entering the network at the peak hours (see README)
    slice_s: float = 900.0  # flows are piecewise constant over slices of this length
    day_sigma: float = 0.08  # day-to-day multiplier ~ N(1, day_sigma)
    slice_sigma: float = 0.05  # per-slice noise ~ N(1, slice_sigma)
    od_concentration: float = 40.0  # Dirichlet concentration of the day's OD shares
    origin_weights: Tuple[Tuple[str, float], ...] = ()  # (edge id, weight); default: by lanes
    destination_weights: Tuple[Tuple[str, float], ...] = ()

    def __post_init__(self):
        if not (self.peak_inflow > 0 and self.slice_s > 0 and 86400 % self.slice_s == 0):
            raise ValueError('peak_inflow must be > 0 and slice_s must divide a day')


def od_pairs(net: Network) -> List[Tuple[str, str]]:
    """Origin edge -> destination edge pairs that are connected, excluding U-turns back to the
    boundary node a vehicle came from."""
    boundary = {n.id for n in net.nodes if n.kind == 'boundary'}
    origins = [lk for lk in net.links if lk.from_node in boundary]
    dests = [lk for lk in net.links if lk.to_node in boundary]
    out_of: Dict[str, List[str]] = {}
    for lk in net.links:
        out_of.setdefault(lk.from_node, []).append(lk.to_node)
    pairs = []
    for o in origins:
        seen, stack = {o.to_node}, [o.to_node]
        while stack:
            for nxt in out_of.get(stack.pop(), []):
                if nxt not in seen and nxt not in boundary:
                    seen.add(nxt)
                    stack.append(nxt)
        for d in dests:
            if d.from_node in seen and d.to_node != o.from_node and not _u_turn(net, o, d):
                pairs.append((o.id, d.id))
    return pairs


def _u_turn(net: Network, o, d) -> bool:
    """Entering and leaving at the same node back along the road it came in on (e.g. 71-1 then
    1-70: nodes 70 and 71 are the two directions of one road). netconvert builds no turnarounds,
    so such a pair has no route."""
    if o.to_node != d.from_node:
        return False
    pos = {n.id: (n.x, n.y) for n in net.nodes}
    (ax, ay), (bx, by) = pos[o.from_node], pos[o.to_node]
    (cx, cy) = pos[d.to_node]
    back = (ax - bx, ay - by)  # from the junction back towards the origin
    out = (cx - bx, cy - by)
    norm = math.hypot(*back) * math.hypot(*out)
    return norm > 0 and (back[0] * out[0] + back[1] * out[1]) / norm > math.cos(math.radians(30))


def od_base_shares(net: Network, config: DemandConfig) -> Dict[Tuple[str, str], float]:
    links = {lk.id: lk for lk in net.links}
    pairs = od_pairs(net)
    ow = dict(config.origin_weights) or {o: float(links[o].lanes) for o, _ in pairs}
    dw = dict(config.destination_weights) or {d: float(links[d].lanes) for _, d in pairs}
    raw = {p: ow.get(p[0], 0.0) * dw.get(p[1], 0.0) for p in pairs}
    total = sum(raw.values())
    if total <= 0:
        raise ValueError('no OD pair with positive weight')
    return {p: w / total for p, w in raw.items() if w > 0}


def inflow_profile(config: DemandConfig, rng: np.random.Generator) -> np.ndarray:
    """:return: [slices] inflow in veh/h for one day, with the day's random variation."""
    n = int(86400 // config.slice_s)
    t = (np.arange(n) + 0.5) * config.slice_s / 3600.0  # slice centres [h]
    hours = np.arange(24) + 0.5
    base = np.interp(t, np.concatenate([[hours[-1] - 24], hours, [hours[0] + 24]]),
                     np.concatenate([[HOURLY_PROFILE[-1]], HOURLY_PROFILE, [HOURLY_PROFILE[0]]]))
    day = max(0.5, rng.normal(1.0, config.day_sigma))
    noise = np.clip(rng.normal(1.0, config.slice_sigma, n), 0.7, 1.3)
    return config.peak_inflow * base * day * noise


@dataclass(frozen=True)
class DayDemand:
    """One day's flows: ``flows[(o, d)]`` is [slices] veh/h."""

    slice_s: float
    flows: Dict[Tuple[str, str], np.ndarray]

    def total(self) -> np.ndarray:
        return sum(self.flows.values())


def day_demand(net: Network, seed: int, config: DemandConfig = DemandConfig()) -> DayDemand:
    rng = np.random.default_rng([int(seed), 0xD3])
    shares = od_base_shares(net, config)
    pairs = sorted(shares)
    day_shares = rng.dirichlet([shares[p] * config.od_concentration for p in pairs])
    inflow = inflow_profile(config, rng)
    return DayDemand(config.slice_s, {p: inflow * s for p, s in zip(pairs, day_shares)})


def routes_xml(demand: DayDemand, begin_s: float = 0.0, end_s: float = 86400.0) -> str:
    """SUMO routes file text for the slices overlapping [begin_s, end_s)."""
    lines = ['<routes>',
             '    <vType id="car" vClass="passenger" length="4.8" minGap="2.5" accel="2.6" '
             'decel="4.5" sigma="0.5" speedFactor="normc(1.0,0.1,0.8,1.2)"/>']
    flows = []
    for (o, d), rates in demand.flows.items():
        for k, rate in enumerate(rates):
            b, e = k * demand.slice_s, (k + 1) * demand.slice_s
            if e <= begin_s or b >= end_s or rate < 1.0:
                continue
            flows.append((b, f'    <flow id={quoteattr(f"{o}_{d}_{k}")} type="car" '
                             f'begin="{max(b, begin_s):.0f}" end="{min(e, end_s):.0f}" '
                             f'from={quoteattr(o)} to={quoteattr(d)} '
                             f'period="exp({rate / 3600.0:.6f})" departLane="best" '
                             f'departSpeed="max"/>'))
    flows.sort(key=lambda x: x[0])  # SUMO wants routes sorted by departure
    lines += [f for _, f in flows]
    lines.append('</routes>')
    return '\n'.join(lines) + '\n'


def expected_vehicles(demand: DayDemand) -> float:
    return float(sum(r.sum() for r in demand.flows.values()) * demand.slice_s / 3600.0)


