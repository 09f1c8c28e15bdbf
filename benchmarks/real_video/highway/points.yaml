# Three-lane highway, traffic towards the camera (see SOURCE.md). One lane seen between its two
# dashed lines: the far ends of two dashes of each line, one dash period apart. US interstate
# markings assumed: 12 ft (3.66 m) lanes, 10 ft dashes with 30 ft gaps (12.2 m period; the
# standard, not measured on site); speeds.csv measures 18 vehicles against that period.
lane_box:
  px: [[232, 267], [326, 270], [242, 225], [316, 227]]
  lane_width_m: 3.66
  dash_spacing_m: 12.2
length_m: 60
mode: line
tuning: {join_gap_m: 3.0, min_track_s: 0.5, track_buffer_s: 2.0, min_width_m: 1.0}
bands:
  - {link: towards, y0_m: -3.66, lanes: 3, lane_w_m: 3.66, direction: -1, line_x_m: 6}
