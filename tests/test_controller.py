"""PiCOL and LookAhead through the node graph: the same seed gives the same run in-process and
over DDS in lockstep; the controller node refuses bad input, keeps running, persists and resumes
its policy; the route planner re-plans a trip."""

import os
import signal
import time

import numpy as np
import pytest
import rclpy
from ttcx_core.metrics import trace_differences
from ttcx_core.ros import ros_io
from ttcx_msgs.msg import CameraAction, LinkState

from conftest import FLATBUSH, PATIENT

LAUNCH = FLATBUSH



@pytest.mark.parametrize('variant', ['network', 'route'])
def test_in_process_and_graph_runs_of_one_seed_are_the_same(spawn, ros_env, tmp_path, variant):
    from ttcx_controller.episode import EpisodeSpec, incidents_arg, run
    from ttcx_controller.experiments.run import graph_args
    # network: the look-ahead policy (a PiCOL subclass that also reads the fused state's
    # observed statuses and keeps per-link state); route: the paper's PiCOL
    spec = EpisodeSpec(seed=2, begin_min=420.0, end_min=440.0, warmup_steps=8,
                       policy='lookahead', gamma=20.0, forget=0.05, bonus=0.5)
    if variant == 'route':  # route loss with exploration, a closure, the trip planner
        spec = EpisodeSpec(seed=5, begin_min=420.0, end_min=440.0, warmup_steps=8,
                           task='route', epsilon=0.3, origin='12', destination='8',
                           incidents=incidents_arg(['2-1@428+30']))
    inproc = run(spec).trace()
    inc = ''
    if spec.incidents:
        inc = tmp_path / 'incidents.yaml'
        inc.write_text('incidents:\n  - {link: "2-1", lanes: [], start_min: 428, '
                       'duration_min: 30}\n')
    proc, out = spawn(LAUNCH + PATIENT + graph_args(spec, str(inc)) +
                      ['--arg', 'trip_start_min=426.0', '--log-dir', str(tmp_path / 'g')],
                      ros_env)
    assert proc.wait(timeout=180) == 0, out.text()
    text = out.text()
    assert 'lockstep timeouts 0' in text and 'peer_timeout_s' not in text, text
    graph = dict(np.load(tmp_path / 'g' / 'trace.npz'))
    assert len(graph['steps']) == 20
    assert trace_differences(inproc, graph) == []
    orient = np.array([graph[f'orientation_{c}'] for c in '123456'])
    assert len({tuple(col) for col in orient.T[8:]}) > 1  # PiCOL moved the cameras
    if variant == 'route':
        assert 'trip at node 12 (minute 426.0): route 12-6-4-2-1-8' in text
        assert 'trip arrived at node 8' in text


def controller_cmd(*params):
    from ament_index_python.packages import get_package_prefix
    exe = os.path.join(get_package_prefix('ttcx_controller'), 'lib/ttcx_controller',
                       'controller_node')
    args = [exe, '--ros-args', '-r', '__node:=controller_1', '-p', "camera_id:='1'"]
    for p in params:
        args += ['-p', p]
    return args


def network_cmd():
    from ament_index_python.packages import get_package_prefix
    return [os.path.join(get_package_prefix('ttcx_core'), 'lib/ttcx_core',
                         'network_node')]


class Peer:
    """This test process as the predictor and the other cameras."""

    def __init__(self):
        from ttcx_core.network import load_network
        rclpy.init()
        self.node = rclpy.create_node('ttcx_test_peer')
        self.net = load_network('flatbush')
        self.actions = []
        self.fused = self.node.create_publisher(LinkState, ros_io.TOPIC_FUSED_STATE,
                                                ros_io.QOS_STEP)
        self.pub = self.node.create_publisher(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS,
                                              ros_io.QOS_STEP)
        self.node.create_subscription(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS,
                                      self.on_action, ros_io.QOS_STEP)

    def wait_matched(self, timeout: float = 120.0):
        """Until the controller subscribes to the fused states and publishes actions to us."""
        end = time.monotonic() + timeout
        while self.fused.get_subscription_count() < 1 or \
                self.node.count_publishers(ros_io.TOPIC_CAMERA_ACTIONS) < 2:
            assert time.monotonic() < end, 'the controller was not discovered'
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def on_action(self, msg):
        if msg.camera_id == '1':
            self.actions.append(msg)

    def state(self, step, volume=300.0, nan=False):
        n = len(self.net.links)
        v = [volume] * n
        if nan:
            v[3] = float('nan')
        return LinkState(step=step, interval_s=60.0, link_ids=list(self.net.link_ids),
                         volumes=v, speeds=[10.0] * n, travel_times=[20.0] * n,
                         statuses=[LinkState.STATUS_PREDICTED] * n)

    def peers(self, step, orientation=0):
        for c in '23456':
            self.pub.publish(CameraAction(camera_id=c, step=step, orientation=orientation))

    def wait_action(self, step, timeout=15.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            got = [a for a in self.actions if a.step == step]
            if got:
                return got[-1]
        raise AssertionError(f'no action of camera 1 for step {step}')

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown()


def test_controller_refuses_bad_input_keeps_deciding_and_resumes_its_policy(spawn, same_domain,
                                                                           tmp_path):
    env = dict(same_domain, TTCX_RUN_ID='test-run')
    spawn(network_cmd(), env)
    policy_file = tmp_path / 'policy_1.json'
    params = ('warmup_steps:=2', 'peer_timeout_s:=0.5', f'policy_file:={policy_file}')
    proc, out = spawn(controller_cmd(*params), env)
    out.wait_for('deciding on /ttcx/fused_state', timeout=30)
    peer = Peer()
    try:
        peer.wait_matched()  # discovery
        peer.fused.publish(peer.state(0))
        assert peer.wait_action(1).policy == 'picol'
        peer.peers(1)
        peer.fused.publish(peer.state(1, nan=True))  # NaN on a link claimed predicted
        out.wait_for('refused fused state of step 1: non-finite or negative volume', timeout=15)
        peer.wait_action(2)  # it still decided the next step, on its last good policy
        peer.pub.publish(CameraAction(camera_id='2', step=2, orientation=9))
        out.wait_for('refused action naming an orientation its camera does not have (camera '
                     '2: 9, has 0..3)', timeout=15)
        peer.peers(2)
        peer.fused.publish(peer.state(2))
        a3 = peer.wait_action(3)
        assert len(a3.probabilities) == 4 and abs(sum(a3.probabilities) - 1) < 1e-9
        peer.fused.publish(peer.state(3))  # no peer actions for step 3: it waits, then goes on
        out.wait_for('step 3: no action from cameras', timeout=15)
        peer.wait_action(4)
        from ttcx_controller import persist
        saved = persist.read_record(persist.slots(policy_file)[1])  # step 5: the odd slot
        assert saved['step'] == 5 and saved['camera_id'] == '1' and saved['run_id'] == 'test-run'
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        proc, out = spawn(controller_cmd(*params), env)  # a respawn in the same run resumes
        out.wait_for(f'resumed the policy from {policy_file} at step 5', timeout=30)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        for slot in persist.slots(policy_file):  # both damaged: nothing to resume from
            slot.write_text('{"format": "ttcx-policy/1", "step": ')
        proc, out = spawn(controller_cmd(*params), env)
        out.wait_for('refused policy file', timeout=30)
        out.wait_for('deciding on /ttcx/fused_state', timeout=15)
        peer.fused.publish(peer.state(10))
        peer.wait_action(11)  # fresh, and running
        assert proc.poll() is None
    finally:
        peer.close()


def test_route_planner_serves_plan_route_on_the_fused_travel_times(spawn, same_domain):
    from ament_index_python.packages import get_package_prefix
    from ttcx_msgs.srv import PlanRoute
    exe = os.path.join(get_package_prefix('ttcx_controller'), 'lib/ttcx_controller',
                       'route_planner')
    spawn(network_cmd(), same_domain)
    proc, out = spawn([exe], same_domain)
    out.wait_for('route planner on', timeout=30)
    peer = Peer()
    try:
        client = peer.node.create_client(PlanRoute, ros_io.SRV_PLAN_ROUTE)
        assert client.wait_for_service(timeout_sec=15)

        def ask(o, d):
            fut = client.call_async(PlanRoute.Request(origin=o, destination=d))
            end = time.monotonic() + 10
            while not fut.done() and time.monotonic() < end:
                rclpy.spin_once(peer.node, timeout_sec=0.05)
            return fut.result()
        assert not ask('12', '8').success  # no fused state yet
        idx = peer.net.link_index()
        state = peer.state(0)
        state.travel_times[idx['2-1']] = 400.0  # a queue on 2-1: go round by 3-1
        bad = peer.state(1)
        bad.travel_times[0] = -1.0
        peer.fused.publish(state)
        peer.fused.publish(bad)
        out.wait_for('refused a link state: fused state: NaN, infinite or negative', timeout=15)
        r = ask('12', '8')
        assert r.success and r.route.reachable
        assert list(r.route.node_ids) == ['12', '6', '4', '3', '1', '8']
        assert r.route.eta_s == pytest.approx(5 * 20.0)
        r = ask('12', '99')
        assert not r.success and "unknown destination node '99'" in r.message
        assert proc.poll() is None
    finally:
        peer.close()
