"""Rendered camera frames of a road view, with the exact truth alongside (pure Python + OpenCV).

A preset's view (``ttcx_core.geometry``: a ground plane in metres, x along the road, y across it,
mapped to pixels by a homography; each link direction the preset covers is a band of lanes on
that plane) is drawn here with OpenCV. Vehicles
(positions along their link in metres, lane, length, width) are drawn as shaded boxes on an
asphalt background with lane markings; optional sensor noise, a lighting gain and occluding
poles. Positions come from SUMO (``vehicle.getLanePosition``) in the twin, or from
``SyntheticRoad`` here, so the vision path can be tested against ground truth without a model
download.
"""

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np
from ttcx_core.geometry import View


@dataclass
class Vehicle:
    vid: int
    link_id: str
    x_m: float  # front bumper along the view's x axis
    lane: int = 0
    length_m: float = 4.5
    width_m: float = 1.8
    shade: int = 200


@dataclass
class RenderOptions:
    noise_sd: float = 0.0  # Gaussian sensor noise, grey levels
    gain: float = 1.0  # lighting (0.5 = dusk)
    poles: int = 0  # occluding vertical poles
    seed: int = 0


class Renderer:

    def __init__(self, view: View, options: Optional[RenderOptions] = None):
        self.view = view
        self.options = options or RenderOptions()
        self.rng = np.random.default_rng(self.options.seed)
        self.background = self._background()
        self.bands = {b.link_id: b for b in view.bands}

    def _background(self) -> np.ndarray:
        v = self.view
        img = np.full((v.height, v.width, 3), (70, 95, 60), np.uint8)  # verge
        road = v.to_px([[0, 0], [v.length_m, 0], [v.length_m, v.road_w_m], [0, v.road_w_m]])
        cv2.fillConvexPoly(img, road.astype(np.int32), (82, 82, 82))
        for b in v.bands:
            for k in range(1, b.lanes + 1):
                y = b.y0_m + k * b.lane_w_m
                for x in np.arange(0, v.length_m, 6.0):
                    seg = v.to_px([[x, y], [min(x + 3.0, v.length_m), y]]).astype(np.int32)
                    cv2.line(img, tuple(seg[0]), tuple(seg[1]), (200, 200, 200), 1)
        tex = np.random.default_rng(12345).normal(0, 3, img.shape[:2])
        return np.clip(img + tex[..., None], 0, 255).astype(np.uint8)

    def box_m(self, v: Vehicle) -> np.ndarray:
        b = self.bands[v.link_id]
        y = b.y0_m + (v.lane + 0.5) * b.lane_w_m
        x1 = v.x_m
        x0 = v.x_m - b.direction * v.length_m
        return np.array([[x0, y - v.width_m / 2], [x1, y - v.width_m / 2],
                         [x1, y + v.width_m / 2], [x0, y + v.width_m / 2]])

    def draw(self, vehicles: Sequence[Vehicle]) -> np.ndarray:
        img = self.background.copy()
        # far ones first, so nearer vehicles occlude them
        for v in sorted(vehicles, key=lambda v: -self.bands[v.link_id].y0_m):
            poly = self.view.to_px(self.box_m(v)).astype(np.int32)
            cv2.fillConvexPoly(img, poly, (v.shade, v.shade, min(255, v.shade + 20)))
            cv2.polylines(img, [poly], True, (30, 30, 30), 1)
        o = self.options
        for k in range(o.poles):
            x = int((k + 1) * self.view.width / (o.poles + 1))
            cv2.rectangle(img, (x - 3, 0), (x + 3, self.view.height), (40, 40, 40), -1)
        out = img.astype(np.float32) * o.gain
        if o.noise_sd > 0:
            out += self.rng.normal(0, o.noise_sd, out.shape)
        return np.clip(out, 0, 255).astype(np.uint8)


@dataclass
class SyntheticRoad:
    """Vehicles arriving on each band (Poisson, ``rates`` veh/h per band), moving at their own
    speed with a car-following gap; the truth the tests and the benchmark count against."""

    view: View
    rates: Dict[str, float]  # link -> veh/h
    speed_mps: Tuple[float, float] = (8.0, 13.0)
    seed: int = 0
    min_gap_m: float = 3.0
    vehicles: List[Vehicle] = field(default_factory=list)
    speeds: Dict[int, float] = field(default_factory=dict)
    crossed: Dict[str, int] = field(default_factory=dict)  # truth: vehicles past the middle

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)
        self.bands = {b.link_id: b for b in self.view.bands}
        self.next_id = 1
        self.crossed = {lid: 0 for lid in self.rates}
        self.mid_speeds: Dict[str, List[float]] = {lid: [] for lid in self.rates}

    def step(self, dt: float) -> List[Vehicle]:
        L = self.view.length_m
        for lid, rate in self.rates.items():
            b = self.bands[lid]
            for lane in range(b.lanes):
                if self.rng.random() < rate / b.lanes * dt / 3600.0:
                    start = 0.0 if b.direction > 0 else L
                    last = [v for v in self.vehicles if v.link_id == lid and v.lane == lane]
                    if last:
                        gap = min(abs(v.x_m - start) for v in last) - 4.5
                        if gap < self.min_gap_m:
                            continue  # the entry is blocked: the vehicle never appears
                    v = Vehicle(self.next_id, lid, start, lane,
                                shade=int(self.rng.integers(150, 250)))
                    self.next_id += 1
                    self.vehicles.append(v)
                    self.speeds[v.vid] = float(self.rng.uniform(*self.speed_mps))
        for v in self.vehicles:
            b = self.bands[v.link_id]
            before = v.x_m
            v.x_m += b.direction * self.speeds[v.vid] * dt
            mid = L / 2
            if (before - mid) * (v.x_m - mid) <= 0 and before != v.x_m:
                self.crossed[v.link_id] += 1
                self.mid_speeds[v.link_id].append(self.speeds[v.vid])
        self.vehicles = [v for v in self.vehicles
                         if -6.0 <= v.x_m <= L + 6.0]
        return list(self.vehicles)
