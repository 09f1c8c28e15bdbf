"""Choose a camera preset's ``tuning`` from a hand count of part of its video, and say how well
that choice counts the part it was not chosen on.

    ./ttcx run python -m ttcx_detector.tune VIDEO --presets P.yaml --truth T.csv --out DIR \\
        [--orientation 0] [--fit-s A:B] [--folds 2] [--keys K,K] [--sweeps 2] [--quiet]

The classical ``mog2`` path needs per-scene settings on real footage (shadows, perspective
limits, joined and split blobs, lost tracks: ``pipeline.TUNING_KEYS``); this is the way to
choose them that a traffic centre can repeat for every camera: count a minute or two by hand
(the truth CSV of ``ttcx_detector.count``), let the search pick the setting that counts that
part best, then check it on footage it did not see.

- **The search**: coordinate descent over ``SEARCH`` (or the keys ``--keys`` names): every key
  in turn, each candidate value, a change kept only when it lowers the cost by ``--min-gain``
  (default 1: one vehicle's count, so that a few hand-counted crossings do not buy a setting
  that fits them by chance), from the preset's own tuning, or from ``REAL_FOOTAGE`` where it
  has none, for at most ``--sweeps`` passes. The cost of a setting on a stretch of video is,
  summed over the link directions, ``|ours - hand| + 0.25 x (missed + false)``
  (``missed``/``false``: crossings of the hand count / of ours that pair with none of the other
  within ``--match-s``): the count error first, getting the right vehicles second.
- **Cheap evaluations**: the background subtraction runs once per detector setting
  (``DETECTOR_KEYS``) over the whole video and its boxes are replayed; every candidate runs
  the node's own counting (``pipeline.CountingCore``: refinement, ByteTrack, lines) on them, so
  a count over the whole video equals what ``ttcx_detector.count`` counts with that tuning.
- **Checked on unseen footage** (``--folds 2``): the video is cut in two at the quietest moment
  near its middle (the widest gap between hand-counted crossings there); the setting chosen on
  each half counts the other; the two together give every hand-counted crossing a count made
  with a setting that never saw it: ``cv.csv``, per link direction.

Writes into DIR (all files or none): ``presets.yaml`` (the presets file with this orientation's
tuning replaced by the one chosen on ``--fit-s``, default the whole video: the file the node
reads), ``search.csv`` (every evaluation: stretch, setting, cost, counts), ``summary.json``,
``timeline.png`` (every crossing of the start setting, of the chosen one and, with ``--folds 2``,
of each half counted with the other's choice, against the hand count) and, with ``--folds 2``,
``cv.csv``. Line counting only: a ``mode: loop`` preset is refused. Bad input
(a video that cannot be read, frames of another size, bad presets, a truth file naming an
unknown link, a fit stretch outside the video) -> a message naming the file and key, exit 2,
nothing written.
"""

import argparse
import csv
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import yaml

from .backends import Mog2Detector
from .count import (CountError, detector_kwargs, iter_frames, load_preset, match, open_video,
                    read_truth, timeline_png, video_parser)
from .outputs import StagedDir
from .pipeline import CountingCore, detector_tuning

#: what each searched key means when a preset does not set it (the pipeline's own defaults)
DEFAULTS = {'shadows': False, 'var_threshold': 25.0, 'min_area': 60, 'min_width_m': 0.0,
            'join_gap_m': 0.0, 'split_width_m': 0.0, 'track_buffer_s': 1.0,
            'min_track_s': 0.0, 'anchor_lift': 0.9, 'band_margin_m': 0.0, 'split_born_m': 0.0,
            'stopped_s': 0.0}
#: the candidate values of every searched key, in the order they are tried
SEARCH = {'shadows': (False, True), 'var_threshold': (16.0, 25.0, 40.0, 64.0),
          'min_area': (30, 60, 120), 'min_width_m': (0.0, 0.5, 1.0, 1.5),
          'join_gap_m': (0.0, 1.5, 3.0, 5.0), 'split_width_m': (0.0, 5.0, 7.0),
          'track_buffer_s': (1.0, 2.0, 3.0), 'min_track_s': (0.0, 0.3, 0.5, 1.0),
          'anchor_lift': (0.9, 1.3, 1.8, 2.4), 'band_margin_m': (0.0, 1.0, 1.75, 2.5),
          'split_born_m': (0.0, 3.0, 4.5, 6.0), 'stopped_s': (0.0, 1.0, 2.5, 5.0)}
#: the background subtractor's keys: a new value means a new pass over the video
DETECTOR_KEYS = ('shadows', 'var_threshold', 'min_area', 'stopped_s')
#: where a preset without tuning starts: the setting chosen on the benchmark's three tuning
#: clips (benchmarks/real_video/README.md, "a common setting")
REAL_FOOTAGE = {'join_gap_m': 3.0, 'min_track_s': 0.5, 'track_buffer_s': 2.0,
                'min_width_m': 1.0, 'anchor_lift': 1.8, 'band_margin_m': 1.75}
MISMATCH_WEIGHT = 0.25
MIN_GAIN = 1.0
WARM_S = 3.0  # a stretch that starts inside the video is tracked from this long before it


def minimal(tuning: Mapping) -> Dict:
    """``tuning`` without the keys that say what the defaults say (what a preset writes)."""
    return {k: v for k, v in sorted(tuning.items()) if DEFAULTS.get(k, object()) != v}


class _Replay:
    """A detector that hands back boxes computed earlier, frame by frame from ``first``."""

    name = 'mog2'

    def __init__(self, boxes: Sequence[np.ndarray], first: int, learn_frames: int):
        self.boxes, self.i = boxes, first
        self.frames = first
        self.learn_frames = learn_frames

    def reset(self):
        pass  # the boxes were computed by one detector over the whole video

    def detect(self, frame):
        b = self.boxes[self.i]
        self.i += 1
        self.frames = self.i
        return b, np.ones(len(b))


class Clip:
    """One video and preset: the ``mog2`` boxes of every frame, once per detector setting."""

    def __init__(self, video, presets_file, orientation: int = 0, learn_s: float = 1.0):
        self.video, self.presets_file, self.orientation = Path(video), presets_file, orientation
        self.presets, self.view = load_preset(presets_file, orientation)
        if getattr(self.view, 'mode', 'line') != 'line':
            raise CountError(f'{presets_file}: presets.{orientation}: mode '
                             f'{self.view.mode!r}: tune chooses line-counting settings only')
        cap, _, self.rate, expected = open_video(self.video, self.view, presets_file,
                                                 orientation)
        cap.release()
        self.expected = expected
        self.learn = detector_kwargs('mog2', self.rate, learn_s)['learn_frames']
        self.cache: Dict[Tuple, List[np.ndarray]] = {}
        self.n_frames = None
        self.passes = 0

    def detector_key(self, tuning: Mapping) -> Tuple:
        return tuple(tuning.get(k, DEFAULTS[k]) for k in DETECTOR_KEYS)

    def boxes(self, tuning: Mapping) -> List[np.ndarray]:
        key = self.detector_key(tuning)
        if key not in self.cache:
            det = Mog2Detector(learn_frames=self.learn)
            det.configure(**detector_tuning(dict(zip(DETECTOR_KEYS, key)), self.rate))
            det.reset()
            cap, frame, _, _ = open_video(self.video, self.view, self.presets_file,
                                          self.orientation)
            out = [det.detect(f)[0] for f in iter_frames(cap, frame, self.view, self.video,
                                                         self.expected)]
            self.cache[key] = out
            self.n_frames = len(out)
            self.passes += 1
        return self.cache[key]

    def frames(self) -> int:
        if self.n_frames is None:
            self.boxes({})
        return self.n_frames

    def crossings(self, tuning: Mapping, a: int, b: int) -> Dict[str, List[int]]:
        """The frames of the crossings the node's counting counts in frames ``[a, b)`` with
        ``tuning`` (tracked from ``WARM_S`` before ``a``; from the first frame when ``a`` is 0,
        as ``ttcx_detector.count`` does)."""
        boxes = self.boxes(tuning)
        view = dataclasses.replace(self.view, tuning=minimal(tuning))
        start = 0 if a == 0 else max(0, a - int(round(WARM_S * self.rate)))
        core = CountingCore(view, _Replay(boxes, start, self.learn), frame_rate=self.rate)
        out = {bd.link_id: [] for bd in view.bands}
        dt = 1.0 / self.rate
        for n in range(start, min(b, len(boxes))):
            core.process(None, n / self.rate, dt)
            for te, lid, _ in core.events:
                f = int(round(te * self.rate))
                if a <= f < b:
                    out[lid].append(f)
            core.events.clear()
        return out


def cost_of(ours: Mapping[str, List[int]], truth: Mapping[str, List[int]], tol: int
            ) -> Tuple[float, Dict[str, Dict[str, int]]]:
    """:return: (the search's cost, per link {hand, ours, matched})."""
    total, per = 0.0, {}
    for lid, hand in truth.items():
        c, h = len(ours[lid]), len(hand)
        m = match(ours[lid], hand, tol)
        total += abs(c - h) + MISMATCH_WEIGHT * ((h - m) + (c - m))
        per[lid] = {'hand': h, 'ours': c, 'matched': m}
    return total, per


def within(truth: Mapping[str, List[int]], a: int, b: int) -> Dict[str, List[int]]:
    return {lid: [f for f in fs if a <= f < b] for lid, fs in truth.items()}


def fit(clip: Clip, truth: Mapping[str, List[int]], a: int, b: int, start: Mapping,
        sweeps: int = 2, match_s: float = 2.0, log: Optional[list] = None,
        say=None, min_gain: float = MIN_GAIN, keys: Sequence[str] = tuple(SEARCH)
        ) -> Tuple[Dict, float]:
    """Coordinate descent over ``SEARCH`` on frames ``[a, b)`` from ``start``.

    :return: (the chosen tuning, its cost); every evaluation is appended to ``log``."""
    tol = max(1, int(round(match_s * clip.rate)))
    part = within(truth, a, b)
    seen: Dict[Tuple, float] = {}

    def score(t: Mapping) -> float:
        key = tuple(sorted(minimal(t).items()))
        if key not in seen:
            c, per = cost_of(clip.crossings(t, a, b), part, tol)
            seen[key] = c
            if log is not None:
                log.append({'fit_frames': f'{a}:{b}', 'tuning': dict(key), 'cost': c,
                            'counts': per})
            if say:
                say(f'{a}:{b}', len(seen), c)
        return seen[key]

    best = dict(start)
    best_cost = score(best)
    for _ in range(max(1, sweeps)):
        changed = False
        for k in keys:
            for v in SEARCH[k]:
                if best.get(k, DEFAULTS[k]) == v:
                    continue
                cand = {**best, k: v}
                c = score(cand)
                if c <= best_cost - max(min_gain, 1e-9):
                    best, best_cost, changed = cand, c, True
        if not changed:
            break
    return minimal(best), best_cost


def quiet_split(truth: Mapping[str, List[int]], n_frames: int) -> int:
    """Where to cut a video in two: the middle of the widest gap between hand-counted crossings
    (every link) whose middle lies in the video's middle third; its middle frame if none."""
    fs = sorted({0, n_frames, *[f for v in truth.values() for f in v]})
    best, at = -1, n_frames // 2
    for p, q in zip(fs, fs[1:]):
        mid = (p + q) // 2
        if n_frames / 3 <= mid <= 2 * n_frames / 3 and q - p > best:
            best, at = q - p, mid
    return at


def cross_validate(clip: Clip, truth: Mapping[str, List[int]], start: Mapping,
                   sweeps: int = 2, match_s: float = 2.0, log: Optional[list] = None,
                   say=None, min_gain: float = MIN_GAIN, keys: Sequence[str] = tuple(SEARCH)
                   ) -> Dict:
    """Two folds at ``quiet_split``: each half's chosen setting counts the other half.

    :return: {split, folds: [{fit, test, tuning}], links: {lid: {hand, ours, matched,
        start_ours}}, crossings: {lid: [frame]}} where ``start_ours`` is what ``start`` counts
        over the same halves and ``crossings`` what the other half's choice counted."""
    n = clip.frames()
    s = quiet_split(truth, n)
    tol = max(1, int(round(match_s * clip.rate)))
    halves = [(0, s), (s, n)]
    links = {lid: {'hand': 0, 'ours': 0, 'matched': 0, 'start_ours': 0, 'start_matched': 0}
             for lid in truth}
    folds = []
    crossings: Dict[str, List[int]] = {}  # each half counted with the other half's choice
    for i, (fa, fb) in enumerate(halves):
        ta, tb = halves[1 - i]
        tuned, _ = fit(clip, truth, fa, fb, start, sweeps, match_s, log, say, min_gain, keys)
        folds.append({'fit_frames': [fa, fb], 'test_frames': [ta, tb], 'tuning': tuned})
        part = within(truth, ta, tb)
        ours = clip.crossings(tuned, ta, tb)
        _, per = cost_of(ours, part, tol)
        _, per0 = cost_of(clip.crossings(start, ta, tb), part, tol)
        for lid in links:
            crossings.setdefault(lid, []).extend(ours[lid])
        for lid in links:
            for k in ('hand', 'ours', 'matched'):
                links[lid][k] += per[lid][k]
            links[lid]['start_ours'] += per0[lid]['ours']
            links[lid]['start_matched'] += per0[lid]['matched']
    return {'split_frame': s, 'folds': folds, 'links': links, 'crossings': crossings}


def error_pct(ours: int, hand: int) -> Optional[float]:
    return round(100.0 * (ours - hand) / hand, 1) if hand else None


def leave_one_scene_out(values: Sequence, errors: Mapping) -> Dict:
    """One value of a key for every scene, chosen without that scene's hand count: ``errors``
    {value: {(scene, direction): |error| %}} (the same directions for every value) -> {scene:
    the value with the lowest mean |error| over the other scenes' directions} (ties: the
    earlier value; a scene alone gets the first)."""
    scenes = sorted({sc for sc, _ in errors[values[0]]})
    out = {}
    for sc in scenes:
        def cost(i):
            rest = [e for (c, _), e in errors[values[i]].items() if c != sc]
            return (sum(rest) / len(rest) if rest else 0.0, i)
        out[sc] = values[min(range(len(values)), key=cost)]
    return out


def tune_video(video, presets_file, truth_file, out, orientation: int = 0,
               fit_s: Optional[Tuple[float, float]] = None, folds: int = 0, sweeps: int = 2,
               match_s: float = 2.0, learn_s: float = 1.0, quiet: bool = False,
               min_gain: float = MIN_GAIN, keys: Sequence[str] = tuple(SEARCH)) -> Dict:
    """The command's work; :return: the summary (also written to ``out``); raises CountError."""
    bad = [k for k in keys if k not in SEARCH]
    if bad or not keys:
        raise CountError(f'--keys {",".join(keys)}: expected some of {", ".join(SEARCH)}')
    if folds not in (0, 1, 2):
        raise CountError(f'--folds {folds}: 0 (none) or 2')
    if sweeps < 1 or not min_gain >= 0 or not match_s > 0:
        raise CountError(f'--sweeps {sweeps} / --min-gain {min_gain:g} / --match-s {match_s:g}: '
                         'expected sweeps >= 1, a gain >= 0 and a match window > 0 s')
    clip = Clip(video, presets_file, orientation, learn_s)
    truth = read_truth(truth_file, [b.link_id for b in clip.view.bands])
    own = dict(getattr(clip.view, 'tuning', {}) or {})
    start = {**DEFAULTS, **(own or REAL_FOOTAGE)}
    t0 = time.monotonic()

    def say(where, k, c):
        if not quiet:
            sys.stderr.write(f'\r  frames {where}: {k} settings tried, {clip.passes} background '
                             f'passes, last cost {c:.2f}, {time.monotonic() - t0:.0f} s   ')
            sys.stderr.flush()

    n = clip.frames()
    if fit_s is None:
        a, b = 0, n
    else:
        a, b = int(round(fit_s[0] * clip.rate)), int(round(fit_s[1] * clip.rate))
        if not 0 <= a < b <= n:
            raise CountError(f'--fit-s {fit_s[0]:g}:{fit_s[1]:g}: outside {video} '
                             f'(0 to {n / clip.rate:.1f} s)')
    log: list = []
    cv = None
    if folds == 2:
        cv = cross_validate(clip, truth, start, sweeps, match_s, log, say, min_gain, keys)
    tuned, cost = fit(clip, truth, a, b, start, sweeps, match_s, log, say, min_gain, keys)
    if not quiet:
        sys.stderr.write('\n')
    tol = max(1, int(round(match_s * clip.rate)))
    at_start, at_end = clip.crossings(start, a, b), clip.crossings(tuned, a, b)
    cost0, before = cost_of(at_start, within(truth, a, b), tol)
    _, after = cost_of(at_end, within(truth, a, b), tol)
    summary = {'video': str(video), 'frames': n, 'fps_video': clip.rate,
               'fit_frames': [a, b], 'start': minimal(start), 'min_gain': min_gain,
               'tuning': tuned,
               'cost_start': cost0, 'cost': cost, 'fit_counts_start': before,
               'fit_counts': after, 'settings_tried': len(log),
               'background_passes': clip.passes,
               'wall_s': round(time.monotonic() - t0, 1)}
    if cv is not None:
        summary['cv'] = cv
    doc = yaml.safe_load(Path(presets_file).read_text())
    entry = doc['presets'][orientation]
    if tuned:
        entry['tuning'] = tuned
    else:
        entry.pop('tuning', None)
    with StagedDir(out) as tmp:
        (tmp / 'presets.yaml').write_text(
            f'# written by python -m ttcx_detector.tune from {Path(video).name}, '
            f'{Path(presets_file).name} and {Path(truth_file).name}: presets.{orientation}.tuning '
            f'chosen on frames {a}:{b}\n' + yaml.safe_dump(doc, sort_keys=False))
        with open(tmp / 'search.csv', 'w', newline='') as f:
            w = csv.writer(f)
            w.writerow(['fit_frames', 'tuning', 'cost', 'counts'])
            for r in log:
                w.writerow([r['fit_frames'], json.dumps(r['tuning']), r['cost'],
                            json.dumps(r['counts'])])
        if cv is not None:
            with open(tmp / 'cv.csv', 'w', newline='') as f:
                w = csv.writer(f)
                w.writerow(['link', 'hand_count', 'our_count', 'error_pct', 'matched',
                            'start_count', 'start_error_pct'])
                for lid, r in cv['links'].items():
                    w.writerow([lid, r['hand'], r['ours'], error_pct(r['ours'], r['hand']),
                                r['matched'], r['start_ours'],
                                error_pct(r['start_ours'], r['hand'])])
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=1))
        whole = (a, b) == (0, n)  # the picture shows the whole video, the fit stretch shaded
        series = [('start', at_start if whole else clip.crossings(start, 0, n)),
                  ('chosen', at_end if whole else clip.crossings(tuned, 0, n))]
        if cv is not None:
            series.append(('chosen on the other half', cv['crossings']))
        timeline_png(tmp / 'timeline.png', truth, series, clip.rate, n, tol,
                     cut=cv['split_frame'] if cv else None, span=None if whole else (a, b),
                     title=f'{Path(video).name}: the start setting and the one chosen on frames '
                     f'{a}:{b}' + (' (shaded)' if not whole else '') +
                     ('; each half counted with the setting chosen on the other (cut at the '
                      'dashed line)' if cv else ''))
    return summary


def _stretch(text: str) -> Tuple[float, float]:
    a, sep, b = text.partition(':')
    try:
        return float(a), float(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: expected A:B in seconds') from None


def main(argv=None) -> int:
    ap = video_parser('python -m ttcx_detector.tune', __doc__.split('\n\n')[0],
                      'hand count CSV (link,frame,class)', truth_required=True)
    ap.add_argument('--fit-s', type=_stretch, default=None, metavar='A:B',
                    help='choose on this stretch of the video [s] (default: all of it)')
    ap.add_argument('--folds', type=int, default=0,
                    help='2: also choose on each half and count the other (cv.csv)')
    ap.add_argument('--keys', default=','.join(SEARCH),
                    help='the tuning keys searched, comma-separated (default: all of them)')
    ap.add_argument('--sweeps', type=int, default=2, help='passes over the keys at most')
    ap.add_argument('--min-gain', type=float, default=MIN_GAIN,
                    help='the cost a change must save to be kept (1: one vehicle)')
    ap.add_argument('--match-s', type=float, default=2.0)
    ap.add_argument('--learn-s', type=float, default=1.0)
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    a = ap.parse_args(argv)
    try:
        s = tune_video(a.video, a.presets, a.truth, a.out, a.orientation, a.fit_s, a.folds,
                       a.sweeps, a.match_s, a.learn_s, a.quiet, a.min_gain,
                       [k for k in a.keys.split(',') if k])
    except CountError as e:
        print(f'tune: {e}', file=sys.stderr)
        return 2
    print(f'{s["settings_tried"]} settings tried in {s["wall_s"]} s; cost {s["cost_start"]:.2f}'
          f' -> {s["cost"]:.2f} on frames {s["fit_frames"][0]}:{s["fit_frames"][1]}')
    print(f'tuning: {s["tuning"] or "(the defaults)"}; presets in {Path(a.out) / "presets.yaml"}')
    for lid, r in s['fit_counts'].items():
        print(f'  {lid}: hand {r["hand"]}, ours {r["ours"]} (was '
              f'{s["fit_counts_start"][lid]["ours"]})')
    if 'cv' in s:
        print(f'counted with the setting chosen on the other half (cut at frame '
              f'{s["cv"]["split_frame"]}):')
        for lid, r in s['cv']['links'].items():
            print(f'  {lid}: hand {r["hand"]}, ours {r["ours"]} ({error_pct(r["ours"], r["hand"])}'
                  f' %), without the search {r["start_ours"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
