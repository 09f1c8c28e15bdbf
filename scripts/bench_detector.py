"""Detector benchmarks (not timed tests): frames per second of the mog2 path (MOG2 + ByteTrack +
line counting + speeds) on one CPU core at 640x360, and counting / speed error against rendered
ground truth at low, medium and peak density.

    ./ttcx run python scripts/bench_detector.py [--seconds 300] [--seeds 3]
    ./ttcx run python scripts/bench_detector.py --graph-minutes 10   # + the node graph

``--graph-minutes`` also runs graphs/flatbush.yaml in lockstep with cameras 1, 2 and 4 seen
through rendered frames and their detector nodes, and compares each step's observation with
the bridge's exact crossings of the rendered view (/ttcx/camera_<id>/render_truth).

Writes runs/bench-detector.json.
"""

import argparse
import json
from pathlib import Path
import sys
import time

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def twin_counts(minutes: float, fps: float):
    """Frames rendered from the Flatbush twin at the morning peak for two camera presets,
    counted, against the twin's own crossings."""
    from ttcx_detector.pipeline import CountingCore
    from ttcx_sim_bridge.sumo_import import load_scenario
    from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
    from ttcx_sim_bridge.twin_camera import TwinCameraView
    net, _, net_file = load_scenario('flatbush', 60.0)
    sim = SumoSim(net, SimConfig(seed=1, begin_s=8 * 3600.0, end_s=8 * 3600.0 + 60 * minutes),
                  net_file=net_file)
    sim.start()
    try:
        cams = [TwinCameraView(sim, '1', 0), TwinCameraView(sim, '2', 1),
                TwinCameraView(sim, '4', 2)]
        cores = [CountingCore(c.view, frame_rate=fps) for c in cams]
        n = int(round(fps))

        def on_substep(t):
            for c, core in zip(cams, cores):
                c.sample(t)
                for k, f in enumerate(c.frames(n, 1.0 / fps)):
                    core.process(f, t + k / fps, 1.0 / fps)
        while not sim.finished:
            sim.advance(on_substep=on_substep)
    finally:
        sim.close()
    rows = {}
    for c, core in zip(cams, cores):
        for r in core.close_interval():
            truth = c.crossed[r.link_id]
            rows[r.link_id] = {'counted': r.count, 'truth': truth,
                               'error': abs(r.count - truth) / truth if truth else None,
                               'speed': r.speed}
            print(f'twin 8:00 +{minutes:.0f} min, link {r.link_id}: counted {r.count}, truth '
                  f'{truth}, mean speed {r.speed:.1f} m/s')
    errs = [v['error'] for v in rows.values() if v['error'] is not None]
    print(f'twin: count error mean {100 * np.mean(errs):.1f} %, max {100 * np.max(errs):.1f} %'
          f' over {len(errs)} links')
    return rows


def graph_counts(minutes: float, cameras=('1', '2', '4')):
    """Per-interval counting error of the detector nodes in the lockstep graph."""
    import os
    import subprocess
    import tempfile
    import rclpy
    from ttcx_msgs.msg import CameraObservation
    from ttcx_core.ros import ros_io
    from ttcx_bringup.launcher import pick_domain
    os.environ['ROS_DOMAIN_ID'] = str(pick_domain())
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init()
    node = rclpy.create_node('bench_detector_graph')
    seen, truth = {}, {}
    node.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS,
                             lambda m: seen.__setitem__((m.camera_id, m.step), m)
                             if m.source == CameraObservation.SOURCE_VISION else None,
                             ros_io.QOS_STEP)
    for c in cameras:
        node.create_subscription(CameraObservation, ros_io.topic_render_truth(c),
                                 lambda m: truth.__setitem__((m.camera_id, m.step), m),
                                 ros_io.QOS_STEP)
    from diagnostic_msgs.msg import DiagnosticArray
    accepted = {}

    def on_diag(arr):
        for st in arr.status:
            if st.name.startswith('ttcx_detector: camera '):
                vals = {kv.key: kv.value for kv in st.values}
                accepted[st.name.rsplit(' ', 1)[-1]] = int(vals.get('frames_accepted', 0))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    log = tempfile.mkdtemp(prefix='bench-detector-graph-')
    cmd = [sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
           str(ROOT / 'graphs/flatbush.yaml'),
           '--arg', f'vision={",".join(cameras)}', '--arg', 'begin_min=480.0', '--arg',
           f'end_min={480.0 + minutes}', '--set', 'predictor.step_timeout_s=30.0', '--set',
           'sumo_bridge.lockstep_timeout_s=30.0', '--log-dir', log]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    while proc.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.05)
    for _ in range(40):
        rclpy.spin_once(node, timeout_sec=0.02)
    wall = time.monotonic() - t0
    node.destroy_node()
    rclpy.try_shutdown()
    res = {'cameras': list(cameras), 'minutes': minutes, 'exit': proc.returncode,
           'wall_s': wall, 'log_dir': log}
    # steps the camera held its orientation throughout, and steps that began with a slew (the
    # background is re-learnt after it: vehicles crossing meanwhile are missed)
    for label, keep in (('steady', lambda m: m.interval_s >= 60.0 - 1e-6),
                        ('after a slew', lambda m: 0 < m.interval_s < 60.0 - 1e-6)):
        errs, counted, true = [], 0, 0
        for key, exact in sorted(truth.items()):
            got = seen.get(key)
            if got is None or not keep(exact):
                continue
            n_true, n_got = sum(exact.counts), sum(got.counts)
            counted, true = counted + n_got, true + n_true
            if n_true:
                errs.append(abs(n_got - n_true) / n_true)
        if not errs:
            continue
        res[label] = {'intervals': len(errs), 'interval_error_median': float(np.median(errs)),
                      'interval_error_p90': float(np.percentile(errs, 90)),
                      'total_counted': counted, 'total_truth': true}
        print(f'graph (cameras {",".join(cameras)} by vision, {minutes:.0f} min in lockstep, '
              f'exit {proc.returncode}), {label}: per-interval count error median '
              f'{100 * np.median(errs):.1f} %, p90 {100 * np.percentile(errs, 90):.1f} % over '
              f'{len(errs)} camera-steps; total {counted} counted vs {true} true')
    res['frames_accepted'] = accepted
    print(f'graph: {wall:.0f} s wall for {minutes:.0f} simulated minutes; frames accepted per '
          f'detector (last diagnostics, 1 s before the end) {accepted} of '
          f'{int(minutes * 60 * 5)} rendered')
    return res


def main(argv=None) -> int:
    from ttcx_core.geometry import Band, perspective_view
    from ttcx_detector.pipeline import CountingCore
    from ttcx_sim_bridge.render import Renderer, RenderOptions, SyntheticRoad
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=300.0)
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument('--fps', type=float, default=10.0)
    ap.add_argument('--twin-minutes', type=float, default=10.0,
                    help='also count frames rendered from the SUMO twin (8:00, seed 1)')
    ap.add_argument('--graph-minutes', type=float, default=0.0,
                    help='also run the lockstep graph with cameras 1, 2, 4 by vision')
    a = ap.parse_args(argv)
    if a.graph_minutes > 0:
        graph = graph_counts(a.graph_minutes)
    cv2.setNumThreads(1)
    view = perspective_view(640, 360, 60.0, [Band('2-1', 0.0, 2, -1), Band('1-2', 7.0, 2, 1)])
    res = {'view': '640x360, 60 m, 2 directions x 2 lanes', 'fps_clip': a.fps, 'density': {}}
    dt = 1.0 / a.fps
    timings = []
    for label, rate in (('low', 300.0), ('medium', 900.0), ('peak', 1800.0)):
        errs, over, sp_err = [], [], []
        for seed in range(a.seeds):
            road = SyntheticRoad(view, {'2-1': rate, '1-2': rate}, seed=seed)
            renderer = Renderer(view, RenderOptions(noise_sd=4.0, seed=seed))
            frames = [renderer.draw(road.step(dt)) for _ in range(int(a.seconds * a.fps))]
            core = CountingCore(view, frame_rate=a.fps)
            t0 = time.perf_counter()
            for k, f in enumerate(frames):
                core.process(f, k * dt, dt)
            timings.append((time.perf_counter() - t0) / len(frames))
            out = {r.link_id: r for r in core.close_interval()}
            for lid, truth in road.crossed.items():
                if truth:
                    errs.append(abs(out[lid].count - truth) / truth)
                    over.append(max(0, out[lid].count - truth) / truth)
                true_speed = np.mean(road.mid_speeds[lid]) if road.mid_speeds[lid] else np.nan
                if np.isfinite(out[lid].speed) and np.isfinite(true_speed):
                    sp_err.append(abs(out[lid].speed - true_speed) / true_speed)
        res['density'][label] = {'veh_per_h_per_direction': rate,
                                 'count_error_mean': float(np.mean(errs)),
                                 'count_error_max': float(np.max(errs)),
                                 'overcount_mean': float(np.mean(over)),
                                 'speed_error_mean': float(np.mean(sp_err))}
        d = res['density'][label]
        print(f'{label:6s} ({rate:.0f} veh/h per direction, {a.seeds} seeds x {a.seconds:.0f} s):'
              f' count error mean {100 * d["count_error_mean"]:.1f} %, max '
              f'{100 * d["count_error_max"]:.1f} %; over-count {100 * d["overcount_mean"]:.1f} %;'
              f' speed error {100 * d["speed_error_mean"]:.1f} %')
    if a.twin_minutes > 0:
        res['twin'] = twin_counts(a.twin_minutes, a.fps)
    if a.graph_minutes > 0:
        res['graph'] = graph
    per_frame = float(np.median(timings))
    res['fps_one_core'] = 1.0 / per_frame
    print(f'mog2 path (detect + ByteTrack + count + speed), 640x360, 1 OpenCV thread: '
          f'{1.0 / per_frame:.0f} frames/s (median over clips; goal >= 60)')
    out = ROOT / 'runs' / 'bench-detector.json'
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
