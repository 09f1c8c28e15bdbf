"""TTC-X controllers: per-camera policies (baselines now, PiCOL with issue 5)."""
