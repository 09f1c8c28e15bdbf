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
