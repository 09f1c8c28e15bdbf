"""The predictor node with an STGP checkpoint: it refuses a model trained for another network
(naming the mismatch) and runs the graph with a matching one."""


import pytest
import torch

from conftest import FLATBUSH, PATIENT

LAUNCH = FLATBUSH


@pytest.fixture(scope='module')
def checkpoint(tmp_path_factory):
    from ttcx_predictor.data import load_sim_dataset
    from ttcx_predictor.train import train
    from ttcx_sim_bridge.dataset import generate
    out = tmp_path_factory.mktemp('stgp')
    generate('flatbush', out / 'days', days=3, workers=2, seed=2, step_s=60.0, meso=True,
             closure_prob=0.0, peak_inflow=2400.0, progress=False, begin_s=25200.0,
             end_s=28800.0)
    series = load_sim_dataset(out / 'days').aggregate(5)
    # with the speed head: the graph also runs the speed channel (fused travel times from it)
    train(series, out / 'ok.pt', epochs=1, batch=8, horizon=3, d_model=8, heads=2, layers=1,
          progress=False, speed_head=True)
    bad = torch.load(out / 'ok.pt', weights_only=True)
    bad['fingerprint'] = 'f' * 64
    torch.save(bad, out / 'other.pt')
    return out


def test_a_checkpoint_for_another_network_is_refused_at_start(spawn, ros_env, checkpoint,
                                                             tmp_path):
    proc, out = spawn(LAUNCH + ['--only', 'sumo_bridge,predictor', '--set',
                                f'predictor.model_path={checkpoint / "other.pt"}',
                                '--arg', 'mode=free_run', '--log-dir', str(tmp_path)], ros_env)
    assert proc.wait(timeout=90) == 1, out.text()
    text = out.text()
    assert 'trained for network fingerprint ffffffffffff' in text
    assert 'predictor died unexpectedly (exit code 2)' in text


def test_the_graph_runs_with_a_matching_checkpoint(spawn, ros_env, checkpoint, tmp_path):
    proc, out = spawn(LAUNCH + PATIENT + ['--set', f'predictor.model_path={checkpoint / "ok.pt"}',
                                '--arg', 'begin_min=420.0', '--arg', 'end_min=440.0',
                                '--log-dir', str(tmp_path)], ros_env)
    assert proc.wait(timeout=120) == 0, out.text()
    text = out.text()
    assert 'forecaster stgp, K=3' in text and 'lockstep timeouts 0' in text
    assert 'speeds forecast (speed head)' in text


def test_trigger_timer_on_simulated_time_is_refused_on_the_events_executor(spawn, ros_env):
    # that executor keeps the wall clock's schedule: a decision timer on /clock would fire at
    # the wrong times; the node says how to run it (--executor single) and exits 2
    from ament_index_python.packages import get_package_prefix
    exe = f"{get_package_prefix('ttcx_predictor')}/lib/ttcx_predictor/predictor_node"
    proc, out = spawn([exe, '--ros-args', '-p', 'trigger:=timer', '-p', 'use_sim_time:=true'],
                      ros_env)
    assert proc.wait(timeout=60) == 2, out.text()
    assert 'needs the single-threaded executor' in out.text()
    assert '--executor single' in out.text()


def test_the_forecast_waits_for_the_decisions_and_comes_before_the_next_fusion():
    """The node in this process, its callbacks called directly (no DDS, no timing): a block's
    forecast is made once every camera that acted has sent its next action, else when the next
    step's first observation arrives, and at the stop if still due."""
    import rclpy
    from builtin_interfaces.msg import Time
    from ttcx_core.network import load_network
    from ttcx_core.ros.network_msgs import network_to_msg
    from ttcx_msgs.msg import CameraAction, CameraObservation
    from ttcx_predictor.predictor_node import Predictor
    net = load_network('flatbush')
    cams = [c.camera_id for c in net.cameras]
    rclpy.init(args=['--ros-args', '-p', 'forecast_every:=1'])  # persistence: no model_path
    try:
        node = Predictor()
        node.on_network(network_to_msg(net))
        events = []
        node.pub_state.publish = lambda m: events.append(('fused', m.step))
        node.pub_fc.publish = lambda m: events.append(('forecast', m.step))

        def act(step, who):
            for c in who:
                o = net.camera(c).orientations[0]
                node.on_action(CameraAction(camera_id=c, step=step, orientation=0,
                                            covered_link_ids=list(o.link_ids)))

        def observe(step, who):
            for c in who:
                links = list(net.camera(c).orientations[0].link_ids)
                msg = CameraObservation(camera_id=c, step=step, interval_s=60.0, orientation=0,
                                        link_ids=links, volumes=[600.0] * len(links),
                                        speeds=[10.0] * len(links), counts=[10] * len(links))
                msg.header.stamp = Time(sec=25200 + 60 * (step + 1))
                node.on_observation(msg)

        act(0, cams)
        observe(0, cams)
        assert events == [('fused', 0)]  # the forecast waits for the decisions of step 1
        act(1, cams[:-1])
        assert events == [('fused', 0)]
        act(1, cams[-1:])
        assert events == [('fused', 0), ('forecast', 0)]
        observe(1, cams)  # no decisions heard for step 2: the next observation brings it
        observe(2, cams[:1])
        assert events[2:] == [('fused', 1), ('forecast', 1)]
        observe(2, cams[1:])
        assert events[4:] == [('fused', 2)]
        node.destroy_node()  # the forecast still due is made at the stop
        assert events[5:] == [('forecast', 2)]
    finally:
        rclpy.try_shutdown()
