# Two-way residential street seen steeply from above, late low sun: the building's long shadow
# covers most of the street, a sunlit patch on the right (see SOURCE.md). A rough calibration
# from the parked cars (about 4.5 m long) and a 7 m travel way between the two parking rows
# (assumed); the speeds have no reference. x along the street to the right, y across it from
# the far parking row's road-side edge (which runs up to the right in the image).
points:
  - {px: [100, 138], m: [0, 0]}
  - {px: [540, 72], m: [20, 0]}
  - {px: [10, 235], m: [0, 7]}
  - {px: [630, 235], m: [20, 7]}
length_m: 20
mode: line
tuning: {join_gap_m: 3.0, min_track_s: 0.3, min_width_m: 1.0, anchor_lift: 1.8, band_margin_m: 1.75}  # MOG2 shadows: worse here
bands:
  - {link: west, y0_m: 0.0, lanes: 1, lane_w_m: 3.5, direction: -1, line_x_m: 16}
  - {link: east, y0_m: 3.5, lanes: 1, lane_w_m: 3.5, direction: 1, line_x_m: 16}
