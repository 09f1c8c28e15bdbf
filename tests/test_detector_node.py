"""The detector node end to end: a video file of rendered traffic (real OpenCV encode/decode)
is counted per link direction and published as CameraObservations over DDS, matching the
rendering's truth; bad presets stop the node naming why."""

import os
import time

import cv2
import numpy as np
import rclpy
from ttcx_msgs.msg import CameraObservation
from ttcx_sim_bridge import ros_io
from ttcx_sim_bridge.render import Band, perspective_view, Renderer, RenderOptions, SyntheticRoad

PRESETS = """presets:
  0: {width: 640, height: 360, length_m: 60.0, tilt: 0.25,
      bands: [{link: "2-1", y0_m: 0.0, lanes: 2, direction: -1},
              {link: "1-2", y0_m: 7.0, lanes: 2, direction: 1}]}
"""


def detector_cmd(*params):
    from ament_index_python.packages import get_package_prefix
    exe = os.path.join(get_package_prefix('ttcx_detector'), 'lib/ttcx_detector', 'detector_node')
    args = [exe, '--ros-args', '-p', "camera_id:='1'"]
    for p in params:
        args += ['-p', p]
    return args


def make_video(path, seconds=40.0, fps=10.0, seed=3):
    view = perspective_view(640, 360, 60.0, [Band('2-1', 0.0, 2, -1), Band('1-2', 7.0, 2, 1)])
    road = SyntheticRoad(view, {'2-1': 700.0, '1-2': 900.0}, seed=seed)
    renderer = Renderer(view, RenderOptions(noise_sd=3.0, seed=seed))
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), fps, (640, 360))
    assert out.isOpened()
    for _ in range(int(seconds * fps)):
        out.write(renderer.draw(road.step(1.0 / fps)))
    out.release()
    return dict(road.crossed)


def test_a_video_file_is_counted_and_published_per_interval(spawn, same_domain, tmp_path):
    video = tmp_path / 'clip.avi'
    truth = make_video(video)
    presets = tmp_path / 'presets.yaml'
    presets.write_text(PRESETS)
    rclpy.init()
    node = rclpy.create_node('ttcx_test_obs')
    got = []
    node.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS, got.append,
                             ros_io.QOS_STEP)
    try:
        proc, out = spawn(detector_cmd(f'source:={video}', f'presets_file:={presets}',
                                       'interval_s:=20.0', 'fps:=400.0'), same_domain)
        end = time.monotonic() + 60
        while time.monotonic() < end and 'end of video' not in out.text():
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(40):
            rclpy.spin_once(node, timeout_sec=0.05)
        assert 'end of video after 400 frames; 2 observations published' in out.text(), \
            out.text()
        assert [m.step for m in got] == [0, 1]
        assert all(m.source == CameraObservation.SOURCE_VISION and m.interval_s > 15
                   for m in got)
        total = {lid: sum(m.counts[list(m.link_ids).index(lid)] for m in got) for lid in truth}
        for lid, n in truth.items():
            assert abs(total[lid] - n) <= 1, (total, truth)
        speeds = np.array([s for m in got for s in m.speeds])
        assert np.all((speeds > 7) & (speeds < 14))
        assert proc.poll() is None  # it keeps running (diagnostics) after the file ended
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_bad_presets_file_stops_the_node_naming_the_problem(spawn, ros_env, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('presets:\n  0: {width: 640, height: 360, length_m: 60, homography: '
                   '[[1, 1, 1], [1, 1, 1], [1, 1, 1]], bands: [{link: "1-2", y0_m: 0}]}\n')
    proc, out = spawn(detector_cmd(f'presets_file:={bad}'), ros_env)
    assert proc.wait(timeout=30) == 2
    assert 'homography is not invertible' in out.text()


def test_the_twin_renders_camera_1_and_its_detector_replaces_the_ideal_one(spawn, same_domain,
                                                                          tmp_path):
    """Lockstep graph: the bridge publishes camera 1's rendered frames (not its ideal
    observation); detector_1 counts them and its observations feed the predictor each step."""
    from ttcx_msgs.msg import LinkState
    from conftest import ROOT
    import sys
    rclpy.init()
    node = rclpy.create_node('ttcx_test_vision')
    obs, truth = [], []
    node.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS, obs.append,
                             ros_io.QOS_STEP)
    node.create_subscription(LinkState, ros_io.TOPIC_GROUND_TRUTH, truth.append,
                             ros_io.QOS_STEP)
    try:
        proc, out = spawn([sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
                           str(ROOT / 'tests/graphs/vision.yaml'), '--set',
                           'sumo_bridge.min_truth_subscribers=2', '--log-dir', str(tmp_path)],
                          same_domain)
        end = time.monotonic() + 150
        while proc.poll() is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(40):
            rclpy.spin_once(node, timeout_sec=0.02)
        assert proc.wait(timeout=30) == 0, out.text()
        text = out.text()
        assert 'lockstep timeouts 0' in text and "counting the twin's rendered frames" in text
        cam1 = sorted((m for m in obs if m.camera_id == '1'), key=lambda m: m.step)
        assert [m.step for m in cam1] == [0, 1, 2, 3]
        assert all(m.source == CameraObservation.SOURCE_VISION for m in cam1)  # no ideal one
        assert all(m.source == CameraObservation.SOURCE_IDEAL for m in obs if m.camera_id != '1')
        # a loose check: the twin's truth counts link *entries*, the detector's line is in the
        # middle of the 60 m next to node 1 (queues and travel time in between); the exact
        # comparison with the rendered crossings is in ttcx_detector/test
        for lid in ('1-2', '2-1'):
            counted = sum(m.counts[list(m.link_ids).index(lid)] for m in cam1)
            true = sum(s.volumes[list(s.link_ids).index(lid)] / 60.0 for s in truth)
            assert counted > 0 and abs(counted - true) <= max(5, 0.35 * true), \
                (lid, counted, true)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
