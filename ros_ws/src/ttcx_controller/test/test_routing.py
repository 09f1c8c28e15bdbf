"""Route planning: fastest paths, closures, and a trip that re-plans at each node."""

import math

import numpy as np
import pytest

from ttcx_controller.routing import drive, RoutePlanner, TravelTimeProfile, Trip
from ttcx_core.network import load_network


@pytest.fixture(scope='module')
def net():
    return load_network('flatbush')


def free_flow(net):
    return np.array([lk.length_m / lk.speed_limit for lk in net.links])


def test_fastest_route_and_its_eta(net):
    planner = RoutePlanner(net)
    tt = free_flow(net)
    r = planner.plan('12', '8', tt)
    assert r.text() == '12-6-4-2-1-8'
    idx = net.link_index()
    assert r.eta_s == pytest.approx(sum(tt[idx[lid]] for lid in r.link_ids))
    # junction ids with a dash of their own (OSM-made nets): the nodes are told apart
    from dataclasses import replace
    assert replace(r, node_ids=('86', '2084-A', '8')).text() == '86 > 2084-A > 8'


def test_a_closed_or_slow_link_is_avoided(net):
    planner = RoutePlanner(net)
    tt = free_flow(net)
    tt[net.link_index()['2-1']] = math.inf
    assert planner.plan('12', '8', tt).text() == '12-6-4-3-1-8'
    tt[net.link_index()['3-1']] = math.inf
    r = planner.plan('12', '8', tt)
    assert not r.reachable and math.isnan(r.eta_s)


def test_boundary_nodes_are_never_a_way_through(net):
    planner = RoutePlanner(net)
    tt = free_flow(net)
    for lk in net.links:
        assert planner.plan('12', '8', tt).node_ids.count(lk.to_node) <= 1
    r = planner.plan('9', '8', tt)
    assert r.node_ids[0] == '9' and all(n not in ('10', '70', '71', '11') for n in r.node_ids)


def test_unknown_nodes_are_named(net):
    with pytest.raises(ValueError, match="unknown destination node '99'"):
        RoutePlanner(net).plan('12', '99', free_flow(net))


def test_a_trip_replans_when_its_next_link_closes(net):
    planner = RoutePlanner(net)
    base = free_flow(net)
    idx = net.link_index()
    steps = 10
    est = np.tile(base, (steps, 1))
    truth = est.copy()
    # 2-1 is closed all along; the estimate only learns it from step 1 on (ends at 120 s)
    truth[:, idx['2-1']] = math.inf
    est[1:, idx['2-1']] = 500.0
    ends = 60.0 * (np.arange(steps) + 1)
    trip = drive(planner, '12', '8', 60.0, 60.0, ends, est, truth)
    assert trip.done
    routes = [leg.route.text() for leg in trip.legs]
    assert routes[0] == '12-6-4-2-1-8'
    assert routes[-1].endswith('1-8')
    waited = [i for i, leg in enumerate(trip.legs) if leg.waited]
    assert waited and trip.legs[waited[0]].node == '2'  # it could not enter 2-1: it waited
    assert '3-1' in routes[waited[0] + 1]  # and re-planned around the closure
    rows = trip.table()
    assert rows[-1]['actual_s'] == pytest.approx(trip.arrived_s - trip.legs[-1].at_s)


def test_a_trip_waits_when_every_way_is_closed(net):
    planner = RoutePlanner(net)
    tt = free_flow(net)
    tt[net.link_index()['1-8']] = math.inf
    trip = Trip(planner, '12', '8', 0.0, 60.0)
    legs = trip.on_state(0, 60.0, tt, tt)
    assert legs and legs[-1].waited and not trip.done
    with pytest.raises(ValueError):
        Trip(planner, 'x', '8', 0.0, 60.0)


def test_time_dependent_plan_uses_the_forecast_of_the_block_each_link_is_reached_in(net):
    """2-1 is fine now but forecast to jam from the next block on: the vehicle reaches it only
    then, so the predictive plan goes round by 3-1; a jam forecast to clear before the vehicle
    gets there is driven through (the plan on the fused state alone avoids it)."""
    planner = RoutePlanner(net)
    idx = net.link_index()
    now = free_flow(net)
    first = planner.plan('12', '8', now)
    assert first.text() == '12-6-4-2-1-8'
    to_node_2 = sum(now[idx[lid]] for lid in first.link_ids[:3])  # when the vehicle is at 2
    block_s = to_node_2 / 2  # it reaches 2-1 in block 2
    fc = np.tile(now, (4, 1))
    fc[1:, idx['2-1']] = 2000.0
    jam_later = TravelTimeProfile(fc, block_s)
    r = planner.plan('12', '8', now, jam_later)
    assert r.text() == '12-6-4-3-1-8'
    # the ETA adds each link's cost in the block it is entered in
    t = 0.0
    for lid, w in zip(r.link_ids, r.link_travel_times):
        assert w == pytest.approx(jam_later.cost(idx[lid], t, now))
        t += w
    assert r.eta_s == pytest.approx(t)
    # jammed now, clear when the vehicle arrives: static avoids it, predictive goes through
    jam_now = now.copy()
    jam_now[idx['2-1']] = 2000.0
    assert planner.plan('12', '8', jam_now).text() == '12-6-4-3-1-8'
    clears = TravelTimeProfile(np.tile(now, (4, 1)), block_s)
    assert planner.plan('12', '8', jam_now, clears).text() == '12-6-4-2-1-8'
    # inside the block under way the fused state is used; beyond the horizon the last block
    assert jam_later.cost(idx['2-1'], 0.0, now) == now[idx['2-1']]
    assert jam_later.cost(idx['2-1'], 100 * block_s, now) == 2000.0
    # no finite forecast for a link: its fused travel time
    fc_nan = fc.copy()
    fc_nan[:, idx['2-1']] = np.nan
    assert planner.plan('12', '8', now, TravelTimeProfile(fc_nan, block_s)).text() == \
        '12-6-4-2-1-8'


def test_a_trip_replans_on_the_forecast_and_a_bad_profile_is_refused(net):
    planner = RoutePlanner(net)
    idx = net.link_index()
    now = free_flow(net)
    fc = np.tile(now, (3, 1))
    fc[1:, idx['2-1']] = 2000.0
    trip = Trip(planner, '12', '8', 0.0, 60.0)
    trip.on_state(0, 0.0, now, now, TravelTimeProfile(fc, 30.0))
    assert trip.legs[0].route.text() == '12-6-4-3-1-8'
    with pytest.raises(ValueError, match='forecast must be'):
        TravelTimeProfile(np.zeros(5), 300.0)
    with pytest.raises(ValueError, match='block_s'):
        TravelTimeProfile(fc, 0.0)
    with pytest.raises(ValueError, match='links'):
        planner.plan('12', '8', now, TravelTimeProfile(fc[:, :3], 300.0))
