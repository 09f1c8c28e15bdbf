"""The SUMO bridge inside the graph, over DDS: a lockstep run reproduces from its seed, set-tilt
and inject-incident validate their requests, and bad scenarios stop the bridge before SUMO."""

import json
import math
import re
import os
import pickle
import shutil
import signal
import time

import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from ttcx_msgs.msg import CameraObservation, CameraState, Incident, LinkState
from ttcx_msgs.srv import InjectIncident, SetTilt

from conftest import FLATBUSH, PATIENT, ROOT

LAUNCH = FLATBUSH
QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
PREFIX = os.environ.get('AMENT_PREFIX_PATH', '').split(':')


def bridge_exe():
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix('ttcx_sim_bridge'), 'lib/ttcx_sim_bridge/sumo_bridge')


class Recorder:
    """An rclpy node in this test process that keeps what the graph publishes."""

    def __init__(self):
        rclpy.init()
        self.node = rclpy.create_node('ttcx_test_recorder')
        self.truth, self.obs, self.states, self.clock = [], [], [], []
        self.node.create_subscription(LinkState, '/ttcx/ground_truth', self.truth.append, QOS)
        self.node.create_subscription(CameraObservation, '/ttcx/observations', self.obs.append,
                                      QOS)
        self.node.create_subscription(CameraState, '/ttcx/camera_states', self.states.append, QOS)
        self.node.create_subscription(Clock, '/clock', self.clock.append, 10)

    def spin_while(self, proc, timeout):
        end = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        for _ in range(20):  # drain what is still queued
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown()


def lockstep_run(spawn, env, tmp_path, seed, tag, extra=()):
    # each run on its own domain: nothing of an earlier run (transient-local history of a node
    # still shutting down) can reach this one
    from ttcx_bringup.launcher import pick_domain
    env = dict(env, ROS_DOMAIN_ID=str(pick_domain()))
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    rec = Recorder()
    try:
        proc, out = spawn(LAUNCH + PATIENT + [
            '--arg', f'seed={seed}', '--arg', 'policy=round_robin', '--arg', 'begin_min=420.0',
            '--arg', 'end_min=432.0', '--log-dir', str(tmp_path / tag),
            # the monitor and this recorder
            '--set', 'sumo_bridge.min_truth_subscribers=2',
            '--set', 'sumo_bridge.snapshot_every=10', *extra], env)
        rec.spin_while(proc, 600)  # until the graph ends (the bound: a hung graph only)
        assert proc.wait(timeout=30) == 0, out.text()
        text = out.text()
        assert 'lockstep timeouts 0' in text, text
        return rec.truth, rec.obs, rec.states, rec.clock, text
    finally:
        rec.close()


def digest(truth, obs):
    """What must be equal between two runs of one seed, keyed by step (and camera)."""
    t = {m.step: (tuple(m.volumes), tuple(round(s, 9) if math.isfinite(s) else -1
                                          for s in m.speeds)) for m in truth}
    o = {(m.step, m.camera_id): (m.orientation, m.slewing, tuple(m.link_ids), tuple(m.counts))
         for m in obs}
    assert sorted(t) == list(range(12)) and len(o) == 72, 'the recorder missed messages'
    return t, o


def test_a_lockstep_run_through_the_graph_reproduces_from_its_seed(spawn, same_domain, tmp_path):
    truth, obs, states, clock, text = lockstep_run(spawn, same_domain, tmp_path, 3, 'a')
    assert [m.step for m in truth] == list(range(12))
    assert len(obs) == 12 * 6 and {m.camera_id for m in obs} == {'1', '2', '3', '4', '5', '6'}
    assert clock and clock[-1].clock.sec == 432 * 60
    # the round-robin controllers moved the cameras through the set-tilt service
    assert {m.orientation for m in obs if m.camera_id == '1'} == {0, 1, 2}  # 5 steps each
    assert any(m.state == CameraState.STATE_SLEWING for m in states) or \
        any(m.interval_s < 60.0 for m in obs)
    # each observation covers exactly the links of its orientation
    cam1 = {0: {'1-2', '2-1'}, 1: {'1-70', '71-1'}, 2: {'1-8'}}
    assert all(set(m.link_ids) == cam1[m.orientation] for m in obs
               if m.camera_id == '1' and not m.slewing)
    summary = json.loads((tmp_path / 'a' / 'summary.json').read_text())  # the monitor's
    assert summary['steps'] == 12 and len(summary['hourly']) == 1
    assert 0 < summary['hourly'][0]['obs_mape'] < 1 and (tmp_path / 'a' / 'summary.png').is_file()
    # the first run (the default) simulated each step in SUMO while the controllers decided it;
    # the second steps strictly after the decisions: the same run, the same snapshot of step 10
    again = lockstep_run(spawn, same_domain, tmp_path, 3, 'b',
                         ['--set', 'sumo_bridge.simulate_ahead=false'])
    first, second = digest(truth, obs), digest(again[0], again[1])
    for part, a, b in (('ground truth', first[0], second[0]), ('observations', first[1],
                                                                second[1])):
        diff = [k for k in a if a[k] != b[k]]
        assert not diff, f'{part} differ between two runs of seed 3 at {diff[:5]}'
    snaps = [tmp_path / tag / 'bridge_state' / 'step-000010' for tag in 'ab']
    for name in ('sumo_state.xml', 'bridge.pkl'):
        a, b = ((d / name).read_bytes() for d in snaps)
        if name.endswith('.pkl'):
            a, b = pickle.loads(a), pickle.loads(b)
        else:  # SUMO's header comment names the time and the run's temporary folder
            a, b = (x[x.index(b'-->'):] for x in (a, b))
        assert a == b, f'the snapshots of step 10 differ in {name}'
    other = lockstep_run(spawn, same_domain, tmp_path, 4, 'c')
    assert digest(truth, obs) != digest(other[0], other[1])


@pytest.fixture
def free_bridge(spawn, same_domain):
    proc, out = spawn([bridge_exe(), '--ros-args', '-p', 'mode:=free_run',
                       '-p', 'real_time_factor:=30.0', '-p', 'begin_min:=420.0',
                       '-p', 'end_min:=480.0'], same_domain)
    out.wait_for('started:', timeout=60)
    rclpy.init()
    node = rclpy.create_node('ttcx_test_client')
    yield node, proc, out
    node.destroy_node()
    rclpy.try_shutdown()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 0


def call(node, srv_type, name, request):
    client = node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=20)
    future = client.call_async(request)
    end = time.monotonic() + 10
    while not future.done() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.result()


def test_set_tilt_and_inject_incident_validate_their_requests(free_bridge):
    node, _, out = free_bridge
    r = call(node, SetTilt, '/ttcx/set_tilt', SetTilt.Request(camera_id='42', orientation=0))
    assert not r.accepted and r.result == SetTilt.Response.RESULT_UNKNOWN_CAMERA
    r = call(node, SetTilt, '/ttcx/set_tilt', SetTilt.Request(camera_id='3', orientation=3))
    assert not r.accepted and r.result == SetTilt.Response.RESULT_UNKNOWN_ORIENTATION
    assert 'orientations 0..2' in r.message
    r = call(node, SetTilt, '/ttcx/set_tilt', SetTilt.Request(camera_id='3', orientation=2))
    assert r.accepted and r.slew_time_s == 3.0 and list(r.covered_link_ids) == ['5-3']
    bad = Incident(link_id='3-9', start_s=0.0, duration_s=3600.0)
    r = call(node, InjectIncident, '/ttcx/inject_incident', InjectIncident.Request(incident=bad))
    assert not r.accepted and "unknown link '3-9'" in r.message
    bad = Incident(link_id='3-1', lanes=[7], start_s=0.0, duration_s=3600.0)
    r = call(node, InjectIncident, '/ttcx/inject_incident', InjectIncident.Request(incident=bad))
    assert not r.accepted and 'lanes 0..1' in r.message
    ok = Incident(link_id='3-1', start_s=0.0, duration_s=3600.0)
    r = call(node, InjectIncident, '/ttcx/inject_incident', InjectIncident.Request(incident=ok))
    assert r.accepted and r.incident_id
    out.wait_for('link 3-1 lanes [0, 1] closed', timeout=20)


def test_a_bad_scenario_is_named_and_sumo_never_starts(spawn, ros_env, tmp_path):
    src = ROOT / 'ros_ws/src/ttcx_sim_bridge/scenarios/flatbush/network.yaml'
    bad = tmp_path / 'network.yaml'
    bad.write_text(src.read_text().replace('links: ["1-8"]', 'links: ["1-8", "1-99"]'))
    proc, out = spawn([bridge_exe(), '--ros-args', '-p', f'scenario:={bad}'], ros_env)
    assert proc.wait(timeout=60) == 2
    text = out.text()
    assert "cameras.1.orientations[2].links[1]: '1-99' is not a link" in text
    assert 'SUMO' not in text.split('fatal')[-1] or 'started' not in text


def test_a_sumo_failure_is_reported_and_the_bridge_exits_nonzero(spawn, ros_env, tmp_path):
    folder = tmp_path / 'broken'
    folder.mkdir()
    shutil.copy(ROOT / 'ros_ws/src/ttcx_sim_bridge/scenarios/flatbush/network.yaml', folder)
    (folder / 'flatbush.net.xml').write_text('<net><edge id="1-2"/></net>')  # not a real net
    proc, out = spawn([bridge_exe(), '--ros-args', '-p', f'scenario:={folder}'], ros_env)
    assert proc.wait(timeout=60) == 1
    assert 'no edge for links' in out.text()


def test_the_launcher_ends_the_graph_when_a_short_day_is_done(spawn, ros_env, tmp_path):
    proc, out = spawn(LAUNCH + ['--num-cameras', '2', '--arg', 'begin_min=600.0',
                                '--arg', 'end_min=603.0', '--set',
                                'sumo_bridge.controllers=["1", "2"]',
                                '--log-dir', str(tmp_path)], ros_env)
    assert proc.wait(timeout=120) == 0, out.text()
    assert 'required node sumo_bridge exited' in out.text()
    summary = json.loads((tmp_path / 'summary.json').read_text())  # the monitor's, at the end
    assert 1 <= summary['steps'] <= 3, summary
    assert {'sumo_bridge', 'monitor', 'controller_1', 'controller_2'} <= \
        {f.stem for f in (tmp_path / 'logs').iterdir()}
    # a good end is not logged as a crash (rclpy's EventsExecutor logs a SystemExit raised from a
    # callback as "[FATAL] Exception in 'timers' callback" with a traceback: ros_io.finish)
    bridge_log = (tmp_path / 'logs' / 'sumo_bridge.log').read_text()
    assert 'done: ' in bridge_log and 'FATAL' not in bridge_log and 'Traceback' not in bridge_log


def test_the_bridge_runs_a_users_sumocfg_with_automatic_cameras(spawn, ros_env, tmp_path):
    from ttcx_sim_bridge.grid import make_grid
    cfg = make_grid(3, tmp_path / 'grid', period=1.0, end_s=600.0, cameras='inner')
    proc, out = spawn([bridge_exe(), '--ros-args', '-p', f'scenario:={cfg}',
                       '-p', 'auto_cameras:=2', '-p', 'mode:=free_run',
                       '-p', 'real_time_factor:=0.0', '-p', 'end_min:=4.0'], ros_env)
    assert proc.wait(timeout=60) == 0, out.text()
    text = out.text()
    assert "twin of 'grid3' started: 24 links, 2 cameras" in text
    assert 'malloc: mimalloc' in text  # the executable preloads it (ttcx_sim_bridge.allocator)
    assert 'done: 4 steps' in text


def test_lockstep_goes_on_without_a_silent_controller_and_says_so(spawn, ros_env, tmp_path):
    """Controller 6 never starts: after lockstep_timeout_s the camera keeps its orientation."""
    only = 'sumo_bridge,predictor,' + ','.join(f'controller_{c}' for c in '12345')
    proc, out = spawn(LAUNCH + ['--only', only, '--arg', 'begin_min=420.0',
                                '--arg', 'end_min=423.0', '--set',
                                'sumo_bridge.min_truth_subscribers=0', '--set',
                                'sumo_bridge.startup_timeout_s=3.0', '--set',
                                'sumo_bridge.lockstep_timeout_s=0.3',
                                # the run is 3 steps: a predictor still loading its model
                                # when they are done (seen once, 15 s at load 8) gets the
                                # time to stop cleanly; persistence loads in a moment
                                '--arg', 'model=', '--sigint-timeout', '60',
                                '--log-dir', str(tmp_path)], ros_env)
    assert proc.wait(timeout=120) == 0, out.text()
    text = out.text()
    assert 'startup_timeout_s passed before every controller connected' in text
    missing = re.findall(r'no decision from cameras (\[.*?\]) within lockstep_timeout_s', text)
    assert missing and all("'6'" in m for m in missing)  # (a slow start may add others)
    assert 'lockstep timeouts 2' in text  # steps 1 and 2 (step 0 needs no decision)


def test_closures_from_an_incidents_file_are_applied_on_time(spawn, ros_env, tmp_path):
    f = tmp_path / 'incidents.yaml'
    f.write_text('incidents:\n  - {link: "2-1", lanes: [], start_min: 421, duration_min: 2}\n')
    proc, out = spawn([bridge_exe(), '--ros-args', '-p', f'incidents_file:={f}',
                       '-p', 'mode:=free_run', '-p', 'real_time_factor:=0.0',
                       '-p', 'begin_min:=420.0', '-p', 'end_min:=425.0'], ros_env)
    assert proc.wait(timeout=60) == 0, out.text()
    text = out.text()
    assert 'link 2-1 lanes [0, 1, 2] closed at 25260 s for 2 min' in text
    assert 'link 2-1 reopened at 25380 s' in text
    bad = tmp_path / 'bad.yaml'
    bad.write_text('incidents:\n  - {link: "2-9", start_min: 421, duration_min: 2}\n')
    proc, out = spawn([bridge_exe(), '--ros-args', '-p', f'incidents_file:={bad}'], ros_env)
    assert proc.wait(timeout=60) == 2
    assert "unknown link '2-9'" in out.text()
