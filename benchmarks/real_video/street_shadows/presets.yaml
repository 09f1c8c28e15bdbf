# written by python -m ttcx_detector.calibrate from street_shadows.mp4 and points.yaml
presets:
  0:
    width: 640
    height: 360
    length_m: 20
    homography:
    - [11.067484662576693, -13.18792230923638, 99.99999999999999]
    - [-4.757668711656444, 6.083825732945073, 138.00000000000003]
    - [-0.02024539877300614, -0.033077945209352304, 1.0]
    bands:
    - {link: west, y0_m: 0.0, lanes: 1, lane_w_m: 3.5, direction: -1, line_x_m: 16}
    - {link: east, y0_m: 3.5, lanes: 1, lane_w_m: 3.5, direction: 1, line_x_m: 16}
    mode: line
    tuning: {join_gap_m: 3.0, min_track_s: 0.3, min_width_m: 1.0, anchor_lift: 1.8,
      band_margin_m: 1.75}
