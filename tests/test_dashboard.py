"""The dashboard in a real headless Chromium (Debian's chromium; tests/conftest.py's
``chromium`` fixture installs it with apt when it is missing, or skips these tests saying why)
and over DDS:

- a short lockstep Flatbush run: the 19 links drawn, camera 1's highlighted links follow its
  orientation, every fused state drawn (the delay is measured; the bound asserted is loose: the
  number for the docs comes from scripts/bench_dashboard.py), a bad token refused, a good one
  passed to the bridge's services and their checks; with foxglove-sdk installed, the same run's
  Foxglove live connection (a protocol client) carries the network, the fused state the page
  shows, camera 1's states and the operator's closure;
- started before /ttcx/network: it waits and says so (log and /api/state), then draws it;
- a dropped connection: the page reconnects to a restarted server by itself;
- a 10 x 10 SUMO grid (ttcx_sim_bridge.grid) still draws;
- a left-hand-traffic net (SUMO's lefthand="true") has each direction drawn on its left;
- cameras on junctions a few metres apart get labels that do not overlap.
"""

import contextlib
import http.client
import importlib.util
import json
import os
import re
import time
import urllib.request

import shutil
import subprocess

import pytest

from conftest import PATIENT, ROOT

from ttcx_bringup.harness import graph_env, start_graph, Watcher

TOKEN = 'operator-token-for-the-test-42'
COVERED = ('Array.from(document.querySelectorAll("#g-cover .cover.on"))'
           '.filter((e) => e.dataset.coveredBy.split(" ").includes("{cam}"))'
           '.map((e) => e.dataset.link).sort()')


@pytest.fixture(scope='session')
def chromium():
    """Debian's headless Chromium: found, else installed with apt-get (as root, the set-up of
    these tests only), else these tests are skipped with the reason."""
    from ttcx_dashboard.browser import chromium_path
    path = chromium_path()
    if path is None and os.environ.get('TTCX_NO_BROWSER_INSTALL') != '1':
        if os.geteuid() != 0 or not shutil.which('apt-get'):
            pytest.skip('headless Chromium missing and apt-get cannot install it here (not '
                        'root or no apt): install the Debian package chromium')
        why = ''
        for cmd in (['apt-get', 'install', '-y', '-qq', '--no-install-recommends', 'chromium'],
                    ['apt-get', 'update', '-qq'],
                    ['apt-get', 'install', '-y', '-qq', '--no-install-recommends', 'chromium']):
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=900,
                                   env=dict(os.environ, DEBIAN_FRONTEND='noninteractive'))
            except subprocess.TimeoutExpired:
                why = f'{" ".join(cmd)} timed out'
                break
            why = r.stderr.strip()[-300:]
            if cmd[1] == 'install' and r.returncode == 0:
                break
        path = chromium_path()
        if path is None:
            pytest.skip(f'headless Chromium could not be installed with apt-get ({why})')
    if path is None:
        pytest.skip('headless Chromium missing (TTCX_NO_BROWSER_INSTALL=1: not installed)')
    return path


def get_json(url: str):
    with urllib.request.urlopen(url, timeout=20) as r:
        return json.load(r)


def url_of(output, timeout=120.0) -> str:
    line = output.wait_for('live view: http', timeout=timeout)
    return re.search(r'live view: (http://\S+)', line).group(1)


def test_the_live_view_of_a_lockstep_flatbush_run(chromium, tmp_path):
    from ttcx_core.network import load_network
    from ttcx_dashboard.browser import Browser
    net = load_network('flatbush')
    cam1 = net.camera('1')
    token_file = tmp_path / 'token'
    token_file.write_text(TOKEN)
    env = graph_env()
    w = Watcher(int(env['ROS_DOMAIN_ID']), 'ttcx_test_dashboard', hold=2)
    # the optional Foxglove connection, where its package is installed (requirements/stack.txt)
    foxglove = importlib.util.find_spec('foxglove') is not None
    graph = start_graph(ROOT / 'graphs/flatbush.yaml', PATIENT + [
        '--arg', 'policy=round_robin', '--arg', 'begin_min=420.0', '--arg', 'end_min=432.0',
        '--arg', 'model=', '--arg', f'dashboard_token_file={token_file}',
        '--arg', f'dashboard_foxglove_port={0 if foxglove else -1}',
        '--set', 'sumo_bridge.lockstep_hold=true'], tmp_path / 'run', env)
    browser = fox = None
    try:
        url = url_of(graph.output)
        assert url.startswith('http://127.0.0.1:') and not url.endswith(':8765/')
        if foxglove:
            from ttcx_dashboard.foxglove_live import FoxgloveClient, SCHEMAS
            line = graph.output.wait_for('Foxglove live connection: ws://', timeout=120)
            fox = FoxgloveClient(re.search(r'(ws://\S+)', line).group(1))
            fox.advertised(SCHEMAS)
            fox.subscribe(*SCHEMAS)
            fox.start()
        browser = Browser()
        browser.open(url)
        assert browser.wait_for('window.ttcx.drawnLinks', 120) == len(net.links) == 19
        assert browser.evaluate('document.querySelectorAll("#g-cams .camera").length') == 6
        # a city's junction ids (up to 200 characters) are cut for the map and the panel
        assert browser.evaluate('[shortId("1"), shortId("cluster_306484187_cluster_12")]') == \
            ['1', 'cluster_3064841\u2026']
        browser.wait_for('1 in window.ttcx.rendered', 240)
        offset = time.time() - time.monotonic()
        seen = {}  # camera 1's orientation on the page -> the links highlighted for it
        delays = []
        for step in range(2, 12):
            w.hold_before(step + 1)
            assert w.wait_step(step, 240, graph.alive), graph.output.tail()
            drawn = browser.wait_for(f'window.ttcx.rendered[{step}]', 240) / 1000.0
            # the fused state may reach the page before this watcher: wait for it here too
            heard = w.wait_fused(step, 240, graph.alive)
            assert heard is not None, graph.output.tail()
            heard += offset
            delays.append(drawn - heard)
            # one read: the page's own state and its drawing at the same moment
            ori, state, links = browser.evaluate(
                '[window.ttcx.state.cameras["1"].orientation, window.ttcx.state.cameras["1"]'
                '.state, ' + COVERED.replace('{cam}', '1') + ']')
            assert links == sorted(cam1.orientations[ori].link_ids), (step, ori, state, links)
            seen[ori] = links
            if step == 6:  # the operator: a bad token, then the services' own checks
                js = ('(async () => {{ document.getElementById("op-token").value = "{t}"; '
                      'const r = await window.ttcx.act("{p}", {b}); return r; }})()')
                r = browser.evaluate(js.format(t='not-the-token', p='api/tilt',
                                               b='{camera_id: "1", orientation: 1}'), True)
                assert r['status'] == 403 and r['body']['error'] == 'bad token'
                r = browser.evaluate(js.format(t=TOKEN, p='api/tilt',
                                               b='{camera_id: "1", orientation: 99}'), True)
                assert r['status'] == 409 and not r['body']['accepted'] and \
                    r['body']['result'] == 2, r  # SetTilt RESULT_UNKNOWN_ORIENTATION
                r = browser.evaluate(js.format(t=TOKEN, p='api/incident',
                                               b='{link_id: "1-2", duration_s: 3600}'), True)
                assert r['status'] == 200 and r['body']['accepted'], r
            if step == 8:  # the closure starts with the first step SUMO had not simulated: 7,
                # or 8 while the bridge simulated 7 ahead (simulate_ahead); shown once it started
                browser.wait_for('document.querySelector(\'#g-closed [data-link="1-2"]\')'
                                 '.classList.contains("on")', 60)
        assert len(seen) >= 2, seen  # the highlight moved with the orientation
        print(f'page drawn after the fused state: median {1000 * sorted(delays)[5]:.0f} ms, '
              f'max {1000 * max(delays):.0f} ms')
        assert max(delays) < 30.0, delays  # loose: the 1 s goal is measured by the benchmark
        if fox is not None:  # the same graph state, as the Foxglove app would get it
            _, _, fnet = fox.wait_for(lambda t, _, m: t == '/ttcx/network')
            assert [lk['id'] for lk in fnet['links']] == [lk.id for lk in net.links]
            shown = get_json(url + 'api/state')['fused']
            _, _, fused = fox.wait_for(
                lambda t, _, m: t == '/ttcx/fused_state' and m['step'] == shown['step'])
            assert [lk['volume'] for lk in fused['links']] == shown['volumes']
            assert [lk['status'] for lk in fused['links']] == shown['statuses']
            _, _, cs = fox.wait_for(lambda t, _, m: t == '/ttcx/camera_states' and
                                    m['camera_id'] == '1')
            o = cam1.orientations[cs['orientation']]
            assert cs['links'] == list(o.link_ids) and cs['orientation_name'] == o.name
            fox.wait_for(lambda t, _, m: t == '/ttcx/closures' and any(
                c['link_id'] == '1-2' and c['source'] == 'operator' for c in m['closures']))
            print(f'Foxglove connection: {len(fox.received)} messages received, checked')
        browser.screenshot(tmp_path / 'dashboard.png')
        w.release()
        assert graph.wait(300) == 0, graph.output.tail()
        with w.lock:
            assert w.rejected['dashboard'] == 0, w.rejected  # its /diagnostics: nothing refused
    finally:
        if browser is not None:
            browser.close()
        if fox is not None:
            fox.close()
        w.close()
        graph.stop()


def test_started_before_the_network_it_waits_and_says_so(spawn, ros_env, tmp_path):
    from ament_index_python.packages import get_package_prefix
    exe = os.path.join(get_package_prefix('ttcx_dashboard'), 'lib/ttcx_dashboard/dashboard')
    token_file = tmp_path / 'token'
    token_file.write_text(TOKEN)
    proc, out = spawn([exe, '--ros-args', '-p', 'port:=0', '-p', 'wait_log_period_s:=0.5',
                       '-p', f'token_file:={token_file}', '-p', 'service_timeout_s:=2.0'],
                      ros_env)
    url = url_of(out, 60)
    out.wait_for('waiting for /ttcx/network', timeout=60, count=2)
    s = get_json(url + 'api/state')
    assert s['network'] is None and s['waiting_for_network'] is not None
    # an operator action with nothing serving it: 503, nothing changes
    c = http.client.HTTPConnection(*url[7:-1].split(':'), timeout=20)
    c.request('POST', '/api/tilt', json.dumps({'camera_id': '1', 'orientation': 1}),
              {'Authorization': f'Bearer {TOKEN}', 'Content-Type': 'application/json'})
    assert c.getresponse().status == 503
    net_exe = os.path.join(get_package_prefix('ttcx_core'), 'lib/ttcx_core/network_node')
    spawn([net_exe, '--ros-args', '-p', 'scenario:=flatbush'], ros_env)
    out.wait_for('network flatbush: ', timeout=120)
    s = get_json(url + 'api/state')
    assert s['waiting_for_network'] is None and len(s['network']['links']) == 19
    assert s['network']['coordinates'] == 'scenario'


def test_a_dropped_connection_reconnects_by_itself(chromium):
    from ttcx_core.network import load_network
    from ttcx_dashboard.browser import Browser
    from ttcx_dashboard.server import DashboardServer
    from ttcx_dashboard.state import DashboardState
    net = load_network('flatbush')
    n = len(net.links)
    st = DashboardState()
    st.set_network(net)
    st.on_fused(1, [10.0] * n, [5.0] * n, [0] * n, False)
    srv = DashboardServer(st, port=0, push_period_s=0.05).start()
    port = srv.port
    with Browser() as b:
        b.open(srv.url)
        b.wait_for('1 in window.ttcx.rendered', 60)
        srv.stop()  # the connection drops
        b.wait_for('window.ttcx.connected === false', 60)
        st.on_fused(2, [20.0] * n, [5.0] * n, [1] * n, False)
        again = DashboardServer(st, port=port, fallback=False).start()
        try:
            b.wait_for('2 in window.ttcx.rendered', 60)
            assert b.evaluate('window.ttcx.connected') is True
            assert b.evaluate('document.querySelector(\'#g-links [data-link="1-2"]\')'
                              '.getAttribute("class")') == 'link st-predicted'
        finally:
            again.stop()


def test_a_10_by_10_grid_still_draws(chromium, tmp_path):
    from ttcx_dashboard.browser import Browser
    from ttcx_dashboard.server import DashboardServer
    from ttcx_dashboard.state import DashboardState
    from ttcx_sim_bridge.grid import make_grid
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    cfg = make_grid(10, tmp_path / 'grid', end_s=120.0, period=10.0)
    net = network_from_sumocfg(cfg, cameras_file=tmp_path / 'grid' / 'cameras.yaml')
    st = DashboardState()
    st.set_network(net)
    n = len(net.links)
    st.on_fused(0, [float(i) for i in range(n)], [5.0] * n, [i % 4 for i in range(n)], False)
    srv = DashboardServer(st, port=0).start()
    try:
        with Browser() as b:
            b.open(srv.url)
            assert b.wait_for('window.ttcx.drawnLinks', 120) == n > 300
            b.wait_for('0 in window.ttcx.rendered', 120)
            assert b.evaluate('document.querySelectorAll("#g-cams .camera").length') == \
                len(net.cameras)
            print(f'grid 10x10: {n} links drawn in {b.evaluate("window.ttcx.drawMs"):.0f} ms')
    finally:
        srv.stop()


@contextlib.contextmanager
def _drawn(net):
    """A browser on the page with ``net`` drawn (a DashboardServer on a DashboardState)."""
    from ttcx_dashboard.browser import Browser
    from ttcx_dashboard.server import DashboardServer
    from ttcx_dashboard.state import DashboardState
    st = DashboardState()
    st.set_network(net)
    srv = DashboardServer(st, port=0).start()
    try:
        with Browser() as b:
            b.open(srv.url)
            assert b.wait_for('window.ttcx.drawnLinks', 120) == len(net.links)
            yield b
    finally:
        srv.stop()


def test_a_lefthand_net_draws_each_direction_on_its_left(chromium, tmp_path):
    """The same 3 x 3 grid generated for right- and for left-hand traffic: the eastbound link
    A1-B1 (y = 200 m) is drawn south of the line between its nodes (the driver's right) in
    the one, north of it in the other, and its westbound twin on the other side."""
    from ttcx_sim_bridge.grid import make_grid
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    line_y = ('[...document.querySelectorAll("#g-links .link")].filter((e) => '
              'e.dataset.link === "{}").map((e) => +e.getAttribute("y1"))[0]')
    side = {}
    for lefthand in (False, True):
        net = network_from_sumocfg(make_grid(3, tmp_path / f'g{lefthand}', end_s=60.0,
                                             lefthand=lefthand))
        assert net.lefthand is lefthand
        with _drawn(net) as b:
            assert b.evaluate('window.ttcx.network.lefthand') is lefthand
            # the page draws northing up: screen y is -200 on the nodes' line
            side[lefthand] = (b.evaluate(line_y.format('A1-B1')) + 200.0,
                              b.evaluate(line_y.format('B1-A1')) + 200.0)
    (east_r, west_r), (east_l, west_l) = side[False], side[True]
    assert east_r > 0 > west_r  # screen y grows southwards: eastbound on the south side
    assert east_l < 0 < west_l
    assert east_l == pytest.approx(-east_r) and west_l == pytest.approx(-west_r)


def test_cameras_a_few_metres_apart_get_labels_that_do_not_overlap(chromium):
    """As on a real scenario where SUMO split a junction for its U-turn: two camera junctions
    6 m apart on a cross of 200 m arms; their labels are stacked, not drawn on each other."""
    from ttcx_core.network import network_from_dict
    nodes = {'c': (0, 0), 'u': (6, 0), 'n': (0, 200), 's': (0, -200), 'w': (-200, 0),
             'e': (206, 0)}
    pairs = [('c', 'n'), ('c', 's'), ('c', 'w'), ('c', 'u'), ('u', 'e')]
    net = network_from_dict({
        'nodes': {k: {'kind': 'intersection' if k in 'cu' else 'boundary', 'x': x, 'y': y}
                  for k, (x, y) in nodes.items()},
        'links': {f'{a}-{b}': {} for p in pairs for a, b in (p, p[::-1])},
        'cameras': {'junction': {'node': 'c', 'orientations': [{'links': ['c-n', 'n-c']}]},
                    'u_turn': {'node': 'u', 'orientations': [{'links': ['u-e', 'e-u']}]}}})
    with _drawn(net) as b:
        boxes = b.evaluate('[...document.querySelectorAll("#g-labels text")].map((t) => '
                           '{const r = t.getBBox(); return [r.x, r.y, r.width, r.height];})')
    assert len(boxes) == 2
    (x0, y0, w0, h0), (x1, y1, w1, h1) = boxes
    overlap_x = min(x0 + w0, x1 + w1) - max(x0, x1)
    overlap_y = min(y0 + h0, y1 + h1) - max(y0, y1)
    assert overlap_x <= 0 or overlap_y <= 0, boxes
