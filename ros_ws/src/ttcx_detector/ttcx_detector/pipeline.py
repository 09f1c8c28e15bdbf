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
  over its last second before it crossed, as a robust slope (:func:`track_speed`: Theil-Sen,
  a duplicated frame dropped, an implausible result none); a link's speed is the mean over
  the tracks counted in the interval that have one.

Presets come from YAML (``preset_from_dict``); a calibration whose homography is not
invertible, or a band that is malformed, is refused with the reason.
"""

import math
from collections import Counter, defaultdict, deque
from dataclasses import dataclass, field
from typing import Deque, Dict, List, Mapping, Optional, Tuple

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


MODES = ('line', 'loop')
#: ``CountingCore.events`` keeps the latest this many crossings (a reader drains them: the count
#: command after every frame; the node does not read them, so a camera that counts for weeks
#: keeps no more than this)
EVENTS_KEPT = 10_000
#: every this many seconds of video the core forgets the tracks it has not seen for
#: ``max(FORGET_S, 2 x track buffer + 5 s)``: ByteTrack has dropped them and never gives an id
#: twice, so nothing of theirs is needed again (their history, first sighting, counted mark)
FORGET_S = 10.0
#: a track's speed is its ground path's slope over this long before it crossed the line
SPEED_WINDOW_S = 1.0
#: faster than this (250 km/h) is a tracking error (two vehicles' boxes joined under one id)
MAX_SPEED_M_S = 70.0
PATH_KEPT = 128  # samples of each track's ground path kept (4 s at 30 frames/s)
TRACK_NEW_SCORE = 0.25  # a detection that matches no track starts one from this score
TRACK_HIGH_SCORE = 0.25  # ByteTrack's first association; lower scores go to the second
#: what a preset may say of the real footage it sees (defaults: as on the twin's frames)
TUNING_KEYS = {'shadows': bool, 'min_width_m': float, 'split_width_m': float,
               'join_gap_m': float, 'track_buffer_s': float, 'loop_length_m': float,
               'loop_on': float, 'loop_off': float, 'min_area': int, 'var_threshold': float,
               'anchor_lift': float, 'min_track_s': float, 'band_margin_m': float,
               'split_born_m': float, 'stopped_s': float}
#: ``stopped_s``: frames a stopped vehicle stays foreground per frame of MOG2's memory
STOPPED_PER_MEMORY = math.log(1 / 0.9)
#: ``split_born_m``: a track first seen out of the box a counted track had this recently
SPLIT_LOOK_S = 1.0
#: ... and holding at least this share of its first box inside that box
SPLIT_INSIDE = 0.5


@dataclass(frozen=True)
class Preset(View):
    """A :class:`View` with where each band is counted and how (a file's presets; the twin's
    views are plain Views: line counting at the middle, no tuning).

    :param line_x_m: one per band: the ground x of its counting line / loop centre [m]
    :param mode: ``line`` (a track crossing the line) or ``loop`` (a virtual loop per lane,
        counted by occupancy on/off, as classic video detection systems count)
    :param tuning: ``TUNING_KEYS`` that differ from the defaults"""

    line_x_m: Tuple[float, ...] = ()
    mode: str = 'line'
    tuning: Mapping = field(default_factory=dict)


#: tuning keys that may be negative (a lift across the road can point either way)
SIGNED_KEYS = ('anchor_lift',)


def check_tuning_value(k: str, v):
    """A tuning value of the right kind: finite, and not negative but for ``SIGNED_KEYS``
    (a negative length or time, or a NaN, would silently turn a rule off); raises ValueError
    naming the key."""
    if TUNING_KEYS[k] in (int, float) and (not math.isfinite(v)
                                            or (v < 0 and k not in SIGNED_KEYS)):
        raise ValueError(f'tuning.{k}: {v!r}: expected a finite number'
                         + ('' if k in SIGNED_KEYS else ' >= 0'))
    return v


def parse_tuning(text: str) -> Dict:
    """``K=V,K=V`` -> a preset's ``tuning`` mapping (``TUNING_KEYS``' keys and types; a bool
    is 1 / true / yes or 0 / false / no); raises ValueError naming the item."""
    out = {}
    for item in filter(None, (t.strip() for t in text.split(','))):
        k, _, v = item.partition('=')
        k, v = k.strip(), v.strip()
        if k not in TUNING_KEYS or not v:
            raise ValueError(f'{item!r}: expected K=V with K one of '
                             f'{", ".join(sorted(TUNING_KEYS))}')
        kind = TUNING_KEYS[k]
        try:
            if kind is bool:
                if v.lower() not in ('1', 'true', 'yes', '0', 'false', 'no'):
                    raise ValueError
                out[k] = v.lower() in ('1', 'true', 'yes')
            else:
                out[k] = kind(v)
        except ValueError:
            raise ValueError(f'{item!r}: {v!r} is not a {kind.__name__}') from None
        check_tuning_value(k, out[k])
    return out


def line_positions(view: View) -> Tuple[float, ...]:
    """The ground x of each band's counting line: the preset's, else the middle of the view."""
    xs = getattr(view, 'line_x_m', ())
    return tuple(xs) if xs else tuple(view.length_m / 2 for _ in view.bands)


def tuning_of(view: View) -> Mapping:
    return getattr(view, 'tuning', {}) or {}


def detector_tuning(tuning: Mapping, frame_rate: float) -> Dict:
    """The part of a preset's tuning the ``mog2`` backend reads (``configure``'s keys):
    ``stopped_s`` (how long a vehicle that stops stays foreground) becomes the background's
    memory in frames at this frame rate: the road's weight (1 - 1/N)^n falls below MOG2's
    background ratio 0.9 after n = N ln(1/0.9) frames."""
    out = {k: tuning[k] for k in ('shadows', 'min_area', 'var_threshold') if k in tuning}
    if tuning.get('stopped_s', 0) > 0:
        out['memory_frames'] = max(10, int(round(tuning['stopped_s'] * frame_rate
                                                 / STOPPED_PER_MEMORY)))
    return out


def preset_from_dict(d: Mapping, where: str = 'preset') -> View:
    """A preset's view: ``{width, height, length_m, tilt | homography, bands: [{link, y0_m,
    lanes, direction, line_x_m}], mode: line | loop, tuning: {...}}``; raises ValueError /
    CalibrationError naming the key."""
    try:
        bands = tuple(Band(str(b['link']), float(b['y0_m']), int(b.get('lanes', 1)),
                           int(b.get('direction', 1)), float(b.get('lane_w_m', 3.5)))
                      for b in d['bands'])
        width, height, length = int(d['width']), int(d['height']), float(d['length_m'])
        line_x = tuple(float(b['line_x_m']) for b in d['bands'] if 'line_x_m' in b)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f'{where}: bad or missing key ({e})') from None
    if not bands or any(b.direction not in (-1, 1) or b.lanes < 1 for b in bands):
        raise ValueError(f'{where}: bands need lanes >= 1 and direction +1 or -1')
    if width < 16 or height < 16 or not length > 0:
        raise ValueError(f'{where}: width, height >= 16 px and length_m > 0 needed')
    if line_x and len(line_x) != len(bands):
        raise ValueError(f'{where}: bands: line_x_m must be given for every band or none')
    mode = str(d.get('mode', 'line'))
    if mode not in MODES:
        raise ValueError(f'{where}: mode: {mode!r} is not one of {", ".join(MODES)}')
    tuning = d.get('tuning') or {}
    if not isinstance(tuning, Mapping):
        raise ValueError(f'{where}: tuning: expected a mapping')
    for k, v in tuning.items():
        if k not in TUNING_KEYS:
            raise ValueError(f'{where}: tuning.{k}: unknown key (known: '
                             f'{", ".join(sorted(TUNING_KEYS))})')
        try:
            TUNING_KEYS[k](v)
        except (TypeError, ValueError):
            raise ValueError(f'{where}: tuning.{k}: {v!r} is not a {TUNING_KEYS[k].__name__}') \
                from None
    tuning = {k: TUNING_KEYS[k](v) for k, v in tuning.items()}
    try:
        for k, v in tuning.items():
            check_tuning_value(k, v)
    except ValueError as e:
        raise ValueError(f'{where}: {e}') from None
    if 'homography' in d:
        h = check_homography(d['homography'])
    else:
        h = perspective_view(width, height, length, bands,
                             float(d.get('tilt', 0.25))).homography
        check_homography(h)
    view = Preset(width, height, length, bands, h, line_x, mode, tuning)
    check_lines_in_frame(view, where)
    return view


def check_lines_in_frame(view: View, where: str = 'preset'):
    """Every band's counting line must be seen: both its ends inside the frame."""
    for i, (b, x) in enumerate(zip(view.bands, line_positions(view))):
        ends = view.to_px([[x, b.y0_m], [x, b.y0_m + b.lanes * b.lane_w_m]])
        if not np.all(np.isfinite(ends)) or np.any(ends < -0.5) or \
                np.any(ends[:, 0] > view.width + 0.5) or np.any(ends[:, 1] > view.height + 0.5):
            raise ValueError(f'{where}: bands[{i}] (link {b.link_id}): the counting line at '
                             f'x = {x:g} m falls outside the {view.width}x{view.height} frame '
                             f'(ends at {np.round(ends, 1).tolist()} px); move line_x_m')


@dataclass
class LinkInterval:
    link_id: str
    count: int
    volume: float  # veh/h over the observed seconds
    speed: float  # m/s, NaN when no vehicle was counted


def refine_boxes(boxes: np.ndarray, ground, tuning: Mapping, lane_w_m: float = 3.5
                 ) -> np.ndarray:
    """Real-footage fixes of background-subtraction blobs, in ground metres (a far car is small):

    - ``join_gap_m``: pieces of one vehicle (a bus broken by a window band, a truck by its
      trailer gap) stacked in the image, mostly overlapping across and closer than this along the
      road at the lower piece's bottom, are joined into one box;
    - ``split_width_m``: a blob whose bottom edge spans more than this across the road (two
      vehicles side by side in a dense queue, merged) is cut into ``round(width / lane width)``
      boxes side by side;
    - ``min_width_m``: a blob whose bottom edge spans less than this on the ground (a person,
      noise, a sway of a tree) is dropped.

    :param ground: pixels [N, 2] -> ground metres [N, 2] (the preset's inverse homography)"""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    if not len(boxes) or not tuning:
        return boxes
    join = tuning.get('join_gap_m', 0.0)
    if join > 0 and len(boxes) > 1:
        boxes = _join(boxes, ground, join)
    split, min_w = tuning.get('split_width_m', 0.0), tuning.get('min_width_m', 0.0)
    if not (split > 0 or min_w > 0):
        return boxes
    cx = (boxes[:, 0] + boxes[:, 2]) / 2
    ends = ground(np.concatenate([np.stack([boxes[:, 0], boxes[:, 3]], 1),
                                  np.stack([boxes[:, 2], boxes[:, 3]], 1),
                                  np.stack([cx, boxes[:, 3]], 1),
                                  np.stack([cx, boxes[:, 3] - 1], 1)]))
    n = len(boxes)
    left, right = ends[:n], ends[n:2 * n]
    across = np.abs(right[:, 1] - left[:, 1])
    extent = np.hypot(*(right - left).T)
    out = []
    for i, b in enumerate(boxes):
        if min_w > 0 and extent[i] < min_w:
            continue
        k = int(round(across[i] / lane_w_m)) if split > 0 and across[i] > split else 1
        if k <= 1:
            out.append(b)
            continue
        xs = np.linspace(b[0], b[2], k + 1)
        out.extend([(xs[j], b[1], xs[j + 1], b[3]) for j in range(k)])
    return np.asarray(out, np.float64).reshape(-1, 4)


def _join(boxes: np.ndarray, ground, gap_m: float) -> np.ndarray:
    """Merge, one pair at a time, the first pair (nearest box first, then the nearest partner)
    that overlaps across by 0.6 of the narrower and is within ``gap_m`` along the road."""
    boxes = boxes[np.argsort(-boxes[:, 3])]  # lowest bottom (nearest) first
    while len(boxes) > 1:
        cx = (boxes[:, 0] + boxes[:, 2]) / 2
        n = len(boxes)
        g = ground(np.concatenate([np.stack([cx, boxes[:, 3]], 1),
                                   np.stack([cx, boxes[:, 3] - 1.0], 1)]))
        m_per_px = np.maximum(np.hypot(*(g[n:] - g[:n]).T), 1e-6)  # at each box's bottom
        x0, y0, x1, y1 = (boxes[:, k] for k in range(4))
        over = np.minimum(x1[:, None], x1[None]) - np.maximum(x0[:, None], x0[None])
        narrow = np.minimum((x1 - x0)[:, None], (x1 - x0)[None])
        gap_px = np.maximum(np.maximum(y0[:, None] - y1[None], y0[None] - y1[:, None]), 0.0)
        ok = (narrow > 0) & (over >= 0.6 * narrow) & (gap_px * m_per_px[:, None] <= gap_m)
        np.fill_diagonal(ok, False)
        if not ok.any():
            break
        i = int(np.argmax(ok.any(axis=1)))
        j = int(np.argmax(ok[i]))
        a, b = boxes[i], boxes[j]
        u = np.array([min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])])
        boxes = np.vstack([np.delete(boxes, [i, j], axis=0), u])
        boxes = boxes[np.argsort(-boxes[:, 3])]
    return boxes


class LoopZones:
    """Virtual loops: one zone per lane of each band, ``length_m`` long around the band's
    counting line; a lane counts one vehicle each time its zone turns occupied (the share of
    foreground pixels rises above ``on``; it turns free again below ``off``: hysteresis), the way
    inductive loops and classic video detection systems count."""

    def __init__(self, view: View, length_m: float = 3.0, on: float = 0.35, off: float = 0.15,
                 hold_frames: int = 2):
        self.on, self.off, self.hold = on, off, hold_frames
        self.zones = []  # (band index, lane, mask, area)
        for i, (b, x) in enumerate(zip(view.bands, line_positions(view))):
            for lane in range(b.lanes):
                y0 = b.y0_m + lane * b.lane_w_m + 0.15 * b.lane_w_m
                y1 = b.y0_m + (lane + 1) * b.lane_w_m - 0.15 * b.lane_w_m
                poly = view.to_px([[x - length_m / 2, y0], [x + length_m / 2, y0],
                                   [x + length_m / 2, y1], [x - length_m / 2, y1]])
                mask = np.zeros((view.height, view.width), np.uint8)
                cv2.fillConvexPoly(mask, np.round(poly).astype(np.int32), 1)
                self.zones.append((i, lane, mask.astype(bool), max(int(mask.sum()), 1), poly))
        self.reset()

    def reset(self):
        self.state = [False] * len(self.zones)
        self.run = [0] * len(self.zones)  # frames the other state has been seen in a row

    def update(self, fg: np.ndarray) -> List[int]:
        """:param fg: foreground mask (non-zero = a vehicle); :return: band index per count."""
        fired = []
        for z, (i, _, mask, area, _) in enumerate(self.zones):
            occ = np.count_nonzero(fg[mask]) / area
            flip = occ >= self.on if not self.state[z] else occ < self.off
            self.run[z] = self.run[z] + 1 if flip else 0
            if self.run[z] >= self.hold:
                self.state[z], self.run[z] = not self.state[z], 0
                if self.state[z]:
                    fired.append(i)
        return fired


def boxes_mask(boxes: np.ndarray, height: int, width: int) -> np.ndarray:
    """A foreground mask from boxes (a detector without one): the lower half of each box."""
    fg = np.zeros((height, width), np.uint8)
    for x0, y0, x1, y1 in np.asarray(boxes).reshape(-1, 4):
        cv2.rectangle(fg, (int(x0), int((y0 + y1) / 2)), (int(x1), int(y1)), 255, -1)
    return fg


def track_speed(path, window_s: Optional[float] = None) -> float:
    """A track's speed [m/s] along the road from its ground path ``[(t, x_m), ...]`` (time
    order), over its last ``window_s``: the median of the slopes between every two samples
    (Theil-Sen), so that one box that jumps (a vehicle joining another, a shadow) moves it
    little, where two samples five frames apart gave a real highway's cars 47.8 m/s for 28.6.
    A sample at the very position of the one before (a duplicated frame: clips re-encoded at a
    higher frame rate repeat frames) is dropped. NaN with fewer than three samples over 0.2 s,
    or above ``MAX_SPEED_M_S``."""
    window_s = SPEED_WINDOW_S if window_s is None else window_s
    pts = []
    for t, x in path:
        if pts and x == pts[-1][1]:
            continue
        pts.append((t, x))
    if not pts:
        return float('nan')
    end = pts[-1][0]
    pts = [p for p in pts if p[0] >= end - window_s - 1e-9]
    if len(pts) < 3 or pts[-1][0] - pts[0][0] < 0.2:
        return float('nan')
    t = np.array([p[0] for p in pts])
    x = np.array([p[1] for p in pts])
    i, j = np.triu_indices(len(t), 1)
    dt = t[j] - t[i]
    ok = dt > 1e-6
    v = abs(float(np.median((x[j] - x[i])[ok] / dt[ok])))
    return v if v <= MAX_SPEED_M_S else float('nan')


class CountingCore:
    """Detection + tracking + per-link line (or virtual-loop) counting + speeds for one camera
    and preset."""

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
        # (time, link, track id or -1 loop), the latest EVENTS_KEPT
        self.events: Deque[Tuple[float, str, int]] = deque(maxlen=EVENTS_KEPT)
        self.set_preset(view)

    def set_preset(self, view: View):
        """A new orientation: new lines, a new background, new tracks."""
        self.view = view
        self.inv = np.linalg.inv(check_homography(view.homography))
        self.tuning = dict(tuning_of(view))
        self.lines = line_positions(view)
        self.mode = getattr(view, 'mode', 'line')
        # lost_track_buffer is in 30 FPS frames whatever the frame rate: 30 keeps a track one
        # second without a detection (at 5 FPS, int(frame_rate) frames would drop every track
        # between two frames); a preset's track_buffer_s keeps them longer (stop-and-go)
        buffer = int(round(30 * self.tuning.get('track_buffer_s', 1.0)))
        # scores: a trained detector's (yolo) as Ultralytics' own ByteTrack settings read them
        # (a new track from 0.25, the first association from 0.25, the boxes down to the
        # detector's 0.1 for the second); the trackers package's 0.7 / 0.6 started no track
        # for most cars of a real clip. mog2 scores every blob 1: no change there.
        self.tracker = self.tracker_cls(frame_rate=self.frame_rate, minimum_consecutive_frames=2,
                                        lost_track_buffer=max(1, buffer),
                                        track_activation_threshold=TRACK_NEW_SCORE,
                                        high_conf_det_threshold=TRACK_HIGH_SCORE)
        if hasattr(self.detector, 'configure'):
            self.detector.configure(**detector_tuning(self.tuning, self.frame_rate))
        self.detector.reset()
        self.loops = LoopZones(view, self.tuning.get('loop_length_m', 3.0),
                               self.tuning.get('loop_on', 0.35),
                               self.tuning.get('loop_off', 0.15)) if self.mode == 'loop' else None
        self.tracks: Dict[int, deque] = defaultdict(lambda: deque(maxlen=self.history))
        self.paths: Dict[int, deque] = defaultdict(lambda: deque(maxlen=PATH_KEPT))  # (t, x_m)
        self.counted: Dict[str, set] = {b.link_id: set() for b in view.bands}
        self.last_tracks = (np.zeros((0, 4)), np.zeros(0, int))  # boxes, ids of the last frame
        self.born: Dict[int, Tuple[float, float]] = {}  # track id -> (time, x_m) first seen
        self.pending: Dict[int, Tuple[str, float]] = {}  # crossed, not yet old enough to count
        self.split_from: Dict[int, int] = {}  # track id -> the counted track it came out of
        self.counted_boxes: Deque[Tuple[float, int, np.ndarray]] = deque()  # the last second's
        self.count_from = None  # time of the first frame after a reset (counting starts)
        self.forget_at = -np.inf  # video time of the next pass that forgets old tracks
        self.forget_after = max(FORGET_S, 2 * buffer / 30.0 + 5.0)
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
        # a preset's band_margin_m: a track just outside the outermost bands (its anchor
        # lifted past the kerb by a rough calibration or a tall vehicle) goes to the nearest
        margin = self.tuning.get('band_margin_m', 0.0)
        if margin > 0:
            dist = [max(b.y0_m - y_m, y_m - b.y0_m - b.lanes * b.lane_w_m)
                    for b in self.view.bands]
            k = int(np.argmin(dist))
            if dist[k] <= margin:
                return self.view.bands[k]
        return None

    def process(self, frame: np.ndarray, t: float, dt: float, slewing: bool = False):
        """One frame at time ``t`` covering ``dt`` seconds."""
        if slewing:
            self.detector.reset()
            if self.loops is not None:
                self.loops.reset()
            self.count_from = None
            return
        if self.count_from is None:
            self.count_from = t
        self.observed_s += dt
        boxes, scores = self.detector.detect(frame)
        if self.tuning and len(boxes):
            lane_w = float(np.median([b.lane_w_m for b in self.view.bands]))
            refined = refine_boxes(boxes, self.ground, self.tuning, lane_w)
            if len(refined) != len(boxes) or not np.array_equal(refined, boxes):
                boxes, scores = refined, np.ones(len(refined))
        if self.loops is not None and getattr(self.detector, 'frames', 1) > \
                getattr(self.detector, 'learn_frames', 0):
            fg = getattr(self.detector, 'last_mask', None)
            if fg is None:
                fg = boxes_mask(boxes, frame.shape[0], frame.shape[1])
            for i in self.loops.update(fg):
                lid = self.view.bands[i].link_id
                self.counts[lid] += 1
                self.events.append((t, lid, -1))
        det = self.sv.Detections(xyxy=np.asarray(boxes, np.float32).reshape(-1, 4),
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
        lift = self.tuning.get('anchor_lift', 0.9)
        line_of = {b.link_id: x for b, x in zip(self.view.bands, self.lines)}
        for tid, (x_m, y_m) in zip(ids, ground):
            if tid < 0:
                continue
            hist = self.tracks[int(tid)]
            hist.append((t, float(x_m), float(y_m)))
            self.paths[int(tid)].append((t, float(x_m)))
            born_t, born_x = self.born.setdefault(int(tid), (t, float(x_m)))
            if len(hist) < 2:
                continue
            band = self._band(float(np.median([h[2] for h in hist])) - lift)
            if band is None or int(tid) in self.counted[band.link_id]:
                continue
            mid = line_of[band.link_id]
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
                self.pending[int(tid)] = (band.link_id, track_speed(self.paths[int(tid)]))
        live = {int(i) for i in ids}
        if self.tuning.get('split_born_m', 0.0) > 0:
            self._split_born(t, xyxy, ids, live, line_of, lift)
        # a crossing counts once its track has lived min_track_s (a piece of a vehicle, a
        # shadow or a flicker that crosses and vanishes is not a vehicle)
        min_age = self.tuning.get('min_track_s', 0.0)
        for tid in list(self.pending):
            if tid not in live:
                if t - self.born[tid][0] > 5.0:  # lost for good before it was old enough
                    del self.pending[tid]
                continue
            if t - self.born[tid][0] + 1e-9 < min_age:
                continue
            lid, v = self.pending.pop(tid)
            if self.loops is None:
                self.counts[lid] += 1
                self.events.append((t, lid, tid))
            if np.isfinite(v):
                self.speed_sum[lid] += v
                self.speed_n[lid] += 1
        if t >= self.forget_at:
            self.forget_at = t + FORGET_S
            self.forget_tracks(t)

    def _split_born(self, t: float, xyxy: np.ndarray, ids: np.ndarray, live: set,
                    line_of: Mapping[str, float], lift: float):
        """Tuning ``split_born_m``: two vehicles that crossed a line as one blob (a queue seen
        along the road, the one behind hidden in the other's box) and separate past it. A track
        first seen (after counting started and the backfill's seconds) with at least
        ``SPLIT_INSIDE`` of its box inside the box that a track counted on a line had in the
        last ``SPLIT_LOOK_S`` is marked; for its first 5 s, from its third sample, it counts on
        that line once it is in the same band, was first seen at most ``split_born_m`` past
        the line and has moved from there in the band's direction (then, as every crossing,
        once it has lived ``min_track_s``).
        A bus or truck broken into pieces past the line counts twice under this rule: a preset
        turns it on where queues are seen along the road (``ttcx_detector.tune`` can choose
        it)."""
        counted = set().union(*self.counted.values())
        recent = self.counted_boxes
        while recent and recent[0][0] < t - SPLIT_LOOK_S - 1e-9:
            recent.popleft()
        late = self.count_from is not None and t > self.count_from + self.backfill_s
        for b, tid in zip(xyxy, ids):
            tid = int(tid)
            if tid < 0:
                continue
            if late and self.born.get(tid, (None,))[0] == t and len(self.tracks[tid]) == 1:
                area = max(float((b[2] - b[0]) * (b[3] - b[1])), 1e-6)
                for _, pid, pb in recent:
                    w = min(b[2], pb[2]) - max(b[0], pb[0])
                    h = min(b[3], pb[3]) - max(b[1], pb[1])
                    if pid != tid and w > 0 and h > 0 and w * h / area >= SPLIT_INSIDE:
                        self.split_from[tid] = pid
                        break
        for b, tid in zip(xyxy, ids):
            if int(tid) in counted:
                recent.append((t, int(tid), np.array(b, np.float64)))
        reach = self.tuning['split_born_m']
        for tid in list(self.split_from):
            if t - self.born[tid][0] > 5.0:
                del self.split_from[tid]
                continue
            hist = self.tracks[tid]
            if tid not in live or len(hist) < 3:
                continue
            band = self._band(float(np.median([h[2] for h in hist])) - lift)
            if band is None or self.split_from[tid] not in self.counted[band.link_id] or \
                    tid in self.counted[band.link_id]:
                continue
            born_x = self.born[tid][1]
            past = (born_x - line_of[band.link_id]) * band.direction
            if 0 <= past <= reach and np.sign(hist[-1][1] - born_x) == band.direction:
                del self.split_from[tid]
                self.counted[band.link_id].add(tid)
                self.pending[tid] = (band.link_id, track_speed(self.paths[tid]))

    def forget_tracks(self, t: float):
        """Drop what is kept of every track not seen since ``t - forget_after`` (a node that
        counts for days would otherwise keep every track it ever saw)."""
        old = [tid for tid, hist in self.tracks.items()
               if not hist or hist[-1][0] < t - self.forget_after]
        for tid in old:
            del self.tracks[tid]
            self.paths.pop(tid, None)
            self.born.pop(tid, None)
            self.pending.pop(tid, None)
            self.split_from.pop(tid, None)
            for ids in self.counted.values():
                ids.discard(tid)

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


LINE_BGR = (0, 200, 255)  # the counting lines on a debug image


def annotate(frame: np.ndarray, core: Optional[CountingCore], slewing: bool = False) -> np.ndarray:
    """A BGR debug image: the counting line of every band with its link id and count so far,
    the last frame's tracks with their ids, and SLEWING when the camera moves."""
    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    if core is not None:
        view = core.view
        if core.loops is not None:
            for z, (_, _, _, _, poly) in enumerate(core.loops.zones):
                cv2.polylines(img, [np.round(poly).astype(np.int32)], True,
                              (0, 0, 255) if core.loops.state[z] else (255, 128, 0), 1)
        for b, mid in zip(view.bands, core.lines):
            a, z = view.to_px([[mid, b.y0_m], [mid, b.y0_m + b.lanes * b.lane_w_m]])
            cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in z), LINE_BGR, 2)
            cv2.putText(img, f'{b.link_id}: {core.counts[b.link_id]}',
                        (int(z[0]) + 4, int((a[1] + z[1]) / 2)), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        LINE_BGR, 1, cv2.LINE_AA)
        for (x0, y0, x1, y1), tid in zip(*core.last_tracks):
            cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), (0, 255, 0), 1)
            cv2.putText(img, str(int(tid)), (int(x0), max(8, int(y0) - 2)),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 255, 0), 1, cv2.LINE_AA)
    if slewing:
        cv2.putText(img, 'SLEWING', (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1,
                    cv2.LINE_AA)
    return img
