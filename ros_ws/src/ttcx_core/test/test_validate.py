"""The per-message value checks every node runs at its boundary (``ttcx_core.validate``): what
passes and what is refused, for the typed arrays a message holds and the numpy arrays an
in-process run passes."""

import array

import numpy as np

from ttcx_core.validate import is_distribution, observation_values_cause

NAN, INF = float('nan'), float('inf')


def test_a_distribution_is_n_finite_non_negative_numbers_summing_to_one():
    for p in (array.array('d', [0.1, 0.2, 0.3, 0.4]), [0.25] * 4, np.full(4, 0.25),
              [1.0, 0.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.25 + 9e-7]):
        assert is_distribution(p, 4), p
    for p, n in (([0.25] * 4, 3), ([0.5, 0.6], 2), ([1.5, -0.5], 2), ([0.5, NAN, 0.5], 3),
                 ([INF, 0.0], 2), ([0.25, 0.25, 0.25, 0.25 + 2e-6], 4), ([], 0),
                 (np.full((2, 2), 0.25), 2), ([[0.5], [0.5]], 2), (['a', 'b'], 2)):
        assert not is_distribution(p, n), (p, n)


def test_observation_values_pass_finite_volumes_and_nan_speeds_and_refuse_the_rest():
    ids, cnt = ['a', 'b', 'c'], array.array('i', [3, 0, 1])
    ok = (array.array('d', [420.0, 0.0, 60.0]), array.array('d', [12.0, NAN, 9.0]))
    assert observation_values_cause(ids, *ok, cnt) == ''
    assert observation_values_cause(ids, np.array(ok[0]), np.array(ok[1]), cnt) == ''
    for vol in ([1.0, -1.0, 0.0], [1.0, NAN, 0.0], [1.0, INF, 0.0]):
        assert observation_values_cause(ids, vol, ok[1], cnt) == \
            'non-finite or negative volume', vol
    for sp in ([1.0, INF, 0.0], [1.0, -INF, 0.0], [1.0, -2.0, 0.0]):
        assert observation_values_cause(ids, ok[0], sp, cnt) == 'invalid speed', sp
    assert observation_values_cause(ids[:2], *ok, cnt) == 'array length mismatch'
    assert observation_values_cause(['a', 'a', 'c'], *ok, cnt) == 'duplicate link id'
    assert observation_values_cause(ids, *ok, cnt, index={'a': 0, 'b': 1}) == \
        'unknown link id'
