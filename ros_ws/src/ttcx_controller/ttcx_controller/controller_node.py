"""One controller per pan-tilt camera: decides the camera's orientation every control step,
publishes the decision (CameraAction) and commands the camera through SetTilt.

Now runs the baseline policies (static, round_robin, uniform); PiCOL arrives with issue 5 on the
same interface. The node only converts messages; the policy is ``ttcx_controller.baselines``.
"""

import sys
import zlib

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from ttcx_msgs.msg import CameraAction, NetworkDescription
from ttcx_msgs.srv import SetTilt
from ttcx_sim_bridge import ros_io
from ttcx_sim_bridge.network_msgs import network_from_msg

from .baselines import make_policy, PolicyConfig, POLICIES


def camera_rng(seed: int, camera_id: str) -> np.random.Generator:
    """The camera's own generator: one seed for the run, a distinct stream per camera."""
    return np.random.default_rng([int(seed), zlib.crc32(camera_id.encode())])


class Controller(Node):

    def __init__(self):
        super().__init__('controller')
        d = self.declare_parameter
        d('camera_id', '', ParameterDescriptor(description='camera this controller drives'))
        d('policy', 'round_robin', ParameterDescriptor(description=f'one of {POLICIES}'))
        d('static_orientation', 0, ParameterDescriptor(description="orientation for 'static'"))
        d('dwell_steps', 5, ParameterDescriptor(description='steps per orientation, round_robin'))
        d('seed', 0, ParameterDescriptor(description="seed of this camera's random generator"))
        d('step_s', 0.0, ParameterDescriptor(
            description='control period [s]; 0 takes the network step'))
        self.camera_id = str(self.get_parameter('camera_id').value)
        if not self.camera_id:
            self.get_logger().fatal('parameter camera_id is required')
            raise SystemExit(2)
        policy = self.get_parameter('policy').value
        if policy not in POLICIES:
            self.get_logger().fatal(f'policy {policy!r} unknown; known: {", ".join(POLICIES)}')
            raise SystemExit(2)
        self.policy = None
        self.camera = None
        self.step = 0
        self.rejected = 0
        self.pub = self.create_publisher(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS,
                                         ros_io.QOS_STEP)
        self.tilt = self.create_client(SetTilt, ros_io.SRV_SET_TILT)
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)
        self.get_logger().info(f'camera {self.camera_id}: waiting for {ros_io.TOPIC_NETWORK}')

    def on_network(self, msg: NetworkDescription):
        if self.policy is not None:
            return
        try:
            net = network_from_msg(msg)
            self.camera = net.camera(self.camera_id)
            config = PolicyConfig(num_orientations=self.camera.num_orientations,
                                  static_orientation=self.get_parameter('static_orientation').value,
                                  dwell_steps=self.get_parameter('dwell_steps').value)
        except (KeyError, ValueError) as e:
            self.get_logger().fatal(f'camera {self.camera_id}: {e}')
            raise SystemExit(2) from e
        self.policy = make_policy(self.get_parameter('policy').value, config,
                                  camera_rng(self.get_parameter('seed').value, self.camera_id))
        period = self.get_parameter('step_s').value or net.step_s
        self.create_timer(period, self.on_step)
        self.get_logger().info(f'camera {self.camera_id} at node {self.camera.node_id}: policy '
                               f'{self.policy.name}, {config.num_orientations} orientations, '
                               f'step {period} s')

    def on_step(self):
        k, probs = self.policy.decide(self.step)
        links = list(self.camera.orientations[k].link_ids)
        msg = CameraAction(camera_id=self.camera_id, step=self.step, orientation=k,
                           covered_link_ids=links, probabilities=[float(p) for p in probs],
                           policy=self.policy.name)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)
        if self.tilt.service_is_ready():
            req = SetTilt.Request(camera_id=self.camera_id, orientation=k, step=self.step,
                                  probabilities=msg.probabilities)
            self.tilt.call_async(req).add_done_callback(self.on_tilt_done)
        self.step += 1

    def on_tilt_done(self, future):
        res = future.result()
        if res is not None and not res.accepted:
            self.rejected += 1
            self.get_logger().warn(f'set_tilt rejected ({self.rejected} so far): {res.message}')


def main(args=None):
    sys.exit(ros_io.run(Controller, args))
