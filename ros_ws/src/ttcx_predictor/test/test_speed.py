"""The speed channel: STGP's second head forecasts link speeds; the fused state's speeds and
travel times of unobserved links come from that forecast (observed links keep the measured
speed, a link last seen standing or closed stays so); checkpoints with the head round-trip and
malformed ones are refused; checkpoints without it behave as before."""

import numpy as np
import pytest
import torch

from ttcx_core.network import load_network
from ttcx_predictor.core import PredictorCore
from ttcx_predictor.data import Series
from ttcx_predictor.fusion import Observation
from ttcx_predictor.stgp import STGP
from ttcx_predictor.train import batch_loss, load_checkpoint, main, make_batch, train

K = 3


def flatbush_series(rng, days=3, steps=30, speeds=True):
    """Random 5-minute volumes and speeds for Flatbush's links (a tenth of the speeds unknown:
    no vehicle), with the network's lengths and speed limits."""
    net = load_network('flatbush')
    n = len(net.links)
    sp = None
    if speeds:
        limits = np.array([lk.speed_limit for lk in net.links])
        sp = rng.uniform(0.2, 1.0, (days, steps, n)) * limits
        sp[rng.random(sp.shape) < 0.1] = np.nan
    network = {'links': [{'id': lk.id, 'length_m': lk.length_m, 'speed_limit': lk.speed_limit}
                         for lk in net.links]}
    return net, Series(list(net.link_ids), net.link_adjacency(),
                       rng.uniform(50, 500, (days, steps, n)), 5.0, 420.0, net.fingerprint(),
                       network=network, speeds=sp)


@pytest.fixture(scope='module')
def models(tmp_path_factory):
    """Two small STGPs for Flatbush (1 epoch): with the speed head and without."""
    rng = np.random.default_rng(0)
    net, s = flatbush_series(rng)
    folder = tmp_path_factory.mktemp('speed')
    kw = dict(epochs=1, batch=8, horizon=K, d_model=8, heads=2, layers=1, progress=False)
    train(s, folder / 'speed.pt', speed_head=True, **kw)
    train(s, folder / 'plain.pt', **kw)
    train(s, folder / 'fused.pt', speed_head=True, inputs={'fused': True}, **kw)
    return net, s, folder / 'speed.pt', folder / 'plain.pt', folder / 'fused.pt'


def test_the_speed_head_outputs_volume_and_speed_and_traces_the_same():
    torch.manual_seed(0)
    a = [[0, 1, 0], [0, 0, 1], [0, 0, 0]]
    m = STGP(a, horizon=K, d_model=8, heads=2, layers=1, in_features=4, speed_head=True).eval()
    x = torch.randn(1, K, 3, 4)
    xt, yt = torch.randn(1, K, 2), torch.randn(1, K, 2)
    slow = m.predict(x, xt, yt)
    assert slow.shape == (1, K, 3, 2)
    m.enable_fast_inference(batch=1)
    assert torch.allclose(m.predict(x, xt, yt), slow, atol=1e-5)
    assert 'speed_head' not in STGP(a, horizon=K, d_model=8, heads=2, layers=1).config
    with pytest.raises(ValueError, match='in_features 4'):
        STGP(a, horizon=K, d_model=8, heads=2, layers=1, speed_head=True)


def test_the_speed_loss_is_masked_where_the_speed_is_unknown():
    rng = np.random.default_rng(0)
    _, s = flatbush_series(rng)
    m = STGP(s.adjacency, horizon=K, d_model=8, heads=2, layers=1, in_features=4,
             speed_head=True).eval()  # no dropout: the same loss for the same inputs
    x = rng.uniform(-1, 1, (4, K, 19))
    xt = rng.uniform(-1, 1, (4, K, 2))
    sx, sy = rng.uniform(-1, 1, (4, K, 19)), rng.uniform(-1, 1, (4, K, 19))
    sy_nan = sy.copy()
    sy_nan[:, :, :5] = np.nan
    b = make_batch(x, x, xt, xt, s, np.random.default_rng(1), speed=(sx, sy_nan))
    assert b[0].shape == (4, K, 19, 4) and b[6][:, :, :5].sum() == 0
    loss, sp = batch_loss(m, b)
    assert np.isfinite(loss.item()) and sp > 0
    # an unknown target changes nothing, whatever value stands in for it
    sy_other = sy_nan.copy()
    b2 = make_batch(x, x, xt, xt, s, np.random.default_rng(1), speed=(sx, sy_other))
    b2 = b2[:5] + (b2[5] + 100 * (1 - b2[6]),) + b2[6:]
    assert batch_loss(m, b2)[1] == pytest.approx(sp)


def test_a_speed_head_checkpoint_round_trips_and_keeps_its_speed_normalisation(models):
    net, s, speed, plain, _ = models
    model, ck = load_checkpoint(speed, list(net.link_ids), net.fingerprint())
    assert model.config['speed_head'] is True and model.config['in_features'] == 4
    assert len(ck['speed_norm']['hi']) == 19 and min(ck['speed_norm']['hi']) > 0
    assert np.allclose(ck['speed_norm']['lo'], 0.0)
    x = torch.randn(1, K, 19, 4)
    xt, yt = torch.randn(1, K, 2), torch.randn(1, K, 2)
    again, _ = load_checkpoint(speed)
    assert torch.allclose(again.predict(x, xt, yt), model.predict(x, xt, yt))
    assert 'speed_head' not in load_checkpoint(plain)[0].config


@pytest.mark.parametrize('edit, match', [
    (lambda c: c.pop('speed_norm'), 'needs speed_norm'),
    (lambda c: c['speed_norm'].update(hi=[1.0] * 3), 'needs speed_norm'),
    (lambda c: c['speed_norm'].update(hi=[0.0] * 19), 'hi must be finite and above lo'),
    (lambda c: c['config'].update(speed_head='yes'), 'speed_head must be true or false'),
    (lambda c: c['state_dict'].pop('speed_head.weight'), 'weights do not fit the model'),
    (lambda c: c['config'].update(in_features=2), 'weights do not fit the model'),
])
def test_a_malformed_speed_checkpoint_is_refused(models, tmp_path, edit, match):
    ck = torch.load(models[2], weights_only=True)
    edit(ck)
    torch.save(ck, tmp_path / 'bad.pt')
    with pytest.raises(ValueError, match=match):
        load_checkpoint(tmp_path / 'bad.pt')


def test_the_speed_head_needs_speeds(tmp_path, capsys):
    rng = np.random.default_rng(0)
    _, s = flatbush_series(rng, speeds=False)
    with pytest.raises(ValueError, match='the speed head needs speeds'):
        train(s, tmp_path / 'm.pt', epochs=1, horizon=K, d_model=8, heads=2, layers=1,
              progress=False, speed_head=True)
    (tmp_path / 't.csv').write_text('day,step,link,value\n' + ''.join(
        f'{d},{t},a,{100 + t}\n' for d in range(3) for t in range(20)))
    (tmp_path / 'adj.csv').write_text('from_link,to_link\n')
    assert main(['--table', str(tmp_path / 't.csv'), '--adjacency', str(tmp_path / 'adj.csv'),
                 '--out', str(tmp_path / 'g.pt'), '--speed-head', '--no-progress']) == 2
    assert '--speed-head needs speeds' in capsys.readouterr().err
    assert not (tmp_path / 'g.pt').exists()


def run_core(net, path, closed_link=None, steps=20):
    """Steps with a camera measuring the even links' speeds (``closed_link`` measured once at
    0 m/s, then never seen again). :return: (core, outputs, seen links, last speeds)."""
    from ttcx_predictor.forecaster import STGPForecaster
    model = STGPForecaster(path, list(net.link_ids), net.fingerprint(), 1.0)
    core = PredictorCore(net, model, forecast_every=5)
    rng = np.random.default_rng(2)
    seen = list(range(0, len(net.links), 2))
    outs = []
    for t in range(steps):
        vols = {i: float(rng.uniform(50, 500)) for i in seen}
        sps = {i: float(rng.uniform(3, 12)) for i in seen}
        if closed_link is not None and t == 0:
            vols[closed_link], sps[closed_link] = 0.0, 0.0
        outs.append(core.step(t, {'c': Observation('c', t, False, vols, sps)},
                              420.0 + t + 1))
    return core, outs, seen, sps


def test_unobserved_links_take_the_forecast_speed_observed_keep_theirs(models):
    net, _, speed, _, _ = models
    closed = 1  # an odd link: seen once standing (a closed road), then never again
    core, outs, seen, sps = run_core(net, speed, closed_link=closed)
    lengths = np.array([lk.length_m for lk in net.links])
    made = [o for o in outs if o.forecast is not None]
    assert made and all(o.speed_forecast.shape == (K, 19) for o in made)
    assert np.allclose(made[0].travel_time_forecast,
                       lengths / np.maximum(made[0].speed_forecast, 0.5))
    last = outs[-1]  # step 19: its block's speeds are the forecast made at step 14
    block = outs[14].speed_forecast[0]
    unseen = [i for i in range(19) if i not in seen and i != closed]
    assert np.allclose(last.speeds[unseen], block[unseen])
    assert not np.allclose(last.speeds[unseen], [net.links[i].speed_limit for i in unseen])
    assert last.speeds[closed] == 0.0  # the forecast does not reopen a closed link
    assert last.travel_times[closed] == pytest.approx(lengths[closed] / 0.5)
    assert np.allclose(last.travel_times, lengths / np.maximum(last.speeds, 0.5))
    # observed links: the speed measured this step, not the forecast
    assert np.allclose(last.speeds[seen], [sps[i] for i in seen])
    assert not np.allclose(last.speeds[seen], block[seen])


def test_without_the_head_speeds_are_the_last_observed_as_before(models):
    net, _, _, plain, _ = models
    core, outs, seen, _ = run_core(net, plain)
    assert all(o.speed_forecast is None for o in outs) and core.speed_block is None
    unseen = [i for i in range(19) if i not in seen]
    assert np.allclose(outs[-1].speeds[unseen], [net.links[i].speed_limit for i in unseen])


def test_evaluate_scores_speeds_and_travel_times_against_persistence(models, tmp_path):
    from ttcx_predictor.evaluate import run
    _, s, speed, plain, _ = models
    res = run(s, speed, tmp_path / 'eval', horizons=(5, 15))
    names = {'stgp (speed head)', 'stgp (speed head, as fused)', 'persistence (last observed)',
             'historical average'}
    for setting in ('fully observed', 'camera-masked'):
        for unit in ('speed [m/s]', 'travel time [s]'):
            part = res[f'{unit}, {setting}']
            assert set(part) == names and set(part['stgp (speed head)']) == {5, 15}
            assert all(np.isfinite(m['mae']) and m['mae'] >= 0 and np.isfinite(m['mape'])
                       for by_h in part.values() for m in by_h.values())
        assert 'stgp' in res[setting]  # the volumes are scored as before
    # persistence fully observed: the last known speed of each link in the window (the
    # training days' mean before any), scored where the true speed is known
    sp, k = s.speeds, K
    mean = np.nanmean(sp[0], axis=0)
    errs = []
    for t in range(k, sp.shape[1] - k + 1):
        last = mean.copy()
        for x in sp[2, t - k:t]:
            last = np.where(np.isfinite(x), x, last)
        truth = sp[2, t]
        errs.append(np.abs(last - truth)[np.isfinite(truth)])
    assert res['speed [m/s], fully observed']['persistence (last observed)'][5]['mae'] == \
        pytest.approx(np.concatenate(errs).mean(), rel=1e-6)
    assert (tmp_path / 'eval' / 'eval_speed.png').is_file()
    assert '| stgp (speed head) |' in (tmp_path / 'eval' / 'eval.md').read_text()
    plain_res = run(s, plain, tmp_path / 'eval2', horizons=(5,))
    assert not any(k.startswith(('speed', 'travel')) for k in plain_res)
    assert not (tmp_path / 'eval2' / 'eval_speed.png').exists()
    no_speeds = Series(s.link_ids, s.adjacency, s.volumes, s.step_min, s.start_min,
                       s.fingerprint, network=s.network)
    with pytest.raises(ValueError, match='forecasts speeds: the data must carry them'):
        run(no_speeds, speed, tmp_path / 'eval3')


def test_a_fused_input_speed_model_is_fed_the_last_known_speeds(models):
    """Trained with the fused state as input: a block in which a link's speed was not measured
    carries its last known speed (mask 0); zeros-fed models get 0 there, as trained."""
    from ttcx_predictor.forecaster import STGPForecaster
    net, _, speed, _, fused = models
    n = len(net.links)
    for path, expect_fill in ((fused, True), (speed, False)):
        f = STGPForecaster(path, list(net.link_ids), net.fingerprint(), 1.0)
        seen = {}

        class Spy:
            horizon = f.model.horizon

            def predict(self, x, *rest):
                seen['x'] = x.clone()
                return f_model.predict(x, *rest)
        f_model, f.model = f.model, Spy()
        vols, obs = np.full(n, 100.0), np.ones(n, dtype=bool)
        for t in range(5 * K):
            sp = np.full(n, np.nan)
            if t < 5:  # link 0 measured at 7 m/s in the first block only
                sp[0] = 7.0
            sp[1] = 5.0  # link 1 measured every minute
            f.update(vols, obs, 421.0 + t, speeds=sp)
        fc = f.forecast()
        assert f.speed_forecast.shape == (K, n) and fc.shape == (K, n)
        x = seen['x'][0].numpy()  # [K, n, 4]
        z7 = f.speed_norm.encode(np.full(n, 7.0))[0]
        assert x[0, 0, 3] == 1.0 and x[1:, 0, 3].sum() == 0  # measured once, then not
        assert np.allclose(x[1:, 0, 2], z7 if expect_fill else 0.0, atol=1e-6)
        assert (x[:, 1, 3] == 1.0).all() and (x[:, 2, 3] == 0.0).all()


def test_the_shipped_speed_checkpoint_forecasts_flatbush_speeds():
    """models/flatbush_stgp_tt.pt (trained on simulated Flatbush days with the speed head;
    the default flatbush_stgp.pt is unchanged and has no head)."""
    from pathlib import Path

    from ttcx_predictor.forecaster import resolve_model, STGPForecaster
    from ttcx_predictor.train import read_checkpoint
    net = load_network('flatbush')
    path = resolve_model('flatbush_stgp_tt')
    assert path.stat().st_size <= 2 * 1024 * 1024
    assert not read_checkpoint(Path(path).with_name('flatbush_stgp.pt'))['config'].get(
        'speed_head')
    f = STGPForecaster(path, list(net.link_ids), net.fingerprint(), 1.0)
    assert f.has_speed and f.horizon == 12
    core, outs, seen, _ = run_core(net, path, steps=15)
    fc = outs[-1].speed_forecast
    limits = np.array([lk.speed_limit for lk in net.links])
    assert fc.shape == (12, 19) and np.isfinite(fc).all()
    assert (fc >= 0).all() and (fc <= 2 * limits).all()  # plausible urban speeds
