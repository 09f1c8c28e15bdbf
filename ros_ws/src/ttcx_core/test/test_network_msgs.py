"""Network <-> NetworkDescription keeps everything and refuses tampered messages."""

import pytest

from ttcx_core.network import load_network
from ttcx_core.ros.network_msgs import network_from_msg, network_to_msg


def test_round_trip_is_lossless():
    net = load_network('flatbush')
    msg = network_to_msg(net)
    assert msg.fingerprint == net.fingerprint()
    assert network_from_msg(msg) == net


def test_a_message_whose_content_does_not_match_its_fingerprint_is_rejected():
    msg = network_to_msg(load_network('flatbush'))
    msg.cameras[0].orientations.pop()
    with pytest.raises(ValueError, match='fingerprint'):
        network_from_msg(msg)


def test_a_message_with_a_dangling_link_is_rejected():
    msg = network_to_msg(load_network('flatbush'))
    msg.fingerprint = ''
    msg.cameras[0].orientations[0].link_ids.append('8-1')
    with pytest.raises(ValueError, match="'8-1' is not a link"):
        network_from_msg(msg)
