"""Detection backends: the yolo path on a real ONNX graph with YOLOv8's output layout (exported
here by torch, run by OpenCV DNN: letterbox, decode, class filter, NMS back to frame pixels),
and its start-up errors; no weights are ever downloaded."""

import numpy as np
import pytest
from ttcx_detector.backends import (decode_yolo, DetectorConfigError, letterbox, make_detector,
                                    Mog2Detector, YoloDetector)

# torch 2.13 warns that its TorchScript-based ONNX exporter is legacy (the new one needs
# onnxscript, which we do not pin)
pytestmark = pytest.mark.filterwarnings('ignore::DeprecationWarning')


def grid_yolo_onnx(path, size=640, cells=4):
    """A toy 'YOLO': one anchor per cell of a ``cells`` x ``cells`` grid of the input, its box the
    cell, its 'car' score (COCO class 2) the cell's mean brightness, its 'person' score (class 0)
    a constant 0.3; output [1, 84, cells^2] like ``yolo export format=onnx``."""
    import torch

    class Grid(torch.nn.Module):
        def forward(self, x):  # x: [1, 3, size, size] in 0..1
            n = cells * cells
            bright = torch.nn.functional.adaptive_avg_pool2d(x, (cells, cells)).mean(1)
            step = size / cells
            c = torch.arange(cells, dtype=torch.float32) * step + step / 2
            cy, cx = torch.meshgrid(c, c, indexing='ij')
            wh = torch.full((1, 1, n), step)
            box = torch.cat([cx.reshape(1, 1, n), cy.reshape(1, 1, n), wh, wh], 1)
            person = torch.full((1, 1, n), 0.3)
            zero = torch.zeros(1, 1, n)
            cls = torch.cat([person, zero, bright.reshape(1, 1, n), zero.expand(1, 77, n)], 1)
            return torch.cat([box, cls], 1)

    torch.onnx.export(Grid(), torch.zeros(1, 3, size, size), str(path), dynamo=False,
                      opset_version=13)
    return path


def test_letterbox_maps_canvas_pixels_back_to_the_frame():
    frame = np.zeros((360, 640, 3), np.uint8)
    canvas, scale, px, py = letterbox(frame, 640)
    assert canvas.shape == (640, 640, 3) and scale == 1.0 and (px, py) == (0.0, 140.0)
    assert (canvas[:140] == 114).all() and (canvas[140:500] == 0).all()


def test_decode_filters_classes_thresholds_and_suppresses_duplicates():
    # three candidates: a car, the same car shifted by 2 px (NMS removes it), a person (filtered)
    out = np.zeros((1, 84, 3), np.float32)
    out[0, :4, 0] = [100, 200, 40, 20]
    out[0, 4 + 2, 0] = 0.9
    out[0, :4, 1] = [102, 200, 40, 20]
    out[0, 4 + 2, 1] = 0.8
    out[0, :4, 2] = [300, 300, 40, 80]
    out[0, 4 + 0, 2] = 0.95
    boxes, scores = decode_yolo(out, scale=0.5, pad_x=0.0, pad_y=140.0, width=1280, height=720)
    assert boxes.shape == (1, 4) and scores == pytest.approx([0.9])
    assert boxes[0] == pytest.approx([160, 100, 240, 140])  # (cx±w/2, cy-140±h/2) / 0.5


def test_yolo_on_an_onnx_model_finds_the_bright_vehicle(tmp_path):
    # the letterbox's grey padding scores 114/255 = 0.45 as a 'car': above the default 0.25
    det = make_detector('yolo', str(grid_yolo_onnx(tmp_path / 'grid.onnx')), conf=0.6)
    assert isinstance(det, YoloDetector) and det.name == 'yolo'
    frame = np.zeros((360, 640), np.uint8)  # mono, like the twin's frames
    # cell (row 1, col 2) of the 640x640 letterboxed input spans x 320-480, y 160-320, i.e.
    # frame rows 20-180 (the canvas is padded by 140 above)
    frame[20:180, 320:480] = 255
    boxes, scores = det.detect(frame)
    assert len(boxes) == 1 and scores[0] > 0.9
    assert boxes[0] == pytest.approx([320, 20, 480, 180], abs=1.0)
    assert len(det.detect(np.zeros((360, 640, 3), np.uint8))[0]) == 0  # the 'person' class
    det.reset()  # stateless: allowed at every slew


def test_yolo_start_up_errors_name_the_cause_and_never_download(tmp_path):
    with pytest.raises(DetectorConfigError, match='needs a weights file'):
        make_detector('yolo', '')
    with pytest.raises(DetectorConfigError, match='does not exist'):
        make_detector('yolo', str(tmp_path / 'yolov8n.onnx'))
    garbage = tmp_path / 'broken.onnx'
    garbage.write_bytes(b'\x00not a model' * 10)
    with pytest.raises(DetectorConfigError, match='OpenCV cannot run this ONNX model'):
        make_detector('yolo', str(garbage))
    other = tmp_path / 'weights.bin'
    other.write_bytes(b'x')
    with pytest.raises(DetectorConfigError, match='an .onnx or a .pt file'):
        make_detector('yolo', str(other))
    pt = tmp_path / 'yolov8n.pt'
    pt.write_bytes(b'x')
    try:
        import ultralytics  # noqa: F401
    except ImportError:
        with pytest.raises(DetectorConfigError, match='need the ultralytics package'):
            make_detector('yolo', str(pt))
    with pytest.raises(DetectorConfigError, match="unknown detection backend 'ssd'"):
        make_detector('ssd')


def test_a_model_with_another_output_layout_is_refused_at_start_up(tmp_path):
    import torch

    class Classifier(torch.nn.Module):
        def forward(self, x):
            return x.mean((2, 3))  # [1, 3]: not [1, 4 + C, N]

    path = tmp_path / 'cls.onnx'
    torch.onnx.export(Classifier(), torch.zeros(1, 3, 64, 64), str(path), dynamo=False,
                      opset_version=13)
    with pytest.raises(DetectorConfigError, match='not the YOLOv8 layout'):
        YoloDetector(str(path), input_size=64)


def test_mog2_is_the_default_and_scores_its_blobs_one():
    det = make_detector()
    assert isinstance(det, Mog2Detector)
    boxes, scores = det.detect(np.zeros((90, 160), np.uint8))
    assert boxes.shape == (0, 4) and scores.shape == (0,)


def _stopped_vehicle_frames(det, rng, after=300):
    """Frames of an empty road, then a bright box that stops there: how many frames the box
    stays a detection."""
    road = np.full((60, 60), 100, np.uint8)

    def noisy(f):
        return np.clip(f + rng.normal(0, 2, f.shape), 0, 255).astype(np.uint8)

    for _ in range(after):
        det.detect(noisy(road))
    car = road.copy()
    car[20:40, 20:40] = 180
    for n in range(1, 5000):
        if len(det.detect(noisy(car))[0]) == 0:
            return n
    return 5000


def test_a_longer_background_memory_keeps_a_stopped_vehicle_in_the_foreground():
    # OpenCV's own rate: the road's weight falls under the background ratio in ~22 frames
    quick = _stopped_vehicle_frames(Mog2Detector(), np.random.default_rng(0))
    kept = _stopped_vehicle_frames(Mog2Detector(memory_frames=900), np.random.default_rng(0))
    assert quick < 40
    assert 80 <= kept <= 120  # N ln(1 / 0.9) = 95 frames


def test_a_preset_without_a_detector_key_gets_the_detectors_own_value_back():
    det = Mog2Detector(min_area=80)
    det.configure(shadows=True, min_area=30, memory_frames=500)  # one orientation's tuning
    assert (det.shadows, det.min_area, det.memory_frames) == (True, 30, 500)
    det.configure()  # the camera's next orientation tunes none of them
    det.reset()
    assert (det.shadows, det.min_area, det.var_threshold, det.memory_frames) == \
        (False, 80, 25.0, 0)
    assert det.rate == -1
