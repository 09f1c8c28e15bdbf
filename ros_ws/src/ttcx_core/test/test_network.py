"""The scenario network: the Flatbush data as the paper has it, and validation that names keys."""

import copy

import pytest
import yaml

from ttcx_core.network import load_network, network_from_dict, NetworkError, resolve_scenario

PAPER_LINKS = {'1-2', '1-70', '1-8', '2-1', '2-4', '2-10', '3-1', '4-2', '4-3', '4-6', '5-3',
               '5-6', '6-4', '6-12', '71-1', '9-2', '10-2', '11-5', '12-6'}


@pytest.fixture(scope='module')
def flatbush():
    return load_network('flatbush')


@pytest.fixture
def raw():
    return yaml.safe_load(resolve_scenario('flatbush').read_text())


def test_flatbush_has_the_papers_nodes_links_and_cameras(flatbush):
    assert {n.id for n in flatbush.nodes} == {'1', '2', '3', '4', '5', '6', '8', '9', '10', '11',
                                              '12', '70', '71'}
    assert set(flatbush.link_ids) == PAPER_LINKS and len(flatbush.links) == 19
    assert [c.camera_id for c in flatbush.cameras] == ['1', '2', '3', '4', '5', '6']
    cam1 = flatbush.camera('1')
    assert [set(o.link_ids) for o in cam1.orientations] == [{'1-2', '2-1'}, {'1-70', '71-1'},
                                                            {'1-8'}, {'3-1'}]
    # every link touching a camera node is covered by one of its orientations
    for cam in flatbush.cameras:
        touching = {lk.id for lk in flatbush.links if cam.node_id in (lk.from_node, lk.to_node)}
        assert touching == {lid for o in cam.orientations for lid in o.link_ids}, cam.camera_id


def test_link_adjacency_follows_the_papers_rule(flatbush):
    idx = flatbush.link_index()
    adj = flatbush.link_adjacency()
    assert adj[idx['12-6']][idx['6-4']] == 1  # (i, j) feeds (j, k)
    assert adj[idx['6-4']][idx['12-6']] == 0
    assert all(adj[i][i] == 0 for i in range(len(adj)))


def test_fingerprint_depends_on_topology_only(flatbush, raw):
    moved = copy.deepcopy(raw)
    moved['nodes']['1']['x'] = 5.0
    assert network_from_dict(moved).fingerprint() == flatbush.fingerprint()
    fewer = copy.deepcopy(raw)
    fewer['cameras']['1']['orientations'].pop()
    assert network_from_dict(fewer).fingerprint() != flatbush.fingerprint()


@pytest.mark.parametrize('mutate, key', [
    (lambda d: d['cameras']['1']['orientations'][0]['links'].append('1-9'),
     "cameras.1.orientations[0].links[2]: '1-9' is not a link"),
    (lambda d: d['cameras']['1']['orientations'][0]['links'].append('4-6'),
     'link 4-6 does not touch node 1'),
    (lambda d: d['links'].update({'1-99': {'lanes': 1}}), "links.1-99: node '99'"),
    (lambda d: d['links']['1-2'].update({'lanes': 0}), 'links.1-2.lanes'),
    (lambda d: d['links']['1-2'].update({'lanes': 'two'}), 'links.1-2.lanes'),
    (lambda d: d['nodes']['1'].pop('x'), 'nodes.1.x: missing'),
    (lambda d: d['nodes']['1'].update({'kind': 'roundabout'}), 'nodes.1.kind'),
    (lambda d: d['cameras']['2'].update({'node': '42'}), 'cameras.2.node'),
    (lambda d: d.update({'step': 60}), 'step: unknown key'),
    (lambda d: d.update({'step_s': -1}), 'step_s'),
])
def test_bad_networks_are_rejected_naming_the_key(raw, mutate, key):
    mutate(raw)
    with pytest.raises(NetworkError, match=None) as err:
        network_from_dict(raw)
    assert key in str(err.value)


def test_unknown_scenario_lists_the_shipped_ones():
    with pytest.raises(NetworkError, match='shipped: flatbush'):
        load_network('nowhere')


def test_invalid_yaml_file_is_reported(tmp_path):
    f = tmp_path / 'network.yaml'
    f.write_text('nodes: [unclosed')
    with pytest.raises(NetworkError, match='not valid YAML'):
        load_network(str(f))
