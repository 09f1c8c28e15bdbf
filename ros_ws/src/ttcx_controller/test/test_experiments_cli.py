"""The experiments' parameter grid: parsed, named and refused as documented (no episode runs)."""

import pytest

from ttcx_controller.episode import EpisodeSpec
from ttcx_controller.experiments.cli import main
from ttcx_controller.experiments.run import grid_variants, parse_grid, variants_for


def test_a_grid_gives_one_named_variant_per_point():
    grid = parse_grid('gamma=5,20 bonus=0,0.5')
    assert grid == {'gamma': [5.0, 20.0], 'bonus': [0.0, 0.5]}
    v = grid_variants('network', EpisodeSpec(), 'lookahead', grid)
    assert list(v) == ['lookahead[bonus=0,gamma=5]', 'lookahead[bonus=0,gamma=20]',
                       'lookahead[bonus=0.5,gamma=5]', 'lookahead[bonus=0.5,gamma=20]']
    spec = v['lookahead[bonus=0.5,gamma=20]']
    assert (spec.policy, spec.task, spec.gamma, spec.bonus) == ('lookahead', 'network', 20.0, 0.5)
    both = variants_for('network', EpisodeSpec(), ('lookahead', grid))
    assert 'picol' in both and 'lookahead[bonus=0,gamma=5]' in both


@pytest.mark.parametrize('text, cause', [('alpha=1', "grid key 'alpha'"),
                                         ('gamma=a,b', 'not a list of numbers'),
                                         ('gamma=', 'no value')])
def test_a_bad_grid_is_refused_with_the_key_and_exit_2(text, cause, capsys, tmp_path):
    with pytest.raises(ValueError, match=cause):
        parse_grid(text)
    assert main(['network', '--grid', text, '--out', str(tmp_path / 'x')]) == 2
    assert cause in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()  # refused before anything was written


def test_an_unknown_scenario_is_refused_with_exit_2(capsys, tmp_path):
    assert main(['route', '--scenario', 'atlantis', '--out', str(tmp_path / 'x')]) == 2
    assert "--scenario: scenario 'atlantis'" in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_the_paper_route_twin_sends_12_to_8_through_3_1_until_it_closes():
    """flatbush_paper_route (issue 16): at free flow the fastest 12 -> 8 route goes through 3-1
    and, with 3-1 closed, over 4-2-1, as in the paper; in flatbush it avoids 3-1. Same topology
    and cameras, so the same trained model serves both."""
    import math
    import numpy as np
    from ttcx_controller.routing import RoutePlanner
    from ttcx_core.network import load_network
    plans = {}
    for name in ('flatbush', 'flatbush_paper_route'):
        net = load_network(name)
        tt = np.array([lk.length_m / lk.speed_limit for lk in net.links])
        closed = tt.copy()
        closed[net.link_index()['3-1']] = math.inf
        planner = RoutePlanner(net)
        plans[name] = (planner.plan('12', '8', tt).text(), planner.plan('12', '8', closed).text(),
                       net.fingerprint())
    assert plans['flatbush'][0] == '12-6-4-2-1-8'
    assert plans['flatbush_paper_route'][:2] == ('12-6-4-3-1-8', '12-6-4-2-1-8')
    assert plans['flatbush'][2] == plans['flatbush_paper_route'][2]
