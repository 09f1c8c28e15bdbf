"""Frame checks and the video source of the detector (pure Python + OpenCV, no rclpy)."""

from collections import Counter
from typing import Optional, Tuple

import numpy as np


class FrameChecker:
    """Rejects frames the pipeline cannot use; counts rejections by cause."""

    def __init__(self, width: int = 0, height: int = 0):
        """:param width, height: expected size in pixels; 0 accepts the first frame's size."""
        self.size = (int(width), int(height)) if width and height else None
        self.rejected = Counter()
        self.accepted = 0

    def check(self, frame: Optional[np.ndarray]) -> Optional[str]:
        """:return: None for a usable BGR/mono uint8 frame, else the cause (and count it)."""
        cause = self._cause(frame)
        if cause is None:
            self.accepted += 1
        else:
            self.rejected[cause] += 1
        return cause

    def _cause(self, frame) -> Optional[str]:
        if frame is None or not isinstance(frame, np.ndarray) or frame.size == 0:
            return 'empty frame'
        if frame.dtype != np.uint8 or frame.ndim not in (2, 3) or \
                (frame.ndim == 3 and frame.shape[2] not in (1, 3)):
            return 'unsupported encoding'
        size = (frame.shape[1], frame.shape[0])
        if self.size is None:
            self.size = size
        elif size != self.size:
            return f'wrong size {size[0]}x{size[1]} (expected {self.size[0]}x{self.size[1]})'
        return None


def image_msg_to_array(height: int, width: int, encoding: str, step: int,
                       data: bytes) -> Tuple[Optional[np.ndarray], Optional[str]]:
    """sensor_msgs/Image fields -> ndarray (no cv_bridge on the PyPI wheels)."""
    channels = {'bgr8': 3, 'rgb8': 3, 'mono8': 1}.get(encoding)
    if channels is None:
        return None, f'unsupported encoding {encoding!r}'
    if height <= 0 or width <= 0 or len(data) == 0:
        return None, 'empty frame'
    if step < width * channels or len(data) < step * height:
        return None, 'truncated image'
    buf = np.frombuffer(bytes(data), dtype=np.uint8, count=step * height).reshape(height, step)
    img = buf[:, :width * channels].reshape(height, width, channels) if channels == 3 \
        else buf[:, :width]
    if encoding == 'rgb8':
        img = img[:, :, ::-1]
    return np.ascontiguousarray(img), None


class VideoSource:
    """A video file or stream URL read with OpenCV; reopens with exponential backoff on failure."""

    def __init__(self, uri: str, backoff_s: float = 0.5, max_backoff_s: float = 10.0,
                 clock=None):
        import time
        import cv2
        self.cv2 = cv2
        self.uri = uri
        self.clock = clock or time.monotonic
        self.backoff = self.min_backoff = backoff_s
        self.max_backoff = max_backoff_s
        self.cap = None
        self.next_try = 0.0
        self.state = 'closed'
        self.reconnects = 0
        self.fps = None  # the file's or stream's frame rate once open (None: unknown)

    def read(self) -> Optional[np.ndarray]:
        """:return: the next frame, or None while the source is down (never raises)."""
        if self.cap is None:
            if self.clock() < self.next_try:
                return None
            self.cap = self.cv2.VideoCapture(self.uri)
            if not self.cap.isOpened():
                self._down()
                return None
            self.state = 'streaming'
            self.backoff = self.min_backoff
            fps = self.cap.get(self.cv2.CAP_PROP_FPS)
            self.fps = float(fps) if fps and fps > 0 else None
        ok, frame = self.cap.read()
        if not ok:
            self._down()
            return None
        return frame

    def _down(self):
        if self.cap is not None:
            self.cap.release()
        self.cap = None
        self.state = 'reconnecting'
        self.reconnects += 1
        self.next_try = self.clock() + self.backoff
        self.backoff = min(self.backoff * 2, self.max_backoff)

    def close(self):
        if self.cap is not None:
            self.cap.release()
        self.cap = None
        self.state = 'closed'
