"""Run summary metrics follow the paper's Eq. obs-maemape / fu-maemape; the plot is written."""

import json
import struct
import zlib

import numpy as np
import pytest

from ttcx_sim_bridge.monitor import _read_frames, FRAME_HEAD, HEAD_SIZE, RunSummary


def test_hourly_metrics_are_the_papers_l1_ratios(tmp_path):
    s = RunSummary(link_ids=['a', 'b'], step_s=1800.0)  # two steps make an hour
    for step in (0, 1):
        s.add_truth(step, [100.0, 100.0], time_s=1800.0 * (step + 1))
        s.add_fused(step, [100.0, 50.0], [True, False])
        s.add_orientation('1', step, step)
    (row,) = s.hourly()
    assert row['obs_mae'] == 100.0 and row['obs_mape'] == 0.5  # b's 100 veh/h missed of 200
    assert row['fusion_mae'] == 50.0 and row['fusion_mape'] == 0.25
    assert row['hour'] == 0.0 and row['network_volume'] == 200.0
    out = s.write(tmp_path, 'test')
    assert json.loads((tmp_path / 'summary.json').read_text()) == json.loads(json.dumps(out))
    assert (tmp_path / 'summary.png').stat().st_size > 1000


def test_unknown_links_count_as_zero_in_fusion_error():
    s = RunSummary(link_ids=['a'], step_s=3600.0)
    s.add_truth(0, [80.0], time_s=3600.0)
    s.add_fused(0, [float('nan')], [False])
    assert s.hourly()[0]['fusion_mape'] == pytest.approx(1.0)


def test_a_respawned_monitor_resumes_only_its_own_runs_state(tmp_path):
    def recorded(steps, value):
        s = RunSummary(link_ids=['a', 'b'], step_s=60.0)
        for step in steps:
            s.add_truth(step, [value, value], time_s=60.0 * (step + 1))
            s.add_fused(step, [value, 0.0], [True, False])
            s.add_orientation('1', step, step % 2)
            s.add_forecast(step, [value, value])
        return s

    path = tmp_path / 'monitor_state.pkl'
    recorded(range(5), 10.0).save_state(path, 'run-1')
    # the respawned monitor got steps 3..6 again from the transient-local replay
    s = recorded(range(3, 7), 99.0)
    assert s.load_state(path, 'run-1') == ''
    assert s.steps() == list(range(7))
    assert s.truth[0][0] == 10.0 and s.truth[4][0] == 99.0  # what it heard itself wins
    assert s.orientations['1'] == {k: k % 2 for k in range(7)}
    assert s.start_s == 0.0
    fresh = recorded([0], 1.0)
    assert 'another run' in fresh.load_state(path, 'run-2')
    assert fresh.steps() == [0]
    other = RunSummary(link_ids=['a'], step_s=60.0)
    assert other.load_state(path, 'run-1') == 'written for another network'
    path.write_bytes(b'garbage')
    assert fresh.load_state(path, 'run-1') == 'not a ttcx-monitor-state/2 file'
    assert fresh.load_state(tmp_path / 'none.pkl', 'run-1') == 'no saved state'


def test_the_checkpoint_is_a_journal_each_save_appends_what_came_since(tmp_path):
    def add(s, steps):
        for step in steps:
            s.add_truth(step, [step, 1.0], time_s=60.0 * (step + 1), travel_times=[9.0, 9.0])
            s.add_fused(step, [step, 0.0], [True, False], [8.0, 8.0])
            s.add_orientation('1', step, step % 3)
            s.add_forecast(step, [step, 2.0])

    path = tmp_path / 'monitor_state.pkl'
    s = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    add(s, range(20))
    s.save_state(path, 'run-1')
    first = path.stat().st_size
    for block in range(1, 4):
        add(s, range(20 * block, 20 * (block + 1)))
        s.save_state(path, 'run-1')
    # each save appended a frame about as big as the first: what was added, not everything
    assert path.stat().st_size < 4.4 * first
    back = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    assert back.load_state(path, 'run-1') == ''
    for k in ('truth', 'fused', 'observed', 'truth_tt', 'fused_tt', 'forecasts'):
        assert sorted(getattr(back, k)) == list(range(80)), k
        assert all(np.array_equal(getattr(back, k)[t], getattr(s, k)[t]) for t in range(80))
    assert back.orientations == s.orientations and back.start_s == s.start_s == 0.0
    # a kill in the middle of an append: the cut frame is dropped, and cut off by the next save
    whole = path.read_bytes()
    frames, end = _read_frames(whole)
    assert end == len(whole) and len(frames) == 5  # the header and four saves
    last = whole[end - HEAD_SIZE - len(frames[-1]):]
    path.write_bytes(whole + last[:len(last) // 2])
    cut = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    assert cut.load_state(path, 'run-1') == '' and sorted(cut.truth) == list(range(80))
    add(cut, [80])
    cut.save_state(path, 'run-1')
    again = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    assert again.load_state(path, 'run-1') == '' and sorted(again.truth) == list(range(81))
    # a state of another run is not appended to: the first save starts the file anew
    other = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    add(other, [0])
    assert 'another run' in other.load_state(path, 'run-2')
    other.save_state(path, 'run-2')
    assert 'another run' in RunSummary(link_ids=['a', 'b'], step_s=60.0).load_state(path, 'run-1')
    last = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    assert last.load_state(path, 'run-2') == '' and sorted(last.truth) == [0]
    # whole frames that do not unpickle: unreadable, nothing merged
    raw = path.read_bytes()
    size = struct.unpack_from(FRAME_HEAD, raw)[0] + HEAD_SIZE
    path.write_bytes(raw[:size] + struct.pack(FRAME_HEAD, 4, zlib.crc32(b'nope')) + b'nope')
    bad = RunSummary(link_ids=['a', 'b'], step_s=60.0)
    assert bad.load_state(path, 'run-2').startswith('unreadable') and not bad.truth


def test_fusion_error_on_five_minute_means_averages_the_minute_noise_out():
    s = RunSummary(link_ids=['a'], step_s=60.0)
    truth = [50.0, 150.0, 50.0, 150.0, 100.0] * 2  # minute noise around a 100 veh/h mean
    for step, v in enumerate(truth):
        s.add_truth(step, [v], time_s=60.0 * (step + 1))
        s.add_fused(step, [100.0], [False])
    (row,) = s.hourly()
    assert row['fusion_mape'] == pytest.approx(np.mean([abs(100 - v) / v for v in truth]))
    assert row['fusion_mape_5min'] == pytest.approx(0.0)  # each 5-minute mean is 100
