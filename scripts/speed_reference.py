"""Reference speeds for a real clip, measured on the video itself rather than by the detector:
for every lane of one link direction, the moment each vehicle's front reaches marks a known
distance apart along the road (e.g. the far ends of successive lane-line dashes), from the
pixels at those marks against the clip's median background (the stacked-rows method of
benchmarks/real_video/README.md, at a few rows instead of the counting line). A vehicle is kept
only when it reaches every mark in turn with segment times that agree (within 60 % and two
frames), so a lane change or a missed edge drops it rather than giving a wrong speed.

    ./ttcx run python scripts/speed_reference.py CLIP PRESETS --link towards \\
        --marks 0,12.2,24.4,36.6 [--out speeds.csv]

``PRESETS``: the clip's calibrated presets file (its first preset); the image rows of the marks
on each lane's centre line come from its homography, so check them against the marks on a frame
(the highway's dashes: within 0.7 m over 36.6 m). Writes one row per vehicle: link, lane, the
frame at each mark (far to near for a direction towards the camera), speed_m_s.
"""

import argparse
import csv
from pathlib import Path
import sys

import cv2
import numpy as np


def rising_edges(on: np.ndarray, quiet: int = 3):
    """Frames where ``on`` turns on (and stays on the next frame) after ``quiet`` off."""
    return [t for t in range(quiet, len(on) - 1)
            if on[t] and on[t + 1] and not on[t - quiet:t].any()]


def main(argv=None) -> int:
    from ttcx_detector.pipeline import presets_from_yaml
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('clip')
    ap.add_argument('presets')
    ap.add_argument('--link', required=True)
    ap.add_argument('--marks', required=True, help='distances along the road [m], comma-separated')
    ap.add_argument('--threshold', type=float, default=18.0,
                    help='grey-level difference from the median background that is a vehicle')
    ap.add_argument('--min-speed', type=float, default=10.0, help='m/s; slower is not matched')
    ap.add_argument('--max-speed', type=float, default=55.0, help='m/s; faster is not matched')
    ap.add_argument('--out', default='speeds.csv')
    a = ap.parse_args(argv)
    view = next(iter(presets_from_yaml(a.presets).values()))
    band = next((b for b in view.bands if b.link_id == a.link), None)
    if band is None:
        print(f'{a.presets}: no band for link {a.link!r}', file=sys.stderr)
        return 2
    marks = sorted(float(m) for m in a.marks.split(','))
    if len(marks) < 3:
        print('--marks: three or more distances', file=sys.stderr)
        return 2
    cap = cv2.VideoCapture(a.clip)
    fps = cap.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY).astype(np.int16))
    if not frames or not fps:
        print(f'{a.clip}: no frames could be read', file=sys.stderr)
        return 2
    video = np.array(frames)
    background = np.median(video[::3], axis=0)
    h = np.asarray(view.homography, float)

    def pixel(x_m, y_m):
        p = h @ np.array([x_m, y_m, 1.0])
        return p[:2] / p[2]

    # the vehicle reaches the marks in its direction of travel
    order = marks[::-1] if band.direction < 0 else marks
    rows = []
    for lane in range(band.lanes):
        y_c = band.y0_m + (lane + 0.5) * band.lane_w_m
        edges = {}
        for x in order:
            cx, cy = pixel(x, y_c)
            half = abs(pixel(x, y_c + 0.25 * band.lane_w_m)[0] - cx)
            cols = np.arange(int(round(cx - half)), int(round(cx + half)) + 1)
            d = np.abs(video[:, int(round(cy)), cols] - background[int(round(cy)), cols])
            edges[x] = rising_edges(d.mean(axis=1) > a.threshold)
        for start in edges[order[0]]:
            chain = [start]
            for x0, x1 in zip(order, order[1:]):
                lo = fps * abs(x1 - x0) / a.max_speed
                hi = fps * abs(x1 - x0) / a.min_speed
                nxt = [t for t in edges[x1] if lo <= t - chain[-1] <= hi]
                if not nxt:
                    break
                chain.append(nxt[0])
            if len(chain) < len(order):
                continue
            # frames per metre of each segment: one vehicle drives them at one pace
            dx = np.abs(np.diff(order))
            pace = np.diff(chain) / dx
            if pace.max() > 1.6 * pace.min() + 2.0 / dx.min():
                continue
            speed = abs(order[-1] - order[0]) / ((chain[-1] - chain[0]) / fps)
            rows.append({'link': a.link, 'lane': lane, **{f'frame_{x:g}m': t for x, t in
                                                         zip(order, chain)},
                         'speed_m_s': round(speed, 2)})
    rows.sort(key=lambda r: r[f'frame_{order[-1]:g}m'])
    out = Path(a.out)
    with open(out, 'w', newline='') as f:
        f.write(f'# {Path(a.clip).name}: made by scripts/speed_reference.py --link {a.link} '
                f'--marks {a.marks}\n')
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ['link', 'speed_m_s'])
        w.writeheader()
        w.writerows(rows)
    sp = [r['speed_m_s'] for r in rows]
    print(f'{len(rows)} vehicles; mean {np.mean(sp):.2f} m/s, median {np.median(sp):.2f}, '
          f'{min(sp):.1f}..{max(sp):.1f} -> {out}' if rows else 'no vehicle measured')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
