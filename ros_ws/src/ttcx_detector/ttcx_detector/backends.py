"""Detection backends behind one interface (pure Python + OpenCV, no rclpy).

A backend has a ``name``, ``reset()`` (forget what it learnt of the scene: called after a slew)
and ``detect(frame) -> (boxes, scores)`` with ``boxes`` an ``[N, 4]`` array of pixel corners
``(x0, y0, x1, y1)`` and ``scores`` ``[N]`` confidences in 0..1.

- ``mog2`` (the default, no weights): OpenCV MOG2 background subtraction, morphology,
  connected components.
- ``yolo``: a YOLOv8/YOLO11-family detector on a weights file the user gives. An ``.onnx`` file
  (``yolo export model=yolov8n.pt format=onnx``) runs on OpenCV's DNN module, so it needs no
  extra package; a ``.pt`` file needs the ``ultralytics`` package, which is not in our pins
  (AGPL-3.0, and it pulls torchvision and more; install it yourself). Nothing is ever
  downloaded: a missing or unreadable file is a ``DetectorConfigError`` at start-up.
"""

from pathlib import Path
from typing import Sequence, Tuple

import cv2
import numpy as np

COCO_VEHICLES = (2, 3, 5, 7)  # COCO class ids: car, motorcycle, bus, truck
BACKENDS = ('mog2', 'yolo')


class DetectorConfigError(ValueError):
    """A backend that cannot start (bad name, missing or unreadable weights)."""


def _no_boxes() -> Tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, 4)), np.zeros(0)


class Mog2Detector:
    """Moving blobs as boxes; every blob scores 1. ``last_mask`` is the last foreground mask
    (255 = vehicle), which the virtual loops read.

    :param shadows: MOG2's shadow detection (a pixel darker than the background by a similar
        factor in every channel is a shadow, not a vehicle): on for real footage with cast
        shadows; off on the twin's frames, whose dark grey cars it would take for shadows.
    :param memory_frames: 0 (the default): OpenCV's own learning rate, which starts fast after
        each reset (1 / (2 × frames seen)) and settles at 1 / ``history``; a vehicle that stops
        then fades into the background in about 22 frames (under a second at 25 frames/s:
        the road's weight falls below MOG2's background ratio, 0.9). N > 0: the rate is 1 / N
        from the first frame after the learnt median, so a stopped vehicle stays foreground
        for about N / 9 frames (a queue at a red light)."""

    name = 'mog2'

    def __init__(self, min_area: int = 60, history: int = 200, var_threshold: float = 25.0,
                 learn_frames: int = 10, shadows: bool = False, memory_frames: int = 0):
        self.min_area = min_area
        self.history, self.var_threshold = history, var_threshold
        self.learn_frames = learn_frames
        self.shadows = shadows
        self.memory_frames = int(memory_frames)
        self.made_with = {'shadows': shadows, 'min_area': min_area,
                          'var_threshold': var_threshold, 'memory_frames': self.memory_frames}
        self.kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        self.last_mask = None
        self.reset()

    def configure(self, shadows=None, min_area=None, var_threshold=None, memory_frames=None):
        """A preset's tuning (takes effect at the next ``reset``). A key not given goes back to
        the value the detector was made with: a preset without ``shadows`` after one with it
        (a camera's other orientation) does not inherit it."""
        given = {'shadows': shadows, 'min_area': min_area, 'var_threshold': var_threshold,
                 'memory_frames': memory_frames}
        v = {k: self.made_with[k] if x is None else x for k, x in given.items()}
        self.shadows, self.min_area = bool(v['shadows']), int(v['min_area'])
        self.var_threshold, self.memory_frames = float(v['var_threshold']), \
            int(v['memory_frames'])

    def reset(self):
        """Forget the background (after a slew the scene is another one)."""
        self.bg = cv2.createBackgroundSubtractorMOG2(self.memory_frames or self.history,
                                                     self.var_threshold,
                                                     detectShadows=self.shadows)
        self.rate = 1.0 / self.memory_frames if self.memory_frames > 0 else -1
        self.frames = 0
        self.learning = []
        self.last_mask = None

    def detect(self, frame: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        # shadows are told apart by colour: MOG2 then models the colour frame
        gray = frame if frame.ndim == 2 or self.shadows else \
            cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        self.frames += 1
        if self.frames <= self.learn_frames:
            # the first frames after a start or a slew: the background is their per-pixel
            # median (vehicles that move are not in it, so they leave no ghosts behind)
            self.learning.append(gray)
            if self.frames == self.learn_frames:
                median = np.median(np.stack(self.learning), axis=0).astype(np.uint8)
                for _ in range(3):
                    self.bg.apply(median, learningRate=1.0)
                self.learning = []
            return _no_boxes()
        mask = self.bg.apply(gray, learningRate=self.rate)
        if self.shadows:  # 127 = shadow, 255 = foreground
            mask = cv2.threshold(mask, 200, 255, cv2.THRESH_BINARY)[1]
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self.kernel)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.kernel, iterations=2)
        self.last_mask = mask
        _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        boxes = [(x, y, x + w, y + h) for x, y, w, h, a in stats[1:] if a >= self.min_area]
        boxes = np.array(boxes, dtype=np.float64).reshape(-1, 4)
        return boxes, np.ones(len(boxes))


def letterbox(frame: np.ndarray, size: int) -> Tuple[np.ndarray, float, float, float]:
    """Resize keeping the aspect ratio into a ``size`` x ``size`` grey canvas (YOLO's input).

    :return: (canvas, scale, pad_x, pad_y): a canvas pixel p is frame pixel (p - pad) / scale.
    """
    h, w = frame.shape[:2]
    scale = size / max(h, w)
    nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
    pad_x, pad_y = (size - nw) / 2, (size - nh) / 2
    canvas = np.full((size, size, 3), 114, np.uint8)
    x0, y0 = int(round(pad_x - 0.1)), int(round(pad_y - 0.1))
    canvas[y0:y0 + nh, x0:x0 + nw] = cv2.resize(frame, (nw, nh), interpolation=cv2.INTER_LINEAR)
    return canvas, scale, float(x0), float(y0)


def decode_yolo(out: np.ndarray, scale: float, pad_x: float, pad_y: float, width: int,
                height: int, conf: float = 0.25, iou: float = 0.45,
                classes: Sequence[int] = COCO_VEHICLES) -> Tuple[np.ndarray, np.ndarray]:
    """YOLOv8-layout output ``[1, 4 + C, N]`` (centre x, centre y, width, height in input
    pixels, then C class scores) -> boxes in frame pixels and scores, after the class filter,
    the score threshold and non-maximum suppression."""
    pred = np.asarray(out, np.float32).reshape(out.shape[-2], out.shape[-1]).T  # [N, 4 + C]
    scores = pred[:, 4:]
    cls = scores.argmax(axis=1)
    best = scores[np.arange(len(pred)), cls]
    keep = (best >= conf) & np.isin(cls, list(classes))
    if not keep.any():
        return _no_boxes()
    p, best = pred[keep], best[keep]
    xyxy = np.stack([p[:, 0] - p[:, 2] / 2, p[:, 1] - p[:, 3] / 2,
                     p[:, 0] + p[:, 2] / 2, p[:, 1] + p[:, 3] / 2], axis=1)
    xyxy = (xyxy - [pad_x, pad_y, pad_x, pad_y]) / scale
    xyxy = np.clip(xyxy, 0, [width, height, width, height])
    wh = np.stack([xyxy[:, 0], xyxy[:, 1], xyxy[:, 2] - xyxy[:, 0], xyxy[:, 3] - xyxy[:, 1]], 1)
    idx = np.asarray(cv2.dnn.NMSBoxes(wh.tolist(), best.tolist(), conf, iou)).reshape(-1)
    return xyxy[idx].astype(np.float64), best[idx].astype(np.float64)


class YoloDetector:
    """A YOLO model on a local weights file (see the module docstring); vehicles only."""

    name = 'yolo'

    def __init__(self, weights: str, input_size: int = 640, conf: float = 0.1,
                 iou: float = 0.45, classes: Sequence[int] = COCO_VEHICLES):
        """``conf`` 0.1: boxes down to ByteTrack's low threshold reach the tracker, which
        starts tracks from 0.25 only (``pipeline.TRACK_NEW_SCORE``)."""
        if not weights:
            raise DetectorConfigError(
                'the yolo backend needs a weights file (parameter weights); TTC-X never '
                'downloads one: export a model where you have one (yolo export '
                'model=yolov8n.pt format=onnx) and give the path')
        path = Path(weights).expanduser()
        if not path.is_file():
            raise DetectorConfigError(f'yolo weights file {path} does not exist (nothing is '
                                      'downloaded; give a local .onnx or .pt file)')
        self.path, self.size = path, int(input_size)
        self.conf, self.iou, self.classes = float(conf), float(iou), tuple(classes)
        if path.suffix == '.onnx':
            try:
                self.net = cv2.dnn.readNetFromONNX(str(path))
                self._check_layout()
            except cv2.error as e:
                raise DetectorConfigError(f'{path}: OpenCV cannot run this ONNX model '
                                          f'({str(e).strip().splitlines()[-1]})') from None
            self.model = None
        elif path.suffix == '.pt':
            try:
                from ultralytics import YOLO
            except ImportError:
                raise DetectorConfigError(
                    f'{path}: .pt weights need the ultralytics package, which TTC-X does not '
                    'pin (pip install ultralytics), or export the model to ONNX') from None
            self.model, self.net = YOLO(str(path)), None
        else:
            raise DetectorConfigError(f'{path}: yolo weights must be an .onnx or a .pt file')

    def _forward(self, frame: np.ndarray):
        canvas, scale, px, py = letterbox(frame, self.size)
        blob = cv2.dnn.blobFromImage(canvas, 1 / 255.0, swapRB=True)
        self.net.setInput(blob)
        return self.net.forward(), scale, px, py

    def _check_layout(self):
        out, *_ = self._forward(np.zeros((self.size, self.size, 3), np.uint8))
        if out.ndim != 3 or out.shape[0] != 1 or out.shape[1] < 5:
            raise DetectorConfigError(
                f'{self.path}: output shape {tuple(out.shape)} is not the YOLOv8 layout '
                '[1, 4 + classes, boxes]')
        if max(self.classes) >= out.shape[1] - 4:
            raise DetectorConfigError(f'{self.path}: {out.shape[1] - 4} classes; the vehicle '
                                      f'classes {self.classes} are not all among them')

    def reset(self):
        pass  # frame by frame: nothing learnt of the scene

    def detect(self, frame: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        bgr = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame
        h, w = bgr.shape[:2]
        if self.model is not None:
            r = self.model.predict(bgr, conf=self.conf, iou=self.iou, classes=list(self.classes),
                                   imgsz=self.size, verbose=False)[0]
            return (r.boxes.xyxy.cpu().numpy().astype(np.float64),
                    r.boxes.conf.cpu().numpy().astype(np.float64))
        out, scale, px, py = self._forward(bgr)
        return decode_yolo(out, scale, px, py, w, h, self.conf, self.iou, self.classes)


def make_detector(name: str = 'mog2', weights: str = '', **kw):
    """The backend called ``name``; raises DetectorConfigError with the reason."""
    if name == 'mog2':
        return Mog2Detector(**kw)
    if name == 'yolo':
        return YoloDetector(weights, **kw)
    raise DetectorConfigError(f'unknown detection backend {name!r} (known: '
                              f'{", ".join(BACKENDS)})')
