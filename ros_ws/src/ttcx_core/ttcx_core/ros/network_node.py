"""Network server: publishes the scenario's NetworkDescription (latched) and serves GetNetwork.

Parameters: ``scenario`` (a shipped scenario name such as ``flatbush`` or a network YAML path).
"""

import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from ttcx_msgs.msg import NetworkDescription
from ttcx_msgs.srv import GetNetwork

from . import ros_io
from .health import NodeHealth
from ..network import load_network, NetworkError
from .network_msgs import network_to_msg


class NetworkServer(Node):

    def __init__(self):
        super().__init__('network')
        self.declare_parameter('scenario', 'flatbush', ParameterDescriptor(
            description='shipped scenario name or path to a network YAML file', read_only=True))
        scenario = self.get_parameter('scenario').value
        try:
            self.network = load_network(scenario)
        except NetworkError as e:
            self.get_logger().fatal(str(e))
            raise SystemExit(2) from e
        self.msg = network_to_msg(self.network)
        self.pub = self.create_publisher(NetworkDescription, ros_io.TOPIC_NETWORK,
                                         ros_io.QOS_LATCHED)
        self.health = NodeHealth(self, extra=lambda: {'fingerprint': self.msg.fingerprint[:12]})
        self.health.input('get_network')
        self.create_service(GetNetwork, ros_io.SRV_GET_NETWORK, self.on_get_network)
        self.msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(self.msg)
        self.get_logger().info(
            f'network {self.network.name!r}: {len(self.network.nodes)} nodes, '
            f'{len(self.network.links)} links, {len(self.network.cameras)} cameras '
            f'(fingerprint {self.msg.fingerprint[:12]})')

    def on_get_network(self, request, response):
        self.health.heard('get_network')
        response.success = True
        response.network = self.msg
        return response


def main(args=None):
    sys.exit(ros_io.run(NetworkServer, args))
