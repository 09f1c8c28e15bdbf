"""Any SUMO scenario: a generated grid read back as a TTC-X network, cameras from YAML or
placed automatically, and the twin running on the user's .sumocfg."""

import numpy as np
import pytest
import yaml

from ttcx_sim_bridge.grid import make_grid
from ttcx_core.network import NetworkError
from ttcx_sim_bridge.sumo_import import load_scenario, network_from_sumocfg
from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim


@pytest.fixture(scope='module')
def grid(tmp_path_factory):
    out = tmp_path_factory.mktemp('grid3')
    return make_grid(3, out, period=1.0, end_s=900.0, cameras='inner'), out


def test_a_grid_becomes_a_network_with_links_per_edge(grid):
    cfg, _ = grid
    net = network_from_sumocfg(cfg)
    assert len(net.nodes) == 9 and len(net.links) == 24  # 12 streets, both directions
    assert all(lk.sumo_edges and lk.id == f'{lk.from_node}-{lk.to_node}' for lk in net.links)
    assert net.cameras == ()


def test_automatic_cameras_go_to_the_highest_degree_junctions(grid):
    cfg, _ = grid
    net = network_from_sumocfg(cfg, auto_cameras=2, placement='degree')
    assert [c.camera_id for c in net.cameras] == ['A1', 'B1']  # B1 has 4 neighbours
    b1 = net.camera('B1')
    assert [set(o.link_ids) for o in b1.orientations] == [
        {'A1-B1', 'B1-A1'}, {'B0-B1', 'B1-B0'}, {'B1-B2', 'B2-B1'}, {'B1-C1', 'C1-B1'}]
    busy = network_from_sumocfg(cfg, auto_cameras=1, placement='busiest')
    assert len(busy.cameras) == 1
    with pytest.raises(NetworkError, match='placement must be'):
        network_from_sumocfg(cfg, auto_cameras=1, placement='random')


def test_signal_placement_takes_only_signalised_junctions(grid, tmp_path):
    """B1, of the highest degree, made an unsignalised junction: "degree" still takes it,
    "signals" takes the next signalised one; more cameras than signals is refused, naming it."""
    import re
    cfg, out = grid
    text = (out / 'grid3.net.xml').read_text()
    text, n = re.subn(r'(<junction id="B1" type=")traffic_light(")', r'\1priority\2', text)
    assert n == 1
    (tmp_path / 'grid3.net.xml').write_text(text)
    for f in out.glob('*.rou.xml'):
        (tmp_path / f.name).write_text(f.read_text())
    mixed = tmp_path / 'mixed.sumocfg'
    mixed.write_text(cfg.read_text())
    assert [c.camera_id for c in network_from_sumocfg(mixed, auto_cameras=2).cameras] == \
        ['A1', 'B1']
    assert [c.camera_id for c in network_from_sumocfg(mixed, auto_cameras=2,
                                                      placement='signals').cameras] == \
        ['A1', 'B0']  # degree 3 like A1; B1 left out
    inner = [n.id for n in network_from_sumocfg(mixed).nodes if n.kind == 'intersection']
    with pytest.raises(NetworkError, match=f'only {len(inner) - 1} signalised junctions'):
        network_from_sumocfg(mixed, auto_cameras=len(inner), placement='signals')


def test_a_lefthand_net_says_so_and_keeps_its_topology(grid, tmp_path):
    """SUMO's lefthand="true" reaches the network and its message; the drive side is not
    topology: the fingerprint (what a trained model checks) is the right-hand twin's."""
    from ttcx_core.network import network_from_dict
    from ttcx_core.ros.network_msgs import network_from_msg, network_to_msg
    right = network_from_sumocfg(grid[0], auto_cameras=1)
    left = network_from_sumocfg(make_grid(3, tmp_path / 'left', period=1.0, end_s=60.0,
                                          lefthand=True), auto_cameras=1)
    assert not right.lefthand and left.lefthand
    assert left.fingerprint() == right.fingerprint()
    assert network_from_msg(network_to_msg(left)) == left
    assert network_to_msg(left).lefthand and not network_to_msg(right).lefthand
    spec = {'nodes': {'1': {'kind': 'boundary', 'x': 0, 'y': 0},
                      '2': {'kind': 'boundary', 'x': 100, 'y': 0}}, 'links': {'1-2': {}}}
    assert network_from_dict({**spec, 'lefthand': True}).lefthand
    with pytest.raises(NetworkError, match="lefthand: expected true or false, got 'yes'"):
        network_from_dict({**spec, 'lefthand': 'yes'})


def test_cameras_yaml_is_validated_against_the_sumo_network(grid, tmp_path):
    cfg, out = grid
    net = network_from_sumocfg(cfg, cameras_file=out / 'cameras.yaml')
    assert [c.camera_id for c in net.cameras] == ['B1']
    bad = yaml.safe_load((out / 'cameras.yaml').read_text())
    bad['cameras']['B1']['orientations'][0]['links'].append('A0-C2')
    f = tmp_path / 'cams.yaml'
    f.write_text(yaml.safe_dump(bad))
    with pytest.raises(NetworkError, match=r"cameras.B1.orientations\[0\].links\[2\]: 'A0-C2'"):
        network_from_sumocfg(cfg, cameras_file=f)


def test_a_broken_sumocfg_is_named(tmp_path):
    cfg = tmp_path / 'x.sumocfg'
    cfg.write_text('<configuration><input><net-file value="nope.net.xml"/></input>'
                   '</configuration>')
    with pytest.raises(NetworkError, match='nope.net.xml not found'):
        network_from_sumocfg(cfg)


def test_the_twin_runs_a_users_sumocfg(grid):
    cfg, out = grid
    net, sumocfg, _ = load_scenario(str(cfg), cameras_file=str(out / 'cameras.yaml'))
    sim = SumoSim(net, SimConfig(sumocfg=sumocfg, begin_s=0.0, end_s=300.0))
    sim.start()
    try:
        steps = [sim.advance() for _ in range(5)]
    finally:
        sim.close()
    assert sum(m.volumes.sum() for m in steps) > 0
    assert np.isfinite(steps[-1].travel_times).all()


def test_bicycles_in_a_users_scenario_are_not_counted_as_traffic(grid, tmp_path):
    """Bicycles ride A0 -> C1, cars B0 -> C1; both take B1-C1: the bicycles' own links measure
    no volume and no speed, the shared one the cars' volume and speed alone (as a camera
    counting cars, motorcycles, buses and trucks would)."""
    cfg, out = grid
    net = network_from_sumocfg(cfg)
    edge = {lk.id: lk.sumo_edges[0] for lk in net.links}
    (tmp_path / 'grid3.net.xml').write_text((out / 'grid3.net.xml').read_text())
    (tmp_path / 'mixed.rou.xml').write_text(
        '<routes><vType id="bike" vClass="bicycle"/><vType id="car" vClass="passenger"/>'
        f'<route id="rb" edges="{edge["A0-A1"]} {edge["A1-B1"]} {edge["B1-C1"]}"/>'
        f'<route id="rc" edges="{edge["B0-B1"]} {edge["B1-C1"]}"/>'
        '<flow id="b" type="bike" route="rb" begin="0" end="600" period="6"/>'
        '<flow id="c" type="car" route="rc" begin="0" end="600" period="10"/></routes>')
    mixed = tmp_path / 'mixed.sumocfg'
    mixed.write_text('<configuration><input><net-file value="grid3.net.xml"/>'
                     '<route-files value="mixed.rou.xml"/></input></configuration>')
    net, sumocfg, _ = load_scenario(str(mixed))
    i = net.link_index()
    sim = SumoSim(net, SimConfig(sumocfg=sumocfg, begin_s=0.0, end_s=600.0))
    sim.start()
    steps, bikes_on_shared = [], 0
    try:
        for _ in range(10):
            steps.append(sim.advance())
            bikes_on_shared += len(set(sim.sumo.edge.getLastStepVehicleIDs(edge['B1-C1'])) &
                                   sim.uncounted)
    finally:
        sim.close()
    assert bikes_on_shared > 0
    vol = sum(m.volumes for m in steps)
    assert vol[i['A0-A1']] == 0 and vol[i['A1-B1']] == 0  # bicycles only
    assert all(np.isnan(m.speeds[i['A0-A1']]) for m in steps)
    cars = [m.volumes[i['B0-B1']] for m in steps[2:]]  # 6 a minute: 360 veh/h
    assert cars == pytest.approx([360.0] * 8, abs=60)
    # the signal at B1 lets them on in platoons: the cars of ten minutes, give or take one
    # minute's (the bicycles would add 600 veh/h every minute)
    assert vol[i['B1-C1']] == pytest.approx(vol[i['B0-B1']], abs=360)
    # cars' speeds, not a bicycle's (at most 20 km/h, 5.6 m/s)
    assert np.nanmin([m.speeds[i['B1-C1']] for m in steps[2:]]) > 6.0, \
        [m.speeds[i['B1-C1']] for m in steps]


NET = """<net>
  <junction id="c_1_#2more" type="traffic_light" x="0" y="0"/>
  <junction id="n-1" type="priority" x="0" y="100"/>
  <junction id="s-1" type="priority" x="0" y="-100"/>
  <junction id="e" type="priority" x="100" y="0"/>
  <junction id=":c_1_#2more_0" type="internal" x="0" y="0"/>
  <edge id=":c_0" function="internal"><lane id=":c_0_0" speed="9" length="5"/></edge>
  <edge id="road" from="n-1" to="c_1_#2more"><lane id="road_0" allow="pedestrian" speed="2"
    length="100"/><lane id="road_1" speed="13.9" length="100"/></edge>
  <edge id="back" from="c_1_#2more" to="n-1"><lane id="back_0" disallow="pedestrian bicycle"
    speed="13.9" length="100"/></edge>
  <edge id="bus" from="c_1_#2more" to="s-1"><lane id="bus_0" allow="bus" speed="13.9"
    length="100"/></edge>
  <edge id="path" from="s-1" to="c_1_#2more"><lane id="path_0" allow="pedestrian bicycle"
    speed="5" length="100"/></edge>
  <edge id="tram" from="c_1_#2more" to="e"><lane id="tram_0" allow="tram rail_urban" speed="14"
    length="100"/></edge>
  <edge id="zone" from="e" to="c_1_#2more"><lane id="zone_0" allow="pedestrian delivery"
    speed="2" length="100"/></edge>
  <edge id="nocars" from="e" to="s-1"><lane id="nocars_0" disallow="passenger private taxi bus
    coach truck trailer evehicle hov" speed="9" length="100"/></edge>
</net>
"""


def test_only_road_edges_become_links_and_junction_ids_keep_their_dashes_and_hashes(tmp_path):
    """As OSM-made nets have them: footpaths, cycle tracks, tram tracks and a pedestrian zone
    open to deliveries are no links; a road with a sidewalk lane is one (its lane count is
    SUMO's, which closures index); ids with "-" and "#" read back unambiguously."""
    from ttcx_core.network import link_ends
    (tmp_path / 'osm.net.xml').write_text(NET)
    cfg = tmp_path / 'osm.sumocfg'
    cfg.write_text('<configuration><input><net-file value="osm.net.xml"/></input>'
                   '</configuration>')
    net = network_from_sumocfg(cfg)
    assert {lk.sumo_edges[0]: lk.id for lk in net.links} == {
        'road': 'n-1-c_1_#2more', 'back': 'c_1_#2more-n-1', 'bus': 'c_1_#2more-s-1'}
    assert next(lk for lk in net.links if lk.sumo_edges == ('road',)).lanes == 2
    assert {n.id for n in net.nodes} == {'c_1_#2more', 'n-1', 's-1'}  # e: only paths and tracks
    nodes = {n.id for n in net.nodes}
    assert link_ends('n-1-c_1_#2more', nodes) == ('n-1', 'c_1_#2more')
    assert link_ends('n-1-c_1_#2more#2', nodes) == ('n-1', 'c_1_#2more')
    with pytest.raises(NetworkError, match='ids of two nodes'):
        link_ends('n-1-e', nodes)
    with pytest.raises(NetworkError, match="ambiguous link id: it reads as 'a' -> 'b-c' or "
                                           "'a-b' -> 'c'"):
        link_ends('a-b-c', {'a', 'b-c', 'a-b', 'c'})
