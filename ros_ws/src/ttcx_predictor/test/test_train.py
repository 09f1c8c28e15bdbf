"""STGP training on real (short) simulated days: it learns, it is seeded, its checkpoint knows
the network it was trained for; plus the data pipeline's pieces."""

import numpy as np
import pytest
import torch

from ttcx_predictor.data import (camera_mask, load_sim_dataset, Normalizer, split_days,
                                 time_features)
from ttcx_predictor.train import load_checkpoint, main, train
from ttcx_sim_bridge.dataset import generate


@pytest.fixture(scope='module')
def days(tmp_path_factory):
    out = tmp_path_factory.mktemp('days')
    generate('flatbush', out, days=3, workers=2, seed=1, step_s=60.0, meso=True,
             closure_prob=0.0, peak_inflow=2400.0, progress=False, begin_s=7 * 3600.0,
             end_s=8 * 3600.0)
    return out


def test_the_dataset_loads_and_aggregates_to_five_minutes(days):
    s = load_sim_dataset(days)
    assert s.volumes.shape == (3, 60, 19) and s.start_min == 420.0
    s5 = s.aggregate(5)
    assert s5.volumes.shape == (3, 12, 19) and s5.step_min == 5.0
    assert np.allclose(s5.volumes[0, 0], s.volumes[0, :5].mean(axis=0))
    assert len(s.orientations) == 6 and s.fingerprint


def test_normalizer_split_masks_and_time_features():
    v = np.array([[[0.0, 10.0], [100.0, 10.0]]])
    n = Normalizer.fit(v)
    assert n.encode(v).min() == -1.0 and n.encode(v)[0, 1, 0] == 1.0
    assert np.allclose(n.decode(n.encode(v)), v)
    assert split_days(10) == (list(range(6)), [6, 7], [8, 9])
    orient = [[['a', 'b'], ['c']], [['d']]]
    m = camera_mask(orient, ['a', 'b', 'c', 'd'], 50, np.random.default_rng(0), p_full=0.0)
    assert m[:, 3].all() and (m[:, 0] == m[:, 1]).all() and (m[:, 0] != m[:, 2]).all()
    assert np.allclose(time_features(np.array([0.0, 360.0]))[:, 0], [0.0, 1.0])


def test_training_learns_is_seeded_and_writes_a_network_aware_checkpoint(days, tmp_path):
    s = load_sim_dataset(days).aggregate(5)
    kw = dict(epochs=4, patience=10, batch=8, horizon=3, d_model=8, heads=2, layers=1,
              progress=False)
    ck = train(s, tmp_path / 'a.pt', seed=3, **kw)
    hist = ck['trained']['history']
    assert hist[-1]['train_mse'] < hist[0]['train_mse']
    again = train(s, tmp_path / 'b.pt', seed=3, **kw)
    assert all(torch.equal(ck['state_dict'][k], again['state_dict'][k]) for k in ck['state_dict'])
    model, meta = load_checkpoint(tmp_path / 'a.pt', link_ids=s.link_ids,
                                  fingerprint=s.fingerprint)
    assert meta['link_ids'] == s.link_ids and model.horizon == 3
    with pytest.raises(ValueError, match='trained for network fingerprint'):
        load_checkpoint(tmp_path / 'a.pt', fingerprint='0' * 64)
    with pytest.raises(ValueError, match='trained for other links'):
        load_checkpoint(tmp_path / 'a.pt', link_ids=list(reversed(s.link_ids)))
    (tmp_path / 'junk.pt').write_bytes(b'not torch')
    with pytest.raises(ValueError, match='not a readable checkpoint'):
        load_checkpoint(tmp_path / 'junk.pt')


def test_the_absolute_error_can_be_trained_on_instead_of_the_squared_one(days, tmp_path):
    """--loss mae: the batch loss is the mean absolute error, the model trains on it and the
    checkpoint says so; an unknown loss is refused before any training."""
    from ttcx_predictor.train import batch_loss

    class Echo(torch.nn.Module):
        def forward(self, x, xt, y_in, yt):
            return x[..., 0]
    x = torch.tensor([[[[1.0, 1.0], [-3.0, 1.0]]]])
    batch = (x, None, None, None, torch.zeros(1, 1, 2))
    assert batch_loss(Echo(), batch, 'mse')[0].item() == pytest.approx(5.0)
    assert batch_loss(Echo(), batch, 'mae')[0].item() == pytest.approx(2.0)
    s = load_sim_dataset(days).aggregate(5)
    ck = train(s, tmp_path / 'a.pt', seed=3, epochs=3, patience=10, batch=8, horizon=3,
               d_model=8, heads=2, layers=1, progress=False, loss='mae')
    hist, t = ck['trained']['history'], ck['trained']
    assert t['loss'] == 'mae' and 'best_val_mae' in t and 'val_mse' not in hist[0]
    assert hist[-1]['train_mae'] < hist[0]['train_mae']
    with pytest.raises(ValueError, match="loss 'hinge'"):
        train(s, tmp_path / 'b.pt', epochs=1, progress=False, loss='hinge')
    assert not (tmp_path / 'b.pt').exists()


def test_the_huber_error_is_squared_below_its_delta_and_linear_above(days, tmp_path, capsys):
    """--loss huber: half the square of an error below delta, delta * (|e| - delta / 2) above
    (so the two pieces meet with the same slope); trained on, it says its delta; a delta of 0 is
    refused with exit 2 and no checkpoint."""
    from ttcx_predictor.train import batch_loss

    class Echo(torch.nn.Module):
        def forward(self, x, xt, y_in, yt):
            return x[..., 0]
    x = torch.tensor([[[[0.05, 1.0], [-3.0, 1.0]]]])
    batch = (x, None, None, None, torch.zeros(1, 1, 2))
    # 0.05 is below 0.1: 0.5 * 0.05²; 3 is above: 0.1 * (3 - 0.05)
    expect = (0.5 * 0.05 ** 2 + 0.1 * 2.95) / 2
    assert batch_loss(Echo(), batch, 'huber', 0.1)[0].item() == pytest.approx(expect)
    # a delta above every error is half the squared error
    half_mse = batch_loss(Echo(), batch, 'mse')[0].item() / 2
    assert batch_loss(Echo(), batch, 'huber', 10.0)[0].item() == pytest.approx(half_mse)
    s = load_sim_dataset(days).aggregate(5)
    ck = train(s, tmp_path / 'h.pt', seed=3, epochs=3, patience=10, batch=8, horizon=3,
               d_model=8, heads=2, layers=1, progress=False, loss='huber', huber_delta=0.2)
    t = ck['trained']
    assert t['loss'] == 'huber' and t['huber_delta'] == 0.2 and 'best_val_huber' in t
    assert t['history'][-1]['train_huber'] < t['history'][0]['train_huber']
    assert main(['--data', str(days), '--out', str(tmp_path / 'z.pt'), '--loss', 'huber',
                 '--huber-delta', '0', '--epochs', '1', '--no-progress']) == 2
    assert 'huber delta 0.0' in capsys.readouterr().err
    assert not (tmp_path / 'z.pt').exists()


def test_the_cli_refuses_a_folder_without_days(tmp_path, capsys):
    assert main(['--data', str(tmp_path), '--out', str(tmp_path / 'm.pt')]) == 2
    assert 'no day_*.parquet' in capsys.readouterr().err


def test_the_live_forecaster_aggregates_minutes_and_falls_back_to_persistence(days, tmp_path):
    from ttcx_predictor.forecaster import STGPForecaster
    s = load_sim_dataset(days)
    s5 = s.aggregate(5)
    train(s5, tmp_path / 'm.pt', epochs=1, batch=8, horizon=3, d_model=8, heads=2, layers=1,
          progress=False)
    f = STGPForecaster(tmp_path / 'm.pt', s.link_ids, s.fingerprint, control_step_min=1.0)
    truth = s.volumes[0]
    mask = np.zeros(19, dtype=bool)
    mask[:8] = True
    for t in range(4):
        f.update(truth[t], mask, 421.0 + t)
    assert f.history_steps == 0 and f.warmup
    assert np.allclose(f.forecast(3)[0][:8], truth[3][:8])  # persistence before a model step
    for t in range(4, 20):
        f.update(truth[t], mask, 421.0 + t)
    assert f.history_steps == 4 and not f.warmup
    fc = f.forecast(3)
    assert fc.shape == (3, 19) and np.all(np.isfinite(fc)) and np.all(fc >= 0)
    with pytest.raises(ValueError, match='trained for other links'):
        STGPForecaster(tmp_path / 'm.pt', s.link_ids[::-1])


def test_evaluation_compares_stgp_with_the_baselines_in_one_run(days, tmp_path):
    import json as _json

    from ttcx_predictor.evaluate import run
    s5 = load_sim_dataset(days).aggregate(5)
    train(s5, tmp_path / 'm.pt', epochs=2, batch=8, horizon=3, d_model=8, heads=2, layers=1,
          progress=False)
    res = run(days, tmp_path / 'm.pt', tmp_path / 'eval')
    for setting in ('fully observed', 'camera-masked'):
        assert set(res[setting]) == {'stgp', 'mlp (no graph)', 'persistence',
                                     'historical average', 'window mean (T-GCN HA)'}
        assert set(res[setting]['stgp']) == {5, 15}
        assert all(np.isfinite(m['mae']) and m['mae'] >= 0
                   for by_h in res[setting].values() for m in by_h.values())
    # persistence sees less under masks: it cannot be better than with every link observed
    assert res['camera-masked']['persistence'][5]['mae'] >= \
        res['fully observed']['persistence'][5]['mae']
    assert (tmp_path / 'eval' / 'eval.png').is_file()
    assert '| stgp |' in (tmp_path / 'eval' / 'eval.md').read_text()
    assert _json.loads((tmp_path / 'eval' / 'eval.json').read_text())['info']['windows'] > 0


def test_a_generic_table_and_adjacency_train_through_the_cli(tmp_path):
    """Bring your own network: 3 links in a chain a -> b -> c, 4 days of 5-min values."""
    rng = np.random.default_rng(0)
    rows = ['day,step,link,value']
    for d in range(4):
        for t in range(30):
            base = 100 + 50 * np.sin(t / 5)
            for k, lk in enumerate('abc'):
                rows.append(f'{d},{t},{lk},{base * (1 + 0.2 * k) + rng.normal(0, 5):.2f}')
    (tmp_path / 't.csv').write_text('\n'.join(rows) + '\n')
    (tmp_path / 'adj.csv').write_text('from_link,to_link\na,b\nb,c\n')
    assert main(['--table', str(tmp_path / 't.csv'), '--adjacency', str(tmp_path / 'adj.csv'),
                 '--out', str(tmp_path / 'g.pt'), '--horizon', '3', '--d-model', '8',
                 '--heads', '2', '--layers', '1', '--epochs', '2', '--agg-min', '5',
                 '--no-progress']) == 0
    model, ckpt = load_checkpoint(tmp_path / 'g.pt', link_ids=['a', 'b', 'c'])
    assert ckpt['adjacency'] == [[0, 1, 0], [0, 0, 1], [0, 0, 0]] and ckpt['step_min'] == 5.0
    (tmp_path / 'bad.csv').write_text('from_link,to_link\na,z\n')
    with pytest.raises(ValueError, match='bad.csv:2'):
        from ttcx_predictor.data import load_generic
        load_generic(tmp_path / 't.csv', tmp_path / 'bad.csv')


def test_live_like_masks_and_the_fused_state_input():
    from ttcx_predictor.data import persistence_fill
    orient = [[['a'], ['b'], ['c']]]
    ids = ['a', 'b', 'c']
    one = camera_mask(orient, ids, 400, np.random.default_rng(0), p_full=0.0)
    five = camera_mask(orient, ids, 400, np.random.default_rng(0), p_full=0.0,
                       minutes_per_step=5, p_stay=0.5)
    assert (one.sum(1) == 1).all()  # one orientation per block
    assert (five.sum(1) >= 1).all() and (five.sum(1) > 1).mean() > 0.3  # several per block
    z = np.array([[[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]])
    m = np.array([[[True, False], [False, False], [False, True]]])
    f = persistence_fill(z, m, np.array([-1.0, -2.0]))
    assert f[0].tolist() == [[1.0, -2.0], [1.0, -2.0], [1.0, 6.0]]
