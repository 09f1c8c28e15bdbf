"""Route-level metrics of the route experiment: trips from an origin to a destination re-planned
at every node on a run's travel times (the controller's route planner), against the plan on the
true travel times and against the trip the vehicle then made (its realised travel time from each
node, moving with the true travel times of the steps it drives through); the re-planning lag
after a closure."""

import math
from typing import Dict, Sequence

import numpy as np

from ..episode import EpisodeSpec
from ..routing import drive, RoutePlanner


def trips_for(net, trace: Dict, estimate: np.ndarray, origin: str, destination: str,
              departures_min: Sequence[float]):
    planner = RoutePlanner(net)
    ends = float(trace['start_s']) + (trace['steps'] + 1) * float(trace['step_s'])
    return [drive(planner, origin, destination, 60.0 * d, float(trace['step_s']), ends,
                  estimate, trace['truth_tt']) for d in departures_min]


def route_metrics(net, traces: Dict[str, Dict], base: EpisodeSpec, departures) -> Dict:
    planner = RoutePlanner(net)
    truth_tr = traces['picol']
    sources = {'predictor_only': traces['predictor_only']['fused_tt'],
               'picol': traces['picol']['fused_tt'], 'truth': truth_tr['truth_tt']}
    ends = float(truth_tr['start_s']) + (truth_tr['steps'] + 1) * float(truth_tr['step_s'])
    out = {}
    closure = base.incidents[0] if base.incidents else None
    for name, est in sources.items():
        trips = trips_for(net, truth_tr, est, base.origin, base.destination, departures)
        legs, realised = [], []
        for trip in trips:
            for row in trip.table():  # the ETA against the time the vehicle then took
                if trip.done and not row['waited'] and row['actual_s'] > 0 and \
                        math.isfinite(row['eta_s']):
                    realised.append(abs(row['eta_s'] - row['actual_s']) / row['actual_s'])
            for leg in trip.legs:
                j = min(leg.step, len(ends) - 1)
                ideal = planner.plan(leg.node, base.destination, truth_tr['truth_tt'][j])
                legs.append({'after': closure is not None and leg.at_s >= closure.start_s,
                             'correct': leg.route.node_ids == ideal.node_ids,
                             'eta_err': abs(leg.route.eta_s - ideal.eta_s) / ideal.eta_s
                             if ideal.reachable and ideal.eta_s > 0 else math.nan})
        after = [x for x in legs if x['after']]
        out[name] = {'trips': trips,
                     'correct_after': float(np.mean([x['correct'] for x in after]))
                     if after else math.nan,
                     'eta_err': float(np.nanmean([x['eta_err'] for x in legs])),
                     'eta_err_realised': float(np.mean(realised)) if realised else math.nan,
                     'arrived': float(np.mean([t.done for t in trips])),
                     'travel_s': float(np.mean([t.arrived_s - t.start_s for t in trips
                                                if t.done])) if any(t.done for t in trips)
                     else math.nan}
        if closure is not None:
            out[name]['replan_lag'] = replan_lag(net, truth_tr, est, base, closure)
    return out


def replan_lag(net, trace, est, base, closure):
    """Steps from the closure becoming visible (first step a camera observes the closed link) to
    the first plan from the origin that avoids it; None when the plan before the closure did
    not use the link (nothing to re-plan) or it never became visible."""
    planner = RoutePlanner(net)
    j = list(net.link_ids).index(closure.link_id)
    steps_end = float(trace['start_s']) + (trace['steps'] + 1) * float(trace['step_s'])
    c = int(np.searchsorted(steps_end, closure.start_s, side='right'))
    if c == 0 or c >= len(steps_end):
        return None
    before = planner.plan(base.origin, base.destination, est[c - 1])
    if closure.link_id not in before.link_ids:
        return None
    seen = np.nonzero(trace['observed'][c:, j])[0]
    if not len(seen):
        return None
    v = c + int(seen[0])
    for k in range(v, len(steps_end)):
        if closure.link_id not in planner.plan(base.origin, base.destination, est[k]).link_ids:
            return k - v
    return math.inf
