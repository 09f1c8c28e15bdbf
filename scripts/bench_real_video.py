"""Real-video benchmark (not a timed test): every clip of benchmarks/real_video counted by the
detector's pipeline (``ttcx_detector.count``, the node's), against the hand count beside it; per
clip and link direction: hand count, our count, error %, and the pipeline's frames per second on
one CPU core (decoding excluded; OpenCV limited to one thread, the process pinned to one core).

    ./ttcx run python scripts/bench_real_video.py [--backend mog2 | yolo [--weights W]]
        [--clips a,b] [--untuned | --tuning K=V,...] [--mode line | loop] [--tune-folds]

The clips are not in the repository (see benchmarks/real_video/README.md): each is expected at
benchmarks/real_video/clips/<name>.mp4 (or the ``clip file:`` its SOURCE.md names, for two
folders counting two legs of one clip) with the sha256 its SOURCE.md gives; a missing or
different clip is reported and skipped. Re-draws each preset's check image from its points file
into runs/bench-real-video/<name>/ and writes runs/bench-real-video[-yolo][-untuned|-common].json
and the Markdown table. ``--backend yolo`` without ``--weights`` takes the trained network that
benchmarks/real_video/WEIGHTS.md names, at the path it gives, after checking its sha256.
``--tune-folds`` (``mog2``) measures per-scene tuning by ``ttcx_detector.tune --folds 2`` instead:
each clip's setting chosen on one half of its hand count counts the other half; the table gives
the start setting's count beside it (no frame rate: the process is not pinned then).
"""

import argparse
import hashlib
import json
import os
from pathlib import Path
import re
import sys

import cv2
import yaml

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / 'benchmarks' / 'real_video'


def sha256(p: Path) -> str:
    h = hashlib.sha256()
    with open(p, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def reference_speeds(path: Path) -> dict:
    """A folder's hand-measured speeds (``speeds.csv``: one vehicle a row, ``link`` and
    ``speed_m_s``; see benchmarks/real_video/README.md) -> {link: (mean m/s, vehicles)}; {}
    where a clip has none."""
    import csv
    if not path.is_file():
        return {}
    by = {}
    with open(path) as f:
        for r in csv.DictReader(line for line in f if not line.startswith('#')):
            by.setdefault(r['link'], []).append(float(r['speed_m_s']))
    return {lid: (round(sum(v) / len(v), 2), len(v)) for lid, v in by.items()}


def plot_tuned(rows, path: Path, held_out=()):
    """Per clip and direction: the hand count, the start setting's count and the count of the
    setting chosen on the other half (``--tune-folds``), as bars."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    labels = [f"{r['clip']} {r['link']}" + (' †' if r['clip'] in held_out else '')
              for r in rows]
    y = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(rows) + 1.4))
    h = 0.27
    ax.barh(y - h, [r['hand'] for r in rows], h, color='#8c8c8c', label='hand count')
    ax.barh(y, [r['start'] for r in rows], h, color='#e08a2c',
            label='start setting (the common one)')
    ax.barh(y + h, [r['ours'] for r in rows], h, color='#2c6fb7',
            label='setting chosen by tune on the other half')
    for i, r in enumerate(rows):
        for dy, n, e in ((0, r['start'], r['start_error_pct']), (h, r['ours'], r['error_pct'])):
            if e is not None:
                ax.text(n + 0.3, i + dy, f'{e:+.0f} %', va='center', fontsize=7)
    ax.set_yticks(y, labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel('vehicles crossing the counting line    († a scene the common setting was '
                  'not chosen on)', fontsize=8)
    ax.set_title('mog2 on real clips: one setting for all vs a setting per scene chosen from\n'
                 'half of its hand count (each half counted with what the other half chose)',
                 fontsize=9)
    ax.legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    from ttcx_detector.calibrate import calibrate
    from ttcx_detector.count import count_video, CountError
    from ttcx_detector.tune import error_pct, tune_video
    from ttcx_detector.pipeline import parse_tuning
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--backend', default='mog2')
    ap.add_argument('--weights', default='')
    ap.add_argument('--clips', default='', help='comma-separated folder names (default all)')
    ap.add_argument('--untuned', action='store_true',
                    help="drop each preset's tuning: the defaults the twin's frames use")
    ap.add_argument('--tuning', default=None, metavar='K=V,...',
                    help="replace each preset's tuning by this one (the same for every clip: "
                    "a setting chosen on some clips, then counted on the others); '' = none")
    ap.add_argument('--mode', choices=('line', 'loop'), default=None,
                    help="count every preset by line crossing or by virtual loops (default: "
                    "each preset's own mode)")
    ap.add_argument('--tune-folds', action='store_true',
                    help='choose the tuning of each clip on one half, count the other (mog2)')
    ap.add_argument('--plot', type=Path, default=ROOT / 'docs/images/real_video_tuned.png',
                    help='--tune-folds: where the bar chart goes')
    ap.add_argument('--out', default=str(ROOT / 'runs' / 'bench-real-video'))
    a = ap.parse_args(argv)
    if a.tune_folds and (a.backend != 'mog2' or a.mode == 'loop'):
        print('--tune-folds: mog2 line counting only', file=sys.stderr)
        return 2
    if a.backend == 'yolo' and not a.weights:
        note = (BENCH / 'WEIGHTS.md').read_text()
        path = BENCH / re.search(r'put it at `([^`]+)`', note).group(1)
        want = re.search(r'sha256: `([0-9a-f]{64})`', note).group(1)
        if not path.is_file() or sha256(path) != want:
            print(f'--backend yolo: {path} missing or not the file of {BENCH / "WEIGHTS.md"} '
                  '(see there where to get it), or give --weights', file=sys.stderr)
            return 2
        a.weights = str(path)
    cv2.setNumThreads(1)
    if hasattr(os, 'sched_setaffinity') and not a.tune_folds:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    try:
        common = parse_tuning(a.tuning or '')
    except ValueError as e:
        print(f'--tuning: {e}', file=sys.stderr)
        return 2
    out = Path(a.out)
    names = [n for n in a.clips.split(',') if n] or sorted(
        d.name for d in BENCH.iterdir() if (d / 'truth.csv').exists())
    rows, skipped = [], []
    for name in names:
        d = BENCH / name
        source = (d / 'SOURCE.md').read_text()
        # a folder counts its own clip, or one it shares with another (two legs of one scene)
        shared = re.search(r'clip file: `clips/([\w.-]+\.mp4)`', source)
        clip = BENCH / 'clips' / (shared.group(1) if shared else f'{name}.mp4')
        want = re.search(r'sha256[^`]*`[^`]*`: `([0-9a-f]{64})`', source)
        if not clip.is_file() or (want and sha256(clip) != want.group(1)):
            skipped.append(name)
            print(f'{name}: clip {clip} missing or not the one of SOURCE.md: skipped')
            continue
        presets = out / name / 'presets.yaml'
        calibrate(clip, d / 'points.yaml', presets, out / name / 'check.png')
        if a.untuned or a.tuning is not None or a.mode:
            p = yaml.safe_load(presets.read_text())
            for v in p['presets'].values():
                if a.untuned or a.tuning is not None:
                    v.pop('tuning', None)
                if a.tuning and not a.untuned:
                    v['tuning'] = common
                if a.mode:
                    v['mode'] = a.mode
            presets.write_text(yaml.safe_dump(p))
        if a.tune_folds:
            try:
                s = tune_video(clip, presets, d / 'truth.csv', out / name / 'tune', folds=2,
                               quiet=True)
            except CountError as e:
                print(f'{name}: {e}', file=sys.stderr)
                return 2
            print(f"{name}: cut at frame {s['cv']['split_frame']}; "
                  f"{', '.join(str(f['tuning']) for f in s['cv']['folds'])}", flush=True)
            for lid, r in s['cv']['links'].items():
                rows.append({'clip': name, 'link': lid, 'hand': r['hand'], 'ours': r['ours'],
                             'error_pct': error_pct(r['ours'], r['hand']),
                             'matched': r['matched'], 'start': r['start_ours'],
                             'start_error_pct': error_pct(r['start_ours'], r['hand']),
                             'folds': s['cv']['folds']})
            continue
        try:
            s = count_video(clip, presets, out / name, d / 'truth.csv',
                            backend=a.backend, weights=a.weights, quiet=True, match_s=2.0)
        except CountError as e:
            print(f'{name}: {e}', file=sys.stderr)
            return 2
        ref = reference_speeds(d / 'speeds.csv')
        for e in s['errors']:
            lid = e['link']
            ours, hand = s['speed_m_s'].get(lid), ref.get(lid)
            rows.append({'clip': name, 'link': lid, 'hand': e['hand_count'],
                         'ours': e['our_count'], 'error_pct': e['error_pct'],
                         'matched': e['matched'], 'fps_one_core': round(s['fps_processing']),
                         'frames': s['frames'], 'speed_m_s': ours,
                         'speed_ref_m_s': hand[0] if hand else None,
                         'speed_ref_vehicles': hand[1] if hand else 0,
                         'speed_error_pct': round(100.0 * (ours - hand[0]) / hand[0], 1)
                         if hand and ours is not None else None})
    errs = [abs(r['error_pct']) for r in rows if r['error_pct'] is not None]
    summary = {'backend': a.backend, 'weights': a.weights, 'untuned': a.untuned,
               'tuning': a.tuning, 'mode': a.mode, 'tune_folds': a.tune_folds, 'rows': rows,
               'skipped': skipped,
               'mean_abs_error_pct': round(sum(errs) / len(errs), 1) if errs else None,
               'max_abs_error_pct': max(errs) if errs else None}
    out.mkdir(parents=True, exist_ok=True)
    name = 'bench-real-video{}{}{}{}.json'.format(
        '' if a.backend == 'mog2' else f'-{a.backend}',
        '-untuned' if a.untuned else '-common' if a.tuning is not None else '',
        f'-{a.mode}' if a.mode else '', '-tuned-folds' if a.tune_folds else '')
    (out.parent / name).write_text(json.dumps(summary, indent=1))
    if a.tune_folds:
        print('\n| clip | direction | hand count | start setting | tuned on the other half |')
        print('| --- | --- | ---: | ---: | ---: |')
        for r in rows:
            print(f"| {r['clip']} | {r['link']} | {r['hand']} | {r['start']}, "
                  f"{r['start_error_pct']:+.1f} % | {r['ours']}, {r['error_pct']:+.1f} % |")
        start = [abs(r['start_error_pct']) for r in rows if r['start_error_pct'] is not None]
        # the held-out folders are those whose committed presets carry no tuning (README)
        held = [n for n in names if 'tuning' not in (BENCH / n / 'presets.yaml').read_text()]
        plot_tuned(rows, a.plot, held)
        print(f"\nmean |error| tuned on the other half {summary['mean_abs_error_pct']} %, "
              f"start setting {round(sum(start) / len(start), 1) if start else None} %; "
              f"skipped: {', '.join(skipped) or 'none'}; the chart: {a.plot}")
        return 0
    print('\n| clip | direction | hand count | our count | error | matched ±2 s | fps, one core |')
    print('| --- | --- | ---: | ---: | ---: | ---: | ---: |')
    for r in rows:
        print(f"| {r['clip']} | {r['link']} | {r['hand']} | {r['ours']} | "
              f"{r['error_pct']:+.1f} % | {r['matched']} | {r['fps_one_core']} |")
    print(f"\nmean |error| {summary['mean_abs_error_pct']} %, worst "
          f"{summary['max_abs_error_pct']} %; skipped: {', '.join(skipped) or 'none'}")
    print('\n| clip | direction | speed by hand (vehicles) | our speed | error |')
    print('| --- | --- | ---: | ---: | ---: |')
    for r in rows:
        if r['speed_ref_m_s'] is not None:
            ours = f"{r['speed_m_s']:.2f} m/s" if r['speed_m_s'] is not None else 'none'
            err = f"{r['speed_error_pct']:+.1f} %" if r['speed_error_pct'] is not None else '—'
            print(f"| {r['clip']} | {r['link']} | {r['speed_ref_m_s']:.2f} m/s "
                  f"({r['speed_ref_vehicles']}) | {ours} | {err} |")
    print('(the other folders have no reference distance: their speeds are not checked)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
