#!/usr/bin/env python3
"""Fuzz the TTC-X graph with Hypothesis-generated bad input and check that nothing changed.

Runs graphs/flatbush.yaml in lockstep twice with one seed: once clean, once while this process
publishes garbage on /ttcx/observations, /ttcx/fused_state, /ttcx/ground_truth,
/ttcx/camera_actions and /ttcx/forecast and calls /ttcx/set_tilt, /ttcx/inject_incident and
/ttcx/plan_route with garbage requests (interleaved with the run: a quota after each step of the
ground truth, in the first ``--garbage-share`` of the steps). It never races the run: the bridge
runs with ``lockstep_hold`` and this process holds it (``/ttcx/lockstep_hold``) at most one step
ahead of the garbage, so each step's quota goes out however slow the machine is, and before the
run's end until every garbage service request was answered and every node's rejection counter
(on /diagnostics) has counted what was delivered to it (or ``--settle-s`` passed). Garbage
service requests go out with at most ``MAX_IN_FLIGHT`` unanswered per service (a service keeps
its last 10 requests in DDS: a flood beyond that overwrites requests before the server takes
them). It reports and checks:

- crashes: both graph runs exit 0 (a node dying takes the graph down non-zero);
- corrupted state: the monitor's trace.npz of the two runs is identical (floats to 1e-9);
- counted rejections: per node, the rise of ``rejected_total`` on /diagnostics over the clean
  run equals the garbage delivered to it; every garbage service request was refused.

What counts as garbage (every message is one ``ttcx_core.validate`` or a node's own check
must refuse; well-formed data for a real camera and step would legitimately change the run, so
it is never sent): each message starts from a plausible one (real cameras, links, steps near
the run's) and carries at least one defect: NaN/Inf or negative volumes, infinite or negative
speeds and travel times, mismatched array lengths, empty or huge (20 000 entries) arrays with
another defect, unknown camera/link/node ids, orientations a camera does not have, links an
orientation does not cover, unknown statuses, probabilities that are not a distribution, a
ground_truth flag wrong for its topic, steps beyond 10^7 and stamps with nanoseconds >= 1e9,
set-tilt commands for a step other than the one being decided, incidents on unknown links or
lanes or with NaN/negative times or an unknown kind, routes between unknown nodes.

Usage: ./ttcx run python scripts/fuzz_graph.py --messages 10000 --steps 60
Exit 0 when every check passed.
"""

import argparse
import json
import math
from pathlib import Path
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent


HUGE = 20_000
MAX_IN_FLIGHT = 4  # unanswered garbage requests per service at a time
NAN, INF = float('nan'), float('inf')


def strategies(net):
    """Hypothesis strategies of (kind, message) garbage for the network ``net``."""
    from hypothesis import strategies as st
    from ttcx_msgs.msg import CameraAction, CameraObservation, Incident, LinkForecast, LinkState
    from ttcx_msgs.srv import InjectIncident, PlanRoute, SetTilt

    cams = [c.camera_id for c in net.cameras]
    links = list(net.link_ids)
    n = len(links)
    unknown_id = st.text(min_size=0, max_size=8).filter(lambda s: s not in cams and
                                                        s not in links and
                                                        s not in {x.id for x in net.nodes})
    step = st.integers(0, 40)
    bad_step = st.integers(10_000_001, 2 ** 64 - 1)
    floats = st.floats(0.0, 3000.0)
    bad_float = st.sampled_from([NAN, INF, -INF, -1.0, -1e300])

    def stamp(msg, bad_ns=False):
        msg.header.stamp.sec = 1_000_000
        msg.header.stamp.nanosec = 1_000_000_000 + 5 if bad_ns else 0
        return msg

    @st.composite
    def observation(draw):
        cam = net.camera(draw(st.sampled_from(cams)))
        k = draw(st.integers(0, cam.num_orientations - 1))
        ids = list(cam.orientations[k].link_ids)
        m = len(ids)
        msg = CameraObservation(camera_id=cam.camera_id, step=draw(step), interval_s=60.0,
                                orientation=k, link_ids=ids,
                                volumes=[draw(floats) for _ in ids],
                                speeds=[draw(st.floats(0.0, 30.0)) for _ in ids],
                                counts=[draw(st.integers(0, 50)) for _ in ids])
        # an orientation without links has no volume or speed to spoil: other defects then
        defect = draw(st.sampled_from(['camera', 'orientation', 'link', 'length', 'huge', 'step',
                                       'stamp', 'interval'] + (['volume', 'speed'] if m else [])))
        if defect == 'camera':
            msg.camera_id = draw(unknown_id)
        elif defect == 'orientation':
            msg.orientation = draw(st.one_of(st.integers(cam.num_orientations, 2 ** 31 - 1),
                                             st.integers(-2 ** 31, -2)))
        elif defect == 'link':
            other = [x for x in links if x not in ids]
            msg.link_ids = ids[:-1] + [draw(st.one_of(unknown_id, st.sampled_from(other)))] \
                if m else [draw(unknown_id)]
            if not m:
                msg.volumes, msg.speeds, msg.counts = [1.0], [1.0], [1]
        elif defect == 'length':
            msg.volumes = list(msg.volumes) + [1.0] * draw(st.integers(1, 3))
        elif defect == 'volume':
            msg.volumes[draw(st.integers(0, m - 1))] = draw(bad_float)
        elif defect == 'speed':
            msg.speeds[draw(st.integers(0, m - 1))] = draw(st.sampled_from([INF, -INF, -3.0]))
        elif defect == 'huge':
            msg.link_ids = [draw(unknown_id)] * HUGE
            msg.volumes, msg.speeds, msg.counts = [1.0] * HUGE, [1.0] * HUGE, [1] * HUGE
        elif defect == 'step':
            msg.step = draw(bad_step)
        elif defect == 'stamp':
            return stamp(msg, bad_ns=True)
        else:  # interval, and an empty message: its orientation is out of range too
            msg.interval_s = draw(st.sampled_from([NAN, INF, -60.0]))
            if not m:
                msg.orientation = -7
        return stamp(msg)

    def link_state(ground_truth):
        @st.composite
        def build(draw):
            msg = LinkState(step=draw(step), interval_s=60.0, ground_truth=ground_truth,
                            link_ids=list(links), volumes=[draw(floats) for _ in links],
                            speeds=[10.0] * n, travel_times=[20.0] * n,
                            statuses=[LinkState.STATUS_PREDICTED] * n)
            i = draw(st.integers(0, n - 1))
            defect = draw(st.sampled_from(['length', 'unknown', 'missing', 'duplicate',
                                           'volume', 'travel', 'status', 'flag', 'step',
                                           'stamp', 'empty', 'huge']))
            if defect == 'length':
                msg.volumes = msg.volumes[:-1]
            elif defect == 'unknown':
                msg.link_ids[i] = draw(unknown_id)
            elif defect == 'missing':
                msg.link_ids, msg.volumes, msg.speeds, msg.travel_times, msg.statuses = (
                    x[:-1] for x in (msg.link_ids, msg.volumes, msg.speeds, msg.travel_times,
                                     msg.statuses))
            elif defect == 'duplicate':
                msg.link_ids[i] = links[(i + 1) % n]
            elif defect == 'volume':
                msg.volumes[i] = draw(bad_float)
            elif defect == 'travel':  # NaN is a legal travel time (no speed known): not garbage
                msg.travel_times[i] = draw(st.sampled_from([-1.0, -INF, -1e9]))
            elif defect == 'status':
                msg.statuses[i] = draw(st.integers(4, 255))
            elif defect == 'flag':
                msg.ground_truth = not ground_truth
            elif defect == 'step':
                msg.step = draw(bad_step)
            elif defect == 'stamp':
                return stamp(msg, bad_ns=True)
            elif defect == 'empty':
                msg.link_ids, msg.volumes, msg.speeds, msg.travel_times, msg.statuses = \
                    [], [], [], [], []
            else:
                msg.link_ids = links + [draw(unknown_id)] * HUGE
                msg.volumes = list(msg.volumes) + [1.0] * HUGE
                msg.speeds = list(msg.speeds) + [1.0] * HUGE
                msg.travel_times = list(msg.travel_times) + [1.0] * HUGE
                msg.statuses = list(msg.statuses) + [0] * HUGE
            return stamp(msg)
        return build()

    @st.composite
    def action(draw):
        cam = net.camera(draw(st.sampled_from(cams)))
        k = draw(st.integers(0, cam.num_orientations - 1))
        msg = CameraAction(camera_id=cam.camera_id, step=draw(step), orientation=k,
                           covered_link_ids=list(cam.orientations[k].link_ids),
                           probabilities=[1.0 / cam.num_orientations] * cam.num_orientations,
                           policy='fuzz')
        defect = draw(st.sampled_from(['camera', 'orientation', 'links', 'probabilities',
                                       'step', 'stamp']))
        if defect == 'camera':
            msg.camera_id = draw(unknown_id)
        elif defect == 'orientation':
            msg.orientation = draw(st.one_of(st.integers(cam.num_orientations, 2 ** 31 - 1),
                                             st.integers(-2 ** 31, -1)))
        elif defect == 'links':
            msg.covered_link_ids = list(msg.covered_link_ids) + [draw(unknown_id)]
        elif defect == 'probabilities':
            msg.probabilities = draw(st.sampled_from([
                [NAN] * cam.num_orientations, [2.0] + [0.0] * (cam.num_orientations - 1),
                [1.0], [0.5] * (cam.num_orientations + 1), [-1.0, 2.0]]))
        elif defect == 'step':
            msg.step = draw(bad_step)
        else:
            return stamp(msg, bad_ns=True)
        return stamp(msg)

    @st.composite
    def forecast(draw):
        h = draw(st.integers(1, 12))
        msg = LinkForecast(step=draw(step), forecast_step_s=300.0, horizon=h, model='fuzz',
                           link_ids=list(links), volumes=[draw(floats)] * (h * n))
        defect = draw(st.sampled_from(['links', 'shape', 'horizon', 'volume', 'step']))
        if defect == 'links':
            msg.link_ids[draw(st.integers(0, n - 1))] = draw(unknown_id)
        elif defect == 'shape':
            msg.volumes = msg.volumes[:-1]
        elif defect == 'horizon':
            msg.horizon, msg.volumes = 0, []
        elif defect == 'volume':
            msg.volumes[draw(st.integers(0, n - 1))] = draw(st.sampled_from([INF, -5.0]))
        else:
            msg.step = draw(bad_step)
        return stamp(msg)

    @st.composite
    def set_tilt(draw):
        cam = net.camera(draw(st.sampled_from(cams)))
        req = SetTilt.Request(camera_id=cam.camera_id,
                              orientation=draw(st.integers(0, cam.num_orientations - 1)),
                              step=draw(bad_step))  # never the step being decided
        defect = draw(st.sampled_from(['camera', 'orientation', 'probabilities', 'step']))
        if defect == 'camera':
            req.camera_id = draw(unknown_id)
        elif defect == 'orientation':
            req.orientation = draw(st.integers(cam.num_orientations, 2 ** 31 - 1))
        elif defect == 'probabilities':
            req.probabilities = [NAN] * cam.num_orientations
        return req

    @st.composite
    def incident(draw):
        lk = draw(st.sampled_from(list(net.links)))
        inc = Incident(link_id=lk.id, start_s=draw(st.floats(0, 1e6)),
                       duration_s=draw(st.floats(1, 1e4)))
        defect = draw(st.sampled_from(['link', 'lanes', 'start', 'duration', 'kind']))
        if defect == 'link':
            inc.link_id = draw(unknown_id)
        elif defect == 'lanes':
            inc.lanes = [draw(st.integers(lk.lanes, 2 ** 31 - 1))]
        elif defect == 'start':
            inc.start_s = draw(st.sampled_from([NAN, INF, -INF]))
        elif defect == 'duration':
            inc.duration_s = draw(st.sampled_from([NAN, INF, -1.0, 0.0]))
        else:
            inc.kind = draw(st.integers(1, 255))
        return InjectIncident.Request(incident=inc)

    @st.composite
    def plan(draw):
        nodes = [x.id for x in net.nodes]
        o, d = draw(st.sampled_from(nodes)), draw(unknown_id)
        if draw(st.booleans()):
            o, d = d, o
        return PlanRoute.Request(origin=o, destination=d)

    return st.one_of(
        st.tuples(st.just('observations'), observation()),
        st.tuples(st.just('fused_state'), link_state(False)),
        st.tuples(st.just('ground_truth'), link_state(True)),
        st.tuples(st.just('camera_actions'), action()),
        st.tuples(st.just('forecast'), forecast()),
        st.tuples(st.just('set_tilt'), set_tilt()),
        st.tuples(st.just('inject_incident'), incident()),
        st.tuples(st.just('plan_route'), plan()))


# which node (diagnostics name 'ttcx <node>') counts garbage of each kind, how many times
def receivers(kind: str, cams):
    ctrl = [f'controller_{c}' for c in cams]
    return {'observations': ['predictor', 'monitor'],
            'fused_state': ctrl + ['route_planner', 'monitor'],
            'ground_truth': ['monitor'],
            'camera_actions': ctrl + ['predictor'],
            'forecast': ['monitor'],
            'set_tilt': ['sumo_bridge'], 'inject_incident': ['sumo_bridge'],
            'plan_route': ['route_planner']}[kind]


class Fuzzer:
    """Sends garbage from the harness's watcher node (``ttcx_bringup.harness.Watcher``: it hears
    the ground truth and /diagnostics and holds the bridge)."""

    def __init__(self, watcher, net, quota: int, garbage_steps: int, rate_hz: float):
        from ttcx_core import names
        from ttcx_core.ros import ros_io
        from ttcx_msgs.msg import CameraAction, CameraObservation, LinkForecast, LinkState
        from ttcx_msgs.srv import InjectIncident, PlanRoute, SetTilt
        self.w, self.net = watcher, net
        self.quota, self.garbage_steps = quota, garbage_steps
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0  # 0: as fast as they are made
        # publishers are created at the first garbage (after step 0): the bridge counts the
        # fused-state and camera-action publishers to know the graph is ready before step 0
        self.types = {'observations': CameraObservation, 'fused_state': LinkState,
                      'ground_truth': LinkState, 'camera_actions': CameraAction,
                      'forecast': LinkForecast}
        self.ns = names.NS
        self.qos = ros_io.QOS_STEP
        self.pubs = {}
        node = watcher.node
        self.clients = {'set_tilt': node.create_client(SetTilt, names.SRV_SET_TILT),
                        'inject_incident': node.create_client(InjectIncident,
                                                              names.SRV_INJECT_INCIDENT),
                        'plan_route': node.create_client(PlanRoute, names.SRV_PLAN_ROUTE)}
        self.ready = set()  # services this client has been matched with
        self.futures = []
        self.sent = {}

    def send(self, kind, msg):
        if kind in self.types:
            if kind not in self.pubs:
                self.pubs[kind] = self.w.node.create_publisher(self.types[kind],
                                                               f'{self.ns}/{kind}', self.qos)
            self.pubs[kind].publish(msg)
        else:
            client = self.clients[kind]
            if kind not in self.ready:
                end = time.monotonic() + 5.0
                while not client.service_is_ready() and time.monotonic() < end:
                    time.sleep(0.05)  # a request sent before the service is matched is lost
                if not client.service_is_ready():
                    return False
                # "ready" is this side's view; the server matches this client's response
                # reader a moment later (a response sent before that is dropped by DDS)
                time.sleep(0.5)
                self.ready.add(kind)
            # flow control: services keep the last 10 requests (rmw's default service QoS) on
            # each side, so more unanswered ones than that would overwrite each other in DDS
            end = time.monotonic() + 10.0
            while sum(1 for k, f in self.futures if k == kind and not f.done()) >= \
                    MAX_IN_FLIGHT and time.monotonic() < end:
                time.sleep(0.002)
            self.futures.append((kind, client.call_async(msg)))
        self.sent[kind] = self.sent.get(kind, 0) + 1
        return True

    def run(self, total: int, seed: int, alive) -> int:
        """Send ``total`` garbage messages: ``quota`` for each ground-truth step below
        ``garbage_steps``, the bridge held at most one step ahead (``alive()`` false: the graph
        is gone); :return: messages sent."""
        from hypothesis import given, HealthCheck, settings
        from hypothesis import seed as hseed
        state = {'step': -1, 'left': 0, 'n': 0}
        self.w.hold_before(1)  # step 0, then wait for its garbage

        @hseed(seed)
        @settings(max_examples=total, database=None, deadline=None, derandomize=False,
                  suppress_health_check=list(HealthCheck), phases=['generate'])
        @given(strategies(self.net))
        def one(item):
            if state.get('done'):  # hypothesis still draws its examples: skip them fast
                return
            if state['left'] <= 0:  # this step's quota is out: on to the next step
                self.w.wait_step(state['step'] + 1, float('inf'), alive)
                step = self.w.step()
                if step <= state['step'] or step >= self.garbage_steps:
                    state['done'] = True
                    return
                state['step'] = step
                state['left'] += self.quota
                # the graph works on the next step while this one's garbage goes out
                self.w.hold_before(step + 2)
            if not self.send(*item):  # the service is gone: the run is over
                state['done'] = True
                return
            state['left'] -= 1
            state['n'] += 1
            if self.period > 0:
                time.sleep(self.period)
        one()
        return state['n']

    def settled(self, expected: dict, baseline: dict) -> bool:
        """Every service request answered and every node's rejections counted."""
        with self.w.lock:
            rejected = dict(self.w.rejected)
        return all(f.done() for _, f in self.futures) and all(
            rejected.get(node, 0) - baseline.get(node, 0) >= k for node, k in expected.items())


def launch_options(args):
    """Launcher options of both runs."""
    options = ['--arg', f'seed={args.seed}', '--arg', f'begin_min={args.begin_min}',
               '--arg', f'end_min={args.begin_min + args.steps}',
               '--arg', f'warmup_steps={args.warmup_steps}',
               # determinism must not hang on timing: a node slowed by the garbage (or a loaded
               # machine) is waited for instead of timed out
               '--set', 'sumo_bridge.lockstep_timeout_s=60.0',
               '--set', 'predictor.step_timeout_s=60.0',
               '--set', 'controller_*.peer_timeout_s=30.0',
               # this process holds the bridge until each step's garbage went out
               '--set', 'sumo_bridge.lockstep_hold=true',
               '--set', f'sumo_bridge.lockstep_min_step_s={args.min_step_s}']
    return options


def expected_rejections(sent_by_kind: dict, cams) -> dict:
    """node -> the garbage deliveries it must count."""
    expected = {}
    for kind, k in sent_by_kind.items():
        for node in receivers(kind, cams):
            expected[node] = expected.get(node, 0) + k
    return expected


def run_graph(args, net, folder: Path, total: int, baseline=None):
    """One graph run, with ``total`` garbage messages (``baseline``: the clean run's
    rejection counters); :return: (exit code, trace, report)."""
    from ttcx_bringup.harness import graph_env, start_graph, Watcher
    env = graph_env()
    w = Watcher(int(env['ROS_DOMAIN_ID']), 'ttcx_fuzzer', network=net)
    fz = Fuzzer(w, net, quota=max(1, math.ceil(total / max(1, args.garbage_steps))),
                garbage_steps=args.garbage_steps, rate_hz=args.rate)
    graph = start_graph(ROOT / 'graphs/flatbush.yaml', launch_options(args), folder, env)
    t0 = time.monotonic()
    sent = 0
    if total:
        sent = fz.run(total, args.seed, alive=lambda: graph.alive() and
                      time.monotonic() - t0 < args.timeout_s)
        # the run's last step, but no exit before the garbage is answered and counted
        w.hold_before(args.steps)
        expected = expected_rejections(fz.sent, [c.camera_id for c in net.cameras])
        end = time.monotonic() + args.settle_s
        while graph.alive() and time.monotonic() < end and \
                not fz.settled(expected, baseline or {}):
            time.sleep(0.2)
    w.release()
    code = graph.wait(max(1.0, args.timeout_s - (time.monotonic() - t0)))
    if code is None:
        code = graph.stop()
    time.sleep(0.5)  # the nodes' final /diagnostics
    futures = [f for _, f in fz.futures]
    answered = [f.result() for f in futures if f.done() and f.result() is not None]
    refused = sum(1 for r in answered if not (getattr(r, 'accepted', False) or
                                              getattr(r, 'success', False)))
    with w.lock:
        rejected = dict(sorted(w.rejected.items()))
    report = {'exit_code': code, 'wall_s': round(time.monotonic() - t0, 1),
              'sent': sent, 'sent_by_kind': dict(fz.sent), 'service_calls': len(futures),
              'service_answered': len(answered), 'service_refused': refused,
              'rejected_total': rejected}
    w.close()
    return code, graph.trace(), report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--messages', type=int, default=10_000, help='garbage messages in all')
    ap.add_argument('--steps', type=int, default=60, help='control steps (minutes) of the run')
    ap.add_argument('--garbage-share', type=float, default=0.6,
                    help='garbage goes out during this share of the steps (the rest lets the '
                         'last diagnostics arrive)')
    ap.add_argument('--begin-min', type=float, default=420.0)
    ap.add_argument('--seed', type=int, default=3)
    ap.add_argument('--warmup-steps', type=int, default=4)
    ap.add_argument('--rate', type=float, default=400.0, help='garbage messages per second, max')
    ap.add_argument('--min-step-s', type=float, default=0.0,
                    help="the bridge's lockstep_min_step_s in both runs (the hold already "
                         "waits for each step's garbage)")
    ap.add_argument('--settle-s', type=float, default=120.0,
                    help='before the end, wall seconds to wait for the answers and counters')
    ap.add_argument('--timeout-s', type=float, default=900.0)
    ap.add_argument('--out', default='', help='folder for the runs (default: a temp folder)')
    args = ap.parse_args(argv)
    args.garbage_steps = max(1, int(args.steps * args.garbage_share))
    from ttcx_core.network import load_network
    net = load_network('flatbush')
    cams = [c.camera_id for c in net.cameras]
    out = Path(args.out or tempfile.mkdtemp(prefix='ttcx-fuzz-'))
    rc0, clean, rep0 = run_graph(args, net, out / 'clean', 0)
    rc1, fuzzed, rep1 = run_graph(args, net, out / 'fuzzed', args.messages,
                                  rep0['rejected_total'])
    expected = expected_rejections(rep1['sent_by_kind'], cams)
    counted = {node: rep1['rejected_total'].get(node, 0) - rep0['rejected_total'].get(node, 0)
               for node in expected}
    from ttcx_core.metrics import trace_differences
    diff = trace_differences(clean, fuzzed) if clean is not None and fuzzed is not None \
        else ['no trace']
    result = {'clean': rep0, 'fuzzed': rep1, 'expected_rejections': expected,
              'counted_rejections': counted, 'trace_differences': diff,
              'steps': int(len(clean['steps'])) if clean is not None else 0,
              # every request reached its server and was counted there as a rejection
              # (counted == expected); each answer that came back is a refusal. A response can
              # still be lost in DDS on a loaded machine: reported, not failed
              'ok': rc0 == 0 and rc1 == 0 and not diff and counted == expected
              and rep1['service_refused'] == rep1['service_answered']}
    print(json.dumps(result, indent=1))
    print(f'fuzz: {rep1["sent"]} garbage messages; exits {rc0}/{rc1}; rejections counted '
          f'{sum(counted.values())} of {sum(expected.values())} deliveries; service requests '
          f'refused {rep1["service_refused"]}/{rep1["service_calls"]}'
          f' ({rep1["service_calls"] - rep1["service_answered"]} answers lost in transit); trace '
          f'{"identical" if not diff else "DIFFERS: " + ", ".join(diff)}; '
          f'{"OK" if result["ok"] else "FAILED"} ({out})', flush=True)
    return 0 if result['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())
