"""Detector node, one per camera: reads frames from a sensor_msgs/Image topic or a video
file/stream, rejects unusable frames with a counter, reports its source state on /diagnostics,
and, given a presets file, counts vehicles per link direction of the current orientation and
publishes one CameraObservation (source VISION) per ``interval_s`` of video time.

The orientation and slewing come from the camera's CameraState (/ttcx/camera_states); a new
orientation switches to its preset (lines, calibration) and re-learns the background; nothing is
counted while slewing or down. With ``presets_from_twin`` (the twin's frames) the frames and the
states are taken in stamp order (``ttcx_detector.ordering``), whichever topic delivered first,
so one seed gives one count. A video file ends with a last, partial observation. The pipeline is
``ttcx_detector.pipeline`` (a ``ttcx_detector.backends`` detector, MOG2 by default or YOLO on a
local weights file, + ByteTrack + line counting + homography speeds); ``debug_image`` publishes
what it saw, annotated.
"""

import math
import os
import sys
import threading

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from ttcx_msgs.msg import CameraObservation, CameraState, NetworkDescription
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth

from .frames import FrameChecker, image_msg_to_array, VideoSource


class Detector(Node):

    def __init__(self):
        super().__init__('detector')
        d = self.declare_parameter
        d('camera_id', '', ParameterDescriptor(description='camera id'))
        d('source', '', ParameterDescriptor(
            description='video file path or stream URL; empty subscribes to image_topic'))
        d('image_topic', 'image_raw', ParameterDescriptor(
            description='sensor_msgs/Image topic when source is empty'))
        d('image_reliable', False, ParameterDescriptor(
            description='image_topic: subscribe reliable, 400 frames deep (no frame lost; '
                        "the twin's frames always are); false = sensor-data QoS (best effort)"))
        d('fps', 30.0, ParameterDescriptor(
            description='frames read per second from a file/stream source [Hz]'))
        d('video_fps', 0.0, ParameterDescriptor(
            description="frame rate of the video's own time base; 0 = the file's [Hz]"))
        d('presets_file', '', ParameterDescriptor(
            description='YAML presets (orientation -> view, link bands, calibration); "" = '
                        'frame checks and diagnostics only'))
        d('orientation', 0, ParameterDescriptor(
            description='orientation to count with until a CameraState says otherwise'))
        d('interval_s', 60.0, ParameterDescriptor(description='observation interval [s]'))
        d('presets_from_twin', False, ParameterDescriptor(
            description="count the SUMO twin's rendered frames: the presets are the twin's "
                        'views of every orientation, built from /ttcx/network'))
        d('render_width', 320, ParameterDescriptor(description='presets_from_twin: width [px]'))
        d('render_height', 180, ParameterDescriptor(description='presets_from_twin: height'))
        d('origin_min', 0.0, ParameterDescriptor(
            description="start of interval 0, minute of day (the bridge's begin_min)"))
        d('backend', 'mog2', ParameterDescriptor(
            description='detection backend: mog2 (no weights) | yolo (needs weights)'))
        d('weights', '', ParameterDescriptor(
            description='yolo: local weights file, .onnx (OpenCV DNN) or .pt (ultralytics); '
                        'never downloaded'))
        d('learn_s', 1.0, ParameterDescriptor(
            description='mog2: seconds of video that (re-)learn the background after a start or '
                        'a slew; nothing is detected meanwhile [s]'))
        d('debug_image', False, ParameterDescriptor(
            description='publish an annotated BGR image (lines, counts, tracks) per frame on '
                        '/ttcx/camera_<id>/debug_image'))
        self.camera_id = self.get_parameter('camera_id').value
        if not self.camera_id:
            self.get_logger().fatal('parameter camera_id is required')
            raise SystemExit(2)
        self.checker = FrameChecker()
        self.logged = set()
        self.source = None
        self.counter = None
        self.early_state = None  # latest CameraState heard before the presets were known
        # the twin's frames and states (two topics) taken in stamp order: one seed, one count
        self.order = None
        if self.get_parameter('presets_from_twin').value:
            from .ordering import StampOrder
            self.order = StampOrder()
        self.frames = 0
        self.counting = False  # a frame was fed to the counter
        self.slew_until = -math.inf  # camera time until which the camera slews [s]
        self.ended = False
        self.published = 0
        self.retries = 0  # failed reconnects in the current outage of the source
        self.seen_reconnects = 0
        from .backends import DetectorConfigError, make_detector
        from .count import detector_kwargs  # the same options as the count command
        try:
            name = self.get_parameter('backend').value
            kw = detector_kwargs(name, self.video_rate(), self.get_parameter('learn_s').value)
            self.backend = make_detector(name, self.get_parameter('weights').value, **kw)
        except DetectorConfigError as e:
            self.get_logger().fatal(f'detector backend: {e}')
            raise SystemExit(2) from e
        self.pub_debug = self.create_publisher(
            Image, ros_io.topic_camera_debug_image(self.camera_id), qos_profile_sensor_data) \
            if self.get_parameter('debug_image').value else None
        # created before the image subscription: when a state change and frames are both
        # waiting, the executor takes the state first (frames after a slew use the new preset)
        self.create_subscription(CameraState, ros_io.TOPIC_CAMERA_STATES, self.on_state,
                                 ros_io.QOS_STEP)
        presets = self.get_parameter('presets_file').value
        if self.get_parameter('presets_from_twin').value:
            self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                     ros_io.QOS_LATCHED)
        elif presets:
            from .pipeline import CalibrationError, presets_from_yaml
            try:
                self._start_counting(presets_from_yaml(presets))
            except (ValueError, CalibrationError) as e:
                self.get_logger().fatal(f'presets_file: {e}')
                raise SystemExit(2) from e
        uri = self.get_parameter('source').value
        if uri:
            self.source = VideoSource(uri)
            self.is_file = os.path.isfile(uri)
            self.create_timer(1.0 / self.get_parameter('fps').value, self.on_tick)
        elif not self.get_parameter('presets_from_twin').value:
            self._subscribe_images()
        # else: once the twin's presets are known (on_network), so that the bridge, which
        # waits for a matched reader of every rendered camera before step 0, never sends
        # frames that this node would drop (and then miss a step's observation)
        # the shared node status (respawns, rejected input: the frame checker's counter) and
        # the detector's own status in one /diagnostics array, on the wall clock
        self.health = NodeHealth(self, period_s=None)
        self.health.core.rejected = self.checker.rejected
        self.health.input('camera_states')
        self.health.input('images' if not uri else 'video')
        self.create_timer(1.0, self.on_diagnostics, clock=ros_io.wall_clock())
        self.get_logger().info(f'camera {self.camera_id}: reading {uri or "image topic"}'
                               + (f', counting with presets {presets}' if presets else ''))
        # the tracker's imports (supervision, scipy: 1-4 s on a busy machine) run while DDS
        # discovers the graph, not once the network has arrived: a (re)started detector counts
        # sooner (measured with scripts/fault_drill.py --nodes detector_1; docs/operations.md)
        threading.Thread(target=_preload_tracker, name='preload_tracker', daemon=True).start()

    def _start_counting(self, presets):
        from .pipeline import IntervalCounter
        self.counter = IntervalCounter(presets, self.get_parameter('interval_s').value,
                                       self.get_parameter('orientation').value,
                                       origin_s=60.0 * self.get_parameter('origin_min').value,
                                       detector=self.backend,
                                       frame_rate=self.video_rate())
        self.pub = self.create_publisher(CameraObservation, ros_io.TOPIC_OBSERVATIONS,
                                         ros_io.QOS_STEP)
        if self.early_state is not None:
            self.on_state(self.early_state)

    def video_rate(self) -> float:
        """Frames per second of video time: ``video_fps``, else a file's own rate, else
        ``fps`` (a stream or an image topic delivers about what it is read at)."""
        if getattr(self, '_rate', None) is None:
            rate = self.get_parameter('video_fps').value
            uri = self.get_parameter('source').value
            if not rate and uri and os.path.isfile(uri):
                import cv2
                cap = cv2.VideoCapture(uri)
                rate = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
                cap.release()
            self._rate = float(rate) if rate and rate > 0 else self.get_parameter('fps').value
        return self._rate

    def on_network(self, msg: NetworkDescription):
        if self.counter is not None:
            return
        from ttcx_core.geometry import twin_view
        net = ros_io.network_or_exit(self, msg)
        try:
            cam = net.camera(self.camera_id)
        except KeyError as e:
            self.get_logger().fatal(str(e))
            raise SystemExit(2) from e
        w, h = self.get_parameter('render_width').value, self.get_parameter('render_height').value
        self._start_counting({k: twin_view(net, self.camera_id, k, 60.0, w, h)
                              for k in range(cam.num_orientations)})
        self.get_logger().info(f"camera {self.camera_id}: counting the twin's rendered frames "
                               f'({cam.num_orientations} presets, {w}x{h})')
        if not self.get_parameter('source').value:
            self._subscribe_images()

    def _subscribe_images(self):
        reliable = self.get_parameter('image_reliable').value or \
            self.get_parameter('presets_from_twin').value
        self.create_subscription(Image, self.get_parameter('image_topic').value,
                                 self.on_image, ros_io.QOS_FRAMES if reliable
                                 else qos_profile_sensor_data)

    def on_tick(self):
        if self.ended:
            return
        was = self.source.state
        frame = self.source.read()
        if frame is None:
            if self.is_file and was == 'streaming' and self.frames:
                self.end_of_video()
            elif self.source.reconnects != self.seen_reconnects:  # one more failed try
                self.seen_reconnects = self.source.reconnects
                self.retries += 1
                if self.retries in (1, 2, 4, 8) or self.retries % 50 == 0:  # not every retry
                    self.get_logger().warn(
                        f'camera {self.camera_id}: source {self.source.uri} gave no frame '
                        f'(cannot open it, or the stream broke); retry {self.retries}, next '
                        f'in {self.source.next_try - self.source.clock():.1f} s')
            return
        if self.retries:
            self.get_logger().info(f'camera {self.camera_id}: source back after '
                                   f'{self.retries} retries')
            self.retries = 0
        rate = self.get_parameter('video_fps').value or self.source.fps or self.video_rate()
        self.on_frame(frame, self.frames / rate, 1.0 / rate)

    def end_of_video(self):
        self.ended = True
        self.source.close()
        if self.counter is not None and self.counter.core is not None and \
                self.counter.core.observed_s > 0:
            self.publish(*self.counter.close())
        self.get_logger().info(f'camera {self.camera_id}: end of video after {self.frames} '
                               f'frames; {self.published} observations published')

    def on_image(self, msg: Image):
        self.health.heard('images')
        frame, cause = image_msg_to_array(msg.height, msg.width, msg.encoding, msg.step, msg.data)
        if frame is None:
            self.checker.rejected[cause] += 1
            self._log_once(cause)
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.order is None:
            self.on_frame(frame, t, 1.0 / self.get_parameter('fps').value, stamped=True)
        else:
            self._apply(self.order.frame(t, (frame, t)))

    def _apply(self, items):
        from .ordering import FRAME
        for kind, item in items:
            if kind == FRAME:
                self.on_frame(item[0], item[1], 1.0 / self.get_parameter('fps').value,
                              stamped=True)
            else:
                self._apply_state(item)

    def on_state(self, msg: CameraState):
        self.health.heard('camera_states')
        if msg.camera_id != self.camera_id:
            return
        if msg.state > CameraState.STATE_DOWN or not 0 <= msg.header.stamp.nanosec < 10**9:
            self.checker.rejected['camera state: unknown state or invalid stamp'] += 1
            self._log_once('camera state: unknown state or invalid stamp')
            return
        if self.counter is None:
            self.early_state = msg  # applied when counting starts (the presets are known)
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.order is None:
            self._apply_state(msg)
        else:
            self._apply(self.order.state(t, msg))

    def _apply_state(self, msg: CameraState):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if msg.state == CameraState.STATE_READY:
            # ready by this stamp at the latest; a known end of the slew stays (frames queued
            # behind this message may still be from the slew)
            self.slew_until = min(self.slew_until, t)
        elif msg.state == CameraState.STATE_SLEWING and math.isfinite(msg.slew_remaining_s) \
                and msg.slew_remaining_s > 0:
            self.slew_until = t + msg.slew_remaining_s  # frames stamped before it: slewing
        else:  # down, or slewing for an unknown time: nothing is counted until it is ready
            self.slew_until = math.inf
        if not self.counter.set_orientation(msg.orientation):
            self._log_once(f'no preset for orientation {msg.orientation}: not counting')

    def on_frame(self, frame, t: float, dt: float, stamped: bool = False):
        """:param stamped: ``t`` is the frame's camera stamp (image topic), not video time."""
        cause = self.checker.check(frame)
        if cause is not None:
            self._log_once(cause)
            return
        self.frames += 1
        if self.counter is None:
            return
        if self.counter.core is not None and \
                (frame.shape[1], frame.shape[0]) != (self.counter.core.view.width,
                                                     self.counter.core.view.height):
            self.checker.rejected['frame size differs from the preset'] += 1
            self._log_once('frame size differs from the preset')
            return
        slewing = (t if stamped else self.get_clock().now().nanoseconds * 1e-9) < \
            self.slew_until
        if not self.counting:  # once per process: when a (re)started detector works again
            self.counting = True
            self.get_logger().info(f'camera {self.camera_id}: counting from the frame at '
                                   f'{t:.2f} s')
        for done in self.counter.feed(frame, t, dt, slewing):
            self.publish(*done)
        if self.pub_debug is not None:
            from .pipeline import annotate
            img = annotate(frame, self.counter.core, slewing)
            msg = Image(height=img.shape[0], width=img.shape[1], encoding='bgr8', is_bigendian=0,
                        step=img.shape[1] * 3, data=img.tobytes())
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = f'camera_{self.camera_id}'
            self.pub_debug.publish(msg)

    def publish(self, index: int, orientation: int, observed_s: float, results):
        msg = CameraObservation(camera_id=self.camera_id, source=CameraObservation.SOURCE_VISION,
                                step=int(max(index, 0)), interval_s=float(observed_s),
                                orientation=int(orientation), slewing=observed_s <= 0,
                                link_ids=[r.link_id for r in results],
                                volumes=[float(r.volume) for r in results],
                                speeds=[float(r.speed) for r in results],
                                counts=[int(r.count) for r in results])
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = f'camera_{self.camera_id}'
        self.pub.publish(msg)
        self.published += 1

    def _log_once(self, cause):
        self.health.core.last_rejected = self.health.core.clock()
        if cause not in self.logged:
            self.logged.add(cause)
            self.get_logger().warn(f'rejected frame: {cause} (further ones are only counted)')

    def on_diagnostics(self):
        state = self.source.state if self.source else 'subscribed'
        if self.ended:
            state = 'ended'
        healthy = state in ('streaming', 'subscribed', 'ended')
        level = DiagnosticStatus.OK if healthy else DiagnosticStatus.WARN
        values = [KeyValue(key='source_state', value=state),
                  KeyValue(key='backend', value=self.backend.name),
                  KeyValue(key='frames_accepted', value=str(self.checker.accepted)),
                  KeyValue(key='observations_published', value=str(self.published))]
        values += [KeyValue(key=f'rejected: {k}', value=str(v))
                   for k, v in sorted(self.checker.rejected.items())]
        if self.source:
            values.append(KeyValue(key='reconnects', value=str(self.source.reconnects)))
        self.health.publish(more=[DiagnosticStatus(
            level=level, name=f'ttcx_detector: camera {self.camera_id}',
            message=state, hardware_id=f'camera_{self.camera_id}', values=values)])

    def destroy_node(self):
        if self.source:
            self.source.close()
        super().destroy_node()


def _preload_tracker():
    try:
        import supervision  # noqa: F401
        import trackers  # noqa: F401
    except ImportError:
        pass  # the pipeline says so when it needs them


def main(args=None):
    sys.exit(ros_io.run(Detector, args))
