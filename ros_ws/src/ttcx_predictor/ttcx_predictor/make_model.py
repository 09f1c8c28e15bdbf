"""A forecaster for any scenario in one command: simulate days of it, then train STGP on them.

    python -m ttcx_predictor.make_model --scenario city/run.sumocfg --auto-cameras 12 --days 20
    ./ttcx demo --arg scenario=city/run.sumocfg --arg auto_cameras=12 --arg model=<the .pt>

Only a command line over the two existing entry points, run one after the other as processes:
``python -m ttcx_sim_bridge.dataset`` (the days; for a .sumocfg whose routes cover less than a
day, a daily profile scaled from its routes, which it says) and ``python -m ttcx_predictor.train``
(the checkpoint). Both show their progress with a time estimate (days, epochs); this prints an
estimate for the whole job once the first phase has a measured pace, and the graph command at the
end. Resumable: days already simulated in ``--data`` are kept. The cameras are part of the
network a model is trained for: run the graph with the same ``auto_cameras`` / ``cameras_file``.

Exit status: 0 done; 2 bad input (the reason of the entry point that refused it); 1 otherwise.
"""

import argparse
from pathlib import Path
import subprocess
import sys
import time


def run(cmd, what: str) -> int:
    print(f'[make_model] {what}: {" ".join(cmd)}', flush=True)
    return subprocess.run(cmd).returncode


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m ttcx_predictor.make_model',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', required=True,
                    help='a .sumocfg, a shipped scenario name or a network YAML')
    ap.add_argument('--days', type=int, default=20, help='simulated days (training + validation)')
    ap.add_argument('--auto-cameras', type=int, default=0, help='a .sumocfg: cameras placed '
                    'automatically (give the graph the same auto_cameras)')
    ap.add_argument('--cameras-file', default='', help='a .sumocfg: YAML with a cameras: mapping')
    ap.add_argument('--placement', default='degree', help='degree | busiest | signals')
    ap.add_argument('--data', type=Path, help='days folder (default data/<scenario name>)')
    ap.add_argument('--out', type=Path, help='checkpoint (default models/<name>_stgp.pt)')
    ap.add_argument('--workers', type=int, default=2, help='parallel day simulations')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--epochs', type=int, default=30)
    ap.add_argument('--patience', type=int, default=5)
    ap.add_argument('--begin-min', type=float, default=0.0, help='each day from this minute')
    ap.add_argument('--end-min', type=float, default=1440.0, help='... to this one')
    ap.add_argument('--max-windows', type=int, help='train on at most this many windows (quick)')
    ap.add_argument('--meso', action='store_true', help='mesoscopic SUMO days (faster)')
    a = ap.parse_args(argv)
    if a.days < 2:
        ap.error('--days must be >= 2 (training and validation days)')
    name = Path(a.scenario).stem if a.scenario.endswith(('.sumocfg', '.yaml')) else a.scenario
    if name in ('run', 'network', 'scenario', 'osm'):  # a generic file name: take its folder
        name = Path(a.scenario).resolve().parent.name
    data = a.data or Path('data') / name
    out = a.out or Path('models') / f'{name}_stgp.pt'
    out.parent.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    ds = [py, '-m', 'ttcx_sim_bridge.dataset', '--scenario', a.scenario, '--out', str(data),
          '--days', str(a.days), '--workers', str(a.workers), '--seed', str(a.seed),
          '--begin-min', str(a.begin_min), '--end-min', str(a.end_min)]
    if a.scenario.endswith('.sumocfg'):
        ds += ['--auto-cameras', str(a.auto_cameras), '--placement', a.placement]
        if a.cameras_file:
            ds += ['--cameras-file', a.cameras_file]
    if a.meso:
        ds.append('--meso')
    tr = [py, '-m', 'ttcx_predictor.train', '--data', str(data), '--out', str(out),
          '--seed', str(a.seed), '--epochs', str(a.epochs), '--patience', str(a.patience)]
    if a.max_windows:
        tr += ['--max-windows', str(a.max_windows)]
    print(f'[make_model] {a.days} days of {a.scenario} into {data}, then STGP into {out} '
          f'(at most {a.epochs} epochs)', flush=True)
    t0 = time.monotonic()
    before = len(list(data.glob('day_*.parquet'))) if data.is_dir() else 0
    code = run(ds, '1/2 simulating days')
    if code != 0:
        return code
    t1 = time.monotonic()
    made = len(list(data.glob('day_*.parquet'))) - before
    if made > 0:
        per_day = (t1 - t0) / made
        print(f'[make_model] days: {t1 - t0:.0f} s ({per_day:.1f} s per day with {a.workers} '
              f'worker(s)); training takes at most {a.epochs} epochs, its bar shows the epoch '
              'time and what is left', flush=True)
    code = run(tr, '2/2 training')
    if code != 0:
        return code
    total = time.monotonic() - t0
    cams = ''
    if a.scenario.endswith('.sumocfg'):
        cams = (f' --arg cameras_file={a.cameras_file}' if a.cameras_file else
                f' --arg auto_cameras={a.auto_cameras}')
        if a.placement != 'degree':
            cams += f' --arg camera_placement={a.placement}'
    print(f'[make_model] done in {total:.0f} s ({t1 - t0:.0f} s days, {time.monotonic() - t1:.0f}'
          f' s training): {out}\n[make_model] run the graph with it:\n  ./ttcx demo --arg '
          f'scenario={a.scenario}{cams} --arg model={out.resolve()}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
