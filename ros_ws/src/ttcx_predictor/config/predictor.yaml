predictor:
  ros__parameters:
    horizon: 12          # forecast steps K (paper: 12 five-minute steps)
    forecast_every: 5    # control steps per predictor cycle (paper: 5; 1 = every step)
    step_s: 0.0          # control period [s]; 0.0 = the network's step_s
