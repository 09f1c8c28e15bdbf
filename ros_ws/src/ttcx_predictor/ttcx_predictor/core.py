"""One predictor step, shared by the predictor node and the in-process experiments (no rclpy):
fuse the step's observations with the forecast in use, feed the forecaster, and when a block of
``forecast_every`` steps closes (after steps every-1, 2 every-1, ...: the step whose end is the
block's end) forecast K blocks ahead, so every step of the next block is fused with the forecast
made for that block. The same inputs give the same outputs in both.

Speeds and travel times: observed where a camera measured vehicles this step; elsewhere, when
the model forecasts speeds (a checkpoint with the speed head), the forecast for the step's
block, else the last observed speed (``fusion.SpeedFusion``; a link last seen standing or closed
stays so until a camera sees it moving).

``blind_after`` >= 0 gives the paper's predictor-only baseline: from that step on observations
are discarded and the model is fed its own forecast (fused = forecast).
"""

from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np

from .fusion import fuse, joint_observation, Observation, PersistenceForecaster, SpeedFusion


@dataclass
class FusedStep:
    step: int
    volumes: np.ndarray  # [links] fused veh/h
    status: np.ndarray  # [links] OBSERVED / PREDICTED / UNKNOWN
    observed: np.ndarray  # [links] bool, the joint observation mask
    speeds: np.ndarray  # [links] m/s
    travel_times: np.ndarray  # [links] s
    predicted: np.ndarray  # [links] the forecast this step was fused with (NaN: none yet)
    warmup: bool
    history_steps: int
    forecast: Optional[np.ndarray] = None  # [K, links] when this step forecast
    # minute of day at which the block that ``predicted`` was made for begins (NaN: none, or a
    # forecaster that does not say, e.g. persistence)
    predicted_start_min: float = float('nan')
    # [K, links] forecast speeds m/s and travel times s when this step forecast and the model
    # forecasts speeds (None otherwise)
    speed_forecast: Optional[np.ndarray] = None
    travel_time_forecast: Optional[np.ndarray] = None


def make_forecaster(net, model_path: str = ''):
    """STGP from a checkpoint (or a shipped model name); "" = persistence."""
    if model_path:
        from .forecaster import STGPForecaster
        return STGPForecaster(model_path, list(net.link_ids), net.fingerprint(),
                              net.step_s / 60.0)
    return PersistenceForecaster(len(net.links))


class PredictorCore:

    def __init__(self, net, model, horizon: int = 12, forecast_every: int = 5,
                 blind_after: int = -1):
        self.net = net
        self.model = model
        self.horizon = getattr(model, 'horizon', horizon)
        self.every = int(forecast_every)
        self.blind_after = int(blind_after)
        self.n = len(net.links)
        self.forecast = np.full(self.n, np.nan)
        self.forecast_start_min = float('nan')
        self.due = False
        self.speed_fusion = SpeedFusion([lk.length_m for lk in net.links],
                                        [lk.speed_limit for lk in net.links])
        self.speed_block: Optional[np.ndarray] = None  # forecast speeds of the current block
        self.speed_forecast: Optional[np.ndarray] = None  # [K, links] of the last forecast

    def blind(self, step: int) -> bool:
        return 0 <= self.blind_after <= step

    def step(self, step: int, heard: Mapping[str, Observation], minute: float,
             defer_forecast: bool = False) -> FusedStep:
        """:param minute: minute of the day at the end of the step; ``defer_forecast``: leave the
        forecast to ``run_forecast()``."""
        predicted = self.forecast.copy()
        blind = self.blind(step)
        if blind:
            heard = {}
        speeds, travel_times = self.speed_fusion.update(heard, self.speed_block)
        if blind:
            values = np.nan_to_num(predicted, nan=0.0)
            mask = np.zeros(self.n, dtype=bool)
            fused, status = fuse(values, mask, predicted)
            # fed its own forecast: the forecast speeds stand for the measured ones
            self.model.update(fused, np.isfinite(predicted), minute, speeds=self.speed_block)
        else:
            values, mask = joint_observation(self.n, heard)
            fused, status = fuse(values, mask, predicted)
            self.model.update(fused, mask, minute, speeds=self.speed_fusion.measured)
        hist = self.model.history_steps if self.model.name == 'stgp' else \
            self.model.history_steps // self.every
        out = FusedStep(step, fused, status, mask, speeds, travel_times, predicted,
                        hist < self.horizon, hist, predicted_start_min=self.forecast_start_min)
        # a block closes with its last step: forecast now, for the block that starts next
        self.due = (step + 1) % self.every == 0
        if not defer_forecast:
            out.forecast = self.run_forecast()
            if out.forecast is not None and self.speed_forecast is not None:
                out.speed_forecast = self.speed_forecast
                out.travel_time_forecast = self.speed_fusion.travel_times(self.speed_forecast)
        return out

    def run_forecast(self) -> Optional[np.ndarray]:
        """The K-step forecast when the last step was a forecast step (else None); the node
        calls it after publishing the fused state, so the forecast is off the decision path
        (the next fusion uses it either way)."""
        if not self.due:
            return None
        self.due = False
        fc = self.model.forecast(self.horizon)
        self.forecast = fc[0]
        sf = getattr(self.model, 'speed_forecast', None)
        self.speed_forecast = None if sf is None else np.asarray(sf)
        self.speed_block = None if sf is None else self.speed_forecast[0]
        self.forecast_start_min = float(getattr(self.model, 'forecast_start_min', float('nan')))
        return fc
