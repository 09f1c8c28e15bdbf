#!/usr/bin/env python3
"""Foundation benchmarks (not tests): DDS round-trip latency of a small ttcx message between two
processes and inside one process, the venv size, and (with --cold) a cold set-up from nothing.

    ./ttcx bench [--n 2000] [--cold] [--out runs/bench/foundation.json]

Latency: ping-pong of ttcx_msgs/CameraAction (one camera's decision, ~100 bytes) over reliable
QoS; a ping is sent only after the previous pong arrived. Reported: p50/p99 in milliseconds over
``--n`` round trips after 200 warm-up ones, plus the ratio of the two medians.
"""

import argparse
import json
import os
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent


def make_nodes():
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from ttcx_msgs.msg import CameraAction
    return Node, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE), CameraAction


def echo_main():
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init()
    Node, qos, CameraAction = make_nodes()
    node = Node('bench_echo')
    pub = node.create_publisher(CameraAction, '/ttcx_bench/pong', qos)
    node.create_subscription(CameraAction, '/ttcx_bench/ping', pub.publish, qos)
    print('READY', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def ping(n: int, inproc: bool):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    Node, qos, CameraAction = make_nodes()
    node = Node('bench_ping')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    if inproc:
        echo = Node('bench_echo_inproc')
        epub = echo.create_publisher(CameraAction, '/ttcx_bench/pong', qos)
        echo.create_subscription(CameraAction, '/ttcx_bench/ping', epub.publish, qos)
        ex.add_node(echo)
    got = []
    node.create_subscription(CameraAction, '/ttcx_bench/pong', lambda m: got.append(m.step), qos)
    pub = node.create_publisher(CameraAction, '/ttcx_bench/ping', qos)
    msg = CameraAction(camera_id='1', orientation=2, covered_link_ids=['1-2', '2-1'],
                       probabilities=[0.1, 0.2, 0.3, 0.4], policy='picol')
    end = time.monotonic() + 30  # discovery: wait until a pong comes back
    while not got and time.monotonic() < end:
        msg.step = 10 ** 9
        pub.publish(msg)
        ex.spin_once(timeout_sec=0.1)
    if not got:
        raise SystemExit('no echo within 30 s')
    rtts = []
    for i in range(200 + n):
        msg.step = i
        t0 = time.perf_counter_ns()
        pub.publish(msg)
        deadline = time.monotonic() + 2
        while (not got or got[-1] != i) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.5)
        if got and got[-1] == i and i >= 200:
            rtts.append((time.perf_counter_ns() - t0) / 1e6)
    ex.shutdown()
    rclpy.try_shutdown()
    rtts.sort()
    return {'n': len(rtts), 'lost': n - len(rtts), 'p50_ms': statistics.median(rtts),
            'p99_ms': rtts[int(0.99 * (len(rtts) - 1))], 'max_ms': rtts[-1]}


def dir_size_mb(path: Path) -> float:
    out = subprocess.run(['du', '-sm', str(path)], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[0])


def cold_setup():
    """A copy of the checkout and a new venv, pip's cache off: the set-up a new machine does."""
    with tempfile.TemporaryDirectory() as tmp:
        files = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                               check=True).stdout.split()
        for f in files:
            (Path(tmp) / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, Path(tmp) / f)
        env = {k: v for k, v in os.environ.items()
               if not k.startswith(('ROS_', 'AMENT_', 'COLCON_', 'CMAKE_', 'PYTHON', 'VIRTUAL_ENV',
                                    '_ROS_WHEELS')) and k != 'LD_LIBRARY_PATH'}
        env['PATH'] = ':'.join(p for p in env['PATH'].split(':') if '/.venv/' not in p)
        env['PIP_NO_CACHE_DIR'] = '1'
        t0 = time.monotonic()
        r = subprocess.run(['bash', f'{tmp}/scripts/setup.sh'], env=env, capture_output=True,
                           text=True)
        cold = time.monotonic() - t0
        if r.returncode != 0:
            raise SystemExit(f'cold set-up failed:\n{r.stderr[-3000:]}')
        t0 = time.monotonic()
        subprocess.run(['bash', f'{tmp}/scripts/setup.sh'], env=env, capture_output=True,
                       check=True)
        noop = time.monotonic() - t0
        return {'cold_setup_s': round(cold, 1), 'noop_setup_s': round(noop, 2),
                'venv_mb': dir_size_mb(Path(tmp) / '.venv')}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--n', type=int, default=2000, help='round trips per case')
    ap.add_argument('--cold', action='store_true', help='also time a cold set-up (minutes)')
    ap.add_argument('--out', type=Path, default=ROOT / 'runs/bench/foundation.json')
    ap.add_argument('--_echo', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--_ping', choices=['inter', 'intra'], help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a._echo:
        return echo_main()
    if a._ping:
        print(json.dumps(ping(a.n, a._ping == 'intra')), flush=True)
        return
    from ttcx_bringup.launcher import pick_domain
    env = dict(os.environ, ROS_DOMAIN_ID=str(pick_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    me = [sys.executable, __file__, '--n', str(a.n)]
    results = {'machine': f'{os.cpu_count()} cores', 'message': 'ttcx_msgs/CameraAction'}
    echo = subprocess.Popen(me + ['--_echo'], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout.readline().strip() == 'READY'
        out = subprocess.run(me + ['--_ping', 'inter'], env=env, capture_output=True, text=True)
        results['inter_process'] = json.loads(out.stdout.strip().splitlines()[-1])
    finally:
        echo.terminate()
        echo.wait(timeout=10)
    out = subprocess.run(me + ['--_ping', 'intra'], env=env, capture_output=True, text=True)
    results['in_process'] = json.loads(out.stdout.strip().splitlines()[-1])
    results['inter_over_intra_p50'] = round(results['inter_process']['p50_ms']
                                            / results['in_process']['p50_ms'], 2)
    venv = Path(os.environ.get('VIRTUAL_ENV', ROOT / '.venv'))
    results['venv_mb'] = dir_size_mb(venv)
    if a.cold:
        results['cold'] = cold_setup()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))


if __name__ == '__main__':
    main()
