"""The optional Foxglove live connection (``ttcx_dashboard.foxglove_live``) against a real
``foxglove-sdk`` WebSocket server on a free port, spoken to by a plain WebSocket client with the
subprotocol of the SDK's server (``foxglove.sdk.v1``; this version of ``foxglove-sdk`` refuses a
client that offers only the older ``foxglove.websocket.v1``): the server is read-only (no
capability), it advertises the five channels with their JSON schemas, a late subscriber gets the
network, and the messages carry the values given, valid against the advertised schemas. Skipped
only where the package cannot be imported."""

import json
import math
import time

import pytest
from ttcx_core.network import load_network
from ttcx_dashboard.state import DashboardState

foxglove = pytest.importorskip(
    'foxglove', reason='foxglove-sdk is not installed (requirements/stack.txt pins it; the '
                       'Foxglove connection is optional)')

from ttcx_dashboard.browser import BrowserError  # noqa: E402
from ttcx_dashboard.foxglove_live import (FoxgloveClient, FoxgloveLive, OLD_PROTOCOL,  # noqa
                                          PROTOCOL, SCHEMAS)

NET = load_network('flatbush')


def check(value, schema, where='$'):
    """A small JSON-schema check (the subset the channels use): type, properties, required,
    items, enum."""
    types = schema.get('type')
    types = [types] if isinstance(types, str) else (types or [])
    py = {'object': dict, 'array': list, 'string': str, 'boolean': bool, 'null': type(None),
          'integer': int, 'number': (int, float)}
    ok = any(isinstance(value, py[t]) and not (t in ('integer', 'number')
                                              and isinstance(value, bool)) for t in types)
    assert ok or not types, f'{where}: {value!r} is not {types}'
    if 'enum' in schema:
        assert value in schema['enum'], f'{where}: {value!r} not in {schema["enum"]}'
    if isinstance(value, dict):
        for k in schema.get('required', []):
            assert k in value, f'{where}: {k} missing'
        for k, sub in schema.get('properties', {}).items():
            if k in value:
                check(value[k], sub, f'{where}.{k}')
    if isinstance(value, list) and 'items' in schema:
        for i, v in enumerate(value):
            check(v, schema['items'], f'{where}[{i}]')


def Client(port: int, protocol: str = f'{PROTOCOL}, {OLD_PROTOCOL}'):
    return FoxgloveClient(f'ws://127.0.0.1:{port}/', protocol=protocol)


def wait_sinks(live, topic, timeout=30.0):
    end = time.monotonic() + timeout
    while not live.channels[topic].has_sinks():
        assert time.monotonic() < end, f'{topic}: the subscription never reached the channel'
        time.sleep(0.02)


@pytest.fixture
def live():
    srv = FoxgloveLive('127.0.0.1', 0, name='TTC-X test')
    yield srv
    srv.stop()


def test_read_only_server_advertises_the_channels_with_their_schemas(live):
    assert live.port > 0 and live.url == f'ws://127.0.0.1:{live.port}'
    c = Client(live.port)
    try:
        assert c.ws.protocol == PROTOCOL
        info = c.next_json('serverInfo')
        assert info['name'] == 'TTC-X test'
        assert info['capabilities'] == []  # no client publish, services, parameters: read-only
        chans = c.advertised(SCHEMAS)
        assert set(chans) == set(SCHEMAS)
        for topic, ch in chans.items():
            assert ch['encoding'] == 'json'
            assert ch['schemaEncoding'] == 'jsonschema'
            assert ch['schemaName'] == SCHEMAS[topic]['title']
            assert json.loads(ch['schema']) == SCHEMAS[topic]
    finally:
        c.close()
    with pytest.raises(BrowserError, match='400'):
        Client(live.port, protocol=OLD_PROTOCOL)


def test_messages_carry_the_graph_state(live):
    st = DashboardState()
    st.set_network(NET)
    live.network(st.network())  # before anyone listens: kept for the late subscriber
    c = Client(live.port)
    try:
        c.advertised(SCHEMAS)
        # nobody subscribed: a camera state is not even built
        live.camera_state('1', 0, 0, 'x', [], [], 0.0)
        assert live.sent['/ttcx/camera_states'] == 0

        c.subscribe('/ttcx/network')
        _, net = c.message('/ttcx/network')
        check(net, SCHEMAS['/ttcx/network'])
        assert [lk['id'] for lk in net['links']] == [lk.id for lk in NET.links]
        assert len(net['links']) == 19 and net['coordinates'] == 'scenario'
        assert {cam['id'] for cam in net['cameras']} == {cam.camera_id for cam in NET.cameras}

        c.subscribe('/ttcx/fused_state')
        wait_sinks(live, '/ttcx/fused_state')
        k = len(NET.links)
        vols = [float(10 * i) for i in range(k)]
        vols[3] = math.nan
        t0 = time.time_ns()
        live.fused(42, [lk.id for lk in NET.links], vols, [30.0 + i for i in range(k)],
                   [i % 4 for i in range(k)], False, sim_s=2520.0)
        log_time, fused = c.message('/ttcx/fused_state')
        check(fused, SCHEMAS['/ttcx/fused_state'])
        assert abs(log_time - t0) < 60e9  # stamped now (wall clock)
        assert fused['step'] == 42 and fused['warmup'] is False and fused['sim_s'] == 2520.0
        assert [lk['id'] for lk in fused['links']] == [lk.id for lk in NET.links]
        assert fused['links'][5] == {'id': NET.links[5].id, 'volume': 50.0,
                                     'travel_time_s': 35.0, 'status': 'predicted'}
        assert fused['links'][3]['volume'] is None  # NaN: null in strict JSON

        cam = NET.cameras[0]
        o = cam.orientations[1]
        c.subscribe('/ttcx/camera_states')
        wait_sinks(live, '/ttcx/camera_states')
        live.camera_state(cam.camera_id, 1, o.index, o.name, list(o.link_ids),
                          [0.25] * 4, 2.5, sim_s=60.0)
        _, cs = c.message('/ttcx/camera_states')
        check(cs, SCHEMAS['/ttcx/camera_states'])
        assert cs == {'camera_id': cam.camera_id, 'state': 'SLEWING', 'orientation': o.index,
                      'orientation_name': o.name, 'links': list(o.link_ids),
                      'probabilities': [0.25] * 4, 'slew_remaining_s': 2.5, 'sim_s': 60.0}

        c.subscribe('/ttcx/route')
        wait_sinks(live, '/ttcx/route')
        lk = NET.links[0]
        live.route(7, lk.from_node, lk.to_node, True, [lk.from_node, lk.to_node], [lk.id],
                   math.inf)
        _, route = c.message('/ttcx/route')
        check(route, SCHEMAS['/ttcx/route'])
        assert route['links'] == [lk.id] and route['eta_s'] is None

        # closures: kept, sent again to a late subscriber, sent again only when they change
        st.add_closure('incident-1', lk.id, 100.0, 600.0)
        st.on_clock(200.0)
        live.closures(st.closure_list(), 200.0)
        c.subscribe('/ttcx/closures')
        _, cl = c.message('/ttcx/closures')
        check(cl, SCHEMAS['/ttcx/closures'])
        assert cl['closures'] == [{'incident_id': 'incident-1', 'link_id': lk.id,
                                   'start_s': 100.0, 'end_s': 700.0, 'source': 'operator',
                                   'active': True}]
        sent = live.sent['/ttcx/closures']
        live.closures(st.closure_list(), 200.0)
        assert live.sent['/ttcx/closures'] == sent  # unchanged: not sent again
        st.on_clock(800.0)
        live.closures(st.closure_list(), 800.0)
        _, cl = c.message('/ttcx/closures')
        assert cl['closures'][0]['active'] is False and cl['sim_s'] == 800.0
    finally:
        c.close()


def test_a_taken_port_falls_back_or_is_refused(live):
    with pytest.raises(OSError, match=str(live.port)):
        FoxgloveLive('127.0.0.1', live.port)
    other = FoxgloveLive('127.0.0.1', live.port, fallback=True)
    try:
        assert other.fell_back and other.port not in (0, live.port)
    finally:
        other.stop()
