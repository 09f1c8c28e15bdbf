"""The renderer draws the base's ground-plane geometry (``ttcx_core.geometry``, plain numpy):
its homography and point mapping equal OpenCV's, so frames and counting lines agree."""

import cv2
import numpy as np

from ttcx_core.geometry import apply_homography, Band, four_point_homography, perspective_view
from ttcx_sim_bridge.render import Renderer, Vehicle


def test_the_numpy_homography_equals_opencvs():
    src = np.float32([[0, 0], [60, 0], [60, 14], [0, 14]])
    dst = np.float32([[52.8, 21.6], [267.2, 21.6], [307.2, 158.4], [12.8, 158.4]])
    h = four_point_homography(src, dst)
    assert np.allclose(h, cv2.getPerspectiveTransform(src, dst), rtol=1e-6, atol=1e-6)
    pts = np.random.default_rng(0).uniform(0, 60, (200, 2))
    assert np.allclose(apply_homography(h, pts),
                       cv2.perspectiveTransform(pts.reshape(-1, 1, 2), h).reshape(-1, 2),
                       rtol=0, atol=1e-9)


def test_a_vehicle_is_drawn_where_the_view_maps_it():
    view = perspective_view(320, 180, 60.0, [Band('1-2', 0.0, 2, 1)])
    frame = Renderer(view).draw([Vehicle(1, '1-2', 30.0, 0, shade=250)])
    x, y = view.to_px([[28.0, 1.75]])[0].astype(int)
    assert frame[y, x].max() >= 200  # the box's shade, not the grey road
