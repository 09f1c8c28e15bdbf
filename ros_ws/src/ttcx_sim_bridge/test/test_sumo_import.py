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
