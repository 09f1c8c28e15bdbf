# written by python -m ttcx_detector.calibrate from intersection.mp4 and points.yaml
presets:
  0:
    width: 640
    height: 480
    length_m: 20
    homography:
    - [27.314102564102562, 15.3949383949384, 25.0]
    - [-7.730769230769241, 2.6730888159459645, 214.0]
    - [0.027389277389277385, -0.030207887350744485, 1.0]
    bands:
    - {link: towards, y0_m: 2.0, lanes: 1, lane_w_m: 5.0, direction: -1, line_x_m: 16.5}
    - {link: away, y0_m: 7.0, lanes: 1, lane_w_m: 5.5, direction: 1, line_x_m: 16.5}
    mode: line
