"""The bag core without ROS: ttcx_msgs types in the typestore, write/read round trip in MCAP,
chunk size, recovery of a torn file (a contiguous prefix, at most one chunk lost), bad input."""

import numpy as np
import pytest
from ttcx_record import bag

TOPIC = '/ttcx/camera_actions'
TYPE = 'ttcx_msgs/msg/CameraAction'


@pytest.fixture(scope='module')
def store():
    return bag.make_typestore()


def action(store, seq: int):
    cls = store.types[TYPE]
    hdr = store.types['std_msgs/msg/Header']
    tm = store.types['builtin_interfaces/msg/Time']
    return cls(header=hdr(stamp=tm(sec=seq, nanosec=0), frame_id=''), camera_id='1', step=seq,
               orientation=seq % 4, covered_link_ids=['2-1', '3-1'],
               probabilities=np.array([0.25] * 4), policy='picol')


def write_bag(path, store, n, chunk_size, close=True):
    w = bag.BagWriter(path, store, chunk_size=chunk_size)
    w.add_topic(TOPIC, TYPE, 'step')
    w.add_topic('/ttcx/network', 'ttcx_msgs/NetworkDescription', 'latched')
    for i in range(n):
        w.write(TOPIC, 1_000_000_000 + i * 1_000_000, store.serialize_cdr(action(store, i), TYPE))
    if close:
        w.close()
    return w


def steps_in(path, store):
    with bag.BagReader(path, store) as r:
        return [r.decode(raw, t).step for _, _, raw, t in r.messages([TOPIC])]


def test_our_types_are_in_the_typestore_from_the_installed_msg_files(store):
    for name in ('LinkState', 'CameraObservation', 'NetworkDescription', 'CameraSpec',
                 'LinkForecast', 'CameraAction', 'CameraState', 'RouteRecommendation'):
        assert bag.knows(store, f'ttcx_msgs/msg/{name}')
    for topic, (msgtype, kind) in bag.TOPICS.items():
        assert bag.knows(store, msgtype) and kind in bag.QOS_KINDS, topic


def test_a_bag_round_trips_in_mcap_with_metadata(store, tmp_path):
    write_bag(tmp_path / 'b', store, 50, chunk_size=2000)
    assert (tmp_path / 'b' / 'metadata.yaml').is_file()
    assert (tmp_path / 'b' / 'b.mcap').is_file()
    assert 'storage_identifier: mcap' in (tmp_path / 'b' / 'metadata.yaml').read_text()
    with bag.BagReader(tmp_path / 'b', store) as r:
        assert r.info.topics[TOPIC] == (TYPE, 50)
        assert r.info.topics['/ttcx/network'] == ('ttcx_msgs/msg/NetworkDescription', 0)
        assert r.info.storage == 'mcap'
    assert steps_in(tmp_path / 'b', store) == list(range(50))
    # small chunks: many of them
    scan = bag.scan_mcap(tmp_path / 'b' / 'b.mcap')
    assert scan.has_footer and scan.chunks >= 50 * 150 // 2000


def test_an_unfinished_bag_is_refused_then_recovered_to_a_prefix_losing_at_most_a_chunk(
        store, tmp_path):
    w = write_bag(tmp_path / 'k', store, 200, chunk_size=3000, close=False)
    w._storage.bio.flush()  # what a SIGKILL leaves: closed chunks on disk, the pending one not
    per_chunk = 3000 // len(store.serialize_cdr(action(store, 0), TYPE)) + 1
    with pytest.raises(bag.BagError, match='reindex'):
        bag.BagReader(tmp_path / 'k', store)
    rep = bag.recover_bag(tmp_path / 'k', store)
    assert rep.action == 'recovered' and rep.chunks == w.chunks_closed
    got = steps_in(tmp_path / 'k', store)
    assert got == list(range(len(got)))  # a contiguous prefix
    assert 0 <= 200 - len(got) <= per_chunk
    assert (tmp_path / 'k' / 'unfinished' / 'k.mcap').is_file()
    assert bag.recover_bag(tmp_path / 'k', store).action == 'intact'


@pytest.mark.parametrize('cut', [0.3, 0.5, 0.77, 0.99])
def test_a_file_torn_anywhere_recovers_its_complete_chunks(store, tmp_path, cut):
    write_bag(tmp_path / 'c', store, 120, chunk_size=1500)
    f = tmp_path / 'c' / 'c.mcap'
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * cut)])
    (tmp_path / 'c' / 'metadata.yaml').unlink()
    bag.recover_bag(tmp_path / 'c', store)
    got = steps_in(tmp_path / 'c', store)
    assert got == list(range(len(got)))
    assert len(got) >= int(120 * cut) - 2 * (1500 // 150 + 1)


def test_bad_input_is_named(store, tmp_path):
    with pytest.raises(bag.BagError, match='no such bag'):
        bag.BagReader(tmp_path / 'nothing', store)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bag.BagError, match='not a rosbag2 bag'):
        bag.BagReader(tmp_path / 'empty', store)
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(bag.BagError, match='not an MCAP file'):
        bag.recover_bag(tmp_path / 'junk', store)
    (tmp_path / 'junk' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    with pytest.raises(bag.BagError, match='not a readable rosbag2 bag'):
        bag.BagReader(tmp_path / 'junk', store)
    w = bag.BagWriter(tmp_path / 'w', store)
    with pytest.raises(bag.BagError, match='not in the typestore'):
        w.add_topic('/x', 'nope_msgs/msg/Nothing')
    w.close()
    with pytest.raises(bag.BagError, match='never overwritten'):
        bag.BagWriter(tmp_path / 'w', store)
