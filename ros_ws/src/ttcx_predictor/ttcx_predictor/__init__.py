"""TTC-X predictor: fusion of partial observations with a K-step forecast (STGP: issue 4)."""
