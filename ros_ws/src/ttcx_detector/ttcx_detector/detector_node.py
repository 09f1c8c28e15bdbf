"""Detector node, one per camera: reads frames from a sensor_msgs/Image topic or a video
file/stream, rejects unusable frames with a counter, and reports its source state on
/diagnostics. Vehicle detection, tracking and per-link counting arrive with issue 6.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from ttcx_sim_bridge import ros_io

from .frames import FrameChecker, image_msg_to_array, VideoSource


class Detector(Node):

    def __init__(self):
        super().__init__('detector')
        self.declare_parameter('camera_id', '', ParameterDescriptor(description='camera id'))
        self.declare_parameter('source', '', ParameterDescriptor(
            description='video file path or stream URL; empty subscribes to image_topic'))
        self.declare_parameter('image_topic', 'image_raw', ParameterDescriptor(
            description='sensor_msgs/Image topic when source is empty'))
        self.declare_parameter('fps', 30.0, ParameterDescriptor(
            description='frames read per second from a file/stream source [Hz]'))
        self.camera_id = self.get_parameter('camera_id').value
        if not self.camera_id:
            self.get_logger().fatal('parameter camera_id is required')
            raise SystemExit(2)
        self.checker = FrameChecker()
        self.logged = set()
        self.source = None
        uri = self.get_parameter('source').value
        if uri:
            self.source = VideoSource(uri)
            self.create_timer(1.0 / self.get_parameter('fps').value, self.on_tick)
        else:
            self.create_subscription(Image, self.get_parameter('image_topic').value,
                                     self.on_image, qos_profile_sensor_data)
        self.diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0, self.on_diagnostics)

    def on_tick(self):
        frame = self.source.read()
        if frame is not None:
            self.on_frame(frame)

    def on_image(self, msg: Image):
        frame, cause = image_msg_to_array(msg.height, msg.width, msg.encoding, msg.step, msg.data)
        if frame is None:
            self.checker.rejected[cause] += 1
            self._log_once(cause)
            return
        self.on_frame(frame)

    def on_frame(self, frame):
        cause = self.checker.check(frame)
        if cause is not None:
            self._log_once(cause)

    def _log_once(self, cause):
        if cause not in self.logged:
            self.logged.add(cause)
            self.get_logger().warn(f'rejected frame: {cause} (further ones are only counted)')

    def on_diagnostics(self):
        state = self.source.state if self.source else 'subscribed'
        healthy = state in ('streaming', 'subscribed')
        level = DiagnosticStatus.OK if healthy else DiagnosticStatus.WARN
        values = [KeyValue(key='source_state', value=state),
                  KeyValue(key='frames_accepted', value=str(self.checker.accepted))]
        values += [KeyValue(key=f'rejected: {k}', value=str(v))
                   for k, v in sorted(self.checker.rejected.items())]
        if self.source:
            values.append(KeyValue(key='reconnects', value=str(self.source.reconnects)))
        arr = DiagnosticArray(status=[DiagnosticStatus(
            level=level, name=f'ttcx_detector: camera {self.camera_id}',
            message=state, hardware_id=f'camera_{self.camera_id}', values=values)])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag.publish(arr)

    def destroy_node(self):
        if self.source:
            self.source.close()
        super().destroy_node()


def main(args=None):
    sys.exit(ros_io.run(Detector, args))
