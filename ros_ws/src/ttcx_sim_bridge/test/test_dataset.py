"""The dataset generator: real short simulated days in parallel processes, the documented
Parquet layout, resuming, and settings that cannot be mixed."""

import json

import numpy as np
import pytest

from ttcx_sim_bridge.dataset import day_is_complete, generate, main, read_day


def make(out, days=2, workers=2, **kw):
    args = dict(scenario='flatbush', out=out, days=days, workers=workers, seed=7, step_s=60.0,
                meso=False, closure_prob=1.0, peak_inflow=2400.0, progress=False,
                begin_s=7 * 3600.0, end_s=7 * 3600.0 + 600.0)
    args.update(kw)
    return generate(**args)


def test_days_are_simulated_in_parallel_into_the_documented_format(tmp_path):
    done = make(tmp_path)
    assert sorted(d['day'] for d in done) == [0, 1]
    meta, cols = read_day(tmp_path / 'day_00000.parquet')
    assert cols['volume_vph'].shape == (10, 19)
    assert cols['minute'][:, 0].tolist() == list(range(421, 431))
    assert np.all(cols['volume_vph'] >= 0) and cols['volume_vph'].sum() > 0
    assert np.array_equal(cols['count'] * 60, cols['volume_vph'].astype(int))
    net = json.loads(meta['ttcx.network'])
    assert len(net['links']) == 19 and net['fingerprint']
    closures = json.loads(meta['ttcx.closures'])
    assert len(closures) == 1 and 7 * 60 <= closures[0]['start_min'] < 7 * 60 + 10
    manifest = json.loads((tmp_path / 'dataset.json').read_text())
    assert manifest['days'] == [0, 1] and manifest['network']['fingerprint'] == net['fingerprint']
    _, other = read_day(tmp_path / 'day_00001.parquet')
    assert not np.array_equal(cols['count'], other['count'])  # each day its own seed


def test_generation_resumes_and_redoes_only_broken_days(tmp_path, capsys):
    make(tmp_path, workers=1)
    first = (tmp_path / 'day_00000.parquet').read_bytes()
    (tmp_path / 'day_00001.parquet').write_bytes(b'truncated')
    assert not day_is_complete(tmp_path / 'day_00001.parquet', 19, 10)
    redone = make(tmp_path, workers=1)
    assert [d['day'] for d in redone] == [1]
    assert (tmp_path / 'day_00000.parquet').read_bytes() == first
    assert make(tmp_path, workers=1) == []


def test_a_folder_made_with_other_settings_is_refused(tmp_path):
    make(tmp_path, days=1, workers=1)
    with pytest.raises(SystemExit, match='other settings'):
        make(tmp_path, days=1, workers=1, seed=8)


def test_the_cli_reports_throughput(tmp_path, capsys):
    assert main(['--out', str(tmp_path), '--days', '1', '--workers', '1', '--begin-min', '480',
                 '--end-min', '485', '--meso', '--no-progress']) == 0
    assert 'days/hour' in capsys.readouterr().out
    _, cols = read_day(tmp_path / 'day_00000.parquet')
    assert cols['volume_vph'].shape == (5, 19)
