"""The dashboard's pure core without ROS: the state model (hourly metrics, cameras, staleness),
the layout, and the HTTP server: the page and /api/state, server-sent events, read-only by
default, the token checked on every request, malformed requests answered 4xx with nothing
changed."""

import http.client
import json
import math
import re
import threading

import pytest
from ttcx_core.network import load_network
from ttcx_dashboard.layout import node_positions
from ttcx_dashboard.server import Actions, DashboardServer
from ttcx_dashboard.state import DashboardState

NET = load_network('flatbush')
TOKEN = 'a-long-enough-token-1234'


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


class Recording(Actions):
    def __init__(self):
        self.calls = []

    def set_tilt(self, camera_id, orientation):
        self.calls.append(('tilt', camera_id, orientation))
        ok = camera_id in {c.camera_id for c in NET.cameras}
        return {'accepted': ok, 'message': '' if ok else 'unknown camera'}

    def inject_incident(self, link_id, lanes, start_s, duration_s):
        self.calls.append(('incident', link_id, lanes, start_s, duration_s))
        return {'accepted': True, 'message': '', 'incident_id': 'incident-1'}


def request(srv, method, path, body=None, headers=None):
    c = http.client.HTTPConnection(srv.host, srv.port, timeout=20)
    c.request(method, path, body=body, headers=headers or {})
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, data


def post(srv, path, obj, token=TOKEN, ctype='application/json'):
    body = obj if isinstance(obj, (bytes, str)) else json.dumps(obj)
    headers = {'Content-Type': ctype}
    if token is not None:
        headers['Authorization'] = f'Bearer {token}'
    return request(srv, 'POST', path, body, headers)


@pytest.fixture
def served(tmp_path):
    made = []

    def make(token: bool = True):
        st = DashboardState(stale_after_s=10.0)
        st.set_network(NET)
        tf = tmp_path / 'token'
        tf.write_text(TOKEN + '\n')
        acts = Recording()
        srv = DashboardServer(st, port=0, token_file=str(tf) if token else '', actions=acts,
                              push_period_s=0.05).start()
        made.append(srv)
        return srv, st, acts, tf

    yield make
    for srv in made:
        srv.stop()


def test_hourly_metrics_follow_the_metrics_definitions():
    clock = Clock()
    st = DashboardState(clock=clock)
    st.set_network(NET)
    n = len(NET.links)
    truth = [100.0] * n
    observed = [0] * 5 + [1] * (n - 5)  # 5 links observed, the rest predicted
    fused = [100.0] * 5 + [50.0] * (n - 5)
    for step in range(3):
        st.on_truth(step, truth, 7 * 3600 + 60 * (step + 1), 60.0)
        st.on_fused(step, fused, [10.0] * n, observed, False)
    rows = st.snapshot()['hourly']
    assert len(rows) == 1 and rows[0]['hour'] == 7 and rows[0]['steps'] == 3
    assert rows[0]['obs_mape'] == pytest.approx((n - 5) / n, abs=1e-4)
    assert rows[0]['fusion_mape'] == pytest.approx(50.0 * (n - 5) / (100.0 * n), abs=1e-4)


def test_cameras_latency_and_the_notice_when_nothing_came():
    clock = Clock()
    st = DashboardState(stale_after_s=10.0, clock=clock)
    assert st.snapshot()['waiting_for_network'] == 0.0 and st.snapshot()['stale']
    st.set_network(NET)
    cam = NET.cameras[0]
    st.on_camera_state(cam.camera_id, 1, 2, list(cam.orientations[2].link_ids), [], 2.5)
    s = st.snapshot()
    assert s['cameras'][cam.camera_id]['state'] == 'SLEWING'
    assert s['cameras'][cam.camera_id]['links'] == list(cam.orientations[2].link_ids)
    for c in NET.cameras:
        st.on_observation(c.camera_id, 4)
    clock.t += 0.25
    for c in NET.cameras:
        st.on_action(c.camera_id, 5, 0, [1.0] + [0.0] * (c.num_orientations - 1), 'static')
    s = st.snapshot()
    assert s['latency_ms']['samples'] == 1 and s['latency_ms']['last'] == pytest.approx(250.0)
    assert st.deciding_step() == 5 and not s['stale']
    clock.t += 11
    assert st.snapshot()['stale'] and st.snapshot()['last_message_age_s'] == pytest.approx(11)


def test_nodes_without_coordinates_get_a_readable_layout():
    pos, source = node_positions(NET.nodes, NET.links)
    assert source == 'scenario'
    flat = [type(nd)(nd.id, nd.kind, 0.0, 0.0) for nd in NET.nodes]
    pos, source = node_positions(flat, NET.links)
    assert source == 'layout' and len({(round(x), round(y)) for x, y in pos.values()}) == \
        len(flat)
    assert all(math.isfinite(v) for p in pos.values() for v in p)


def test_the_page_and_the_state_are_served_and_read_only_by_default(served):
    srv, st, acts, _ = served(token=False)
    status, page = request(srv, 'GET', '/')
    assert status == 200 and b'app.js' in page
    status, js = request(srv, 'GET', '/app.js')
    assert status == 200 and b'EventSource' in js
    status, css = request(srv, 'GET', '/style.css')
    # nothing fetched from outside: every src / href / url() / fetch is relative
    outside = re.compile(rb'(src=|href=|url\(|fetch\(|EventSource\()\s*["\']?(https?:)?//')
    assert status == 200 and not any(outside.search(x) for x in (page, js, css))
    status, body = request(srv, 'GET', '/api/state')
    s = json.loads(body)
    assert status == 200 and len(s['network']['links']) == 19 and not s['operator_actions']
    status, body = post(srv, '/api/tilt', {'camera_id': '1', 'orientation': 1})
    assert status == 403 and b'read-only' in body and acts.calls == []


def test_server_sent_events_push_the_network_then_each_change(served):
    srv, st, _, _ = served()
    c = http.client.HTTPConnection(srv.host, srv.port, timeout=20)
    c.request('GET', '/api/events')
    r = c.getresponse()
    assert r.status == 200 and r.getheader('Content-Type') == 'text/event-stream'
    events = []

    def read():
        name = None
        for raw in r:
            line = raw.decode().rstrip('\n')
            if line.startswith('event: '):
                name = line[7:]
            elif line.startswith('data: '):
                events.append((name, json.loads(line[6:])))
                if len([e for e in events if e[0] == 'state']) >= 2:
                    return

    t = threading.Thread(target=read, daemon=True)
    t.start()
    n = len(NET.links)
    while not any(e[0] == 'state' for e in events) and t.is_alive():
        t.join(0.05)
    st.on_fused(7, [1.0] * n, [2.0] * n, [0] * n, False)
    t.join(20)
    c.close()
    assert [e[0] for e in events[:2]] == ['network', 'state']
    assert events[-1][1]['fused_step'] == 7 and 'network' not in events[-1][1]


def test_a_new_fused_state_is_pushed_at_once_not_after_the_push_period():
    """Other changes wait for the push period (here 10 min); a new fused state does not."""
    st = DashboardState()
    st.set_network(NET)
    srv = DashboardServer(st, port=0, push_period_s=600.0).start()
    try:
        c = http.client.HTTPConnection(srv.host, srv.port, timeout=60)
        c.request('GET', '/api/events')
        r = c.getresponse()
        states = []

        def read():
            for raw in r:
                line = raw.decode()
                if line.startswith('data: ') and '"fused_step"' in line:
                    states.append(json.loads(line[6:]))
                    if len(states) >= 2:
                        return

        t = threading.Thread(target=read, daemon=True)
        t.start()
        while not states and t.is_alive():
            t.join(0.05)
        cam = NET.cameras[0]
        o = cam.orientations[1]
        st.on_camera_state(cam.camera_id, 1, o.index, list(o.link_ids), [], 2.0)  # waits
        n = len(NET.links)
        st.on_fused(3, [1.0] * n, [2.0] * n, [0] * n, False)
        t.join(60)  # far below the 600 s period
        c.close()
        assert len(states) == 2, 'the fused state waited for the push period'
        assert states[1]['fused_step'] == 3
        assert states[1]['cameras'][cam.camera_id]['state'] == 'SLEWING'  # it went along
    finally:
        srv.stop()


BAD = [  # (path, body, token, content type, status)
    ('/api/tilt', {'camera_id': '1', 'orientation': 1}, None, 'application/json', 401),
    ('/api/tilt', {'camera_id': '1', 'orientation': 1}, 'wrong-token-123', 'application/json',
     403),
    ('/api/tilt', {'camera_id': '1', 'orientation': 1}, TOKEN[:-1], 'application/json', 403),
    ('/api/tilt', b'{not json', TOKEN, 'application/json', 400),
    ('/api/tilt', b'[' * 3000, TOKEN, 'application/json', 400),
    ('/api/tilt', [1, 2], TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '1'}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '1', 'orientation': 1, 'x': 2}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '1', 'orientation': '1'}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '1', 'orientation': True}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '1', 'orientation': 2 ** 40}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '', 'orientation': 1}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': 'c' * 513, 'orientation': 1}, TOKEN, 'application/json', 400),
    ('/api/tilt', {'camera_id': '1', 'orientation': 1}, TOKEN, 'text/plain', 415),
    ('/api/tilt', b'x' * 5000, TOKEN, 'application/json', 413),
    ('/api/incident', {'link_id': '1-2', 'duration_s': float('nan')}, TOKEN,
     'application/json', 400),
    ('/api/incident', {'link_id': '1-2', 'duration_s': 60, 'lanes': [-1]}, TOKEN,
     'application/json', 400),
    ('/api/incident', {'link_id': '1-2', 'duration_s': 60, 'lanes': 'all'}, TOKEN,
     'application/json', 400),
    ('/api/nothing', {}, TOKEN, 'application/json', 404),
]


@pytest.mark.parametrize('path,body,token,ctype,status', BAD)
def test_malformed_or_unauthorised_requests_get_4xx_and_change_nothing(served, path, body, token,
                                                                       ctype, status):
    srv, st, acts, _ = served()
    before = st.snapshot()
    got, reply = post(srv, path, body, token, ctype)
    assert got == status, reply
    assert 'error' in json.loads(reply) and acts.calls == []
    after = st.snapshot()
    timed = {'clock', 'last_message_age_s', 'stale'}  # what time alone changes
    assert {k: v for k, v in after.items() if k not in timed} == \
        {k: v for k, v in before.items() if k not in timed}


def test_the_long_ids_of_a_real_citys_joined_junctions_are_accepted():
    from ttcx_dashboard.server import incident_request, tilt_request
    junction = 'cluster_' + '_'.join(str(1000000000 + k) for k in range(13)) + '_#4more'
    assert len(junction) >= 148  # as long as the public TAVF-Hamburg net's longest
    assert tilt_request({'camera_id': junction, 'orientation': 1})['camera_id'] == junction
    link = f'{junction}-{junction}2'
    assert incident_request({'link_id': link, 'duration_s': 60})['link_id'] == link


def test_other_methods_and_unknown_pages_are_refused(served):
    srv, _, acts, _ = served()
    assert request(srv, 'DELETE', '/api/state')[0] == 405
    assert request(srv, 'PUT', '/api/tilt', b'{}')[0] == 405
    assert request(srv, 'GET', '/api/tilt')[0] == 405
    assert request(srv, 'GET', '/../../etc/passwd')[0] == 404
    assert request(srv, 'OPTIONS', '/api/tilt')[0] == 405  # no CORS: other origins cannot act
    c = http.client.HTTPConnection(srv.host, srv.port, timeout=20)
    c.putrequest('POST', '/api/tilt')
    c.putheader('Authorization', f'Bearer {TOKEN}')
    c.putheader('Content-Type', 'application/json')
    c.endheaders()
    assert c.getresponse().status == 411
    c.close()
    assert acts.calls == []


def test_the_token_file_is_read_at_every_request(served):
    srv, st, acts, tf = served()
    status, body = post(srv, '/api/tilt', {'camera_id': '1', 'orientation': 1})
    assert status == 200 and acts.calls == [('tilt', '1', 1)]
    status, body = post(srv, '/api/tilt', {'camera_id': '99', 'orientation': 1})
    assert status == 409 and b'unknown camera' in body  # the service's refusal, passed on
    tf.write_text('another-token-5678')
    assert post(srv, '/api/tilt', {'camera_id': '1', 'orientation': 1})[0] == 403
    assert post(srv, '/api/tilt', {'camera_id': '1', 'orientation': 1},
                token='another-token-5678')[0] == 200
    tf.unlink()
    assert post(srv, '/api/tilt', {'camera_id': '1', 'orientation': 1},
                token='another-token-5678')[0] == 403
    assert len(acts.calls) == 3
    status, body = post(srv, '/api/incident', {'link_id': '1-2', 'duration_s': 60},
                        token='another-token-5678')
    assert status == 403


def test_a_taken_port_falls_back_to_a_free_one(served):
    srv, st, _, _ = served()
    other = DashboardServer(st, port=srv.port).start()
    try:
        assert other.fell_back and other.port != srv.port
        assert request(other, 'GET', '/api/state')[0] == 200
    finally:
        other.stop()
    with pytest.raises(OSError):
        DashboardServer(st, port=srv.port, fallback=False)
