"""T-GCN's protocol on a public dataset: a chronological split by fractions of the whole series
(not by day), fully observed inputs, its accuracy metric 1 - ||Y - Y_hat||_F / ||Y||_F, its
"HA" (the rolled mean of the input window) and its convention of scoring all steps up to a
horizon together; bad input is refused by name."""

import json

import numpy as np
import pytest

from ttcx_predictor import evaluate, train
from ttcx_predictor.data import load_matrix_csv, Series, split_series, series_split_steps
from ttcx_predictor.evaluate import metrics, score, window_mean_forecast

STEPS = 288


def write_days(tmp_path, days=2, n=3, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(days * STEPS)
    v = (60 + 8 * np.sin(2 * np.pi * t / STEPS))[:, None] * (1 + 0.1 * np.arange(n))[None] + \
        rng.normal(0, 1, (len(t), n))
    ids = [f's{i}' for i in range(n)]
    (tmp_path / 'v.csv').write_text('\n'.join([','.join(ids)] + [
        ','.join(f'{x:.3f}' for x in r) for r in v]) + '\n')
    (tmp_path / 'a.csv').write_text('\n'.join(
        ','.join('1' if abs(p - q) == 1 else '0' for q in range(n)) for p in range(n)) + '\n')
    return v


def test_accuracy_is_one_minus_the_relative_frobenius_error():
    truth = np.array([[3.0, 4.0], [0.0, np.nan]])
    pred = np.array([[3.0, 4.0], [0.0, 7.0]])
    assert metrics(pred, truth, 1.0)['acc'] == pytest.approx(1.0)  # NaN cell left out
    pred = np.array([[0.0, 4.0], [0.0, 0.0]])  # error 3 on a truth of norm 5
    m = metrics(pred, truth, 1.0)
    assert m['acc'] == pytest.approx(1 - 3 / 5) and m['mae'] == pytest.approx(1.0)
    assert m['rmse'] == pytest.approx(np.sqrt(3.0))
    with pytest.raises(ValueError, match='shape'):
        metrics(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match='no known true value'):
        metrics(np.zeros(2), np.full(2, np.nan))
    with pytest.raises(ValueError, match='NaN/Inf'):
        metrics(np.array([1.0, np.inf]), np.array([1.0, 2.0]))


def test_the_window_mean_rolls_its_own_forecasts_in_as_t_gcn_does():
    z = np.arange(4, dtype=float).reshape(1, 4, 1)  # window 0, 1, 2, 3
    out = window_mean_forecast(z, 3)[0, :, 0]
    p1 = 1.5
    p2 = np.mean([1, 2, 3, p1])
    p3 = np.mean([2, 3, p1, p2])
    assert out == pytest.approx([p1, p2, p3])


def test_pooled_scores_take_every_step_up_to_the_horizon():
    truth = np.zeros((1, 3, 1)) + 10.0
    pred = {'m': truth + np.array([1.0, 2.0, 3.0])[None, :, None]}
    point = score(pred, truth, (5, 15), 5.0, 3, 1.0)['m']
    pooled = score(pred, truth, (5, 15), 5.0, 3, 1.0, pooled=True)['m']
    assert point[5]['mae'] == pooled[5]['mae'] == pytest.approx(1.0)
    assert point[15]['mae'] == pytest.approx(3.0) and pooled[15]['mae'] == pytest.approx(2.0)


def test_the_series_split_cuts_the_joined_days_by_fraction(tmp_path):
    write_days(tmp_path, days=2)
    s = load_matrix_csv(tmp_path / 'v.csv', tmp_path / 'a.csv')
    tr, va, te = split_series(s, (0.7, 0.1, 0.2))
    total = 2 * STEPS
    assert series_split_steps(s, (0.7, 0.1, 0.2)) == [
        [0, int(total * 0.7)], [int(total * 0.7), int(total * 0.8)], [int(total * 0.8), total]]
    assert te.volumes.shape == (1, total - int(total * 0.8), 3)
    assert te.start_min == int(total * 0.8) * 5.0  # its time features go on past midnight
    joined = s.volumes.reshape(-1, 3)
    assert np.array_equal(te.volumes[0], joined[int(total * 0.8):])
    assert np.array_equal(np.concatenate([tr.volumes[0], va.volumes[0], te.volumes[0]]), joined)
    for bad in ((0.8, 0.2), (0.8, 0.0, 0.2), (0.7, 0.2, 0.2), (0.7, float('nan'), 0.3)):
        with pytest.raises(ValueError, match='three fractions'):
            split_series(s, bad)
    hours = Series(s.link_ids, s.adjacency, s.volumes[:, 72:144], 5.0, 360.0)  # 06:00-12:00
    with pytest.raises(ValueError, match='whole days from midnight'):
        split_series(hours, (0.7, 0.1, 0.2))


def test_train_and_evaluate_with_t_gcn_s_protocol(tmp_path, capsys):
    write_days(tmp_path, days=2)
    data = ['--matrix', str(tmp_path / 'v.csv'), '--adjacency', str(tmp_path / 'a.csv')]
    small = ['--horizon', '3', '--d-model', '8', '--heads', '2', '--layers', '1', '--epochs',
             '3', '--max-windows', '32', '--no-progress']
    assert train.main(data + ['--out', str(tmp_path / 'm.pt'), '--split-series', '0.7,0.1,0.2',
                              '--no-input-masks', '--max-minutes', '0'] + small) == 0
    ck = train.read_checkpoint(tmp_path / 'm.pt')
    assert ck['inputs']['masked'] is False
    # a spent wall-clock budget stops after the epoch under way, keeping the best weights
    assert ck['trained']['epochs'] == 1 and ck['trained']['stopped'] == 'time budget'
    assert ck['trained']['series_split']['steps'][2] == [int(2 * STEPS * 0.8), 2 * STEPS]
    res = evaluate.run(load_matrix_csv(tmp_path / 'v.csv', tmp_path / 'a.csv'), tmp_path / 'm.pt',
                       tmp_path / 'ev', mape_min=1.0, horizons=(5, 15), pooled=True)
    assert set(res) >= {'fully observed', 'fully observed, steps 1..h pooled'}
    assert set(res['fully observed']) == {'stgp', 'mlp (no graph)', 'persistence',
                                          'historical average', 'window mean (T-GCN HA)'}
    m = res['fully observed, steps 1..h pooled']['persistence']
    assert 0 < m[15]['acc'] < 1 and m[15]['mae'] > 0
    only = evaluate.run(load_matrix_csv(tmp_path / 'v.csv', tmp_path / 'a.csv'),
                        tmp_path / 'm.pt', tmp_path / 'ev1', horizons=(15,),
                        fully_observed_only=True)
    assert set(only) == {'fully observed'}
    assert only['fully observed']['stgp'][15] == res['fully observed']['stgp'][15]
    # the smooth daily curve: the time-of-day mean of the training piece beats zero knowledge
    assert res['fully observed']['historical average'][15]['acc'] > 0.9
    # bad options and data are refused with exit 2 and a message naming them
    with pytest.raises(SystemExit) as e:
        train.main(data + ['--out', str(tmp_path / 'x.pt'), '--split-series', '0.7,x,0.2'])
    assert e.value.code == 2
    assert train.main(data + ['--out', str(tmp_path / 'x.pt'), '--split-series',
                              '0.9,0.2,0.1'] + small) == 2
    assert 'three fractions' in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        train.main(data + ['--out', str(tmp_path / 'x.pt'), '--max-minutes', '-1'])
    assert e.value.code == 2
    write_days(tmp_path, days=3)  # another length than the checkpoint was split on
    assert evaluate.main(data + ['--model', str(tmp_path / 'm.pt'), '--out',
                                 str(tmp_path / 'ev2')]) == 2
    assert 'split by fraction' in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        evaluate.main(data + ['--model', str(tmp_path / 'm.pt'), '--horizons', '15,-5'])
    assert e.value.code == 2


def test_evaluate_scores_the_validation_piece_when_asked_and_never_the_test_one(tmp_path, capsys):
    v = write_days(tmp_path, days=2)
    data = ['--matrix', str(tmp_path / 'v.csv'), '--adjacency', str(tmp_path / 'a.csv')]
    assert train.main(data + ['--out', str(tmp_path / 'm.pt'), '--split-series', '0.6,0.2,0.2',
                              '--no-input-masks', '--horizon', '3', '--d-model', '8', '--heads',
                              '2', '--layers', '1', '--epochs', '1', '--max-windows', '16',
                              '--no-progress']) == 0
    series = load_matrix_csv(tmp_path / 'v.csv', tmp_path / 'a.csv')
    (a, b), (c, d) = series_split_steps(series, (0.6, 0.2, 0.2))[1:]
    k = 3
    scored = {}
    for split, (lo, hi) in (('validation', (a, b)), ('test', (c, d))):
        res = evaluate.run(series, tmp_path / 'm.pt', tmp_path / split, mape_min=1.0,
                           horizons=(5, 15), fully_observed_only=True, split=split)
        info = json.loads((tmp_path / split / 'eval.json').read_text())['info']
        assert info['split'] == split and info['windows'] == (hi - lo) - 2 * k + 1
        assert f'{info["windows"]} {split} windows' in (tmp_path / split / 'eval.md').read_text()
        # persistence, by hand on that piece of the joined series: the last input step
        # forecasts step h of every window
        piece = v[lo:hi]
        last = piece[k - 1:len(piece) - k]
        for h, j in ((5, 1), (15, 3)):
            want = np.abs(piece[k - 1 + j:len(piece) - k + j] - last).mean()
            got = res['fully observed']['persistence'][h]['mae']
            assert got == pytest.approx(want, rel=1e-3, abs=2e-3)
        scored[split] = res['fully observed']['stgp'][15]['mae']
    assert scored['validation'] != scored['test']
    assert evaluate.main(data + ['--model', str(tmp_path / 'm.pt'), '--split', 'validation',
                                 '--out', str(tmp_path / 'cli'), '--mape-min', '1']) == 0
    assert 'validation windows' in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        evaluate.main(data + ['--model', str(tmp_path / 'm.pt'), '--split', 'val'])
    assert e.value.code == 2
    with pytest.raises(ValueError, match='one of test, validation'):
        evaluate.run(series, tmp_path / 'm.pt', tmp_path / 'x', split='train')
