predictor:
  ros__parameters:
    horizon: 12            # forecast steps K (paper: 12 five-minute steps)
    model_path: ""         # STGP checkpoint path or shipped model name; "" = persistence
    forecast_every: 5      # control steps per predictor cycle (paper: 5; 1 = every step)
    blind_after_step: -1   # >= 0: predictor-only baseline, observations discarded from then
    trigger: observations  # observations: close a step when every camera reported | timer
    step_timeout_s: 2.0    # trigger=observations: wall seconds a partial step waits
    step_s: 0.0            # trigger=timer: control period [s]; 0.0 = the network's step_s
