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
from ttcx_msgs.msg import CameraAction, LinkState, NetworkDescription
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
            description='trigger=timer: control period [s]; 0 takes the network step'))
        d('trigger', 'fused_state', ParameterDescriptor(
            description='fused_state: decide step t+1 when the fused state of step t arrives '
                        '(lockstep with the bridge); timer: decide on a clock'))
        self.camera_id = str(self.get_parameter('camera_id').value)
        if not self.camera_id:
            self.get_logger().fatal('parameter camera_id is required')
            raise SystemExit(2)
        policy = self.get_parameter('policy').value
        if self.get_parameter('trigger').value not in ('fused_state', 'timer'):
            self.get_logger().fatal('trigger must be fused_state or timer')
            raise SystemExit(2)
        if policy not in POLICIES:
            self.get_logger().fatal(f'policy {policy!r} unknown; known: {", ".join(POLICIES)}')
            raise SystemExit(2)
        self.policy = None
        self.camera = None
        self.step = 0
        self.rejected = 0
        self.tilt = self.create_client(SetTilt, ros_io.SRV_SET_TILT)
        self.queued = None
        self.create_timer(0.02, self.flush, clock=ros_io.wall_clock())  # also under sim time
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
        # created only now: the bridge counts these publishers to know the controllers are ready
        self.pub = self.create_publisher(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS,
                                         ros_io.QOS_STEP)
        trigger = self.get_parameter('trigger').value
        if trigger == 'timer':
            period = self.get_parameter('step_s').value or net.step_s
            self.create_timer(period, self.on_timer)
            how = f'every {period} s'
        else:
            self.create_subscription(LinkState, ros_io.TOPIC_FUSED_STATE, self.on_fused,
                                     ros_io.QOS_STEP)
            how = f'on {ros_io.TOPIC_FUSED_STATE}'
        self.get_logger().info(f'camera {self.camera_id} at node {self.camera.node_id}: policy '
                               f'{self.policy.name}, {config.num_orientations} orientations, '
                               f'deciding {how}')

    def on_timer(self):
        self.decide(self.step)
        self.step += 1

    def on_fused(self, msg: LinkState):
        if msg.step + 1 < self.step:
            return  # an old or repeated state
        self.step = msg.step + 1
        self.decide(self.step)

    def decide(self, step: int):
        k, probs = self.policy.decide(step)
        links = list(self.camera.orientations[k].link_ids)
        msg = CameraAction(camera_id=self.camera_id, step=step, orientation=k,
                           covered_link_ids=links, probabilities=[float(p) for p in probs],
                           policy=self.policy.name)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)
        self.queued = SetTilt.Request(camera_id=self.camera_id, orientation=k, step=step,
                                      probabilities=msg.probabilities)
        self.flush()

    def flush(self):
        """Send the latest command once the set-tilt service is discovered (a newer decision
        replaces one that could not be sent yet)."""
        if self.queued is not None and self.tilt.service_is_ready():
            self.tilt.call_async(self.queued).add_done_callback(self.on_tilt_done)
            self.queued = None

    def on_tilt_done(self, future):
        res = future.result()
        if res is not None and not res.accepted:
            self.rejected += 1
            self.get_logger().warn(f'set_tilt rejected ({self.rejected} so far): {res.message}')


def main(args=None):
    sys.exit(ros_io.run(Controller, args))
