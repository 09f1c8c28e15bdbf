"""Ground-plane geometry of a camera preset and its calibration types (pure numpy, no OpenCV).

A preset's view is a ground plane in metres (x along the road, y across it) mapped to pixels by
a homography; each link direction the preset covers is a :class:`Band` of lanes on that plane.
The twin's renderer (``ttcx_sim_bridge.render``) draws such a view and the detector's counting
(``ttcx_detector.pipeline``) reads it, so both agree on where a link is in the frame.
"""

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np


def four_point_homography(src, dst) -> np.ndarray:
    """The 3x3 homography mapping four points ``src`` [4, 2] onto ``dst`` [4, 2] (h33 = 1; what
    OpenCV's ``getPerspectiveTransform`` computes)."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    a = np.zeros((8, 8))
    b = np.zeros(8)
    for i, ((x, y), (u, v)) in enumerate(zip(src, dst)):
        a[i] = [x, y, 1, 0, 0, 0, -x * u, -y * u]
        a[i + 4] = [0, 0, 0, x, y, 1, -x * v, -y * v]
        b[i], b[i + 4] = u, v
    return np.append(np.linalg.solve(a, b), 1.0).reshape(3, 3)


def apply_homography(h: np.ndarray, pts) -> np.ndarray:
    """[points, 2] -> [points, 2] through the homography ``h`` (what OpenCV's
    ``perspectiveTransform`` computes; a point mapped to infinity gives 0, 0)."""
    p = np.asarray(pts, np.float64).reshape(-1, 2)
    q = np.c_[p, np.ones(len(p))] @ np.asarray(h, np.float64).T
    w = q[:, 2:]
    ok = np.abs(w) > np.finfo(np.float64).eps
    return np.where(ok, q[:, :2] / np.where(ok, w, 1.0), 0.0)


@dataclass(frozen=True)
class Band:
    """One link direction in the view: its lanes span ``y0_m .. y0_m + lanes * lane_w_m``; traffic
    moves towards +x (``direction`` +1) or -x (-1)."""

    link_id: str
    y0_m: float
    lanes: int = 1
    direction: int = 1
    lane_w_m: float = 3.5


@dataclass(frozen=True)
class View:
    """A preset's geometry: the visible stretch ``0 .. length_m`` of road, the bands, and the
    homography from ground metres to pixels."""

    width: int
    height: int
    length_m: float
    bands: Tuple[Band, ...]
    homography: np.ndarray  # 3x3, (x_m, y_m, 1) -> pixels

    @property
    def road_w_m(self) -> float:
        return max(b.y0_m + b.lanes * b.lane_w_m for b in self.bands)

    def to_px(self, pts_m: np.ndarray) -> np.ndarray:
        """[points, 2] ground metres -> [points, 2] pixels."""
        return apply_homography(self.homography, pts_m)


def perspective_view(width: int, height: int, length_m: float, bands: Sequence[Band],
                     tilt: float = 0.25) -> View:
    """A view looking along the road from one side: the far edge of the road is drawn ``tilt``
    narrower than the near one (0 = top-down)."""
    road_w = max(b.y0_m + b.lanes * b.lane_w_m for b in bands)
    margin_x, margin_y = 0.04 * width, 0.12 * height
    near, far = height - margin_y, margin_y
    shrink = tilt * width / 2
    src = np.float32([[0, 0], [length_m, 0], [length_m, road_w], [0, road_w]])
    dst = np.float32([[margin_x + shrink, far], [width - margin_x - shrink, far],
                      [width - margin_x, near], [margin_x, near]])
    return View(width, height, float(length_m), tuple(bands), four_point_homography(src, dst))


def twin_view(net, camera_id: str, orientation: int, visible_m: float = 60.0,
              width: int = 640, height: int = 360) -> View:
    """The rendered view of a camera orientation: a band per covered link, inbound links moving
    towards +x (the camera's junction), outbound ones away. The detector builds the same view
    from the network description (its preset for that orientation)."""
    cam = net.camera(camera_id)
    links = {lk.id: lk for lk in net.links}
    bands, y = [], 0.0
    for lid in cam.orientations[orientation].link_ids:
        lk = links[lid]
        bands.append(Band(lid, y, lk.lanes, 1 if lk.to_node == cam.node_id else -1))
        y += lk.lanes * 3.5
    return perspective_view(width, height, float(visible_m), bands)
