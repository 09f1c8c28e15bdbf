"""Detector benchmarks (not timed tests): frames per second of the mog2 path (MOG2 + ByteTrack +
line counting + speeds) on one CPU core at 640x360, and counting / speed error against rendered
ground truth at low, medium and peak density.

    ./ttcx run python scripts/bench_detector.py [--seconds 300] [--seeds 3]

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


def main(argv=None) -> int:
    from ttcx_detector.pipeline import CountingCore
    from ttcx_detector.render import Band, perspective_view, Renderer, RenderOptions, SyntheticRoad
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=300.0)
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument('--fps', type=float, default=10.0)
    a = ap.parse_args(argv)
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
