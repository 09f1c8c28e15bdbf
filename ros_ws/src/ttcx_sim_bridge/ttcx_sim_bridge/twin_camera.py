"""Rendered frames of what a simulated PTC sees in the SUMO twin, with the exact truth alongside
(pure Python; libsumo through the running ``SumoSim``).

For the camera's current orientation every covered link becomes a band of its lanes on a
``visible_m`` stretch next to the camera's junction (the end of an inbound link, the start of an
outbound one). Once per SUMO step (``sample``, from ``SumoSim.advance(on_substep=...)``) the
vehicles on those stretches are read (lane position, lane, speed, length); ``frames`` renders
``fps`` frames per SUMO second by moving each vehicle on at its speed. The truth is the number of
vehicles crossing the middle of the stretch, per link and direction: what the detector's
counting line should see.
"""

from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np
from ttcx_core.geometry import twin_view

from .render import Renderer, RenderOptions, Vehicle


class TwinCameraView:

    def __init__(self, sim, camera_id: str, orientation: int, visible_m: float = 60.0,
                 width: int = 640, height: int = 360, options: RenderOptions = None):
        net = sim.net
        index = net.link_index()
        self.sim = sim
        self.orientation = orientation
        self.visible_m = float(visible_m)
        self.view = twin_view(net, camera_id, orientation, visible_m, width, height)
        self.items = []  # (link id, SUMO edge, lane length, inbound)
        for b in self.view.bands:
            edge = sim.edges[index[b.link_id]]
            length = float(sim.sumo.lane.getLength(f'{edge}_0'))
            self.items.append((b.link_id, edge, length, b.direction > 0))
        self.renderer = Renderer(self.view, options or RenderOptions())
        self.ids: Dict[str, int] = {}
        self.prev_x: Dict[str, float] = {}
        self.crossed = {lid: 0 for lid, *_ in self.items}
        self.crossed_speed = {lid: 0.0 for lid, *_ in self.items}  # sum over crossings [m/s]
        self.current: List[Tuple[Vehicle, float]] = []

    def _x(self, pos: float, length: float, inbound: bool) -> float:
        return pos - (length - self.visible_m) if inbound else self.visible_m - pos

    def sample(self, _time_s: float = 0.0) -> None:
        v = self.sim.sumo.vehicle
        mid = self.visible_m / 2
        out = []
        seen = {}
        for lid, edge, length, inbound in self.items:
            lanes = self.view.bands[[b.link_id for b in self.view.bands].index(lid)].lanes
            direction = 1 if inbound else -1
            for vid in self.sim.sumo.edge.getLastStepVehicleIDs(edge):
                if vid in self.sim.uncounted:  # a bicycle: the measured volumes leave it out
                    continue
                x = self._x(float(v.getLanePosition(vid)), length, inbound)
                seen[vid] = x
                before = self.prev_x.get(vid)
                if before is not None and (before - mid) * (x - mid) <= 0 and \
                        np.sign(x - before) == direction:
                    self.crossed[lid] += 1
                    self.crossed_speed[lid] += float(v.getSpeed(vid))
                if -6.0 <= x <= self.visible_m + 6.0:
                    num = self.ids.setdefault(vid, len(self.ids) + 1)
                    veh = Vehicle(num, lid, x, min(int(v.getLaneIndex(vid)), lanes - 1),
                                  length_m=float(v.getLength(vid)),
                                  shade=150 + (num * 37) % 100)
                    out.append((veh, direction * float(v.getSpeed(vid))))
        self.prev_x = seen
        self.current = out

    def take_truth(self) -> Dict[str, Tuple[int, float]]:
        """:return: link id -> (vehicles that crossed the middle since the last call, their mean
        speed in m/s or NaN); the counters start again from zero."""
        out = {lid: (n, self.crossed_speed[lid] / n if n else float('nan'))
               for lid, n in self.crossed.items()}
        self.crossed = dict.fromkeys(self.crossed, 0)
        self.crossed_speed = dict.fromkeys(self.crossed_speed, 0.0)
        return out

    def frames(self, n: int, dt: float, offset_s: float = 0.0):
        """``n`` frames ``dt`` apart from ``offset_s`` after the last sample (vehicles moved on,
        or back for a negative offset, at their speed)."""
        for k in range(n):
            tau = offset_s + k * dt
            vs = [Vehicle(veh.vid, veh.link_id, veh.x_m + speed * tau, veh.lane,
                          veh.length_m, veh.width_m, veh.shade)
                  for veh, speed in self.current]
            yield self.renderer.draw(vs)


@dataclass(frozen=True)
class StepTruth:
    """What the detector of a rendered camera should have counted in one control step: the
    vehicles across the middle of each band, over the seconds the camera was not slewing.

    :param interval_s: seconds of the step the camera was not slewing [s]
    :param orientation: the camera's orientation
    :param slewing: the camera slewed the whole step (nothing observed)
    :param link_ids: the links of the camera's view
    :param volumes: crossings per link over ``interval_s`` [veh/h]
    :param speeds: mean speed of those crossings per link [m/s]
    :param counts: crossings per link [veh]
    """

    interval_s: float
    orientation: int
    slewing: bool
    link_ids: List[str]
    volumes: List[float]
    speeds: List[float]
    counts: List[int]


class TwinCameras:
    """The rendered cameras of a running twin: a :class:`TwinCameraView` per camera (made again
    when its orientation changes), its frames after each SUMO step and its exact crossings per
    control step. The bridge node only turns them into messages.

    :param sim: the running ``SumoSim``
    :param cameras: the simulated PTCs (``cameras.SimCameras``: orientation and slew of each)
    :param camera_ids: the cameras to render
    :param fps: rendered frames per simulated second [Hz]
    :param width: frame width [px]
    :param height: frame height [px]
    """

    def __init__(self, sim, cameras, camera_ids: Sequence[str], fps: float, width: int,
                 height: int):
        self.sim, self.cameras = sim, cameras
        self.camera_ids = list(camera_ids)
        self.fps, self.width, self.height = float(fps), int(width), int(height)
        self.views: Dict[str, TwinCameraView] = {}

    def after_substep(self, t: float) -> List[Tuple[str, float, np.ndarray]]:
        """After the SUMO step that ended at ``t`` [s]: every rendered camera's frames of that
        second as (camera id, stamp [s], mono8 image)."""
        dt_sim = self.sim.config.sim_step_s
        n = max(1, int(round(self.fps * dt_sim)))
        out = []
        for cid in self.camera_ids:
            cam = self.cameras.cams[cid]
            view = self.views.get(cid)
            if view is None or view.orientation != cam.orientation:
                view = self.views[cid] = TwinCameraView(self.sim, cid, cam.orientation,
                                                        width=self.width, height=self.height)
            view.sample(t)
            if t <= cam.slew_until_s:
                view.take_truth()  # a slewing camera sees nothing: no crossing counts
            for k, frame in enumerate(view.frames(n, 1.0 / self.fps, offset_s=-dt_sim)):
                gray = np.ascontiguousarray(frame.mean(axis=2).astype(np.uint8))
                out.append((cid, t - dt_sim + k / self.fps, gray))
        return out

    def step_truth(self, camera_id: str, step_start: float) -> StepTruth:
        """The crossings of ``camera_id`` since the last call (the step that began at
        ``step_start`` [s])."""
        cam = self.cameras.cams[camera_id]
        view = self.views.get(camera_id)
        truth = view.take_truth() if view is not None else {}
        step_s = self.sim.config.step_s
        observed = step_s - min(step_s, max(0.0, cam.slew_until_s - step_start))
        links = list(truth)
        return StepTruth(
            interval_s=observed, orientation=cam.orientation, slewing=observed <= 0,
            link_ids=links,
            volumes=[truth[k][0] * 3600.0 / observed if observed > 0 else 0.0 for k in links],
            speeds=[truth[k][1] for k in links], counts=[truth[k][0] for k in links])
