"""Two processes exchange every ttcx_msgs message type over DDS, bit for bit, and every
ttcx_msgs service makes a round trip."""

import sys
import time

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from helpers.echo_node import MSG_TYPES, SRV_TYPES, srv_response
from helpers.msg_fill import fill

from conftest import ROOT

EXPECTED_MSGS = {'CameraObservation', 'LinkState', 'LinkForecast', 'CameraAction', 'CameraState',
                 'RouteRecommendation', 'Incident', 'LinkSpec', 'NodeSpec', 'OrientationSpec',
                 'CameraSpec', 'NetworkDescription'}
EXPECTED_SRVS = {'SetTilt', 'PlanRoute', 'InjectIncident', 'GetNetwork'}


def test_the_interfaces_exist():
    assert {t.__name__ for t in MSG_TYPES} == EXPECTED_MSGS
    assert {t.__name__ for t in SRV_TYPES} == EXPECTED_SRVS


@pytest.fixture
def peer(spawn, same_domain):
    proc, out = spawn([sys.executable, str(ROOT / 'tests/helpers/echo_node.py')], same_domain)
    out.wait_for('READY', timeout=30)
    rclpy.init()
    node = rclpy.create_node('ttcx_test_client')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def spin_until(node, cond, timeout):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return cond()


def test_every_message_type_round_trips_between_processes(peer):
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    sent, got, pubs = {}, {}, {}
    for i, t in enumerate(MSG_TYPES):
        sent[t.__name__] = fill(t, 10 * i + 1)
        pubs[t.__name__] = peer.create_publisher(t, f'/ttcx_test/in/{t.__name__}', qos)
        peer.create_subscription(t, f'/ttcx_test/out/{t.__name__}',
                                 lambda m, n=t.__name__: got.setdefault(n, m), qos)
    end = time.monotonic() + 40
    while len(got) < len(MSG_TYPES) and time.monotonic() < end:
        for name, pub in pubs.items():
            if name not in got:
                pub.publish(sent[name])
        spin_until(peer, lambda: len(got) == len(MSG_TYPES), 0.3)
    missing = sorted(set(sent) - set(got))
    assert not missing, f'no echo for {missing}'
    for name, msg in sent.items():
        assert got[name] == msg, f'{name} changed on the way: {got[name]} != {msg}'
    # float64 survives bit for bit (the learning loop relies on it)
    assert got['LinkState'].volumes[0] == sent['LinkState'].volumes[0]
    assert got['LinkState'].volumes[0] != round(got['LinkState'].volumes[0], 10)


def test_every_service_round_trips_between_processes(peer):
    for i, s in enumerate(SRV_TYPES):
        client = peer.create_client(s, f'/ttcx_test/srv/{s.__name__}')
        assert client.wait_for_service(timeout_sec=20), f'{s.__name__} not discovered'
        request = fill(s.Request, 100 + i)
        future = client.call_async(request)
        assert spin_until(peer, future.done, 10), f'{s.__name__}: no response'
        assert future.result() == srv_response(s, request), s.__name__
