#!/usr/bin/env python3
"""Fault drill: kill -9 the graph's nodes one at a time during a lockstep Flatbush run and
measure how the graph recovers.

It starts ``graphs/flatbush.yaml --respawn`` on a free ROS_DOMAIN_ID and watches the run from a
watcher node in this process (both from the graph harness ``ttcx_bringup.harness``: ground truth,
fused states, camera actions, routes, the ROS graph) and, once the run has reached a kill's step,
SIGKILLs that node's process (its pid from the launcher's ``started NAME (pid N)`` line). The
next kill waits until the previous node is back and ``--gap-steps`` more steps went by.

The drill never races the run: the bridge runs with ``lockstep_hold`` and the drill holds it
(``/ttcx/lockstep_hold``) before the step after a kill's step, and after a kill before the step
``--gap-steps`` later, until the killed node is back and the next kill is done; after the last
kill's node is back it lets the run go to its end. So a kill happens exactly at its step and the
run cannot end before every kill was made and recovered, however slow the machine. A stall of
the bridge while it is held counts into "bridge stalled" (never more than until the node was
back); held time is never a lockstep timeout.

Per kill it measures: the wall time from the kill to the launcher's respawn, to the node's first
log line, to its node name in the ROS graph and to its first publication (predictor: a fused
state; controller: its camera's action; route planner: a route; the monitor publishes nothing);
the steps the bridge made meanwhile and how long it stalled; the bridge's lockstep timeouts
(steps where the camera kept its orientation); a controller's resumed step (its log line) and
decisions taken twice for one step; fused states published twice for one step. After the run:
the steps, fused states and camera orientations that the monitor's ``trace.npz`` lacks.

The bridge owns the simulation (libsumo runs inside its process); killed (``--nodes
...,sumo_bridge``) it is respawned and resumes its newest snapshot: the drill measures the time
to its ``resumed from step S`` line and to the first new step, the steps re-simulated (S to the
kill's step) and checks that the day still completes with every step in the monitor's trace.

``--graph onvif`` drills the real-camera graph instead (``graphs/onvif.yaml``: network server,
ONVIF adapter, one controller per camera on a wall-clock timer) against local ONVIF PTZ cameras
(``ttcx_onvif.sim_endpoint``: real SOAP over loopback, one per Flatbush camera): no simulator
and no lockstep, so kills are spaced by ``--gap-s`` wall seconds after the previous node is back.
For the adapter it measures the time to its first camera state, to the first preset move it
sends, and to every camera ready again, and checks that it sent each camera back to the
orientation last commanded before the kill (its ``state_file``), not to the initial one.

Writes ``drill.json`` and ``drill.md`` (one table row per kill) into ``--out``. Exit status 0
when every step was done and every killed node came back; 1 otherwise.

    ./ttcx run python scripts/fault_drill.py --minutes 60 --nodes predictor,controller_3,monitor
    ./ttcx run python scripts/fault_drill.py --graph onvif --nodes onvif_adapter,controller_2
"""

import argparse
import json
import os
from pathlib import Path
import re
import signal
import sys
import time

ROOT = Path(__file__).resolve().parents[1]

VISION = 1  # CameraObservation.SOURCE_VISION
DEFAULT_NODES = 'predictor,controller_3,route_planner,monitor'
DEFAULT_ONVIF_NODES = 'onvif_adapter,controller_2'
ONVIF_PASSWORD_ENV = 'TTCX_DRILL_ONVIF_PASSWORD'


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--graph', choices=('flatbush', 'onvif'), default='flatbush',
                    help='flatbush: the simulated graph in lockstep; onvif: the real-camera '
                         'graph against local ONVIF cameras (see above)')
    ap.add_argument('--gap-s', type=float, default=3.0,
                    help='onvif: wall seconds after a node is back before the next kill')
    ap.add_argument('--minutes', type=float, default=60.0, help='simulated minutes (steps)')
    ap.add_argument('--begin-min', type=float, default=420.0, help='start, minutes after '
                                                                   'midnight (default 7:00)')
    ap.add_argument('--nodes', default=None,
                    help=f'nodes to kill, in order (flatbush: {DEFAULT_NODES}; onvif: '
                         f'{DEFAULT_ONVIF_NODES})')
    ap.add_argument('--first-kill-step', type=int, default=8)
    ap.add_argument('--gap-steps', type=int, default=5,
                    help='steps after a node is back before the next kill')
    ap.add_argument('--policy', default='picol')
    ap.add_argument('--model', default='', help='predictor model ("" = persistence)')
    ap.add_argument('--num-cameras', type=int, default=6)
    ap.add_argument('--vision', default='',
                    help='cameras seen through video by a detector node (graph arg vision, e.g. '
                         '"1"); their detectors can then be killed (--nodes detector_1)')
    ap.add_argument('--lockstep-timeout', type=float, default=None,
                    help="bridge lockstep_timeout_s (default: the graph's, 5 s)")
    ap.add_argument('--snapshot-every', type=int, default=None,
                    help="bridge snapshot_every (default: the bridge's, 30 steps)")
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', type=Path, help='run folder (default runs/fault-drill-<time>)')
    ap.add_argument('--timeout', type=float, default=900.0, help='wall seconds for the whole run')
    ap.add_argument('--back-timeout', type=float, default=90.0,
                    help='wall seconds a killed node gets to come back')
    return ap.parse_args(argv)


def wait_until(cond, timeout: float, poll: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(poll)
    return None


def first_output(obs, name: str, t0: float):
    """Wall time of the node's first publication after ``t0`` (None: none yet or none to
    watch)."""
    with obs.lock:
        if name == 'predictor':
            ts = [t for t, _ in obs.fused if t > t0]
        elif name.startswith('controller_'):
            cam = name[len('controller_'):]
            ts = [t for t, c, _, _, pub in obs.actions if c == cam and pub > t0]
        elif name.startswith('detector_'):  # its camera's first observation counted in frames
            cam = name[len('detector_'):]
            ts = [t for t, c, _, src in obs.observations if c == cam and t > t0 and src == VISION]
        elif name == 'sumo_bridge':  # a step after the kill's: the resumed twin goes on
            ts = [t for s, t in obs.truth.items() if t > t0]
        else:
            return None
    return min(ts) if ts else None


def watches_output(name: str) -> bool:
    return name in ('predictor', 'sumo_bridge') or name.startswith(('controller_', 'detector_'))


def kill_one(args, obs, graph, name: str, at_step: int) -> dict:
    """Kill ``name`` once step ``at_step`` was heard (``obs``: the harness's Watcher, ``graph``:
    its GraphProcess) and measure its way back."""
    out = graph.output
    obs.wait_step(at_step, args.timeout, alive=graph.alive)
    hit = graph.pid_of(name)
    row = {'node': name, 'kill_step': obs.step()}
    if not graph.alive():
        row['error'] = f'the run ended before step {at_step}'
        return row
    if hit is None:
        row['error'] = 'no pid (node not started?)'
        return row
    t_pid, pid = hit
    t0 = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    row['pid'] = pid
    row['_t0'] = t0
    # the run goes on while the node is away, but not past the earliest next kill
    obs.hold_before(row['kill_step'] + args.gap_steps + 1)
    spawned = wait_until(lambda: graph.pid_of(name, after=t0), args.back_timeout)
    if spawned is None:
        row['error'] = 'not respawned'
        return row
    t_spawn, new_pid = spawned
    row['respawned_s'] = round(t_spawn - t0, 2)
    log = wait_until(lambda: out.first(rf'^\[{name}\] ', after=t_spawn), args.back_timeout)
    row['first_log_s'] = round(log[0] - t0, 2) if log else None
    seen = wait_until(lambda: obs.in_graph(name) and time.monotonic(), args.back_timeout, 0.2)
    row['in_graph_s'] = round(seen - t0, 2) if seen else None
    if name.startswith('detector_'):  # its first frame fed to the counter: working again
        # (its first observation follows when that step's frames end)
        hit = wait_until(lambda: out.first(rf'^\[{name}\] .*: counting from the frame at',
                                           after=t_spawn), args.back_timeout)
        row['counting_s'] = round(hit[0] - t0, 2) if hit else None
    if watches_output(name):
        pub = wait_until(lambda: first_output(obs, name, t_spawn), args.back_timeout)
        row['first_output_s'] = round(pub - t0, 2) if pub else None
    row['back_step'] = obs.step()
    if name.startswith('controller_'):
        res = wait_until(lambda: out.first(rf'^\[{name}\] .*resumed the policy from '
                                           r'\S+ at step (\d+)', after=t_spawn), 5.0)
        row['resumed_at_step'] = int(res[1].group(1)) if res else None
    if name == 'sumo_bridge':
        res = wait_until(lambda: out.first(r'^\[sumo_bridge\] .*resumed from step (\d+) ',
                                           after=t_spawn), 5.0)
        row['resumed_s'] = round(res[0] - t0, 2) if res else None
        row['resumed_from_step'] = int(res[1].group(1)) if res else None
        row['resimulated_steps'] = row['kill_step'] - row['resumed_from_step'] + 1 \
            if res else None
    row['_t_spawn'] = t_spawn
    return row


def analyse(args, obs, out, rows: list, run_dir: Path, code: int):
    import numpy as np
    with obs.lock:
        truth = dict(obs.truth)
        fused = list(obs.fused)
        actions = list(obs.actions)
        forecasts = list(obs.forecasts)
    steps = sorted(truth)
    timeouts = [(t, int(m.group(1)), m.group(2)) for t, m in
                out.all(r'^\[sumo_bridge\] .*step (\d+): no decision from cameras (\[[^\]]*\])')]
    peer_waits = out.all(r'^\[controller_\w+\] .*no action from cameras .* within '
                         r'peer_timeout_s')
    ends = [r.get('_t0') or float('inf') for r in rows[1:]] + [float('inf')]
    for row, t_end in zip(rows, ends):
        t0, t_spawn = row.pop('_t0', None), row.pop('_t_spawn', None)
        if t0 is None or t_spawn is None:
            continue
        window = [s for s in steps if t0 <= truth[s] < t_end]
        gaps = np.diff([t0] + [truth[s] for s in window]) if window else np.array([])
        row['stall_s'] = round(float(gaps.max()), 2) if gaps.size else None
        back = max(row.get(k) or 0.0 for k in ('in_graph_s', 'first_output_s'))
        row['back_s'] = back
        row['steps_until_back'] = sum(1 for s in window if truth[s] <= t0 + back)
        row['lockstep_timeouts'] = sum(1 for t, _, _ in timeouts if t0 <= t < t_end)
        row['timeout_steps'] = [s for t, s, _ in timeouts if t0 <= t < t_end]
        # controllers that decided a step with a peer's action missing (its last known taken)
        row['peer_timeouts'] = sum(1 for t, _ in peer_waits if t0 <= t < t_end)
        name = row['node']
        if name.startswith('controller_'):
            cam = name[len('controller_'):]
            # the old instance published before it was killed, the new one after: told apart
            # by their publication time (the old one's last actions may arrive after the new
            # one is started on a busy machine)
            old = {s: k for _, c, s, k, pub in actions if c == cam and pub < t0}
            new = [(s, k) for _, c, s, k, pub in actions if c == cam and pub >= t0]
            row['last_decided_step'] = last = max(old) if old else None
            row['repeated_actions'] = sum(1 for s, k in new if old.get(s) == k)
            row['conflicting_actions'] = sum(1 for s, k in new if s in old and old[s] != k)
            row['decided_twice'] = len(new) - len({s for s, _ in new})
            resumed = row.get('resumed_at_step')
            # killed after saving a decision but before it was heard: the new instance sends
            # that saved decision (step resumed - 1) again
            row['resent_unsent_step'] = resumed is not None and last is not None and \
                resumed == last + 2 and any(s == resumed - 1 for s, _ in new)
            row['resumed_ok'] = resumed is not None and last is not None and (
                resumed == last + 1 or row['resent_unsent_step'])
        if name == 'predictor':
            before = {s for t, s in fused if t < t0}
            after = [s for t, s in fused if t0 <= t < t_end]
            row['fused_republished'] = len(set(after) & before)
            # forecasts for steps after the kill that the respawned predictor made in warm-up
            # (its history is what the observations' replay still held)
            was_warm = any(not w for t, s, w in forecasts if t < t0)
            row['forecasts_in_warmup_after'] = sum(
                1 for t, s, w in forecasts if t0 <= t < t_end and s >= row['kill_step'] and w) \
                if was_warm else None
    summary = {}
    trace_file = run_dir / 'trace.npz'
    if trace_file.is_file():
        tr = np.load(trace_file)
        have = set(int(s) for s in tr['steps'])
        last = max(steps) if steps else -1
        summary['monitor_steps'] = len(have)
        summary['monitor_missing_steps'] = sorted(set(range(last + 1)) - have)
        summary['monitor_missing_orientations'] = {
            k[len('orientation_'):]: int((tr[k] < 0).sum()) for k in tr.files
            if k.startswith('orientation_')}
    else:
        summary['monitor_steps'] = None
    bridge_done = out.all(r'^\[sumo_bridge\] .*done: (\d+) steps.*lockstep timeouts (\d+), '
                          r'rejected tilts (\d+)')
    expected = int(round(args.minutes))
    summary.update({
        'launcher_exit': code, 'expected_steps': expected, 'steps_seen': len(steps),
        'bridge_finished': bool(bridge_done),
        'bridge_lockstep_timeouts': int(bridge_done[-1][1].group(2)) if bridge_done else None,
        'bridge_rejected_tilts': int(bridge_done[-1][1].group(3)) if bridge_done else None,
        'stop': [m.group(1) for _, m in out.all(r'\[ttcx_launch\] stopped: (.*)')],
        # nodes the launcher saw die during the run (each killed one once; anything else is a
        # crash the drill did not cause), and nodes that did not stop cleanly at shutdown
        'died': [m.group(1) for _, m in out.all(r'\[ttcx_launch\] (?:ERROR: )?(\w+) died '
                                                 r'unexpectedly')],
        'unclean_teardown': [m.group(1) for _, m in out.all(
            r'\[ttcx_launch\] ERROR: (\w+) did not shut down cleanly')]})
    return summary


def markdown(args, rows, summary, command: str) -> str:
    cols = [('node', 'killed'), ('kill_step', 'at step'), ('respawned_s', 'respawn [s]'),
            ('first_log_s', 'first log [s]'), ('in_graph_s', 'in graph [s]'),
            ('first_output_s', 'first output [s]'), ('stall_s', 'bridge stalled [s]'),
            ('steps_until_back', 'steps until back'),
            ('lockstep_timeouts', 'lockstep timeouts'), ('lost', 'lost / notes')]
    lines = [f'`{command}`', '',
             '| ' + ' | '.join(c[1] for c in cols) + ' |',
             '|' + '---|' * len(cols)]
    for r in rows:
        notes = []
        if 'resumed_at_step' in r:
            notes.append(f"resumed its policy at step {r['resumed_at_step']}"
                         + (' (= last decision + 1)' if r.get('resumed_ok') else ' (NOT '
                            f"last decision + 1 = {(r.get('last_decided_step') or 0) + 1})"))
            if r.get('resent_unsent_step'):
                notes.append(f"its decision for step {r['resumed_at_step'] - 1} was saved but "
                             'not heard before the kill: sent by the new instance')
            notes.append(f"re-sent its last decision {r.get('repeated_actions', 0)}x, "
                         f"{r.get('conflicting_actions', 0) + r.get('decided_twice', 0)} step(s)"
                         ' decided twice')
        if 'fused_republished' in r:
            notes.append(f"{r['fused_republished']} old step(s) re-fused from the replay")
            if r.get('forecasts_in_warmup_after'):
                notes.append(f"{r['forecasts_in_warmup_after']} forecast(s) in warm-up again "
                             '(history lost)')
        if r.get('counting_s') is not None:
            notes.append(f"counting frames again after {r['counting_s']} s")
        if r.get('peer_timeouts'):
            notes.append(f"{r['peer_timeouts']} controller decision(s) took a peer's last known "
                         'orientation (peer_timeout_s)')
        if r.get('timeout_steps'):
            notes.append(f"cameras kept their orientation at steps {r['timeout_steps']}")
        if r['node'] == 'sumo_bridge':
            notes.append(f"resumed from step {r.get('resumed_from_step')} after "
                         f"{r.get('resumed_s')} s; {r.get('resimulated_steps')} step(s) "
                         're-simulated (published before the kill: sent again, the first kept)')
        if r.get('error'):
            notes.append(f"ERROR: {r['error']}")
        r = dict(r, lost='; '.join(notes))
        lines.append('| ' + ' | '.join('' if r.get(k) is None else str(r.get(k))
                                       for k, _ in cols) + ' |')
    miss = summary.get('monitor_missing_steps')
    lines += ['', f"Run: {summary['steps_seen']} of {summary['expected_steps']} steps seen; "
              f"bridge finished: {summary['bridge_finished']}, lockstep timeouts "
              f"{summary['bridge_lockstep_timeouts']}, rejected tilts "
              f"{summary['bridge_rejected_tilts']}; monitor trace: {summary.get('monitor_steps')}"
              f" steps, missing {len(miss) if miss is not None else '?'}"
              f" ({miss if miss else 'none'}), camera orientations missing per camera "
              f"{summary.get('monitor_missing_orientations')}.", '']
    return '\n'.join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    from ttcx_bringup.harness import graph_env, start_graph, Watcher
    run_dir = (args.out or ROOT / 'runs' / time.strftime('fault-drill-%Y%m%d-%H%M%S')).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    env = graph_env()
    default = DEFAULT_ONVIF_NODES if args.graph == 'onvif' else DEFAULT_NODES
    nodes = [n.strip() for n in (args.nodes or default).split(',') if n.strip()]
    if args.graph == 'onvif':
        return onvif_drill(args, nodes, run_dir, env, argv)
    options = ['--respawn', '--num-cameras', str(args.num_cameras), '--seed', str(args.seed),
               '--arg', f'begin_min={args.begin_min}',
               '--arg', f'end_min={args.begin_min + args.minutes}',
               '--arg', f'model={args.model}', '--arg', f'policy={args.policy}',
               '--arg', f'vision={args.vision}',
               # the bridge starts once the monitor and this drill's watcher both hear the truth
               '--set', 'sumo_bridge.min_truth_subscribers=2',
               # the drill holds the bridge at its kill steps (see the module docstring)
               '--set', 'sumo_bridge.lockstep_hold=true']
    if args.snapshot_every is not None:
        options += ['--set', f'sumo_bridge.snapshot_every={int(args.snapshot_every)}']
    if args.lockstep_timeout is not None:
        options += ['--set', f'sumo_bridge.lockstep_timeout_s={float(args.lockstep_timeout)}']
    print(f'[fault_drill] graphs/flatbush.yaml {" ".join(options)} (domain '
          f'{env["ROS_DOMAIN_ID"]})', flush=True)
    obs = Watcher(int(env['ROS_DOMAIN_ID']), 'fault_drill', hold=args.first_kill_step + 1)
    graph = start_graph(ROOT / 'graphs/flatbush.yaml', options, run_dir, env)
    rows = []
    code = None
    try:
        target = args.first_kill_step
        for name in nodes:
            if not graph.alive():
                break
            print(f'[fault_drill] killing {name} at step >= {target}', flush=True)
            row = kill_one(args, obs, graph, name, target)
            print(f'[fault_drill] {json.dumps({k: v for k, v in row.items() if k[0] != "_"})}',
                  flush=True)
            rows.append(row)
            if row.get('error'):
                break
            target = row.get('back_step', row['kill_step']) + args.gap_steps
            obs.hold_before(target + 1)
        obs.release()  # every kill done and its node back: the run goes to its end
        code = graph.wait(timeout=max(1.0, args.timeout))
    finally:
        code = graph.stop() if code is None else code
        obs.close()
    out = graph.output
    summary = analyse(args, obs, out, rows, run_dir, code)
    command = 'python scripts/fault_drill.py ' + ' '.join(argv if argv is not None
                                                         else sys.argv[1:])
    report = {'command': command, 'kills': rows, 'run': summary}
    (run_dir / 'drill.json').write_text(json.dumps(report, indent=1))
    md = markdown(args, rows, summary, command.strip())
    (run_dir / 'drill.md').write_text(md)
    print(md, flush=True)
    ok = all(not r.get('error') for r in rows)
    ok = ok and sorted(summary['died']) == sorted(nodes)
    # a surviving node's native crash while the graph is torn down (seen once with Fast DDS
    # after a peer was SIGKILLed) is reported, not failed: the run itself was complete
    clean = code == 0 or (code == 1 and summary['unclean_teardown'])
    ok = ok and summary['bridge_finished'] and clean
    print(f'[fault_drill] {"OK" if ok else "FAILED"}; report in {run_dir}/drill.json, drill.md',
          flush=True)
    return 0 if ok else 1


# -- the real-camera graph ------------------------------------------------------------------------
def onvif_cameras(run_dir: Path, password: str):
    """One local ONVIF camera per Flatbush camera (presets "1".."n") and the adapter's cameras
    file for them."""
    from ttcx_core.network import load_network
    from ttcx_onvif.sim_endpoint import OnvifEndpoint
    net = load_network('flatbush')
    eps, lines = {}, ['defaults:', '  username: ttcx', f'  password_env: {ONVIF_PASSWORD_ENV}',
                      '  profile: Profile_1', 'cameras:']
    for cam in net.cameras:
        n = cam.num_orientations
        eps[cam.camera_id] = OnvifEndpoint(password=password, move_s=0.2,
                                    presets={str(k + 1): f'view {k}' for k in range(n)}).start()
        lines += [f'  "{cam.camera_id}":', f'    address: 127.0.0.1:{eps[cam.camera_id].port}',
                  f'    presets: {[str(k + 1) for k in range(n)]}']
    path = run_dir / 'onvif_cameras.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return eps, path


def last_goto(ep, before: float):
    """The orientation a local camera was last sent to before ``before`` (None: never)."""
    hits = [tok for tok, t in zip(list(ep.goto), list(ep.goto_times)) if t < before]
    return int(hits[-1]) - 1 if hits else None


def read_onvif_state(run_dir: Path) -> dict:
    """The adapter's state file (camera -> commanded orientation; {} while there is none)."""
    try:
        return dict(json.loads((run_dir / 'onvif_state.json').read_text())['orientations'])
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def all_ready(obs, cameras, after: float) -> bool:
    with obs.lock:
        last = {}
        for t, cam, state, _ in obs.states:
            if t > after:
                last[cam] = state
    return all(last.get(c) == 0 for c in cameras)  # CameraState.STATE_READY


def kill_onvif_node(args, obs, graph, eps, name: str) -> dict:
    out = graph.output
    hit = graph.pid_of(name)
    row = {'node': name}
    if hit is None or not graph.alive():
        row['error'] = 'no pid (node not started?)' if graph.alive() else 'the graph ended'
        return row
    if name == 'onvif_adapter' and not wait_until(
            lambda: len(read_onvif_state(graph.run_dir)) == len(eps), args.back_timeout):
        row['error'] = 'the state file never held every camera (no accepted set-tilt?)'
        return row
    t0 = time.monotonic()
    os.kill(hit[1], signal.SIGKILL)
    row['_t0'] = t0
    before = {c: last_goto(ep, t0) for c, ep in eps.items()}
    saved = {}
    if name == 'onvif_adapter':  # what the dead adapter left in its state file
        wait_until(lambda: graph.popen.poll() is not None or graph.output.first(
            r'\[ttcx_launch\] onvif_adapter died unexpectedly', after=t0), 10.0)
        saved = read_onvif_state(graph.run_dir)
    spawned = wait_until(lambda: graph.pid_of(name, after=t0), args.back_timeout)
    if spawned is None:
        row['error'] = 'not respawned'
        return row
    t_spawn = spawned[0]
    row['respawned_s'] = round(t_spawn - t0, 2)
    log = wait_until(lambda: out.first(rf'^\[{name}\] ', after=t_spawn), args.back_timeout)
    row['first_log_s'] = round(log[0] - t0, 2) if log else None
    seen = wait_until(lambda: obs.in_graph(name) and time.monotonic(), args.back_timeout, 0.2)
    row['in_graph_s'] = round(seen - t0, 2) if seen else None
    if name == 'onvif_adapter':
        def first_state():
            with obs.lock:
                ts = [t for t, _, _, _ in obs.states if t > t_spawn]
            return min(ts) if ts else None
        pub = wait_until(first_state, args.back_timeout)
        row['first_output_s'] = round(pub - t0, 2) if pub else None

        def first_move():
            ts = [t for ep in eps.values() for t in list(ep.goto_times) if t > t_spawn]
            return min(ts) if ts else None
        move = wait_until(first_move, args.back_timeout)
        row['first_move_s'] = round(move - t0, 2) if move else None
        ready = wait_until(lambda: all_ready(obs, eps, t_spawn) and time.monotonic(),
                           args.back_timeout)
        row['all_ready_s'] = round(ready - t0, 2) if ready else None
        res = wait_until(lambda: out.first(r'^\[onvif_adapter\] .*resumed the commanded '
                                           r'orientations from \S+: (.*)$', after=t_spawn), 5.0)
        resumed = dict(re.findall(r'camera (\w+) -> (\d+)', res[1].group(1))) if res else {}
        row['resumed'] = {c: int(k) for c, k in resumed.items()}
        # each camera's first move after the respawn: back to where it was commanded before
        # the kill (or a newer command of its controller that came first)
        firsts = {}
        for c, ep in eps.items():
            after = [int(tok) - 1 for tok, t in zip(list(ep.goto), list(ep.goto_times))
                     if t > t_spawn]
            firsts[c] = after[0] if after else None
        # sent back to what its state file said (the last accepted command)...
        row['sent_back'] = sum(1 for c in eps if firsts[c] is not None
                               and firsts[c] == saved.get(c))
        # ...which is where the camera was last sent before the kill, unless the kill fell
        # between a preset move and the file's update
        row['saved_is_last_move'] = sum(1 for c in eps if saved.get(c) == before[c])
        row['cameras'] = len(eps)
    elif name.startswith('controller_'):
        cam = name[len('controller_'):]
        pub = wait_until(lambda: first_output(obs, name, t_spawn), args.back_timeout)
        row['first_output_s'] = round(pub - t0, 2) if pub else None
        ep = eps.get(cam)
        move = wait_until(lambda: [t for t in list(ep.goto_times) if t > t_spawn],
                          args.back_timeout) if ep else None
        row['first_move_s'] = round(min(move) - t0, 2) if move else None
    return row


def onvif_markdown(rows, summary, command: str) -> str:
    cols = [('node', 'killed'), ('respawned_s', 'respawn [s]'), ('first_log_s', 'first log [s]'),
            ('in_graph_s', 'in graph [s]'), ('first_output_s', 'first output [s]'),
            ('first_move_s', 'first preset move [s]'), ('all_ready_s', 'all cameras ready [s]'),
            ('notes', 'notes')]
    lines = [f'`{command}`', '', '| ' + ' | '.join(c[1] for c in cols) + ' |',
             '|' + '---|' * len(cols)]
    for r in rows:
        notes = []
        if 'sent_back' in r:
            notes.append(f"sent {r['sent_back']} of {r['cameras']} cameras back to the "
                         f"orientation in its state file ({r['saved_is_last_move']} of them "
                         f"where each was last sent before the kill): {r.get('resumed')}")
        if r.get('error'):
            notes.append(f"ERROR: {r['error']}")
        r = dict(r, notes='; '.join(notes))
        lines.append('| ' + ' | '.join('' if r.get(k) is None else str(r.get(k))
                                       for k, _ in cols) + ' |')
    lines += ['', f"Run: launcher exit {summary['launcher_exit']}, died {summary['died']}, "
              f"preset moves per camera {summary['moves']}, unclean teardown "
              f"{summary['unclean_teardown'] or 'none'}.", '']
    return '\n'.join(lines)


def onvif_drill(args, nodes, run_dir: Path, env, argv) -> int:
    import secrets
    from ttcx_bringup.harness import start_graph, Watcher
    password = secrets.token_hex(8)
    eps, cameras_file = onvif_cameras(run_dir, password)
    env = dict(env, **{ONVIF_PASSWORD_ENV: password})
    only = ['network', 'onvif_adapter'] + [f'controller_{c}' for c in eps]
    options = ['--respawn', '--arg', f'cameras_file={cameras_file}', '--arg', 'policy=round_robin',
               '--arg', 'step_s=1.0', '--arg', 'dwell_steps=3', '--only', ','.join(only),
               '--set', 'onvif_adapter.poll_s=0.05', '--set', 'onvif_adapter.state_period_s=0.5']
    print(f'[fault_drill] graphs/onvif.yaml {" ".join(options)} (domain '
          f'{env["ROS_DOMAIN_ID"]}; {len(eps)} local ONVIF cameras)', flush=True)
    obs = Watcher(int(env['ROS_DOMAIN_ID']), 'fault_drill')
    graph = start_graph(ROOT / 'graphs/onvif.yaml', options, run_dir, env)
    rows, code = [], None
    try:
        if not wait_until(lambda: all_ready(obs, eps, 0.0), args.back_timeout):
            rows.append({'node': nodes[0], 'error': 'the cameras never all reported ready'})
        else:
            for name in nodes:
                time.sleep(args.gap_s)  # spacing only: each kill waits for the last node back
                print(f'[fault_drill] killing {name}', flush=True)
                row = kill_onvif_node(args, obs, graph, eps, name)
                row.pop('_t0', None)
                print(f'[fault_drill] {json.dumps(row)}', flush=True)
                rows.append(row)
                if row.get('error'):
                    break
            wait_until(lambda: all_ready(obs, eps, time.monotonic() - 1.0), args.back_timeout)
    finally:
        code = graph.stop()
        obs.close()
        for ep in eps.values():
            ep.stop()
    out = graph.output
    summary = {
        'launcher_exit': code, 'moves': {c: len(ep.goto) for c, ep in eps.items()},
        'died': [m.group(1) for _, m in out.all(r'\[ttcx_launch\] (?:ERROR: )?(\w+) died '
                                                 r'unexpectedly')],
        'unclean_teardown': [m.group(1) for _, m in out.all(
            r'\[ttcx_launch\] ERROR: (\w+) did not shut down cleanly')]}
    command = 'python scripts/fault_drill.py ' + ' '.join(argv if argv is not None
                                                         else sys.argv[1:])
    (run_dir / 'drill.json').write_text(json.dumps({'command': command, 'kills': rows,
                                                    'run': summary}, indent=1))
    md = onvif_markdown(rows, summary, command.strip())
    (run_dir / 'drill.md').write_text(md)
    print(md, flush=True)
    ok = all(not r.get('error') for r in rows) and sorted(summary['died']) == sorted(nodes)
    ok = ok and (code == 0 or (code == 1 and summary['unclean_teardown']))
    print(f'[fault_drill] {"OK" if ok else "FAILED"}; report in {run_dir}/drill.json, drill.md',
          flush=True)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
