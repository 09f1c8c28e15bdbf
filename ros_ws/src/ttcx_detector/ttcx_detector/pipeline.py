"""Video -> vehicles -> per-link counts and speeds (pure Python + OpenCV, no rclpy).

- Detection: a backend of ``ttcx_detector.backends``: ``mog2`` (OpenCV MOG2 background
  subtraction, no weights; re-learns its background after a slew) or ``yolo`` (a local weights
  file).
- Tracking: ByteTrack from Roboflow's maintained ``trackers`` package on ``supervision``
  detections.
- Counting: one line per link direction of the preset, across its lanes at the middle of the
  view; a track counts once when its bottom-centre crosses the line in the link's direction
  (a track id is never counted twice on a line); nothing is counted while the camera slews.
- Speed: the ground-plane position of each track (the inverse of the preset's homography)
  over its last frames; a link's speed is the mean over the tracks counted in the interval.

Presets come from YAML (``preset_from_dict``); a calibration whose homography is not
invertible, or a band that is malformed, is refused with the reason.
"""

from collections import Counter, defaultdict, deque
from dataclasses import dataclass
from typing import Dict, List, Mapping, Optional, Tuple

import cv2
import numpy as np
from ttcx_core.geometry import Band, perspective_view, View

from .backends import Mog2Detector  # noqa: F401  (the default backend, re-exported)


class CalibrationError(ValueError):
    pass


def check_homography(h) -> np.ndarray:
    h = np.asarray(h, dtype=np.float64)
    if h.shape != (3, 3) or not np.all(np.isfinite(h)):
        raise CalibrationError('homography must be a finite 3x3 matrix')
    if abs(np.linalg.det(h)) < 1e-12 or np.linalg.cond(h) > 1e12:
        raise CalibrationError('homography is not invertible')
    return h


def preset_from_dict(d: Mapping, where: str = 'preset') -> View:
    """A preset's view: ``{width, height, length_m, tilt | homography, bands: [{link, y0_m,
    lanes, direction}]}``; raises ValueError / CalibrationError naming the key."""
    try:
        bands = tuple(Band(str(b['link']), float(b['y0_m']), int(b.get('lanes', 1)),
                           int(b.get('direction', 1))) for b in d['bands'])
        width, height, length = int(d['width']), int(d['height']), float(d['length_m'])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f'{where}: bad or missing key ({e})') from None
    if not bands or any(b.direction not in (-1, 1) or b.lanes < 1 for b in bands):
        raise ValueError(f'{where}: bands need lanes >= 1 and direction +1 or -1')
    if 'homography' in d:
        return View(width, height, length, bands, check_homography(d['homography']))
    view = perspective_view(width, height, length, bands, float(d.get('tilt', 0.25)))
    check_homography(view.homography)
    return view


@dataclass
class LinkInterval:
    link_id: str
    count: int
    volume: float  # veh/h over the observed seconds
    speed: float  # m/s, NaN when no vehicle was counted


class CountingCore:
    """Detection + tracking + per-link line counting + speeds for one camera and preset."""

    def __init__(self, view: View, detector=None, frame_rate: float = 10.0,
                 history_frames: int = 5, backfill_s: float = 3.0):
        """:param backfill_s: tracks first seen this long after counting (re)started (a start or
            the end of a slew: the detector is still learning the background) and already past
            a line are counted when their speed puts the crossing after the start."""
        import supervision as sv
        from trackers import ByteTrackTracker
        self.sv = sv
        self.view = view
        self.detector = detector or Mog2Detector()
        self.inv = np.linalg.inv(check_homography(view.homography))
        self.tracker_cls = ByteTrackTracker
        self.frame_rate = frame_rate
        self.history = history_frames
        self.backfill_s = backfill_s
        self.refused = Counter()
        self.set_preset(view)

    def set_preset(self, view: View):
        """A new orientation: new lines, a new background, new tracks."""
        self.view = view
        self.inv = np.linalg.inv(check_homography(view.homography))
        # lost_track_buffer is in 30 FPS frames whatever the frame rate: 30 keeps a track one
        # second without a detection (at 5 FPS, int(frame_rate) frames would drop every track
        # between two frames)
        self.tracker = self.tracker_cls(frame_rate=self.frame_rate, minimum_consecutive_frames=2,
                                        lost_track_buffer=30)
        self.detector.reset()
        self.tracks: Dict[int, deque] = defaultdict(lambda: deque(maxlen=self.history))
        self.counted: Dict[str, set] = {b.link_id: set() for b in view.bands}
        self.last_tracks = (np.zeros((0, 4)), np.zeros(0, int))  # boxes, ids of the last frame
        self.born: Dict[int, Tuple[float, float]] = {}  # track id -> (time, x_m) first seen
        self.count_from = None  # time of the first frame after a reset (counting starts)
        self.begin_interval()

    def begin_interval(self):
        self.counts = {b.link_id: 0 for b in self.view.bands}
        self.speed_sum = {b.link_id: 0.0 for b in self.view.bands}
        self.speed_n = {b.link_id: 0 for b in self.view.bands}
        self.observed_s = 0.0

    def ground(self, px: np.ndarray) -> np.ndarray:
        p = cv2.perspectiveTransform(np.asarray(px, np.float64).reshape(-1, 1, 2), self.inv)
        return p.reshape(-1, 2)

    def _band(self, y_m: float) -> Optional[Band]:
        for b in self.view.bands:
            if b.y0_m <= y_m < b.y0_m + b.lanes * b.lane_w_m:
                return b
        return None

    def process(self, frame: np.ndarray, t: float, dt: float, slewing: bool = False):
        """One frame at time ``t`` covering ``dt`` seconds."""
        if slewing:
            self.detector.reset()
            self.count_from = None
            return
        if self.count_from is None:
            self.count_from = t
        self.observed_s += dt
        boxes, scores = self.detector.detect(frame)
        det = self.sv.Detections(xyxy=boxes.astype(np.float32),
                                 confidence=np.asarray(scores, np.float32))
        tracked = self.tracker.update(det, timestamp=t)
        self.last_tracks = (np.asarray(tracked.xyxy).reshape(-1, 4),
                            np.asarray(tracked.tracker_id).reshape(-1)) if len(tracked) \
            else (np.zeros((0, 4)), np.zeros(0, int))
        if len(tracked) == 0:
            return
        xyxy = tracked.xyxy
        ids = tracked.tracker_id
        # the box's bottom centre lies on the road at the vehicle's near side; its ground y is
        # in the band of the lane the vehicle drives in (give or take half a vehicle width)
        anchors = np.stack([(xyxy[:, 0] + xyxy[:, 2]) / 2, xyxy[:, 3]], axis=1)
        ground = self.ground(anchors)
        mid = self.view.length_m / 2
        for tid, (x_m, y_m) in zip(ids, ground):
            if tid < 0:
                continue
            hist = self.tracks[int(tid)]
            hist.append((t, float(x_m), float(y_m)))
            born_t, born_x = self.born.setdefault(int(tid), (t, float(x_m)))
            if len(hist) < 2:
                continue
            band = self._band(float(np.median([h[2] for h in hist])) - 0.9)
            if band is None or int(tid) in self.counted[band.link_id]:
                continue
            (t0, x0, _), (t1, x1, _) = hist[0], hist[-1]
            prev_x = hist[-2][1]
            crossed = (prev_x - mid) * (x_m - mid) <= 0 and \
                np.sign(x_m - prev_x) == band.direction
            if not crossed and len(hist) >= 3 and born_t <= self.count_from + self.backfill_s \
                    and np.sign(born_x - mid) == band.direction and t > born_t:
                # first seen already past the line while the background was being (re)learnt:
                # it crossed at born_t - (born_x - mid) / v; count it if that was after counting
                # started (no track existed before then, so this cannot count a vehicle twice)
                v = (x_m - born_x) / (t - born_t)
                crossed = np.sign(v) == band.direction and abs(v) > 0.5 and \
                    born_t - (born_x - mid) / v >= self.count_from - 1e-6
            if crossed:
                self.counted[band.link_id].add(int(tid))
                self.counts[band.link_id] += 1
                if t1 > t0:
                    self.speed_sum[band.link_id] += abs(x1 - x0) / (t1 - t0)
                    self.speed_n[band.link_id] += 1

    def close_interval(self) -> List[LinkInterval]:
        out = []
        for b in self.view.bands:
            c = self.counts[b.link_id]
            n = self.speed_n[b.link_id]
            out.append(LinkInterval(b.link_id, c,
                                    c * 3600.0 / self.observed_s if self.observed_s else 0.0,
                                    self.speed_sum[b.link_id] / n if n else float('nan')))
        self.begin_interval()
        return out


def presets_from_yaml(path) -> Dict[int, View]:
    """A camera's presets file::

        presets:
          0: {width: 640, height: 360, length_m: 60, tilt: 0.25,
              bands: [{link: "2-1", y0_m: 0, lanes: 3, direction: 1}, ...]}
          1: {...}

    keyed by orientation index; raises ValueError / CalibrationError naming the preset."""
    import yaml
    from pathlib import Path
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f'{path}: {e}') from None
    presets = (data or {}).get('presets') if isinstance(data, dict) else None
    if not isinstance(presets, dict) or not presets:
        raise ValueError(f'{path}: expected a presets: mapping of orientation index -> preset')
    out = {}
    for k, d in presets.items():
        if not isinstance(k, int) or k < 0 or not isinstance(d, dict):
            raise ValueError(f'{path}: presets.{k}: keys are orientation indices 0, 1, ...')
        out[k] = preset_from_dict(d, f'{path}: presets.{k}')
    return out


class IntervalCounter:
    """Frames in, one result per ``interval_s`` of video time out (``CountingCore`` per preset;
    an orientation without a preset is not counted, and says so)."""

    def __init__(self, presets: Mapping[int, View], interval_s: float = 60.0,
                 orientation: int = 0, frame_rate: float = 10.0, origin_s: float = 0.0,
                 detector=None):
        if interval_s <= 0:
            raise ValueError('interval_s must be > 0')
        self.presets = dict(presets)
        self.interval_s = float(interval_s)
        self.origin_s = float(origin_s)  # interval 0 starts here (the bridge's step 0)
        self.frame_rate = frame_rate
        self.detector = detector  # one backend for every preset (None: mog2)
        self.core = None
        self.orientation = None
        self.index = None  # interval being counted
        self.set_orientation(orientation)

    def set_orientation(self, k: int) -> bool:
        """:return: False when the camera has no preset for orientation ``k``."""
        if k == self.orientation:
            return k in self.presets
        self.orientation = k
        if k not in self.presets:
            self.core = None
            return False
        if self.core is None:
            self.core = CountingCore(self.presets[k], self.detector, frame_rate=self.frame_rate)
        else:
            self.core.set_preset(self.presets[k])
        return True

    def close(self):
        """:return: (interval index, orientation, observed seconds, [LinkInterval])."""
        observed = self.core.observed_s
        return self.index, self.orientation, observed, self.core.close_interval()

    def feed(self, frame: np.ndarray, t: float, dt: float, slewing: bool = False):
        """:return: [(interval index, orientation, observed s, [LinkInterval])] the frame
        closed."""
        done = []
        k = int((t - self.origin_s + 1e-9) // self.interval_s)
        if self.index is None:
            self.index = k
        if k > self.index and self.core is not None:
            done.append(self.close())
        self.index = max(self.index, k)
        if self.core is not None:
            self.core.process(frame, t, dt, slewing)
            end = self.origin_s + (self.index + 1) * self.interval_s
            if t + dt >= end - 1e-6:  # the interval's last frame: close it now (lockstep
                done.append(self.close())  # waits for this observation)
                self.index += 1
        return done


def count_clip(view: View, rates: Mapping[str, float], seconds: float, fps: float = 10.0,
               seed: int = 0, render_options=None) -> Tuple[Dict[str, int], Dict[str, int],
                                                           Dict[str, float], Dict[str, float]]:
    """Render a synthetic clip, count it; :return: (counted, truth, speed, true mean speed)."""
    from ttcx_sim_bridge.render import Renderer, RenderOptions, SyntheticRoad
    road = SyntheticRoad(view, dict(rates), seed=seed)
    renderer = Renderer(view, render_options or RenderOptions(seed=seed))
    core = CountingCore(view, frame_rate=fps)
    dt = 1.0 / fps
    for k in range(int(seconds * fps)):
        core.process(renderer.draw(road.step(dt)), k * dt, dt)
    res = core.close_interval()
    counted = {r.link_id: r.count for r in res}
    speed = {r.link_id: r.speed for r in res}
    true_speed = {lid: float(np.mean(s)) if s else float('nan')
                  for lid, s in road.mid_speeds.items()}
    return counted, dict(road.crossed), speed, true_speed


def annotate(frame: np.ndarray, core: Optional[CountingCore], slewing: bool = False) -> np.ndarray:
    """A BGR debug image: the counting line of every band with its link id and count so far,
    the last frame's tracks with their ids, and SLEWING when the camera moves."""
    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    if core is not None:
        view, mid = core.view, core.view.length_m / 2
        for b in view.bands:
            a, z = view.to_px([[mid, b.y0_m], [mid, b.y0_m + b.lanes * b.lane_w_m]])
            cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in z), (0, 200, 255), 2)
            cv2.putText(img, f'{b.link_id}: {core.counts[b.link_id]}',
                        (int(z[0]) + 4, int((a[1] + z[1]) / 2)), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        (0, 200, 255), 1, cv2.LINE_AA)
        for (x0, y0, x1, y1), tid in zip(*core.last_tracks):
            cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), (0, 255, 0), 1)
            cv2.putText(img, str(int(tid)), (int(x0), max(8, int(y0) - 2)),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 255, 0), 1, cv2.LINE_AA)
    if slewing:
        cv2.putText(img, 'SLEWING', (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1,
                    cv2.LINE_AA)
    return img
