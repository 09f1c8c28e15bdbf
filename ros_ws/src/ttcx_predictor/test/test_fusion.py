"""Fusion s^f = s^c + s_hat * (1 - a), the persistence forecaster, and observation checks."""

import math

import numpy as np
import pytest

from ttcx_predictor.fusion import (FUSED, fuse, joint_observation, Observation,
                                   ObservationValidator, OBSERVED, PersistenceForecaster,
                                   PREDICTED, UNKNOWN)

LINKS = ['1-2', '2-1', '1-8']


def test_fuse_takes_observations_where_covered_and_the_forecast_elsewhere():
    fused, status = fuse(np.array([100.0, 0.0, 7.0]), np.array([1, 0, 0]),
                         np.array([90.0, 50.0, np.nan]))
    assert fused[:2].tolist() == [100.0, 50.0] and math.isnan(fused[2])
    assert status.tolist() == [OBSERVED, PREDICTED, UNKNOWN]
    assert FUSED not in status


def test_persistence_forecasts_the_last_known_value():
    f = PersistenceForecaster(3)
    f.update(np.array([1.0, np.nan, 3.0]))
    f.update(np.array([np.nan, 2.0, 4.0]))
    fc = f.forecast(2)
    assert fc.shape == (2, 3) and fc.tolist() == [[1.0, 2.0, 4.0]] * 2
    assert f.history_steps == 2


def check(v, **kw):
    args = dict(camera_id='1', step=0, slewing=False, link_ids=['1-2'], volumes=[10.0],
                speeds=[5.0], counts=[1])
    args.update(kw)
    return v.check(**args)


@pytest.mark.parametrize('kw, cause', [
    ({'volumes': [float('nan')]}, 'non-finite or negative volume'),
    ({'volumes': [float('inf')]}, 'non-finite or negative volume'),
    ({'volumes': [-1.0]}, 'non-finite or negative volume'),
    ({'link_ids': ['9-9']}, 'unknown link id'),
    ({'volumes': [1.0, 2.0]}, 'array length mismatch'),
    ({'link_ids': ['1-2', '1-2'], 'volumes': [1.0, 1.0], 'speeds': [1.0, 1.0],
      'counts': [1, 1]}, 'duplicate link id'),
    ({'speeds': [-3.0]}, 'invalid speed'),
])
def test_bad_observations_are_rejected_and_counted(kw, cause):
    v = ObservationValidator(LINKS)
    obs, why = check(v, **kw)
    assert obs is None and why == cause and v.rejected[cause] == 1


def test_good_observation_passes_and_nan_speed_means_no_vehicle():
    v = ObservationValidator(LINKS)
    obs, why = check(v, speeds=[float('nan')])
    assert why is None and obs.volumes == {0: 10.0}
    assert not v.rejected


def test_joint_observation_is_the_or_of_the_cameras_and_skips_slewing_ones():
    obs = {'1': Observation('1', 0, False, {0: 5.0}, {0: 1.0}),
           '2': Observation('2', 0, True, {2: 9.0}, {2: 1.0})}
    values, mask = joint_observation(3, obs)
    assert mask.tolist() == [True, False, False] and values[0] == 5.0


def test_speeds_fuse_the_latest_observation_and_give_finite_travel_times():
    from ttcx_predictor.fusion import SpeedFusion
    f = SpeedFusion([100.0, 200.0, 300.0], [10.0, 10.0, 10.0])
    s, tt = f.update({})
    assert s.tolist() == [10.0, 10.0, 10.0] and tt.tolist() == [10.0, 20.0, 30.0]
    s, tt = f.update({'1': Observation('1', 0, False, {0: 5.0, 1: 0.0}, {0: 5.0, 1: 0.0}),
                      '2': Observation('2', 0, True, {2: 1.0}, {2: 1.0})})
    assert s.tolist() == [5.0, 0.0, 10.0] and tt.tolist() == [20.0, 400.0, 30.0]
    s, _ = f.update({'1': Observation('1', 1, False, {0: 9.0}, {0: float('nan')})})
    assert s[0] == 5.0  # no vehicle seen: keep the last speed
