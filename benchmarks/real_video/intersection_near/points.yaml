# Four-way urban intersection filmed from a pole (see SOURCE.md). Counted here: the near leg, the
# big zebra crossing in front of the camera (its stripes run along the road). Ground x along that
# road, from the crossing's near edge (the stripes' lower-left ends) into the intersection; y
# across it, along the crossing, from a stripe near the traffic-light pole. Scale from the
# zebra: 1.0 m from stripe to stripe and 4 m stripes (both assumed: the common 0.5 m stripe,
# 0.5 m gap; no measured reference, so speeds are not checked). Points: the ends of the 4th and
# the 16th stripe counted from the upper left (found by thresholding frame 900).
points:
  - {px: [25, 214], m: [0, 0]}
  - {px: [121, 165], m: [4, 0]}
  - {px: [329, 386], m: [0, 12]}
  - {px: [427, 288], m: [4, 12]}
length_m: 20
mode: line
bands:
  - {link: towards, y0_m: -3.5, lanes: 1, lane_w_m: 5.0, direction: -1, line_x_m: 2}
  - {link: away, y0_m: 1.5, lanes: 3, lane_w_m: 3.5, direction: 1, line_x_m: 2}
