"""The real-camera core without a wire: cameras file validation, the capability check and the
move state machine (timeout, dwell, down and back) driven by a fake ONVIF client on a fake
clock."""

import pytest

from ttcx_core.network import load_network
from ttcx_core.tilt import CAMERA_DOWN, INVALID, OK, TIMEOUT, TOO_SOON, UNKNOWN_ORIENTATION
from ttcx_onvif.onvif_camera import (Capabilities, CameraError, cameras_from_dict,
                                     check_against_network, ConfigError, DOWN, FAULT,
                                     OnvifCamera, READY, resolve_presets, SLEWING, Timing)

CAM = {'address': '10.0.0.5:8080', 'username': 'ttcx', 'password_env': 'TTCX_TEST_PW',
       'profile': 'P1', 'presets': ['1', '2', '3', 'east'], 'move_timeout_s': 5.0,
       'min_dwell_s': 10.0}


@pytest.fixture
def net():
    return load_network('flatbush')


@pytest.fixture
def cfg(monkeypatch):
    monkeypatch.setenv('TTCX_TEST_PW', 'hunter2')
    return cameras_from_dict({'cameras': {'1': CAM}})['1']


def test_cameras_file_is_validated(net, tmp_path):
    c = cameras_from_dict({'defaults': {'username': 'u', 'password_env': 'X', 'profile': 'P'},
                           'cameras': {1: {'address': 'https://cam', 'presets': {0: 'a', 1: 'b'},
                                           'password_file': '/x'}}})['1']
    assert (c.host, c.port, c.presets, c.password_file, c.password_env) == \
        ('https://cam', 443, ('a', 'b'), '/x', '')
    bad = [({'password': 'hunter2'}, 'never from this file'),
           ({'address': 'http://u:p@cam'}, 'credentials do not belong'),
           ({'presets': {0: 'a', 2: 'b'}}, 'must be 0..1'),
           ({'presets': []}, 'presets'),
           ({'move_timeout_s': 0}, 'move_timeout_s'),
           ({'colour': 'red'}, 'unknown keys'),
           ({'password_file': '/x'}, 'exactly one of')]
    for change, text in bad:
        with pytest.raises(ConfigError, match=text) as e:
            cameras_from_dict({'cameras': {'1': dict(CAM, **change)}})
        assert 'hunter2' not in str(e.value)
    with pytest.raises(ConfigError, match='not a camera of network'):
        check_against_network(cameras_from_dict({'cameras': {'99': CAM}}), net)
    with pytest.raises(ConfigError, match='3 presets for 4 orientations'):
        check_against_network(cameras_from_dict(
            {'cameras': {'1': dict(CAM, presets=['1', '2', '3'])}}), net)
    secret = tmp_path / 'pw'
    secret.write_text('s3cret\n')
    own = dict(CAM, password_env='', password_file=str(secret))
    c = cameras_from_dict({'cameras': {'1': own}})
    assert c['1'].password() == 's3cret'
    with pytest.raises(ConfigError, match='TTCX_TEST_PW.*not set'):
        cameras_from_dict({'cameras': {'1': CAM}})['1'].password()


def test_presets_resolve_by_token_then_name(cfg):
    caps = Capabilities({'P1': True}, {'1': 'north', '2': 'west', '3': 'south', '4': 'east'})
    assert resolve_presets(cfg, caps) == ('1', '2', '3', '4')
    with pytest.raises(ValueError, match=r"preset 'east' \(orientation 3\) not on the camera; "
                                         r'its presets: 1 \(north\), 2 \(west\), 3 \(south\)'):
        resolve_presets(cfg, Capabilities({'P1': True}, {'1': 'north', '2': 'west',
                                                         '3': 'south'}))
    with pytest.raises(ValueError, match="profile 'P1' is not on the camera"):
        resolve_presets(cfg, Capabilities({'P2': True}, {}))
    with pytest.raises(ValueError, match='no PTZ configuration'):
        resolve_presets(cfg, Capabilities({'P1': False}, {}))


class FakeCamera:
    """The camera behind the fake clients: presets, how long a move takes, silence, password."""

    def __init__(self, clock):
        self.clock = clock
        self.presets = {'1': 'north', '2': 'west', '3': 'south', '4': 'east'}
        self.move_s = 2.0
        self.moving_until = -1.0
        self.silent = False
        self.password = 'hunter2'
        self.goto = []

    def client(self, config, password):
        cam = self

        class Client:
            def _check(self):
                if cam.silent:
                    raise CameraError('timeout', 'no answer within 2 s')
                if password != cam.password:
                    raise CameraError('auth', 'the camera refused the credentials')

            def probe(self):
                self._check()
                return Capabilities({'P1': True}, dict(cam.presets))

            def goto_preset(self, token):
                self._check()
                if token not in cam.presets:
                    raise CameraError('fault', 'no such preset', 'NoToken')
                cam.goto.append(token)
                cam.moving_until = cam.clock.t + cam.move_s

            def move_status(self):
                self._check()
                return 'MOVING' if cam.clock.t < cam.moving_until else 'IDLE'

        client = Client()
        client._check()  # connecting asks the camera (GetCapabilities)
        return client


class Clock:
    t = 0.0


def run_until(cam, clock, until_s, dt=0.1):
    while clock.t < until_s:
        clock.t = round(clock.t + dt, 6)
        cam.poll(clock.t)


@pytest.fixture
def rig(net, cfg):
    clock = Clock()
    fake = FakeCamera(clock)
    logs = []
    cam = OnvifCamera(cfg, net.camera('1'), fake.client, Timing(poll_s=0.1, heartbeat_s=1.0,
                                                                down_after_s=3.0, retry_s=5.0),
                      lambda level, text: logs.append((level, text)))
    return cam, fake, clock, logs


def test_a_move_is_done_when_the_camera_says_idle_and_dwell_is_enforced(rig):
    cam, fake, clock, logs = rig
    assert cam.snapshot(0.0).state == DOWN and cam.snapshot(0.0).link_ids == ()
    cam.poll(0.0)  # probe, then send the head to orientation 0
    assert fake.goto == ['1'] and cam.state == SLEWING
    run_until(cam, clock, 1.9)
    assert cam.state == SLEWING
    run_until(cam, clock, 2.1)
    assert cam.state == READY and cam.snapshot(clock.t).link_ids == ('1-2', '2-1')
    assert cam.set_tilt(0, clock.t).message == 'already there'
    assert cam.set_tilt(4, clock.t).result == UNKNOWN_ORIENTATION
    assert cam.set_tilt(1, clock.t, [0.5, 0.5]).result == INVALID
    clock.t = 10.5
    r = cam.set_tilt(1, 10.5, [0.1, 0.6, 0.2, 0.1])
    assert r.result == OK and r.links == ('1-70', '71-1') and fake.goto[-1] == '2'
    assert cam.set_tilt(2, 10.6).message == 'camera 1 is still moving to orientation 1'
    assert cam.set_tilt(1, 10.6).message == 'already moving there'
    run_until(cam, clock, 13.0)
    assert cam.state == READY and cam.snapshot(13.0).probabilities == (0.1, 0.6, 0.2, 0.1)
    too_soon = cam.set_tilt(2, 15.0)
    assert too_soon.result == TOO_SOON and 'minimum dwell is 10.0 s' in too_soon.message
    assert cam.set_tilt(2, 20.6).result == OK
    assert cam.counters['set_tilt_too_soon'] == 2 and cam.counters['moves_done'] == 2


def test_a_slow_move_hits_its_timeout_then_finishes_late(rig):
    cam, fake, clock, logs = rig
    fake.move_s = 8.0  # move_timeout_s is 5
    cam.poll(0.0)
    run_until(cam, clock, 4.95)  # up to t = 5.0: not over 5 s yet
    assert cam.state == SLEWING
    run_until(cam, clock, 5.2)
    snap = cam.snapshot(clock.t)
    assert snap.state == FAULT and snap.link_ids == () and 'not finished after 5.0 s' in \
        snap.reason and cam.counters['move_timeouts'] == 1
    assert any(level == 'error' and 'not finished' in text for level, text in logs)
    run_until(cam, clock, 8.2)
    assert cam.state == READY and cam.counters['late_moves'] == 1


def test_a_silent_camera_goes_down_and_comes_back_to_its_orientation(rig):
    cam, fake, clock, logs = rig
    cam.poll(0.0)
    run_until(cam, clock, 2.5)
    clock.t = 12.0
    assert cam.set_tilt(3, 12.0).result == OK
    run_until(cam, clock, 15.0)
    assert cam.state == READY and cam.orientation == 3
    fake.silent = True
    run_until(cam, clock, 17.5)
    assert cam.state == READY  # one missed heartbeat is not down yet
    run_until(cam, clock, 19.5)
    snap = cam.snapshot(clock.t)
    assert snap.state == DOWN and snap.link_ids == () and snap.answer_age_s >= 3.0
    r = cam.set_tilt(1, clock.t)
    assert r.result == CAMERA_DOWN and 'no answer' in r.message
    run_until(cam, clock, 40.0)
    assert cam.state == DOWN and cam.counters['down_events'] == 1
    assert sum('is down' in text for _, text in logs) == 1  # said once, not every probe
    fake.silent = False
    goto = len(fake.goto)
    run_until(cam, clock, 48.0)
    assert cam.state == READY and cam.orientation == 3 and fake.goto[goto:] == ['4']


def test_a_silent_goto_is_a_timeout_and_bad_credentials_take_the_camera_down(rig):
    cam, fake, clock, logs = rig
    cam.poll(0.0)
    run_until(cam, clock, 12.0)
    fake.silent = True
    r = cam.set_tilt(1, clock.t)
    assert r.result == TIMEOUT and cam.state == READY  # answered 1 s ago: not down yet
    fake.silent = False
    fake.password = 'changed'
    run_until(cam, clock, 13.5)
    assert cam.state == DOWN and 'credentials' in cam.reason
    assert all('hunter2' not in text for _, text in logs)
    fake.password = 'hunter2'
    run_until(cam, clock, 40.0)
    assert cam.state == DOWN  # refused credentials: probed again after refused_retry_s (30 s)
    run_until(cam, clock, 47.0)
    assert cam.state == READY


def test_a_missing_preset_refuses_the_camera(rig):
    cam, fake, clock, logs = rig
    del fake.presets['4']
    cam.poll(0.0)
    assert cam.state == DOWN and fake.goto == []
    assert "preset 'east' (orientation 3) not on the camera" in cam.reason
    assert cam.set_tilt(0, 1.0).result == CAMERA_DOWN
