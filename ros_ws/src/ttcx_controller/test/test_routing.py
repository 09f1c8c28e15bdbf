"""Route planning: fastest paths, closures, and a trip that re-plans at each node."""

import math

import numpy as np
import pytest

from ttcx_controller.routing import drive, RoutePlanner, Trip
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
