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
    ends = step_ends(trace)
    return [drive(planner, origin, destination, 60.0 * d, float(trace['step_s']), ends,
                  estimate, trace['truth_tt']) for d in departures_min]


def route_metrics(net, traces: Dict[str, Dict], base: EpisodeSpec, departures) -> Dict:
    """Per variant of ``traces`` (picol and predictor_only at least) and for the plan on the
    true travel times ('truth'): the trips and their metrics."""
    planner = RoutePlanner(net)
    truth_tr = traces['picol']
    sources = {n: tr['fused_tt'] for n, tr in traces.items()}
    sources['truth'] = truth_tr['truth_tt']
    ends = step_ends(truth_tr)
    out = {}
    closure = base.incidents[0] if base.incidents else None
    for name, est in sources.items():
        trips = trips_for(net, truth_tr, est, base.origin, base.destination, departures)
        # the step from which the method's state shows the closure (truth: the closure's own)
        visible = None if closure is None else visible_step(
            net, truth_tr if name == 'truth' else traces[name], closure, at_once=name == 'truth')
        legs, realised = [], []
        for trip in trips:
            for row in trip.table():  # the ETA against the time the vehicle then took
                if trip.done and not row['waited'] and row['actual_s'] > 0 and \
                        math.isfinite(row['eta_s']):
                    realised.append(abs(row['eta_s'] - row['actual_s']) / row['actual_s'])
            for leg in trip.legs:
                j = min(leg.step, len(ends) - 1)
                ideal = planner.plan(leg.node, base.destination, truth_tr['truth_tt'][j])
                # no route on the true state (a vehicle at node 3 when 3-1 closes: its only way
                # out is shut): the vehicle waits, and there is no route to get right
                legs.append({'after': closure is not None and leg.at_s >= closure.start_s
                             and ideal.reachable,
                             'no_route': not ideal.reachable,
                             'visible': visible is not None and leg.step >= visible,
                             'correct': leg.route.node_ids == ideal.node_ids,
                             'eta_err': abs(leg.route.eta_s - ideal.eta_s) / ideal.eta_s
                             if ideal.reachable and ideal.eta_s > 0 else math.nan})
        after = [x for x in legs if x['after']]
        seen = [x for x in after if x['visible']]
        out[name] = {'trips': trips,
                     'correct_after': float(np.mean([x['correct'] for x in after]))
                     if after else math.nan,
                     # legs planned on a state that already showed the closure, and the steps
                     # from the closure to that state (the legs before it are the ones a
                     # planner cannot get right: the closed link looks open)
                     'correct_after_visible': float(np.mean([x['correct'] for x in seen]))
                     if seen else math.nan,
                     'wrong_before_visible': sum(1 for x in after
                                                 if not x['correct'] and not x['visible']),
                     'wrong_after_visible': sum(1 for x in seen if not x['correct']),
                     'no_route_legs': sum(1 for x in legs if x['no_route']),
                     'visible_lag': None if visible is None else
                     visible - closure_step(truth_tr, closure),
                     'eta_err': float(np.nanmean([x['eta_err'] for x in legs])),
                     'eta_err_realised': float(np.mean(realised)) if realised else math.nan,
                     'arrived': float(np.mean([t.done for t in trips])),
                     'travel_s': float(np.mean([t.arrived_s - t.start_s for t in trips
                                                if t.done])) if any(t.done for t in trips)
                     else math.nan}
        if closure is not None:
            out[name]['replan_lag'] = replan_lag(net, truth_tr, est, base, closure)
    return out


def step_ends(trace) -> np.ndarray:
    """Simulation time [s] at which each step's state is known (its end)."""
    return float(trace['start_s']) + (trace['steps'] + 1) * float(trace['step_s'])


def closure_step(trace, closure) -> int:
    """The first step whose state covers the closure's start."""
    return int(np.searchsorted(step_ends(trace), closure.start_s, side='right'))


def visible_step(net, trace, closure, at_once: bool = False):
    """The first step from the closure's start at which a camera observed the closed link in
    ``trace`` (None: never); ``at_once``: the closure's own step (the truth sees it)."""
    c = closure_step(trace, closure)
    if c >= len(trace['steps']):
        return None
    if at_once:
        return c
    seen = np.nonzero(trace['observed'][c:, list(net.link_ids).index(closure.link_id)])[0]
    return c + int(seen[0]) if len(seen) else None


def replan_lag(net, trace, est, base, closure):
    """Steps from the closure becoming visible (first step a camera observes the closed link) to
    the first plan from the origin that avoids it; None when the plan before the closure did
    not use the link (nothing to re-plan) or it never became visible."""
    planner = RoutePlanner(net)
    steps_end = step_ends(trace)
    c = closure_step(trace, closure)
    if c == 0 or c >= len(steps_end):
        return None
    before = planner.plan(base.origin, base.destination, est[c - 1])
    if closure.link_id not in before.link_ids:
        return None
    v = visible_step(net, trace, closure)
    if v is None:
        return None
    for k in range(v, len(steps_end)):
        if closure.link_id not in planner.plan(base.origin, base.destination, est[k]).link_ids:
            return k - v
    return math.inf
