"""A day of a user's SUMO scenario (pure Python): its route files usually cover an hour or a few,
not a day; for the predictor's training days the scenario's demand is repeated over the day and
thinned by the daily profile of the generated demand (``demand.HOURLY_PROFILE``), the scenario's
own demand standing for the peak.

- the span of the routes is ``[first departure, last departure]`` rounded up to whole minutes,
  at least 15 min; a day is cut into consecutive copies of it (the last one cut at midnight);
- in copy k every vehicle / trip / person (with a numeric ``depart``) is kept with probability
  ``profile(mid-time of copy k) x day factor`` (at most 1; the day factor ~ N(1, 0.08) from the
  seed, as the generated days have), shifted by ``k x span - first departure`` and renamed
  ``<id>~<k>``; ``flow`` elements are shifted and their rate scaled by the same factor;
  ``until`` / ``arrival`` of stops move with their vehicle;
- vehicle types, routes and distributions are written once; everything in departure order.

Routes covering a whole day are used as they are (``needed`` False).
"""

import copy
from dataclasses import dataclass
import math
from pathlib import Path
from typing import List, Optional
import xml.etree.ElementTree as ET

import numpy as np

from .demand import HOURLY_PROFILE
from .sumo_import import parse_xml

DAY_S = 86400.0
MOVERS = ('vehicle', 'trip', 'person', 'personFlow', 'flow', 'container', 'containerFlow')


@dataclass(frozen=True)
class RouteSpan:
    begin_s: float
    end_s: float
    movers: int  # vehicles, trips, persons, flows with a numeric departure

    @property
    def span_s(self) -> float:
        return max(900.0, 60.0 * math.ceil((self.end_s - self.begin_s + 1.0) / 60.0))

    @property
    def covers_day(self) -> bool:
        return self.end_s - self.begin_s >= DAY_S - 3600.0


def _depart(el) -> Optional[float]:
    v = el.get('depart', el.get('begin'))
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def route_span(route_files: List[Path]) -> RouteSpan:
    lo, hi, n = math.inf, -math.inf, 0
    for f in route_files:
        for el in parse_xml(f).getroot():
            if el.tag in MOVERS:
                d = _depart(el)
                if d is not None:
                    end = float(el.get('end', d)) if el.tag.endswith('low') else d
                    lo, hi, n = min(lo, d), max(hi, end), n + 1
    if n == 0:
        raise ValueError(f'{", ".join(map(str, route_files))}: no vehicle, trip, person or flow '
                         'with a numeric departure')
    return RouteSpan(lo, hi, n)


def profile_at(t_s: float) -> float:
    """The daily profile (share of the peak) at a time of day, interpolated between hours."""
    hours = np.arange(25) + 0.5
    values = list(HOURLY_PROFILE) + [HOURLY_PROFILE[0]]
    return float(np.interp((t_s / 3600.0) % 24.0, np.concatenate([[-0.5], hours]),
                           [HOURLY_PROFILE[-1]] + values))


def _shift(el, dt: float):
    for attr in ('depart', 'begin', 'end'):
        if el.get(attr) is not None and _depart_attr(el.get(attr)) is not None:
            el.set(attr, f'{float(el.get(attr)) + dt:.2f}')
    for stop in el.iter('stop'):
        for attr in ('until', 'arrival', 'started', 'ended'):
            if stop.get(attr) is not None and _depart_attr(stop.get(attr)) is not None:
                stop.set(attr, f'{float(stop.get(attr)) + dt:.2f}')


def _depart_attr(v):
    try:
        return float(v)
    except ValueError:
        return None


def _scale_flow(el, f: float):
    for attr in ('vehsPerHour', 'personsPerHour', 'perHour'):
        if el.get(attr):
            el.set(attr, f'{float(el.get(attr)) * f:.4f}')
    if el.get('number'):
        el.set('number', str(int(round(float(el.get('number')) * f))))
    if el.get('probability'):
        el.set('probability', f'{float(el.get("probability")) * f:.6f}')
    if el.get('period') and _depart_attr(el.get('period')) is not None and f > 0:
        el.set('period', f'{float(el.get("period")) / f:.4f}')


def day_routes(route_files: List[Path], seed: int, out: Path, begin_s: float = 0.0,
               end_s: float = DAY_S, day_sigma: float = 0.08) -> dict:
    """Write the day's routes into ``out``; :return: what was done (for the output)."""
    span = route_span(route_files)
    rng = np.random.default_rng([int(seed), 0xDA7])
    factor = max(0.5, rng.normal(1.0, day_sigma))
    defs, movers = [], []
    for f in route_files:
        for el in parse_xml(f).getroot():
            if el.tag in MOVERS:
                if _depart(el) is not None:
                    movers.append(el)
            else:
                defs.append(el)
    out_movers = []
    copies = int(math.ceil((end_s - begin_s) / span.span_s))
    for k in range(copies):
        start = begin_s + k * span.span_s
        p = min(1.0, profile_at(start + span.span_s / 2) * factor)
        keep = rng.random(len(movers)) < p
        dt = start - span.begin_s
        for el, ok in zip(movers, keep):
            flow = el.tag.endswith('low')
            if not (ok or flow):
                continue
            c = copy.deepcopy(el)
            c.set('id', f'{el.get("id")}~{k}')
            _shift(c, dt)
            if flow:
                _scale_flow(c, p)
            d = _depart(c)
            if d is not None and d < end_s:
                out_movers.append((d, c))
    out_movers.sort(key=lambda x: x[0])
    root = ET.Element('routes')
    root.extend(defs)
    root.extend(c for _, c in out_movers)
    out.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(out, encoding='unicode')
    return {'span_min': span.span_s / 60.0, 'scenario_movers': span.movers,
            'copies': copies, 'day_factor': round(factor, 3), 'day_movers': len(out_movers)}
