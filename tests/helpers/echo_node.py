"""Peer process for the DDS tests: echoes every ttcx_msgs message type back and serves every
ttcx_msgs service with a response derived from the request.

    python echo_node.py   (ROS_DOMAIN_ID from the environment)

Topics: /ttcx_test/in/<Type> -> /ttcx_test/out/<Type>. Prints READY when set up.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
import ttcx_msgs.msg
import ttcx_msgs.srv

sys.path.insert(0, __file__.rsplit('/', 2)[0])
from helpers.msg_fill import fill  # noqa: E402

MSG_TYPES = [getattr(ttcx_msgs.msg, n) for n in dir(ttcx_msgs.msg)
             if not n.startswith('_')
             and hasattr(getattr(ttcx_msgs.msg, n), 'get_fields_and_field_types')]
SRV_TYPES = [getattr(ttcx_msgs.srv, n) for n in dir(ttcx_msgs.srv)
             if not n.startswith('_') and hasattr(getattr(ttcx_msgs.srv, n), 'Request')
             and not n.endswith(('_Request', '_Response', '_Event'))]


def srv_response(srv_type, request):
    """Deterministic response: filled, with every string field of the request echoed in."""
    resp = fill(srv_type.Response, 5)
    if srv_type.__name__ == 'SetTilt':
        resp.covered_link_ids = [request.camera_id, str(request.orientation)]
        resp.slew_time_s = float(sum(request.probabilities))
    elif srv_type.__name__ == 'PlanRoute':
        resp.route.origin, resp.route.destination = request.origin, request.destination
    elif srv_type.__name__ == 'InjectIncident':
        resp.incident_id = request.incident.link_id + ':' + request.incident.incident_id
    return resp


class Echo(Node):

    def __init__(self):
        super().__init__('ttcx_echo')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = {}
        for t in MSG_TYPES:
            pub = self.create_publisher(t, f'/ttcx_test/out/{t.__name__}', qos)
            self.create_subscription(t, f'/ttcx_test/in/{t.__name__}',
                                     lambda m, p=pub: p.publish(m), qos)
        for s in SRV_TYPES:
            self.create_service(s, f'/ttcx_test/srv/{s.__name__}',
                                lambda rq, rs, s=s: srv_response(s, rq))


def main():
    rclpy.init()
    node = Echo()
    print('READY', len(MSG_TYPES), len(SRV_TYPES), flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
