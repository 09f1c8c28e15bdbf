"""The SUMO twin, for real (libsumo, short horizons): volumes, determinism, closures."""

import dataclasses
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from ttcx_core.network import Link, load_network
from ttcx_sim_bridge.sumo_scenario import shipped_net_file
from ttcx_sim_bridge.sumo_sim import SimConfig, SimError, SumoSim

NET = load_network('flatbush')
IDX = NET.link_index()
AM = 7 * 3600.0


def run(steps, seed=0, begin=AM, close_at=None, close=('2-1', ()), reopen_at=None):
    sim = SumoSim(NET, SimConfig(seed=seed, begin_s=begin, end_s=begin + 60.0 * steps),
                  net_file=shipped_net_file('flatbush'))
    sim.start()
    out = []
    try:
        while not sim.finished:
            if sim.step == close_at:
                sim.close_lanes(*close)
            if sim.step == reopen_at:
                sim.reopen(close[0])
            out.append(sim.advance())
        return out, sim.total_teleports, sim.diverted
    finally:
        sim.close()


def test_a_peak_hour_has_plausible_volumes_speeds_and_no_teleports():
    steps, teleports, _ = run(60)
    total = np.mean([m.volumes.sum() for m in steps[10:]])
    assert 6000 <= total <= 20000, f'network-wide volume {total:.0f} veh/h'
    assert teleports == 0
    speeds = np.concatenate([m.speeds for m in steps])
    finite = speeds[np.isfinite(speeds)]
    assert finite.size and finite.max() <= 11.176 * 1.25
    assert steps[-1].entered.shape == (60, 19)


def test_the_same_seed_gives_the_same_run_and_another_seed_does_not():
    a, _, _ = run(15, seed=5)
    b, _, _ = run(15, seed=5)
    c, _, _ = run(15, seed=6)
    assert all(np.array_equal(x.entered, y.entered) for x, y in zip(a, b))
    assert any(not np.array_equal(x.entered, y.entered) for x, y in zip(a, c))


def test_a_full_closure_diverts_traffic_instead_of_stalling_it():
    base, _, _ = run(75, seed=1)
    closed, teleports, _ = run(75, seed=1, close_at=15)
    after = slice(20, 75)

    def mean(steps, link):
        return np.mean([m.volumes[IDX[link]] for m in steps[after]])

    assert all(m.volumes[IDX['2-1']] == 0 for m in closed[18:])
    assert all(np.isinf(m.travel_times[IDX['2-1']]) for m in closed[16:])
    assert mean(closed, '3-1') > mean(base, '3-1') + 200  # the detour via 4-3-3-1
    assert mean(closed, '1-8') > 0.6 * mean(base, '1-8')  # trips still arrive downstream
    assert teleports == 0  # nobody stalled at the junction until SUMO teleported them
    assert closed[-1].vehicles < 2.0 * base[-1].vehicles  # no gridlock


def test_a_lane_closure_keeps_the_link_flowing_and_reopening_restores_it():
    steps, teleports, _ = run(40, seed=2, close_at=5, close=('1-2', (0,)), reopen_at=25)
    assert np.mean([m.volumes[IDX['1-2']] for m in steps[8:25]]) > 0
    assert all(np.isfinite(m.travel_times[IDX['1-2']]) for m in steps)
    assert teleports == 0


def test_bad_lanes_and_links_are_rejected():
    sim = SumoSim(NET, SimConfig(begin_s=AM, end_s=AM + 60), net_file=shipped_net_file('flatbush'))
    sim.start()
    try:
        with pytest.raises(ValueError, match='lanes 0..0'):
            sim.close_lanes('2-10', [1])
        with pytest.raises(ValueError, match="unknown link '7-7'"):
            sim.close_lanes('7-7')
        assert sim.closed == {}
    finally:
        sim.close()


def test_a_network_that_sumo_does_not_have_is_a_clear_error():
    extra = Link(id='8-1', from_node='8', to_node='1', length_m=200.0, lanes=1,
                 speed_limit=11.0)
    net = dataclasses.replace(NET, links=NET.links + (extra,))
    sim = SumoSim(net, SimConfig(begin_s=AM, end_s=AM + 60), net_file=shipped_net_file('flatbush'))
    with pytest.raises(SimError, match=r"no edge for links \['8-1'\]"):
        sim.start()


def check_resume_repeats(tmp_path):
    """Run 16 steps, snapshot at step 10, resume from it: steps 10-14 again, the same."""
    tmp_path = Path(tmp_path)
    cfg = SimConfig(seed=0, begin_s=AM, end_s=AM + 60.0 * 16)
    first = SumoSim(NET, cfg, net_file=shipped_net_file('flatbush'))
    first.start()
    out = {}
    try:
        while not first.finished:
            if first.step == 4:
                first.close_lanes('2-1', ())
            if first.step == 10:
                first.save_state(tmp_path / 'state.xml')
                state = first.state_dict()
            m = first.advance()
            out[m.step] = m
    finally:
        first.close()
    again = SumoSim(NET, cfg, net_file=shipped_net_file('flatbush'))
    again.start(tmp_path / 'state.xml', state)
    try:
        assert again.step == 10 and again.time_s == AM + 600.0 and set(again.closed) == {'2-1'}
        for step in range(10, 15):
            m = again.advance()
            assert m.step == step and m.vehicles == out[step].vehicles
            np.testing.assert_array_equal(m.volumes, out[step].volumes)
            np.testing.assert_array_equal(np.nan_to_num(m.speeds), np.nan_to_num(out[step].speeds))
    finally:
        again.close()


def test_a_twin_resumed_from_its_snapshot_repeats_the_steps_up_to_the_next_demand_slice(tmp_path):
    # SUMO's state keeps vehicles, flows, routing and random streams, but the flows of a demand
    # slice that starts after the snapshot are parsed in another order: from the next 15-min
    # slice on the resumed run is a different (equally valid) draw (docs/operations.md).
    # In a fresh process, as a respawned bridge is: after other libsumo runs in one process the
    # resumed steps differ (libsumo keeps state across simulations of one process)
    code = (f'import runpy; runpy.run_path({__file__!r})["check_resume_repeats"]'
            f'({str(tmp_path)!r})')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]


class _ScriptedSumo:
    """A stand-in for libsumo that returns scripted vehicle ids on one edge, one tuple a second
    (SUMO gives the ids of the vehicles on an edge in lane order, which changes as they pass)."""

    def __init__(self, edge, seconds):
        self.seconds, self.t = list(seconds), 0.0
        sumo = self

        class Simulation:
            def getTime(self):
                return sumo.t

            def getMinExpectedNumber(self):
                return 0

            def __getattr__(self, name):  # the per-second counters: nothing teleports, arrives
                return lambda: 0

        class Edge:
            def getAllSubscriptionResults(self):
                ids = sumo.seconds.pop(0)
                return {edge: {0x12: ids, 0x11: 10.0 if ids else -1.0}}

        self.simulation, self.edge = Simulation(), Edge()

    def simulationStep(self):
        self.t += 1.0


def test_a_vehicle_enters_once_however_sumo_orders_the_ids_and_again_after_it_left():
    """Entries are the ids new on an edge since the last second: the same vehicles in another
    order are no entry; one that left and came back is; after a snapshot (the order unknown)
    the ids are compared as sets."""
    sim = SumoSim(NET, SimConfig(step_s=6.0))
    edge = sim.edges[0]
    sim.sumo = _ScriptedSumo(edge, [('a', 'b'), ('b', 'a'), ('b', 'a', 'c'), (), ('c',), ('c',)])
    sim.started = True
    m = sim.advance()
    assert m.entered[:, 0].tolist() == [2, 0, 1, 0, 1, 0]
    assert m.entered[:, 1:].sum() == 0
    assert m.volumes[0] == 4 * 3600 / 6.0
    # presence-weighted speed: 2 + 2 + 3 + 0 + 1 + 1 vehicle-seconds at 10 m/s
    assert m.speeds[0] == pytest.approx(10.0) and np.isnan(m.speeds[1])
    state = sim.state_dict()
    resumed = SumoSim(NET, SimConfig(step_s=2.0),
                      sumo=_ScriptedSumo(edge, [('c', 'd'), ('d', 'c')]))
    resumed.started = True
    resumed._restore(state)
    assert resumed.advance().entered[:, 0].tolist() == [1, 0]
    sim.close()
    resumed.close()
