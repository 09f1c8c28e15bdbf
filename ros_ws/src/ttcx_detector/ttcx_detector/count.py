"""Count the vehicles of a video file the way the detector node does, and see what it did.

    ./ttcx run python -m ttcx_detector.count VIDEO --presets P.yaml --out DIR \\
        [--truth T.csv] [--orientation 0] [--interval-s 60] [--backend mog2 --weights W] \\
        [--set K=V,...] [--video] [--sheet 12] [--quiet]

Writes into DIR (all files or none): ``counts.csv`` (per interval, link direction: count,
veh/h, mean speed), ``crossings.csv`` (every counted crossing: frame, time, link, track),
``sheet.png`` (a contact sheet of annotated frames: lines, tracks, counts so far),
``annotated.mp4`` with ``--video``, and with ``--truth`` ``errors.csv`` (per link direction:
hand count, our count, error %, crossings matched within ``--match-s``), ``timeline.png``
(every crossing against the hand count: paired, counted but not by hand, missed) and
``mistakes.png`` (the annotated frames of those missed and not by hand, ``--mistakes`` of
them), and ``summary.json``.
The pipeline is the node's (``ttcx_detector.pipeline.IntervalCounter`` on a
``ttcx_detector.backends`` detector). Bad input (a video that cannot be read or is truncated,
frames of another size than the preset, bad presets, an unknown backend, missing weights, a
truth file that names an unknown link) -> a message naming the file and key, exit 2, nothing
written in DIR.

The truth CSV (``link,frame,class[,note]``, one row per vehicle crossing): see
benchmarks/real_video/README.md.
"""

import argparse
import csv
import dataclasses
import io
import json
import sys
import textwrap
import time
from collections import Counter
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from .backends import DetectorConfigError, make_detector
from .outputs import StagedDir
from .pipeline import (annotate, CalibrationError, IntervalCounter, parse_tuning,
                       presets_from_yaml)


class CountError(ValueError):
    """Input the command cannot count (message names the file and the key)."""


def detector_kwargs(backend: str, rate: float, learn_s: float = 1.0) -> Dict:
    """The backend options the node and this command derive from the video's frame rate."""
    return {'learn_frames': max(2, round(rate * learn_s))} if backend == 'mog2' else {}


def read_truth(path, links) -> Dict[str, List[int]]:
    """``link,frame,class[,note]`` rows -> {link: [frame, ...]}; every preset link present."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise CountError(f'{path}: {e}') from None
    rows = csv.DictReader(io.StringIO('\n'.join(
        ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith('#'))))
    if rows.fieldnames is None or not {'link', 'frame'} <= set(rows.fieldnames):
        raise CountError(f'{path}: needs a header with columns link, frame (and class)')
    out = {lid: [] for lid in links}
    for n, r in enumerate(rows, start=2):
        lid = (r.get('link') or '').strip()
        if lid not in out:
            raise CountError(f'{path}: row {n}: link {lid!r} is not in the presets (known: '
                             f'{", ".join(links)})')
        try:
            out[lid].append(int(r['frame']))
        except (TypeError, ValueError):
            raise CountError(f'{path}: row {n}: frame {r.get("frame")!r} is not an integer') \
                from None
    return out


def pairing(ours: List[int], truth: List[int], tol: int) -> List[Tuple[int, int]]:
    """Crossings of ours and of the truth paired one to one within ``tol`` frames (greedy in
    time order, the nearest of ours for each hand crossing): [(our frame, hand frame)]."""
    ours, truth = sorted(ours), sorted(truth)
    used = [False] * len(ours)
    out = []
    for f in truth:
        best = None
        for i, g in enumerate(ours):
            if not used[i] and abs(g - f) <= tol and (best is None or
                                                      abs(g - f) < abs(ours[best] - f)):
                best = i
        if best is not None:
            used[best] = True
            out.append((ours[best], f))
    return out


def unpaired(ours: List[int], truth: List[int], tol: int
             ) -> Tuple[List[int], List[int], List[int]]:
    """(our crossings that :func:`pairing` pairs, ours it does not, hand crossings it does
    not), each sorted; frames counted with their multiplicity (two crossings in one frame)."""
    pairs = pairing(ours, truth, tol)
    hit, seen = Counter(o for o, _ in pairs), Counter(h for _, h in pairs)
    return (sorted(hit.elements()), sorted((Counter(ours) - hit).elements()),
            sorted((Counter(truth) - seen).elements()))


def match(ours: List[int], truth: List[int], tol: int) -> int:
    """How many pairs :func:`pairing` makes."""
    return len(pairing(ours, truth, tol))


def timeline_png(path: Path, truth: Mapping[str, List[int]],
                 series: Sequence[Tuple[str, Mapping[str, List[int]]]], rate: float,
                 n_frames: int, tol: int, cut: Optional[int] = None,
                 span: Optional[Tuple[int, int]] = None, title: str = ''):
    """A picture of every crossing against the hand count: per link direction, the hand
    count's crossings on the top row and under it one row per series (a setting's counts):
    green where a crossing pairs with a hand one within ``tol`` frames, orange where it pairs
    with none (counted, not by hand), a red cross on the row where a hand crossing found none
    (missed). ``cut``: a frame to mark (the two halves of a cross-validation); ``span``: frames
    to shade (the stretch a setting was chosen on)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    links = list(truth)
    fig, axes = plt.subplots(len(links), 1, squeeze=False, sharex=True,
                             figsize=(11, 0.9 + (0.45 * (len(series) + 1) + 0.5) * len(links)))
    for ax, lid in zip(axes[:, 0], links):
        hand = sorted(truth[lid])
        labels = [f'hand: {len(hand)}']
        ax.scatter([f / rate for f in hand], [0] * len(hand), marker='|', s=160, c='k')
        for k, (name, got) in enumerate(series, start=1):
            ours = sorted(got.get(lid, []))
            hit, false, missed = unpaired(ours, hand, tol)
            for frames, mark, size, colour in ((hit, '|', 160, 'tab:green'),
                                               (false, '|', 160, 'tab:orange'),
                                               (missed, 'x', 40, 'tab:red')):
                ax.scatter([f / rate for f in frames], [-k] * len(frames), marker=mark,
                           s=size, c=colour)
            labels.append(f'{name}: {len(ours)} ({len(hit)} paired)')
        if cut is not None:
            ax.axvline(cut / rate, color='0.5', ls='--', lw=1)
        if span is not None:
            ax.axvspan(span[0] / rate, span[1] / rate, color='tab:blue', alpha=0.08)
        ax.set_yticks([-k for k in range(len(labels))], labels)
        ax.set_ylim(-len(labels) + 0.4, 0.6)
        ax.set_title(lid, loc='left', fontsize=10)
        ax.grid(axis='x', alpha=0.3)
    ax.set_xlim(0, max(n_frames, 1) / rate)
    ax.set_xlabel(f'video time [s]\ngreen: paired with a hand crossing within {tol / rate:g} s;'
                  ' orange: not in the hand count; red x: a hand crossing missed', fontsize=9)
    if title:
        fig.suptitle(textwrap.fill(title, 110), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


class Progress:
    """A one-line progress bar on stderr (nothing when ``quiet``)."""

    def __init__(self, total: int, quiet: bool = False, width: int = 30):
        self.total, self.quiet, self.width = max(total, 1), quiet, width
        self.t0 = time.monotonic()
        self.last = -1.0

    def update(self, n: int):
        now = time.monotonic()
        if self.quiet or (now - self.last < 0.5 and n < self.total):
            return
        self.last = now
        f = min(n / self.total, 1.0)
        rate = n / max(now - self.t0, 1e-9)
        bar = '#' * int(f * self.width)
        sys.stderr.write(f'\r[{bar:<{self.width}}] {n}/{self.total} frames, {rate:.0f} fps ')
        sys.stderr.flush()

    def done(self):
        if not self.quiet:
            sys.stderr.write('\n')


def load_preset(presets_file, orientation: int = 0):
    """:return: (every preset of the file, the one of ``orientation``); raises CountError."""
    try:
        presets = presets_from_yaml(presets_file)
    except (ValueError, CalibrationError) as e:
        raise CountError(str(e)) from None
    if orientation not in presets:
        raise CountError(f'{presets_file}: presets.{orientation}: no such orientation (have '
                         f'{sorted(presets)})')
    return presets, presets[orientation]


def open_video(video: Path, view, presets_file, orientation: int = 0):
    """Open ``video`` and read its first frame, checked against the preset's size.

    :return: (capture, first frame, frame rate, frame count its header announces); raises
        CountError naming the file."""
    if not video.is_file():
        raise CountError(f'{video}: no such file')
    cap = cv2.VideoCapture(str(video))
    ok, frame = cap.read() if cap.isOpened() else (False, None)
    if not ok or frame is None:
        cap.release()
        raise CountError(f'{video}: not a video OpenCV can read (unreadable, empty or '
                         'truncated)')
    if (frame.shape[1], frame.shape[0]) != (view.width, view.height):
        cap.release()
        raise CountError(f'{video}: frames are {frame.shape[1]}x{frame.shape[0]}, '
                         f'{presets_file}: presets.{orientation} width/height say '
                         f'{view.width}x{view.height}')
    rate = cap.get(cv2.CAP_PROP_FPS)
    rate = float(rate) if rate and 0 < rate < 1000 else 25.0
    return cap, frame, rate, int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)


def truncated(n: int, expected: int) -> bool:
    """Fewer frames read than the header announced, beyond a variable-rate file's slack (one
    real clip announced 734 frames of its 754)."""
    return bool(expected) and n < 0.95 * expected - 2


def iter_frames(cap, frame, view, video, expected: int, max_frames: int = 0):
    """The frames of a video ``open_video`` opened, from the first it read, each checked against
    the preset's size (CountError naming the frame); the capture is released when they end,
    and a video that ended well before its header said (``truncated``) raises CountError then
    (not when ``max_frames`` stopped it)."""
    n = 0
    try:
        while frame is not None:
            if (frame.shape[1], frame.shape[0]) != (view.width, view.height):
                raise CountError(f'{video}: frame {n} is {frame.shape[1]}x{frame.shape[0]}, '
                                 f'the others {view.width}x{view.height}')
            yield frame
            n += 1
            if max_frames and n >= max_frames:
                return
            ok, frame = cap.read()
            if not ok:
                frame = None
    finally:
        cap.release()
    if not max_frames and truncated(n, expected):
        raise CountError(f'{video}: truncated or damaged: {n} frames could be read of the '
                         f'{expected} its header announces')


def count_video(video, presets_file, out, truth=None, orientation: int = 0,
                interval_s: float = 60.0, backend: str = 'mog2', weights: str = '',
                learn_s: float = 1.0, write_video: bool = False, sheet: int = 12,
                match_s: float = 1.0, quiet: bool = False, max_frames: int = 0,
                tuning: Optional[Mapping] = None, mistakes: int = 12) -> Dict:
    """Count ``video``; :return: the summary (also written to ``out``); raises CountError.

    :param tuning: keys that replace those of the preset's ``tuning`` for this count (to try a
        setting before it goes into the presets file)
    :param mistakes: with a truth file, at most this many annotated frames of missed and of
        uncounted-by-hand crossings in ``mistakes.png`` (0: none)"""
    presets, view = load_preset(presets_file, orientation)
    if tuning:
        view = dataclasses.replace(view, tuning={**(getattr(view, 'tuning', {}) or {}),
                                                 **tuning})
        presets = {**presets, orientation: view}
    links = [b.link_id for b in view.bands]
    truth_frames = read_truth(truth, links) if truth else None
    video = Path(video)
    cap, frame, rate, expected = open_video(video, view, presets_file, orientation)
    total = min(expected, max_frames) if max_frames and expected else (max_frames or expected)
    try:
        det = make_detector(backend, weights, **detector_kwargs(backend, rate, learn_s))
    except DetectorConfigError as e:
        cap.release()
        raise CountError(f'--backend/--weights: {e}') from None
    counter = IntervalCounter(presets, interval_s, orientation, frame_rate=rate, detector=det)
    rows, crossings = [], []
    sheet_at = set(np.linspace(0, max(total - 1, 0), sheet).round().astype(int).tolist()) \
        if sheet > 0 and total else set()
    tiles = []
    # frames where a mistake may show, kept (half size) until the pairing at the end says which
    # were: each hand crossing's frame, each of our crossings' frame
    hand_at = {f for fs in (truth_frames or {}).values() for f in fs} if mistakes > 0 else set()
    keep = {'hand': {}, 'ours': {}}
    with StagedDir(out) as tmp:
        writer = None
        if write_video:
            writer = cv2.VideoWriter(str(tmp / 'annotated.mp4'),
                                     cv2.VideoWriter_fourcc(*'mp4v'), rate,
                                     (view.width, view.height))
        bar = Progress(total, quiet)
        n, t_proc = 0, 0.0
        try:
            for frame in iter_frames(cap, frame, view, video, expected, max_frames):
                t = n / rate
                c0 = time.process_time()
                for idx, k, obs, res in counter.feed(frame, t, 1.0 / rate):
                    rows.extend(_rows(idx, interval_s, obs, res, view))
                t_proc += time.process_time() - c0
                core = counter.core
                fired = bool(core.events)
                for te, lid, tid in core.events:  # drained: the core keeps only the latest
                    crossings.append({'frame': n, 'time_s': round(te, 3), 'link': lid,
                                      'track': tid})
                core.events.clear()
                wanted = [k for k, on in (('hand', n in hand_at),
                                          ('ours', fired and truth_frames is not None
                                           and mistakes > 0))
                          if on and len(keep[k]) < MISTAKE_FRAMES_KEPT]
                if writer is not None or n in sheet_at or wanted:
                    img = annotate(frame, core)
                    for k in wanted:
                        keep[k][n] = cv2.resize(img, (view.width // 2, view.height // 2))
                    cv2.putText(img, f'frame {n}  t {t:.1f} s', (6, view.height - 8),
                                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
                    if writer is not None:
                        writer.write(img)
                    if n in sheet_at:
                        tiles.append(img)
                n += 1
                bar.update(n)
        finally:
            bar.done()
        if counter.core is not None and counter.core.observed_s > 0:  # the last, partial one
            idx, k, obs, res = counter.close()
            rows.extend(_rows(idx, interval_s, obs, res, view))
        if writer is not None:
            writer.release()
        _write_csv(tmp / 'counts.csv', rows)
        _write_csv(tmp / 'crossings.csv', crossings,
                   ['frame', 'time_s', 'link', 'track'])
        if tiles:
            cv2.imwrite(str(tmp / 'sheet.png'), contact_sheet(tiles))
        totals = {lid: sum(r['count'] for r in rows if r['link'] == lid) for lid in links}
        summary = {'video': str(video), 'frames': n, 'fps_video': rate,
                   'fps_processing': n / t_proc if t_proc > 0 else None,
                   'backend': backend, 'orientation': orientation,
                   'mode': getattr(view, 'mode', 'line'),
                   'tuning': dict(getattr(view, 'tuning', {}) or {}), 'counted': totals,
                   'speed_m_s': {lid: _clip_speed(rows, lid) for lid in links}}
        if truth_frames is not None:
            tol = max(1, int(round(match_s * rate)))
            ours = {lid: [c['frame'] for c in crossings if c['link'] == lid] for lid in links}
            errs = []
            for lid in links:
                hand = len(truth_frames[lid])
                errs.append({'link': lid, 'hand_count': hand, 'our_count': totals[lid],
                             'error_pct': round(100.0 * (totals[lid] - hand) / hand, 1)
                             if hand else None,
                             'matched': match(ours[lid], truth_frames[lid], tol)})
            _write_csv(tmp / 'errors.csv', errs)
            summary['errors'] = errs
            timeline_png(tmp / 'timeline.png', truth_frames, [('ours', ours)], rate, n, tol,
                         title=f'{video.name}: crossings against the hand count')
            wrong = mistake_tiles(keep, truth_frames, ours, tol, mistakes)
            if wrong:
                cv2.imwrite(str(tmp / 'mistakes.png'), contact_sheet(wrong))
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=1))
    return summary


def _clip_speed(rows, link: str) -> Optional[float]:
    """The whole clip's speed of one link: its intervals' speeds weighted by their counts."""
    got = [(r['count'], r['speed_m_s']) for r in rows if r['link'] == link and r['count']
           and r['speed_m_s'] != '']  # '': no counted track had a speed
    n = sum(c for c, _ in got)
    return round(sum(c * v for c, v in got) / n, 2) if n else None


def _rows(idx, interval_s, observed, res, view) -> List[Mapping]:
    dirs = {b.link_id: b.direction for b in view.bands}
    return [{'interval': idx, 't0_s': round(idx * interval_s, 3),
             'observed_s': round(observed, 3), 'link': r.link_id,
             'direction': dirs[r.link_id], 'count': r.count,
             'volume_veh_h': round(r.volume, 1),
             'speed_m_s': '' if np.isnan(r.speed) else round(r.speed, 2)} for r in res]


def _write_csv(path: Path, rows: List[Mapping], fields: Optional[List[str]] = None):
    fields = fields or (list(rows[0]) if rows else ['interval'])
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


#: frames kept for ``mistakes.png``, of each kind (hand crossings, ours), at half size
MISTAKE_FRAMES_KEPT = 300


def mistake_tiles(keep: Mapping[str, Mapping[int, np.ndarray]],
                  truth: Mapping[str, List[int]], ours_by_link: Mapping[str, List[int]],
                  tol: int, most: int) -> List[np.ndarray]:
    """The annotated frames of the hand crossings nothing of ours paired with (MISSED) and of
    our crossings that paired with no hand one (NOT BY HAND), in time order, at most ``most``,
    each captioned; frames not kept (past ``MISTAKE_FRAMES_KEPT``) are left out."""
    found = []
    for lid, hand in truth.items():
        _, false, missed = unpaired(ours_by_link[lid], hand, tol)
        found += [(f, 'hand', f'MISSED {lid} (hand, frame {f})') for f in missed]
        found += [(f, 'ours', f'NOT BY HAND {lid} (frame {f})') for f in false]
    out = []
    for f, kind, text in sorted(found)[:most]:
        img = keep[kind].get(f)
        if img is None:
            continue
        img = img.copy()
        cv2.rectangle(img, (0, 0), (img.shape[1], 18), (0, 0, 0), -1)
        cv2.putText(img, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                    (80, 80, 255) if kind == 'hand' else (0, 165, 255), 1, cv2.LINE_AA)
        out.append(img)
    return out


def contact_sheet(tiles: List[np.ndarray], cols: int = 3, width: int = 1280) -> np.ndarray:
    tw = width // cols
    th = int(round(tiles[0].shape[0] * tw / tiles[0].shape[1]))
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * th, cols * tw, 3), np.uint8)
    for i, t in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = cv2.resize(t, (tw, th))
    return sheet


def video_parser(prog: str, description: str, truth_help: str, truth_required: bool = False
                 ) -> argparse.ArgumentParser:
    """The arguments ``count`` and ``tune`` share: a video, its presets, an output folder, a
    hand count and the orientation."""
    ap = argparse.ArgumentParser(prog=prog, description=description)
    ap.add_argument('video')
    ap.add_argument('--presets', required=True, help="presets YAML (the node's presets_file)")
    ap.add_argument('--out', required=True, help='folder for the results')
    ap.add_argument('--truth', required=truth_required, help=truth_help)
    ap.add_argument('--orientation', type=int, default=0)
    return ap


def main(argv=None) -> int:
    ap = video_parser('python -m ttcx_detector.count', __doc__.split('\n\n')[0],
                      'hand count CSV (link,frame,class): adds errors.csv and timeline.png')
    ap.add_argument('--interval-s', type=float, default=60.0)
    ap.add_argument('--backend', default='mog2', help='mog2 | yolo')
    ap.add_argument('--weights', default='', help='yolo: a local .onnx or .pt file')
    ap.add_argument('--learn-s', type=float, default=1.0)
    ap.add_argument('--video', action='store_true', dest='write_video',
                    help='also write annotated.mp4')
    ap.add_argument('--sheet', type=int, default=12, help='frames on the contact sheet')
    ap.add_argument('--mistakes', type=int, default=12,
                    help='with --truth: frames of missed / not-by-hand crossings in '
                    'mistakes.png (0: none)')
    ap.add_argument('--match-s', type=float, default=1.0)
    ap.add_argument('--max-frames', type=int, default=0)
    ap.add_argument('--set', default='', metavar='K=V,...',
                    help="replace these keys of the preset's tuning for this count (e.g. "
                    'split_born_m=4.5,shadows=true); the presets file is not changed')
    ap.add_argument('--quiet', action='store_true', help='no progress bar')
    a = ap.parse_args(argv)
    if not a.interval_s > 0:
        print('count: --interval-s must be > 0', file=sys.stderr)
        return 2
    try:
        over = parse_tuning(a.set)
    except ValueError as e:
        print(f'count: --set: {e}', file=sys.stderr)
        return 2
    try:
        s = count_video(a.video, a.presets, a.out, a.truth, a.orientation, a.interval_s,
                        a.backend, a.weights, a.learn_s, a.write_video, a.sheet, a.match_s,
                        a.quiet, a.max_frames, over, a.mistakes)
    except CountError as e:
        print(f'count: {e}', file=sys.stderr)
        return 2
    print(f'{s["frames"]} frames, counted {s["counted"]}; results in {a.out}')
    for e in s.get('errors', []):
        print(f'  {e["link"]}: hand {e["hand_count"]}, ours {e["our_count"]}, error '
              f'{e["error_pct"]} %, matched {e["matched"]}')
    if s.get('errors') and a.backend == 'mog2':
        print(f'to choose the tuning of this preset from this hand count: python -m '
              f'ttcx_detector.tune {a.video} --presets {a.presets} --truth {a.truth} --out DIR')
    return 0


if __name__ == '__main__':
    sys.exit(main())
