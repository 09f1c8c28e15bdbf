"""Baseline policies: what they choose, their probabilities, and seeded reproducibility."""

import numpy as np
import pytest

from ttcx_controller.baselines import make_policy, PolicyConfig
from ttcx_controller.controller_node import camera_rng


def run(name, steps=12, seed=3, camera='1', **kw):
    policy = make_policy(name, PolicyConfig(num_orientations=4, **kw), camera_rng(seed, camera))
    return [policy.decide(t) for t in range(steps)]


def test_static_holds_its_orientation():
    out = run('static', static_orientation=2)
    assert {k for k, _ in out} == {2}
    assert all(p.tolist() == [0, 0, 1, 0] for _, p in out)


def test_round_robin_patrols_every_orientation_in_turn():
    assert [k for k, _ in run('round_robin', dwell_steps=2, steps=10)] == \
        [0, 0, 1, 1, 2, 2, 3, 3, 0, 0]


def test_uniform_is_reproducible_per_seed_and_distinct_per_camera():
    a = [k for k, _ in run('uniform', steps=50)]
    assert a == [k for k, _ in run('uniform', steps=50)]
    assert a != [k for k, _ in run('uniform', steps=50, camera='2')]
    assert a != [k for k, _ in run('uniform', steps=50, seed=4)]
    assert set(a) == {0, 1, 2, 3}
    assert np.allclose(run('uniform', steps=1)[0][1], 0.25)


@pytest.mark.parametrize('kw, msg', [({'static_orientation': 4}, 'out of range'),
                                     ({'dwell_steps': 0}, 'dwell_steps'),
                                     ({'num_orientations': 0}, 'num_orientations')])
def test_bad_configs_are_rejected(kw, msg):
    with pytest.raises(ValueError, match=msg):
        PolicyConfig(**{'num_orientations': 4, **kw})


def test_unknown_policy_names_the_known_ones():
    with pytest.raises(ValueError, match='static, round_robin, uniform'):
        make_policy('picol9', PolicyConfig(num_orientations=2), camera_rng(0, '1'))
