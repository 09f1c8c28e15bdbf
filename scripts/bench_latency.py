"""Where the decision path's time goes: the lockstep Flatbush graph (or any graph options) run
with a probe on its domain that stamps, in wall time, every step's last camera observation, the
fused state and each controller's action, beside the bridge's own observation -> all-tilts
latency. Segments per step t (medians and p99 over the steps):

- ``predictor``: last observation of step t heard -> fused state of step t heard (the
  predictor waits for every camera, fuses, publishes: 2 DDS hops);
- ``controllers``: fused state heard -> the last camera's action for step t + 1 heard (PiCOL,
  policy file write, publish: 2 hops; the spread is the slowest controller);
- ``tilt service``: the bridge's latency minus the two above (the set-tilt calls' hop and the
  bridge's own wake-up; approximate: the probe's hops are not the bridge's);
- ``obs_to_last_action``: the probe's last observation -> last action of step t + 1, apart for
  the steps after which the predictor forecasts (``forecast``: (t + 1) % 5 == 0) and the others.

    ./ttcx run python scripts/bench_latency.py [--minutes 120] [--label base] [--graph G]
        [--no-probe] [-- LAUNCH OPTIONS]

Prints one JSON line per run; appends it to runs/bench-latency.jsonl. Run several labels one
after the other (same machine, same load) to compare.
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

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'ros_ws/src/ttcx_bringup'))


def pct(values):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {'p50': None, 'p99': None}
    return {'p50': round(float(np.percentile(v, 50)), 2),
            'p99': round(float(np.percentile(v, 99)), 2)}


class Probe:
    """A node on the graph's domain that stamps arrivals (wall clock, monotonic)."""

    def __init__(self, domain: int):
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from ttcx_core.ros import ros_io
        from ttcx_msgs.msg import CameraAction, CameraObservation, LinkState
        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node('ttcx_latency_probe')
        self.obs, self.fused, self.actions = {}, {}, {}
        n = self.node
        n.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS,
                              lambda m: self.obs.__setitem__(m.step, time.monotonic()),
                              ros_io.QOS_OBSERVATIONS)
        n.create_subscription(LinkState, ros_io.TOPIC_FUSED_STATE,
                              lambda m: self.fused.setdefault(m.step, time.monotonic()),
                              ros_io.QOS_STEP)
        n.create_subscription(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS,
                              lambda m: self.actions.setdefault(m.step, {}).setdefault(
                                  m.camera_id, time.monotonic()), ros_io.QOS_STEP)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        self.stop = False
        self.thread = threading.Thread(target=self.spin, daemon=True)
        self.thread.start()

    def spin(self):
        while not self.stop:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.stop = True
        self.thread.join(2)
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def segments(self, cameras: int, every: int = 5):
        """-> (predictor, controllers, observation -> last action by kind of step): the
        kinds are ``forecast`` (step t closes a predictor block, (t + 1) % every == 0: the
        predictor's K-step forecast follows its fused state) and ``other``."""
        pred, ctrl, total = [], [], {'forecast': [], 'other': []}
        for t in sorted(self.fused):
            acts = self.actions.get(t + 1, {})
            if t in self.obs:
                pred.append(1e3 * (self.fused[t] - self.obs[t]))
            if len(acts) >= cameras:
                last = max(acts.values())
                ctrl.append(1e3 * (last - self.fused[t]))
                if t in self.obs:
                    kind = 'forecast' if (t + 1) % every == 0 else 'other'
                    total[kind].append(1e3 * (last - self.obs[t]))
        return pred, ctrl, total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=120.0, help='simulated minutes from 7:00')
    ap.add_argument('--begin', type=float, default=420.0)
    ap.add_argument('--label', default='run')
    ap.add_argument('--root', type=Path, default=ROOT, help='checkout whose launcher runs')
    ap.add_argument('--cameras', type=int, default=6)
    ap.add_argument('--graph', type=Path, default=None,
                    help="graph file (default: the checkout's graphs/flatbush.yaml)")
    ap.add_argument('--no-probe', action='store_true',
                    help="no probe node: only the bridge's own figures (the day, obs -> all "
                         'tilts), without the load of a seventh reader of every message')
    ap.add_argument('launch', nargs=argparse.REMAINDER, help='-- then launcher options')
    a = ap.parse_args(argv)
    from ttcx_bringup.launcher import pick_domain
    domain = pick_domain()
    extra = [x for x in a.launch if x != '--']
    probe = None if a.no_probe else Probe(domain)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(a.root / 'scripts/ttcx_launch.py'),
               str(a.graph or a.root / 'graphs/flatbush.yaml'), '--domain-id', str(domain),
               '--arg', f'begin_min={a.begin}', '--arg', f'end_min={a.begin + a.minutes}',
               '--log-dir', tmp] + extra
        t0 = time.monotonic()
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
        wall = time.monotonic() - t0
    if probe is not None:
        probe.close()
    m = re.search(r'done: (\d+) steps in ([\d.]+) s wall.*latency p50 ([\d.]+) ms, p95 ([\d.]+)'
                  r' ms, p99 ([\d.]+) ms', r.stdout)
    if r.returncode != 0 or not m:
        print(r.stdout[-4000:], file=sys.stderr)
        return 1
    pred, ctrl, total = probe.segments(a.cameras) if probe else ([], [], {})
    out = {'label': a.label, 'options': extra, 'probe': probe is not None,
           'steps': int(m.group(1)),
           'bridge_wall_s': float(m.group(2)), 'launch_wall_s': round(wall, 1),
           'obs_to_all_tilts_ms': {'p50': float(m.group(3)), 'p95': float(m.group(4)),
                                   'p99': float(m.group(5))},
           'predictor_ms': pct(pred), 'controllers_ms': pct(ctrl),
           'obs_to_last_action_ms': {k: pct(v) for k, v in total.items()},
           'load_avg_1min_at_end': round(os.getloadavg()[0], 2)}
    out['tilt_service_ms_p50'] = round(out['obs_to_all_tilts_ms']['p50']
                                       - (out['predictor_ms']['p50'] or 0)
                                       - (out['controllers_ms']['p50'] or 0), 2)
    line = json.dumps(out)
    print(line)
    dest = ROOT / 'runs/bench-latency.jsonl'
    dest.parent.mkdir(exist_ok=True)
    with dest.open('a') as f:
        f.write(line + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
