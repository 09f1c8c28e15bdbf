"""Checkpoints are plain data read with weights_only=True: a file holding pickled code is refused
before anything in it runs, and so is one whose weights do not fit the model it describes."""

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from ttcx_predictor.data import Series
from ttcx_predictor.train import FORMAT, load_checkpoint, read_checkpoint, train

SHIPPED = Path(__file__).resolve().parent.parent / 'models' / 'flatbush_stgp.pt'


class Evil:
    """Unpickling this runs os.system: what weights_only=False would execute."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f'touch {self.marker}',))


@pytest.fixture(scope='module')
def ckpt_path(tmp_path_factory):
    rng = np.random.default_rng(0)
    s = Series(['a', 'b', 'c'], [[0, 1, 0], [0, 0, 1], [0, 0, 0]],
               rng.uniform(50, 500, (3, 20, 3)), 5.0, 420.0, 'f' * 64)
    out = tmp_path_factory.mktemp('ck') / 'm.pt'
    train(s, out, epochs=1, batch=8, horizon=3, d_model=8, heads=2, layers=1, progress=False)
    return out


def test_a_checkpoint_is_plain_data_and_loads_with_weights_only(ckpt_path):
    ck = torch.load(ckpt_path, weights_only=True)
    assert ck['format'] == FORMAT and ck['model'] == 'stgp'
    model, meta = load_checkpoint(ckpt_path, ['a', 'b', 'c'], 'f' * 64)
    assert model.n_links == 3 and meta['link_ids'] == ['a', 'b', 'c']


def test_a_checkpoint_holding_pickled_code_is_refused_and_nothing_runs(ckpt_path, tmp_path):
    marker = tmp_path / 'pwned'
    ck = torch.load(ckpt_path, weights_only=True)
    ck['trained'] = Evil(str(marker))
    torch.save(ck, tmp_path / 'evil.pt')
    with pytest.raises(ValueError, match=r'evil\.pt: refused: the file holds pickled code'):
        load_checkpoint(tmp_path / 'evil.pt')
    assert not marker.exists()
    # a plain pickle (not a torch zip) with code in it: refused too
    import pickle
    (tmp_path / 'evil.pkl').write_bytes(pickle.dumps(Evil(str(marker)), protocol=2))
    with pytest.raises(ValueError, match='refused|not a readable checkpoint'):
        load_checkpoint(tmp_path / 'evil.pkl')
    assert not marker.exists()


@pytest.mark.parametrize('edit, match', [
    (lambda c: c.update(model='other'), 'not a TTC-X STGP checkpoint'),
    (lambda c: c.update(format=99), 'checkpoint format 99'),
    (lambda c: c['config'].update(nonsense=1), r"unknown model configuration \['nonsense'\]"),
    (lambda c: c.update(link_ids=['a', 'b']), 'do not match its 2 links'),
    (lambda c: c['state_dict'].pop('head.weight'), 'weights do not fit the model'),
    (lambda c: c['config'].update(d_model=16), 'weights do not fit the model'),
    (lambda c: c.pop('norm'), "key 'norm' missing"),
])
def test_a_malformed_checkpoint_is_refused_naming_what_is_wrong(ckpt_path, tmp_path, edit, match):
    ck = torch.load(ckpt_path, weights_only=True)
    edit(ck)
    torch.save(ck, tmp_path / 'bad.pt')
    with pytest.raises(ValueError, match=match):
        load_checkpoint(tmp_path / 'bad.pt')


def test_the_shipped_checkpoint_is_in_the_current_format():
    ck = read_checkpoint(SHIPPED)
    assert ck['format'] == FORMAT and len(ck['link_ids']) == 19


def test_the_traced_model_is_cached_by_checkpoint_hash_and_gives_the_same_forecast(
        ckpt_path, tmp_path, monkeypatch):
    from ttcx_predictor import forecaster
    monkeypatch.setenv('TTCX_CACHE_DIR', str(tmp_path / 'cache'))
    monkeypatch.setattr(forecaster, '_LOADED', {})
    x = torch.randn(1, 3, 3, 2)
    xt, yt = torch.randn(1, 3, 2), torch.randn(1, 3, 2)
    model, ck = forecaster._load(str(ckpt_path), ('a', 'b', 'c'), 'f' * 64)
    assert ck['trace_cache'] == 'traced+saved'
    first = model.predict(x, xt, yt)
    monkeypatch.setattr(forecaster, '_LOADED', {})  # a new process, as after a respawn
    model2, ck2 = forecaster._load(str(ckpt_path), ('a', 'b', 'c'), 'f' * 64)
    assert ck2['trace_cache'] == 'loaded' and len(model2._fast) == 2  # encoder, decoder step
    assert torch.allclose(model2.predict(x, xt, yt), first, atol=1e-6)
    # a damaged cache file is traced again, not an error
    for f in (tmp_path / 'cache').rglob('step.pt'):
        f.write_bytes(b'broken')
    monkeypatch.setattr(forecaster, '_LOADED', {})
    assert forecaster._load(str(ckpt_path), ('a', 'b', 'c'), 'f' * 64)[1]['trace_cache'] == \
        'traced+saved'
