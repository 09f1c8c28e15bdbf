"""The ONVIF adapter node against local ONVIF PTZ endpoints (real SOAP over loopback, spoken by
onvif-zeep): a preset move reported done when the camera says IDLE, an unknown preset refused,
a slow move hitting its timeout, a camera going silent and coming back, bad credentials — all
over DDS through the set-tilt service, /ttcx/camera_states and /diagnostics; passwords never
appear in the logs; a bad cameras file stops the node with exit code 2; graphs/onvif.yaml moves a
camera from its controller."""

import math
import os
import signal
import sys
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ttcx_core.network import load_network
from ttcx_core.ros import ros_io
from ttcx_core.ros.network_msgs import network_to_msg
from ttcx_msgs.msg import CameraState, NetworkDescription
from ttcx_msgs.srv import SetTilt

from conftest import ROOT
from ttcx_onvif.sim_endpoint import OnvifEndpoint

PASSWORD, WRONG = 'c0rrect-h0rse', 'wr0ng-batt3ry'


def adapter_exe():
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix('ttcx_onvif'), 'lib/ttcx_onvif/onvif_adapter')


class Graph:
    """This test process's node: publishes the network, calls set-tilt, keeps the camera
    states and diagnostics."""

    def __init__(self):
        rclpy.init()
        self.node = rclpy.create_node('ttcx_test_onvif')
        self.net = load_network('flatbush')
        pub = self.node.create_publisher(NetworkDescription, ros_io.TOPIC_NETWORK,
                                         ros_io.QOS_LATCHED)
        pub.publish(network_to_msg(self.net))
        self.states, self.diags = [], []
        self.node.create_subscription(CameraState, ros_io.TOPIC_CAMERA_STATES,
                                      lambda m: self.states.append((time.monotonic(), m)),
                                      ros_io.QOS_STEP)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.tilt = self.node.create_client(SetTilt, ros_io.SRV_SET_TILT)

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def set_tilt(self, camera_id: str, orientation: int) -> SetTilt.Response:
        assert self.tilt.wait_for_service(timeout_sec=10.0)
        future = self.tilt.call_async(SetTilt.Request(camera_id=camera_id,
                                                      orientation=orientation))
        end = time.monotonic() + 5.0
        while not future.done() and time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.02)
        assert future.done(), 'no set_tilt response within 5 s'
        return future.result()

    def state(self, camera_id: str):
        mine = [m for _, m in self.states if m.camera_id == camera_id]
        return mine[-1] if mine else None

    def wait_state(self, camera_id: str, state: int, timeout: float, orientation=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.state(camera_id)
            if m is not None and m.state == state and orientation in (None, m.orientation):
                return time.monotonic()
            rclpy.spin_once(self.node, timeout_sec=0.02)
        raise AssertionError(f'camera {camera_id} not in state {state} within {timeout} s; '
                             f'last: {self.state(camera_id)}')

    def diagnostic(self, camera_id: str) -> DiagnosticStatus:
        name = f'ttcx onvif_adapter: camera {camera_id}'
        return [s for a in self.diags for s in a.status if s.name == name][-1]

    def wait_diagnostic(self, camera_id: str, level, timeout: float,
                        since=None) -> DiagnosticStatus:
        """The camera's first /diagnostics status at ``level`` among those heard after the
        first ``since`` arrays (default: from now on; they come every diagnostics_period_s:
        wait for one, never for a fixed time)."""
        name = f'ttcx onvif_adapter: camera {camera_id}'
        seen = len(self.diags) if since is None else since
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            hits = [s for a in self.diags[seen:] for s in a.status
                    if s.name == name and s.level == level]
            if hits:
                return hits[0]
            rclpy.spin_once(self.node, timeout_sec=0.02)
        raise AssertionError(f'camera {camera_id}: no diagnostic at level {level!r} within '
                             f'{timeout} s; last: {self.diagnostic(camera_id)}')

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def cameras(same_domain, tmp_path):
    """Five endpoints: 1 and 5 fine, 2 lacks a configured preset, 3 gets a wrong password, 4
    moves slower than its move timeout."""
    net = load_network('flatbush')
    eps = {}
    for cid in ('1', '2', '3', '4', '5'):
        n = net.camera(cid).num_orientations
        eps[cid] = OnvifEndpoint(password=PASSWORD, move_s=0.3, presets={
            str(k + 1): f'view {k}' for k in range(n)}).start()
    eps['4'].move_s = 2.5
    lines = ['defaults:', '  username: ttcx', '  password_env: TTCX_TEST_ONVIF_PW',
             '  profile: Profile_1', '  request_timeout_s: 0.5', '  move_timeout_s: 1.0',
             'cameras:']
    for cid, ep in eps.items():
        presets = [str(k + 1) for k in range(len(ep.presets))]
        presets[1] = 'view 1'  # by name
        if cid == '2':
            presets[-1] = 'beach'
        lines += [f'  "{cid}":', f'    address: 127.0.0.1:{ep.port}', f'    presets: {presets}']
        if cid == '1':
            lines.append('    min_dwell_s: 1.0')
        if cid == '3':
            lines.append('    password_env: TTCX_TEST_ONVIF_PW3')
    path = tmp_path / 'cameras.yaml'
    path.write_text('\n'.join(lines) + '\n')
    env = dict(same_domain, TTCX_TEST_ONVIF_PW=PASSWORD, TTCX_TEST_ONVIF_PW3=WRONG)
    yield eps, path, env
    for ep in eps.values():
        ep.stop()


FAST = ['-p', 'poll_s:=0.05', '-p', 'heartbeat_s:=0.2', '-p', 'down_after_s:=1.0',
        '-p', 'retry_s:=0.5', '-p', 'refused_retry_s:=5.0', '-p', 'state_period_s:=0.5',
        '-p', 'diagnostics_period_s:=0.5']


def test_the_adapter_drives_onvif_cameras_through_set_tilt(spawn, cameras):
    eps, path, env = cameras
    graph = Graph()
    try:
        proc, out = spawn([adapter_exe(), '--ros-args', '-p', f'cameras_file:={path}'] + FAST,
                          env)
        out.wait_for('serving set-tilt for cameras 1, 2, 3, 4, 5', timeout=20)
        # start-up: each camera probed and sent to orientation 0; done when it reports IDLE
        graph.wait_state('1', CameraState.STATE_READY, 10, orientation=0)
        assert eps['1'].calls['GetCapabilities'] >= 1 and eps['1'].calls['GetProfiles'] >= 1
        assert eps['1'].calls['GetPresets'] >= 1 and eps['1'].goto == ['1']

        # preset move: accepted, SLEWING, READY only once GetStatus says IDLE
        t0 = time.monotonic()
        r = graph.set_tilt('1', 1)
        assert r.accepted and r.result == SetTilt.Response.RESULT_OK, r.message
        assert list(r.covered_link_ids) == list(graph.net.camera('1').orientations[1].link_ids)
        assert eps['1'].goto[-1] == '2'  # orientation 1 configured by name 'view 1'
        soon = graph.set_tilt('1', 2)
        assert soon.result == SetTilt.Response.RESULT_TOO_SOON, soon.message
        ready = graph.wait_state('1', CameraState.STATE_READY, 5, orientation=1)
        took = ready - t0
        assert took >= 0.3, took  # the endpoint reports MOVING for 0.3 s: not READY before
        assert any(m.state == CameraState.STATE_SLEWING and m.orientation == 1
                   for _, m in graph.states if m.camera_id == '1')
        print(f'set_tilt -> READY against the local endpoint: {took:.3f} s (move 0.3 s)')
        assert graph.set_tilt('1', 2).result == SetTilt.Response.RESULT_TOO_SOON  # dwell 1 s
        assert graph.set_tilt('9', 0).result == SetTilt.Response.RESULT_UNKNOWN_CAMERA
        assert graph.set_tilt('1', 7).result == SetTilt.Response.RESULT_UNKNOWN_ORIENTATION

        # unknown preset: the camera is refused, never moved, its links unobserved
        n2 = graph.net.camera('2').num_orientations
        out.wait_for(f"preset 'beach' (orientation {n2 - 1}) not on the camera", timeout=5)
        r = graph.set_tilt('2', 0)
        assert r.result == SetTilt.Response.RESULT_CAMERA_DOWN and 'beach' in r.message
        assert eps['2'].goto == []
        assert graph.state('2').state == CameraState.STATE_DOWN
        assert list(graph.state('2').covered_link_ids) == []

        # bad credentials: refused by the camera, marked down, the adapter keeps running
        out.wait_for('camera 3 (', timeout=5)
        out.wait_for('refused the credentials', timeout=5)
        assert eps['3'].auth_failures >= 1 and eps['3'].goto == []
        assert graph.set_tilt('3', 1).result == SetTilt.Response.RESULT_CAMERA_DOWN

        # slow move: not done at its 1 s timeout -> an error, DOWN; READY once it stops. The
        # camera keeps moving until the test stops it, after the fault's diagnostic was heard
        # (with a fixed 2.5-s move, a busy machine once published no diagnostic in the 1.5 s
        # between the timeout and the end of the move)
        graph.wait_state('4', CameraState.STATE_READY, 10, orientation=0)  # start-up: late too
        eps['4'].move_s = math.inf
        t0, n0 = time.monotonic(), len(graph.diags)
        assert graph.set_tilt('4', 1).accepted
        late = graph.wait_state('4', CameraState.STATE_DOWN, 10) - t0
        assert late >= 1.0, late  # not before its move timeout
        assert list(graph.state('4').covered_link_ids) == []
        d = graph.wait_diagnostic('4', DiagnosticStatus.WARN, 30, since=n0)
        assert 'not finished after 1.0 s' in d.message, d
        assert graph.state('4').state == CameraState.STATE_DOWN  # still moving: still down
        eps['4'].moving_until = -math.inf  # the move ends now
        graph.wait_state('4', CameraState.STATE_READY, 10, orientation=1)
        out.wait_for('camera 4: move to orientation 1 finished late', timeout=5)

        # camera 1 goes silent: down within ~down_after_s, the others keep working
        graph.wait_state('5', CameraState.STATE_READY, 5, orientation=0)
        time.sleep(1.0)  # past camera 1's dwell
        eps['1'].silent = True
        t_silent = time.monotonic()
        graph.wait_state('1', CameraState.STATE_DOWN, 5)
        print(f'silent camera marked down after {time.monotonic() - t_silent:.2f} s')
        r = graph.set_tilt('1', 2)
        assert r.result == SetTilt.Response.RESULT_CAMERA_DOWN, r.message
        r = graph.set_tilt('5', 2)
        assert r.accepted, r.message
        graph.wait_state('5', CameraState.STATE_READY, 5, orientation=2)
        d = graph.wait_diagnostic('1', DiagnosticStatus.ERROR, 10)
        values = {kv.key: kv.value for kv in d.values}
        assert 'no answer within 0.5 s' in d.message, (d, out.tail(15))
        assert float(values['last_answer_age_s']) >= 1.0 and int(values['down_events']) == 1
        graph.wait_diagnostic('5', DiagnosticStatus.OK, 10)
        graph.wait_diagnostic('3', DiagnosticStatus.ERROR, 10)
        # it answers again: probed, sent back to its orientation, READY
        goto = len(eps['1'].goto)
        eps['1'].silent = False
        graph.wait_state('1', CameraState.STATE_READY, 5, orientation=1)
        assert eps['1'].goto[goto:] == ['2']

        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=15) == 0, out.text()
        text = out.text()
        assert PASSWORD not in text and WRONG not in text, 'a password reached the log'
        assert 'Traceback' not in text, text
    finally:
        graph.close()


@pytest.mark.parametrize('change, message', [
    ('    password: hunter2\n', "'password' is not allowed here"),
    ('    presets: ["1", "2"]\n', '2 presets for 4 orientations'),
    ('', 'TTCX_TEST_ONVIF_UNSET (password_env) is not set'),
])
def test_a_bad_cameras_file_stops_the_adapter(spawn, same_domain, tmp_path, change, message):
    path = tmp_path / 'cameras.yaml'
    env_var = 'TTCX_TEST_ONVIF_UNSET' if not change else 'TTCX_TEST_ONVIF_PW'
    path.write_text('cameras:\n  "1":\n    address: 127.0.0.1:9\n    username: u\n'
                    f'    password_env: {env_var}\n    profile: P\n'
                    + (change if 'presets' in change else '    presets: ["1", "2", "3", "4"]\n'
                       + change))
    env = dict(same_domain, TTCX_TEST_ONVIF_PW=PASSWORD)
    env.pop('TTCX_TEST_ONVIF_UNSET', None)
    graph = Graph() if 'presets' in change else None  # the network check needs the network
    try:
        proc, out = spawn([adapter_exe(), '--ros-args', '-p', f'cameras_file:={path}'], env)
        end = time.monotonic() + 20
        while proc.poll() is None and time.monotonic() < end:
            if graph is not None:
                graph.spin(0.1)
            else:
                time.sleep(0.1)
        assert proc.wait(timeout=5) == 2, out.text()
        text = out.text()
        assert message in text and 'hunter2' not in text and PASSWORD not in text, text
    finally:
        if graph is not None:
            graph.close()


def test_the_onvif_graph_moves_a_camera_from_its_controller(spawn, ros_env, tmp_path):
    """graphs/onvif.yaml: network server, adapter and a round-robin controller on a timer move
    the local endpoint's head through its presets."""
    ep = OnvifEndpoint(password=PASSWORD, move_s=0.2,
                       presets={'1': 'north', '2': 'west', '3': 'south', '4': 'east'}).start()
    try:
        path = tmp_path / 'cameras.yaml'
        path.write_text('cameras:\n  "1":\n'
                        f'    address: 127.0.0.1:{ep.port}\n    username: ttcx\n'
                        '    password_env: TTCX_ONVIF_PASSWORD\n    profile: Profile_1\n'
                        '    presets: ["1", "2", "3", "4"]\n')
        env = dict(ros_env, TTCX_ONVIF_PASSWORD=PASSWORD)
        proc, out = spawn([sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
                           str(ROOT / 'graphs/onvif.yaml'), '--cameras', '1',
                           '--only', 'network,onvif_adapter,controller_1',
                           '--arg', f'cameras_file={path}', '--arg', 'policy=round_robin',
                           '--arg', 'step_s=1.0', '--arg', 'dwell_steps=1',
                           '--set', 'onvif_adapter.poll_s=0.05', '--duration', '9',
                           '--log-dir', str(tmp_path / 'run')], env)
        assert proc.wait(timeout=60) == 0, out.text()
        assert len(ep.goto) >= 4 and set(ep.goto) == {'1', '2', '3', '4'}, (ep.goto, out.text())
        logs = ''.join(p.read_text() for p in (tmp_path / 'run' / 'logs').glob('*.log'))
        assert 'at orientation 1' in logs and PASSWORD not in logs + out.text()
    finally:
        ep.stop()


def test_the_onvif_client_names_each_failure_without_the_password(monkeypatch):
    """onvif-zeep against the endpoint, in this process: what the camera says and what goes
    wrong on the wire become the core's CameraError kinds; a refused GotoPreset is a result."""
    from ttcx_onvif.onvif_camera import CameraError, cameras_from_dict, OnvifCamera
    from ttcx_onvif.onvif_client import make_client
    ep = OnvifEndpoint(password=PASSWORD, presets={'1': 'a', '2': 'b', '3': 'c', '4': 'd'},
                       move_s=0.2)
    ep.start()
    monkeypatch.setenv('TTCX_TEST_ONVIF_PW', PASSWORD)
    cfg = cameras_from_dict({'cameras': {'1': {
        'address': f'127.0.0.1:{ep.port}', 'username': 'ttcx', 'profile': 'Profile_1',
        'password_env': 'TTCX_TEST_ONVIF_PW', 'presets': ['1', '2', '3', '4'],
        'request_timeout_s': 0.5}}})['1']
    try:
        client = make_client(cfg, PASSWORD)
        caps = client.probe()
        assert caps.profiles == {'Profile_1': True} and caps.stream_uri.startswith('rtsp://')
        assert caps.presets == {'1': 'a', '2': 'b', '3': 'c', '4': 'd'}
        client.goto_preset('3')
        assert ep.goto == ['3'] and client.move_status() == 'MOVING'
        with pytest.raises(CameraError) as e:
            client.goto_preset('9')
        assert (e.value.kind, e.value.code) == ('fault', 'NoToken')
        # the camera lost a preset after the probe: that orientation's command is refused
        cam = OnvifCamera(cfg, load_network('flatbush').camera('1'), make_client)
        cam.poll(0.0)
        time.sleep(0.25)
        cam.poll(1.0)
        assert cam.snapshot(1.0).state == 'ready'
        del ep.presets['2']
        r = cam.set_tilt(1, 100.0)
        assert r.result == SetTilt.Response.RESULT_UNKNOWN_ORIENTATION and 'NoToken' in r.message
        ep.silent = True
        with pytest.raises(CameraError) as e:
            client.move_status()
        assert e.value.kind == 'timeout'
        ep.silent = False
        with pytest.raises(CameraError) as e:
            make_client(cfg, WRONG)
        assert e.value.kind == 'auth' and WRONG not in str(e.value)
        ep.stop()
        with pytest.raises(CameraError) as e:
            client.move_status()
        assert e.value.kind == 'unreachable' and PASSWORD not in str(e.value)
    finally:
        ep.stop()
