#!/usr/bin/env python3
"""Benchmarks of the dashboard (docs/dashboard.md): its CPU on a Flatbush day, how soon the page
draws a fused state, how large a network still draws, and the screenshot of a real run.

    ./ttcx run python scripts/bench_dashboard.py day [--minutes 1440] [--screenshot PNG]
    ./ttcx run python scripts/bench_dashboard.py grid --n 10 20 30
    ./ttcx run python scripts/bench_dashboard.py scenario sumo-scenarios/bologna/acosta/run.sumocfg

``day``: graphs/flatbush.yaml in lockstep (the demo's settings; the route planner's trip 12 -> 8
on, so the page shows a route) with a headless Chromium page open on the dashboard the whole
time. CPU: the dashboard process's user + system time (/proc/<pid>/stat) over the wall time from
the page's first drawing to the end of the day, as a share of one core. Page delay: for every
fused state the page drew, the browser's Date.now() when it drew it minus the wall time this
process's DDS subscriber heard that state (same machine, same clock); median and p95 (the page
draws at most one push per ``push_period_s``, so it skips steps when the day runs faster).

``grid``: an N x N grid from ttcx_sim_bridge.grid, served by the pure server, opened in the
browser: links drawn, the time to draw the network, the time to apply one state to it.

``scenario``: the same for a real SUMO scenario's network, loaded by the bridge's own loader
(``load_scenario``, what ``scenario:=...sumocfg`` does; ``--auto-cameras`` as the graph's
``auto_cameras``), and the ``--grid`` sizes in the same run, each opened ``--repeat`` times
(medians), then the load average; ``--baseline-web DIR`` draws each also with an older page
(alternating, same run).
"""

import argparse
import json
import os
from pathlib import Path
import re
import statistics
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def day(args) -> int:
    from ttcx_bringup.harness import graph_env, start_graph, Watcher
    from ttcx_dashboard.browser import Browser
    env = graph_env()
    run_dir = Path(tempfile.mkdtemp(prefix='bench-dashboard-'))
    w = Watcher(int(env['ROS_DOMAIN_ID']), 'bench_dashboard')
    begin = args.begin_min
    graph = start_graph(ROOT / 'graphs/flatbush.yaml', [
        '--arg', f'begin_min={begin}', '--arg', f'end_min={begin + args.minutes}',
        '--arg', 'origin=12', '--arg', 'destination=8', '--seed', str(args.seed)], run_dir, env)
    browser = None
    try:
        line = graph.output.wait_for('live view: http', timeout=300)
        url = re.search(r'live view: (http://\S+)', line).group(1)
        pid = None
        while pid is None:
            hit = graph.pid_of('dashboard')
            pid = hit and hit[1]
            time.sleep(0.1)
        browser = Browser()
        browser.open(url)
        browser.wait_for('window.ttcx.drawnLinks', 300)
        browser.wait_for('Object.keys(window.ttcx.rendered).length', 600)
        t0, c0 = time.monotonic(), cpu_s(pid)
        t1, c1 = t0, c0
        shot_step = int(args.shot_at * args.minutes)
        shot = None
        while graph.alive():
            try:
                c1, t1 = cpu_s(pid), time.monotonic()
            except (FileNotFoundError, ProcessLookupError):
                break
            if args.screenshot and shot is None and w.step() >= shot_step:
                shot = browser.screenshot(args.screenshot)
                print(f'screenshot of step {w.step()}: {shot}', flush=True)
            time.sleep(0.25)
        rendered = {int(k): v / 1000.0 for k, v in browser.evaluate(
            'window.ttcx.rendered').items()}
        code = graph.wait(120)
    finally:
        if browser is not None:
            browser.close()
        graph.stop()
    offset = time.time() - time.monotonic()
    with w.lock:
        heard = {}
        for t, s in w.fused:
            heard.setdefault(int(s), t + offset)
    w.close()
    delays = sorted(rendered[s] - heard[s] for s in rendered if s in heard)
    out = {
        'minutes': args.minutes, 'exit_code': code, 'wall_s': round(t1 - t0, 1),
        'dashboard_cpu_s': round(c1 - c0, 2),
        'dashboard_cpu_share_of_a_core': round((c1 - c0) / max(1e-9, t1 - t0), 4),
        'fused_states_heard': len(heard), 'fused_states_drawn': len(rendered),
        'steps_per_wall_s': round(len(heard) / max(1e-9, t1 - t0), 2),
        'dashboard_cpu_ms_per_step': round(1000 * (c1 - c0) / max(1, len(heard)), 2),
        'page_delay_ms_median': round(1000 * statistics.median(delays), 1) if delays else None,
        'page_delay_ms_p95': round(1000 * delays[int(0.95 * (len(delays) - 1))], 1)
        if delays else None,
        'page_delay_ms_max': round(1000 * delays[-1], 1) if delays else None,
    }
    print(json.dumps(out, indent=1))
    return 0 if code == 0 else 1


def draw(b, net, label: str, web: Path = None) -> dict:
    """Serve one network by the pure server, open it in the browser ``b``: links drawn, the
    time to draw the network, the median time to apply one state to it (5 states). ``web``: serve
    the page from this folder instead (another version of ``ttcx_dashboard/web``)."""
    from ttcx_dashboard import server
    from ttcx_dashboard.server import DashboardServer
    from ttcx_dashboard.state import DashboardState
    shipped, server.WEB = server.WEB, Path(web) if web else server.WEB
    try:
        return _draw(b, net, label, DashboardServer, DashboardState)
    finally:
        server.WEB = shipped


def _draw(b, net, label, DashboardServer, DashboardState) -> dict:
    st = DashboardState()
    st.set_network(net)
    k = len(net.links)
    srv = DashboardServer(st, port=0, push_period_s=0.05).start()
    try:
        t = time.monotonic()
        b.open(srv.url)
        b.wait_for('window.ttcx.drawnLinks', 300)
        loaded = time.monotonic() - t
        draw_ms = b.evaluate('window.ttcx.drawMs')
        times = []
        for step in range(5):
            st.on_fused(step, [float((i * 37 + step) % 3000) for i in range(k)],
                        [5.0] * k, [(i + step) % 4 for i in range(k)], False)
            t = time.time()
            drawn = b.wait_for(f'window.ttcx.rendered[{step}]', 120) / 1000.0
            times.append(1000 * (drawn - t))
        row = {'network': label, 'nodes': len(net.nodes), 'links': k,
               'cameras': len(net.cameras), 'coordinates': st.network()['coordinates'],
               'drawn': b.evaluate('window.ttcx.drawnLinks'),
               'page_load_to_drawn_s': round(loaded, 2),
               'network_draw_ms': round(draw_ms, 1),
               'state_push_to_drawn_ms_median': round(statistics.median(times), 1)}
        print(json.dumps(row), flush=True)
        return row
    finally:
        srv.stop()


def grid_net(n: int, tmp: Path):
    from ttcx_sim_bridge.grid import make_grid
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    folder = tmp / f'grid{n}'
    cfg = make_grid(n, folder, end_s=120.0, period=10.0)
    return network_from_sumocfg(cfg, cameras_file=folder / 'cameras.yaml')


def grid(args) -> int:
    from ttcx_dashboard.browser import Browser
    rows = []
    with tempfile.TemporaryDirectory() as tmp, Browser() as b:
        for n in args.n:
            rows.append(dict(draw(b, grid_net(n, Path(tmp)), f'grid {n}x{n}'), n=n))
    return 0 if all(r['drawn'] == r['links'] for r in rows) else 1


def scenario(args) -> int:
    """Real SUMO scenarios, loaded by the bridge's own loader (``scenario=...sumocfg``), drawn
    beside N x N grids in the same run."""
    from ttcx_dashboard.browser import Browser
    from ttcx_sim_bridge.sumo_import import load_scenario
    from ttcx_core.network import NetworkError
    nets = []
    for cfg in args.sumocfg:
        if not cfg.endswith('.sumocfg') or not Path(cfg).is_file():
            print(f'bench_dashboard: {cfg}: not a .sumocfg file (docs/dashboard.md says how to '
                  'get the Bologna scenario)', file=sys.stderr)
            return 2
        try:
            net, _, _ = load_scenario(cfg, auto_cameras=args.auto_cameras)
        except NetworkError as e:
            print(f'bench_dashboard: {cfg}: {e}', file=sys.stderr)
            return 2
        nets.append((net, cfg))
    rows = []
    with tempfile.TemporaryDirectory() as tmp, Browser() as b:
        nets += [(grid_net(n, Path(tmp)), f'grid {n}x{n}') for n in args.grid]
        pages = [('shipped', None)] + ([('baseline', args.baseline_web)]
                                       if args.baseline_web else [])
        for net, label in nets:
            runs = {page: [] for page, _ in pages}
            for _ in range(args.repeat):  # alternating, so both pages see the same load
                for page, web in pages:
                    runs[page].append(draw(b, net, label, web))
            for page, _ in pages:
                rs = runs[page]
                row = dict(rs[-1], page=page, repeats=args.repeat,
                           drawn=min(r['drawn'] for r in rs))
                for k in ('page_load_to_drawn_s', 'network_draw_ms',
                          'state_push_to_drawn_ms_median'):
                    row[k] = statistics.median(r[k] for r in rs)
                rows.append(row)
    print('medians of', args.repeat, 'page loads each:')
    for row in rows:
        print(json.dumps(row), flush=True)
    print(json.dumps({'load_average': os.getloadavg()}), flush=True)
    return 0 if all(r['drawn'] == r['links'] for r in rows) else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='what', required=True)
    d = sub.add_parser('day', help='CPU and page delay on a Flatbush day')
    d.add_argument('--minutes', type=float, default=1440.0)
    d.add_argument('--begin-min', type=float, default=0.0)
    d.add_argument('--seed', type=int, default=0)
    d.add_argument('--screenshot', type=Path, help='PNG of the page at --shot-at of the run')
    d.add_argument('--shot-at', type=float, default=0.6, help='share of the run [0-1]')
    g = sub.add_parser('grid', help='N x N grids drawn')
    g.add_argument('--n', type=int, nargs='+', default=[10])
    c = sub.add_parser('scenario', help="real SUMO scenarios' networks drawn (beside grids)")
    c.add_argument('sumocfg', nargs='+', help='a .sumocfg (e.g. bologna/acosta/run.sumocfg)')
    c.add_argument('--auto-cameras', type=int, default=12,
                   help="cameras placed as the bridge's auto_cameras does (default 12)")
    c.add_argument('--grid', type=int, nargs='*', default=[10],
                   help='N x N grids drawn in the same run (default 10)')
    c.add_argument('--repeat', type=int, default=3,
                   help='page loads per network; the medians are reported (default 3)')
    c.add_argument('--baseline-web', type=Path,
                   help='also serve the page from this folder (an older ttcx_dashboard/web), '
                        'alternating with the shipped one: an A/B in the same run')
    a = ap.parse_args(argv)
    return {'day': day, 'grid': grid, 'scenario': scenario}[a.what](a)


if __name__ == '__main__':
    sys.exit(main())
