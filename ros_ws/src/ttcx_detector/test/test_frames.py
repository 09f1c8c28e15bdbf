"""Frame checks, Image decoding without cv_bridge, and the reconnecting video source."""

import cv2
import numpy as np

from ttcx_detector.frames import FrameChecker, image_msg_to_array, VideoSource


def test_frame_checker_rejects_empty_wrongly_encoded_and_resized_frames():
    c = FrameChecker()
    assert c.check(np.zeros((36, 64, 3), np.uint8)) is None
    assert c.check(None) == 'empty frame'
    assert c.check(np.zeros((0, 0, 3), np.uint8)) == 'empty frame'
    assert c.check(np.zeros((36, 64, 3), np.float32)) == 'unsupported encoding'
    assert c.check(np.zeros((36, 64, 4), np.uint8)) == 'unsupported encoding'
    assert c.check(np.zeros((72, 64, 3), np.uint8)).startswith('wrong size 64x72')
    assert c.accepted == 1 and sum(c.rejected.values()) == 5


def test_image_fields_decode_with_row_padding_and_rgb_swap():
    img = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = img.reshape(2, 9)
    out, why = image_msg_to_array(2, 3, 'rgb8', 12, padded.tobytes())
    assert why is None and np.array_equal(out, img[:, :, ::-1])
    assert image_msg_to_array(2, 3, 'bgr8', 9, b'\x00' * 10)[1] == 'truncated image'
    assert image_msg_to_array(2, 3, 'yuv422', 6, b'\x00' * 12)[1].startswith('unsupported')


def test_video_source_reads_a_real_file_then_backs_off_when_it_breaks(tmp_path):
    path = str(tmp_path / 'clip.avi')
    w = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*'MJPG'), 10, (64, 48))
    for i in range(5):
        w.write(np.full((48, 64, 3), 40 * i, np.uint8))
    w.release()
    now = [0.0]
    src = VideoSource(path, backoff_s=1.0, clock=lambda: now[0])
    frames = [src.read() for _ in range(5)]
    assert all(f is not None and f.shape == (48, 64, 3) for f in frames)
    assert src.read() is None and src.state == 'reconnecting' and src.reconnects == 1
    assert src.read() is None  # within the backoff: no retry
    now[0] = 1.5
    assert src.read() is not None  # reopened (a file restarts from its first frame)


def test_a_corrupt_or_missing_source_never_raises(tmp_path):
    bad = tmp_path / 'corrupt.mp4'
    bad.write_bytes(b'not a video at all' * 100)
    now = [0.0]
    src = VideoSource(str(bad), backoff_s=0.5, max_backoff_s=2.0, clock=lambda: now[0])
    for t in range(6):
        now[0] = t * 10.0
        assert src.read() is None
    assert src.state == 'reconnecting' and src.reconnects == 6 and src.backoff == 2.0
