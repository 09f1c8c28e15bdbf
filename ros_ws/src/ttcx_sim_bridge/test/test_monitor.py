"""Run summary metrics follow the paper's Eq. obs-maemape / fu-maemape; the plot is written."""

import json

import pytest

from ttcx_sim_bridge.monitor import RunSummary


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
