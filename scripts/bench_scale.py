"""Scale benchmark: the whole graph (bridge, predictor, monitor, route planner, one controller per
camera) in lockstep on the grid generator's 10 x 10 grid and on a real city scenario, with 6, 25
and 100 cameras, one process per camera and grouped (``--group controller[:N]``).

    ./ttcx run nice python scripts/bench_scale.py --real /path/to/city/run.sumocfg \
        [--cameras 6,25,100] [--minutes 10] [--modes separate,grouped] [--hour-check]

Per run: wall seconds per simulated hour (the bridge's wall time over its steps, scaled to 60
steps; ``--minutes`` steps are run), the observation -> all-tilts latency p50/p99 the bridge
measures, memory (PSS, sampled every second from /proc: the largest process and the largest
total of the graph's processes) and the process count. Persistence forecaster (no trained model
exists for these networks), PiCOL controllers, the PATIENT lockstep options (a slow step delays
the run instead of changing it). A camera count above the scenario's camera-capable junctions
is capped there (said in the output). ``--hour-check``: also one full simulated hour of the
grid with the largest camera count, grouped (the goal: <= 5 min wall, <= 8 GiB).

Writes runs/bench-scale.json and the plot docs/images/bench_scale.png.
"""

import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import threading
import time

ROOT = Path(__file__).resolve().parent.parent
PATIENT = ['--set', 'sumo_bridge.lockstep_timeout_s=120.0',
           '--set', 'controller_*.peer_timeout_s=120.0',
           '--set', 'predictor.step_timeout_s=120.0']


def descendants(pid: int):
    kids = {}
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += kids.get(p, [])
    return out


def pss_kib(pid: int) -> int:
    try:
        for line in Path(f'/proc/{pid}/smaps_rollup').read_text().splitlines():
            if line.startswith('Pss:'):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def name_of(pid: int) -> str:
    try:
        args = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return '?'
    for a in args:
        if a.startswith(b'__node:='):
            return a.decode()[8:]
        if a.endswith(b'.members.yaml'):
            return Path(a.decode()).name.replace('.members.yaml', '')
    return Path(args[1].decode()).name if len(args) > 1 and args[1] else '?'


class MemorySampler:
    def __init__(self, pid: int):
        self.pid, self.stop = pid, False
        self.max_total, self.max_proc, self.max_procs = 0, {}, 0
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop:
            pids = descendants(self.pid)
            total = 0
            for p in pids:
                k = pss_kib(p)
                total += k
                n = name_of(p)
                self.max_proc[n] = max(self.max_proc.get(n, 0), k)
            self.max_total = max(self.max_total, total)
            self.max_procs = max(self.max_procs, len(pids) - 1)  # the launcher's children
            time.sleep(1.0)

    def close(self):
        self.stop = True
        self.thread.join(3)


def camera_capacity(cfg: Path) -> int:
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    net = network_from_sumocfg(cfg)
    return sum(1 for n in net.nodes if n.kind == 'intersection')


def run_graph(cfg: Path, cameras: int, minutes: float, mode: str, group_size: int,
              group_executor: str = 'events'):
    with tempfile.TemporaryDirectory(prefix='ttcx-scale-') as tmp:
        cmd = [sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
               str(ROOT / 'graphs/flatbush.yaml'), '--arg', f'scenario={cfg}',
               '--arg', f'auto_cameras={cameras}', '--arg', 'begin_min=0.0',
               '--arg', f'end_min={minutes}', '--arg', 'model=', '--arg', 'warmup_steps=2',
               '--sigint-timeout', '60', '--log-dir', tmp] + PATIENT
        if mode == 'grouped':
            cmd += ['--group', f'controller:{group_size}' if group_size else 'controller',
                    '--group-executor', group_executor]
        t0 = time.monotonic()
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        mem = MemorySampler(p.pid)
        out, _ = p.communicate(timeout=7200)
        wall = time.monotonic() - t0
        mem.close()
    m = re.search(r'done: (\d+) steps in ([\d.]+) s wall.*lockstep timeouts (\d+)', out)
    lat = re.search(r'done: .*latency p50 ([\d.]+) ms, p95 ([\d.]+) ms, p99 ([\d.]+) ms', out)
    if p.returncode != 0 or not m:
        log = Path(tempfile.gettempdir()) / f'ttcx-scale-failed-{cameras}-{mode}.log'
        log.write_text(out)
        raise RuntimeError(f'run failed ({p.returncode}; whole output in {log}): '
                           f'{" ".join(cmd)}\n{out[-4000:]}')
    steps, bridge_wall = int(m.group(1)), float(m.group(2))
    top = max(mem.max_proc.items(), key=lambda kv: kv[1])
    ctrl = [v for k, v in mem.max_proc.items() if k.startswith('controller_')]
    return {'cameras': cameras, 'mode': mode, 'steps': steps, 'bridge_wall_s': bridge_wall,
            'launch_to_exit_s': round(wall, 1),
            'wall_per_sim_hour_s': round(bridge_wall / steps * 60.0, 1),
            'lockstep_timeouts': int(m.group(3)),
            # none when no step had every camera's decision in time (lockstep timeouts)
            'latency_ms': {'p50': float(lat.group(1)), 'p95': float(lat.group(2)),
                           'p99': float(lat.group(3))} if lat else None,
            'processes': mem.max_procs,
            'memory_total_mib': round(mem.max_total / 1024, 1),
            'memory_largest_process': {'name': top[0], 'mib': round(top[1] / 1024, 1)},
            'memory_per_controller_process_mib': round(max(ctrl) / 1024, 1) if ctrl else None,
            'load_avg_1min_at_end': round(os.getloadavg()[0], 2)}


def plot(results, path: Path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    for (scen, mode), rows in sorted(group_rows(results).items()):
        rows = sorted(rows, key=lambda r: r['cameras'])
        x = [r['cameras'] for r in rows]
        style = '-o' if mode == 'separate' else '--s'
        label = f'{scen}, {mode}'
        ax[0].plot(x, [r['wall_per_sim_hour_s'] for r in rows], style, label=label)
        ax[1].plot(x, [r['latency_ms']['p99'] if r['latency_ms'] else float('nan')
                       for r in rows], style, label=label)
        ax[2].plot(x, [r['memory_total_mib'] / 1024 for r in rows], style, label=label)
    for a, title in zip(ax, ('wall s per simulated hour', 'observation -> all tilts p99 [ms]',
                             'memory, all processes (PSS) [GiB]')):
        a.set_xlabel('cameras')
        a.set_title(title)
        a.grid(alpha=0.3)
    ax[0].axhline(300, color='grey', lw=0.8, ls=':')
    ax[2].axhline(8, color='grey', lw=0.8, ls=':')
    ax[0].legend(fontsize=8)
    fig.suptitle('TTC-X graph in lockstep: cost against cameras (scripts/bench_scale.py)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def group_rows(results):
    out = {}
    for r in results['runs']:
        out.setdefault((r['scenario'], r['mode']), []).append(r)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--real', type=Path, help="a real city's .sumocfg (see docs/testing.md)")
    ap.add_argument('--cameras', default='6,25,100')
    ap.add_argument('--modes', default='separate,grouped')
    ap.add_argument('--minutes', type=float, default=10.0, help='simulated minutes per run')
    ap.add_argument('--group-executor', choices=('events', 'single'), default='events',
                    help="grouped runs: the launcher's --group-executor")
    ap.add_argument('--group-size', type=int, default=0,
                    help='grouped: cameras per process (0 = all in one)')
    ap.add_argument('--max-separate', type=int, default=100,
                    help='separate mode only up to this many cameras (memory of a shared host)')
    ap.add_argument('--hour-check', action='store_true')
    ap.add_argument('--out', type=Path, default=ROOT / 'runs/bench-scale.json')
    ap.add_argument('--plot', type=Path, default=ROOT / 'docs/images/bench_scale.png')
    a = ap.parse_args(argv)
    from ttcx_sim_bridge.grid import make_grid
    work = Path(tempfile.mkdtemp(prefix='ttcx-scale-scen-'))
    scenarios = {'grid10': make_grid(10, work / 'grid10', period=2.0, end_s=4000.0)}
    if a.real:
        scenarios[a.real.parent.name or 'real'] = a.real.resolve()
    counts = [int(c) for c in a.cameras.split(',')]
    results = {'host': {'cpus': os.cpu_count(), 'load_avg_at_start': os.getloadavg()},
               'minutes': a.minutes, 'runs': []}
    for scen, cfg in scenarios.items():
        cap = camera_capacity(cfg)
        for n in counts:
            k = min(n, cap)
            if k < n:
                print(f'{scen}: {n} cameras asked, {cap} junctions can hold one: {k}',
                      flush=True)
            for mode in a.modes.split(','):
                if mode == 'separate' and k > a.max_separate:
                    print(f'{scen} {k} cameras separate: skipped (--max-separate)', flush=True)
                    continue
                r = dict(run_graph(cfg, k, a.minutes, mode, a.group_size,
                                   a.group_executor), scenario=scen,
                         asked=n, group_executor=a.group_executor)
                results['runs'].append(r)
                print(json.dumps(r), flush=True)
                a.out.parent.mkdir(parents=True, exist_ok=True)
                a.out.write_text(json.dumps(results, indent=1))
    if a.hour_check:
        k = min(max(counts), camera_capacity(scenarios['grid10']))
        r = dict(run_graph(scenarios['grid10'], k, 60.0, 'grouped', a.group_size,
                           a.group_executor),
                 scenario='grid10', asked=max(counts), hour_check=True)
        results['hour_check'] = r
        print(json.dumps(r), flush=True)
    results['host']['load_avg_at_end'] = os.getloadavg()
    a.out.write_text(json.dumps(results, indent=1))
    plot(results, a.plot)
    print(f'wrote {a.out} and {a.plot}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
