"""TTC-X camera detector: frame sources and frame checks now; counting arrives with issue 6."""
