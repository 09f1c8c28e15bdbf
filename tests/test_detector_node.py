"""The detector node end to end: a video file of rendered traffic (real OpenCV encode/decode)
is counted per link direction and published as CameraObservations over DDS, matching the
rendering's truth; bad presets stop the node naming why."""

import os
import time

import cv2
import numpy as np
import rclpy
from ttcx_core.geometry import Band, perspective_view
from ttcx_core.ros import ros_io
from ttcx_msgs.msg import CameraObservation
from ttcx_sim_bridge.render import Renderer, RenderOptions, SyntheticRoad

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
    from conftest import PATIENT, ROOT
    import sys
    rclpy.init()
    node = rclpy.create_node('ttcx_test_vision')
    obs, truth, rendered = [], [], []
    node.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS, obs.append,
                             ros_io.QOS_STEP)
    node.create_subscription(CameraObservation, ros_io.topic_render_truth('1'), rendered.append,
                             ros_io.QOS_STEP)
    node.create_subscription(LinkState, ros_io.TOPIC_GROUND_TRUTH, truth.append,
                             ros_io.QOS_STEP)
    try:
        proc, out = spawn([sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
                           str(ROOT / 'tests/graphs/vision.yaml'), *PATIENT, '--set',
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
        # the bridge's exact crossings of the rendered view, step by step: the same
        # orientation and links as the detector's observation (round robin: a slew every
        # step), and counts within 10 % over the run
        assert [m.step for m in rendered] == [0, 1, 2, 3]
        counted, true = 0, 0
        for seen, exact in zip(cam1, rendered):
            why = (seen, exact)
            assert seen.orientation == exact.orientation, why
            assert sorted(seen.link_ids) == sorted(exact.link_ids) and seen.link_ids, why
            assert abs(seen.interval_s - exact.interval_s) <= 1.0, why
            counted += sum(seen.counts)
            true += sum(exact.counts)
        assert true > 20 and abs(counted - true) <= max(2, 0.1 * true), (counted, true)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _diag_values(msgs):
    """key -> value of the latest detector status on /diagnostics."""
    for arr in reversed(msgs):
        for st in arr.status:
            if st.name.startswith('ttcx_detector'):
                return {kv.key: kv.value for kv in st.values}
    return {}


def test_bad_frames_are_rejected_with_a_counter_and_the_node_keeps_counting(spawn, same_domain,
                                                                            tmp_path):
    """Empty, truncated, wrongly encoded and wrong-size sensor_msgs/Images over DDS: each is
    refused, logged once, counted in /diagnostics; the good frames around them are counted and
    annotated on the debug image."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    presets = tmp_path / 'presets.yaml'
    presets.write_text(PRESETS)
    rclpy.init()
    node = rclpy.create_node('ttcx_test_bad_frames')
    diags, debug = [], []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    node.create_subscription(Image, '/ttcx/camera_1/debug_image', debug.append,
                             qos_profile_sensor_data)
    pub = node.create_publisher(Image, '/test/image', ros_io.QOS_FRAMES)
    view = perspective_view(640, 360, 60.0, [Band('2-1', 0.0, 2, -1), Band('1-2', 7.0, 2, 1)])
    road = SyntheticRoad(view, {'2-1': 900.0, '1-2': 900.0}, seed=1)
    renderer = Renderer(view, RenderOptions(seed=1))

    def image(h, w, enc, data, step=None, k=0):
        msg = Image(height=h, width=w, encoding=enc, step=w * (3 if enc == 'bgr8' else 1)
                    if step is None else step, data=data)
        msg.header.stamp.sec = k
        return msg

    def good(k):
        return image(360, 640, 'bgr8', renderer.draw(road.step(0.1)).tobytes(), k=k)

    try:
        proc, out = spawn(detector_cmd('image_topic:=/test/image', 'image_reliable:=true',
                                       f'presets_file:={presets}',
                                       'debug_image:=true', 'fps:=10.0'), same_domain)
        out.wait_for('counting with presets', timeout=30)
        end = time.monotonic() + 20
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        bad = [image(0, 0, 'bgr8', b''),  # empty
               image(360, 640, 'bgr8', b'\x00' * 1000),  # truncated
               image(360, 640, 'yuv422', b'\x00' * 640 * 360 * 2),  # wrong encoding
               image(180, 320, 'mono8', b'\x00' * 320 * 180)]  # wrong size
        msgs = [good(0)] + bad + [good(k) for k in range(1, 60)] + bad
        for m in msgs:
            pub.publish(m)
            for _ in range(3):
                rclpy.spin_once(node, timeout_sec=0.01)
        want = {'rejected: empty frame': '2', 'rejected: truncated image': '2',
                "rejected: unsupported encoding 'yuv422'": '2',
                'rejected: wrong size 320x180 (expected 640x360)': '2', 'frames_accepted': '60'}
        end = time.monotonic() + 20
        while time.monotonic() < end and \
                any(_diag_values(diags).get(k) != v for k, v in want.items()):
            rclpy.spin_once(node, timeout_sec=0.05)
        got = _diag_values(diags)
        assert all(got.get(k) == v for k, v in want.items()), got
        assert proc.poll() is None, out.text()  # still running
        text = out.text()
        for cause in ('empty frame', 'truncated image', "unsupported encoding 'yuv422'"):
            assert text.count(f'rejected frame: {cause}') == 1, text  # logged once, then counted
        assert debug and debug[-1].encoding == 'bgr8' and \
            (debug[-1].height, debug[-1].width) == (360, 640)
        # every annotated frame carries the counting lines in their exact colour (a rendered
        # frame never has it); track boxes are not checked: the last debug image heard (best
        # effort) may be of a frame with no vehicle tracked
        img = np.frombuffer(bytes(debug[-1].data), np.uint8).reshape(360, 640, 3)
        from ttcx_detector.pipeline import LINE_BGR
        assert np.all(img == LINE_BGR, axis=2).sum() > 100  # the lines, 2 px wide
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_corrupt_video_file_is_retried_with_backoff_and_the_node_stays_up(spawn, ros_env,
                                                                           tmp_path):
    broken = tmp_path / 'broken.mp4'
    broken.write_bytes(b'\x00\x00\x00\x18ftypmp42' + os.urandom(4096))
    proc, out = spawn(detector_cmd(f'source:={broken}', 'fps:=20.0'), ros_env)
    out.wait_for('gave no frame', timeout=30)
    out.wait_for('retry 2,', timeout=30)
    assert proc.poll() is None  # still up, retrying
    proc.send_signal(2)
    assert proc.wait(timeout=20) in (0, -2, 130)


def test_the_yolo_backend_without_its_weights_stops_at_start_up_naming_the_file(spawn, ros_env,
                                                                               tmp_path):
    missing = tmp_path / 'yolov8n.onnx'
    proc, out = spawn(detector_cmd('backend:=yolo', f'weights:={missing}'), ros_env)
    assert proc.wait(timeout=30) == 2
    assert f'yolo weights file {missing} does not exist' in out.text()
