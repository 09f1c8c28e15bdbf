"""Sweep one tuning key over the real-video benchmark (not a timed test): every clip counted by
``scripts/bench_real_video.py --tuning BASE,KEY=V`` for each value V, then per value the mean
|error| per direction over all folders, the tuning folders and the held-out ones, and a
**leave-one-folder-out** choice: for each folder, the value with the lowest mean |error| over
the directions of the *other* folders (ties: the earlier value in --values), and that folder's
errors with it, so that no folder's own hand count chose the value it is scored with.

    ./ttcx run python scripts/sweep_real_video.py --key stopped_s --values 0,1,2.5,5,20 \\
        [--tuning K=V,...] [--clips a,b] [--out runs/sweep-real-video] [--plot P]

``--tuning`` (default: the common setting, ``ttcx_detector.tune.REAL_FOOTAGE``) is the rest of
the setting, the same for every value. Writes OUT/<value>/ (each bench run's files),
OUT/sweep.json and the chart (default OUT/sweep.png); prints the tables in Markdown.
"""

import argparse
import json
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / 'benchmarks' / 'real_video'


def mean(xs):
    xs = list(xs)
    return round(sum(xs) / len(xs), 1) if xs else None


def pct(x) -> str:
    return '—' if x is None else f'{x} %'


def leave_one_folder_out(values, rows_by_value):
    """{folder: value chosen on the other folders}, and per (clip, link) the |error| with it."""
    from ttcx_detector.tune import leave_one_scene_out
    choice = leave_one_scene_out(values, {v: {(r['clip'], r['link']): abs(r['error_pct'])
                                              for r in rows} for v, rows in rows_by_value.items()})
    errors = {(r['clip'], r['link']): abs(r['error_pct'])
              for f, v in choice.items() for r in rows_by_value[v] if r['clip'] == f}
    return choice, errors


def plot(path: Path, key, values, rows_by_value, held, lofo_mean):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    x = list(range(len(values)))
    fig, ax = plt.subplots(figsize=(8, 4.2))
    folders = sorted({r['clip'] for r in rows_by_value[values[0]]})
    for f in folders:
        ax.plot(x, [mean(abs(r['error_pct']) for r in rows_by_value[v] if r['clip'] == f)
                    for v in values], color='0.8', lw=1, ls='--' if f in held else '-')
        ax.text(x[-1] + 0.05, mean(abs(r['error_pct']) for r in rows_by_value[values[-1]]
                                   if r['clip'] == f), f, fontsize=7, color='0.5', va='center')
    for name, keep, colour in (('all folders', lambda c: True, 'k'),
                               ('tuning folders', lambda c: c not in held, '#e08a2c'),
                               ('held-out folders', lambda c: c in held, '#2c6fb7')):
        ax.plot(x, [mean(abs(r['error_pct']) for r in rows_by_value[v] if keep(r['clip']))
                    for v in values], marker='o', color=colour, lw=2, label=name)
    ax.axhline(5, color='tab:green', lw=1, ls=':', label='goal: 5 %')
    ax.axhline(lofo_mean, color='tab:red', lw=1, ls='-.',
               label=f'value chosen without the folder: {lofo_mean} %')
    ax.set_xticks(x, [str(v) for v in values])
    ax.set_xlim(-0.2, x[-1] + 1.2)
    ax.set_xlabel(f'{key}    (thin lines: each folder; dashed: held out)', fontsize=8)
    ax.set_ylabel('mean |error| per direction [%]', fontsize=8)
    ax.set_title(f'mog2 on real clips: the common setting with {key} swept', fontsize=9)
    ax.legend(fontsize=7, loc='upper left')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    from ttcx_detector.pipeline import parse_tuning, TUNING_KEYS
    from ttcx_detector.tune import REAL_FOOTAGE
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--key', required=True, help='the tuning key to sweep')
    ap.add_argument('--values', required=True, help='comma-separated values, in order')
    ap.add_argument('--tuning', default=None, metavar='K=V,...',
                    help='the rest of the setting (default: the common one)')
    ap.add_argument('--clips', default='')
    ap.add_argument('--out', type=Path, default=ROOT / 'runs' / 'sweep-real-video')
    ap.add_argument('--plot', type=Path, default=None)
    a = ap.parse_args(argv)
    base = a.tuning if a.tuning is not None else ','.join(
        f'{k}={v}' for k, v in sorted(REAL_FOOTAGE.items()))
    values = [v.strip() for v in a.values.split(',') if v.strip()]
    try:
        if a.key not in TUNING_KEYS:
            raise ValueError(f'unknown key {a.key!r}')
        parse_tuning(base)
        for v in values:
            parse_tuning(f'{a.key}={v}')
        if len(values) < 2:
            raise ValueError('give two values or more')
    except ValueError as e:
        print(f'sweep: {e}', file=sys.stderr)
        return 2
    rows_by_value = {}
    for v in values:
        print(f'== {a.key}={v}', flush=True)
        tuning = ','.join(filter(None, [base, f'{a.key}={v}']))
        argv_v = [sys.executable, str(ROOT / 'scripts' / 'bench_real_video.py'), '--tuning',
                  tuning, '--out', str(a.out / v / 'clips')]
        if a.clips:
            argv_v += ['--clips', a.clips]
        if subprocess.run(argv_v).returncode != 0:
            return 2
        summary = json.loads((a.out / v / 'bench-real-video-common.json').read_text())
        if summary['skipped']:
            print(f"sweep: clips skipped ({', '.join(summary['skipped'])}): the values would "
                  'not be compared on the same folders', file=sys.stderr)
            return 2
        rows_by_value[v] = summary['rows']
    folders = sorted({r['clip'] for r in rows_by_value[values[0]]})
    held = {f for f in folders
            if 'tuning' not in (BENCH / f / 'presets.yaml').read_text()}
    choice, lofo = leave_one_folder_out(values, rows_by_value)
    lofo_mean = mean(lofo.values())
    print(f"\n| clip (direction) | set | hand | {' | '.join(f'{a.key} {v}' for v in values)} "
          '| chosen without the folder |')
    print('| --- | --- | ---: |' + ' ---: |' * (len(values) + 1))
    first = rows_by_value[values[0]]
    for i, r in enumerate(first):
        cells = [f"{rows_by_value[v][i]['ours']}, {rows_by_value[v][i]['error_pct']:+.1f} %"
                 for v in values]
        pick = next(x for x in rows_by_value[choice[r['clip']]]
                    if x['clip'] == r['clip'] and x['link'] == r['link'])
        print(f"| {r['clip']} ({r['link']}) | {'held out' if r['clip'] in held else 'tuning'} "
              f"| {r['hand']} | {' | '.join(cells)} | {choice[r['clip']]}: {pick['ours']}, "
              f"{pick['error_pct']:+.1f} % |")
    stats = {}
    for v in values:
        rs = rows_by_value[v]
        stats[v] = {'all': mean(abs(r['error_pct']) for r in rs),
                    'tuning': mean(abs(r['error_pct']) for r in rs if r['clip'] not in held),
                    'held_out': mean(abs(r['error_pct']) for r in rs if r['clip'] in held)}
    for part in ('all', 'tuning', 'held_out'):
        print(f"| mean \\|error\\|, {part.replace('_', ' ')} | | | "
              f"{' | '.join(pct(stats[v][part]) for v in values)} | "
              + pct(lofo_mean if part == 'all' else
                    mean(e for (c, _), e in lofo.items() if (c in held) == (part != 'tuning')))
              + ' |')
    path = a.plot or a.out / 'sweep.png'
    plot(path, a.key, values, rows_by_value, held, lofo_mean)
    (a.out / 'sweep.json').write_text(json.dumps(
        {'key': a.key, 'values': values, 'base': base, 'stats': stats, 'held_out': sorted(held),
         'chosen_without_the_folder': choice, 'lofo_mean_abs_error_pct': lofo_mean},
        indent=1))
    print(f'\nleave one folder out: {choice}; mean |error| {lofo_mean} %; the chart: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
