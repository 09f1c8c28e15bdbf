"""Two network namespaces joined by a veth pair: two "hosts" on one machine, for graph tests
and benchmarks that spread a graph over several hosts (docs/several_hosts.md).

Each namespace has ``lo`` up and one end of the veth with an address of a private /30
(10.213.7.1 and 10.213.7.2 by default) plus a multicast route on it (for SUBNET discovery);
nothing is attached to the machine's real interfaces, so no DDS traffic leaves the pair.
``HostPair`` makes them (root and ``ip netns`` needed: ``unavailable()`` says why not) and
removes them again; deleting a namespace also deletes its veth end, and with it the peer end.

Commands run in a namespace through ``ip netns exec NS CMD ...`` (``command``): ``ip`` joins
the namespace and execs the command, so the process it returns is the command itself (signals
reach it directly).
"""

import os
import shutil
import subprocess
from typing import List, Optional

SUBNET_ADDRS = ('10.213.7.1', '10.213.7.2')
PREFIX = 30


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check,
                          timeout=20)


def unavailable() -> Optional[str]:
    """Why two namespaces cannot be made here (None: they can); the probe makes and removes
    a namespace and a veth pair."""
    if shutil.which('ip') is None:
        return 'no `ip` command (iproute2) to make network namespaces'
    if os.geteuid() != 0:
        return 'network namespaces need root (CAP_NET_ADMIN, CAP_SYS_ADMIN); not root here'
    probe = f'ttcxprobe{os.getpid()}'
    made = _ip('netns', 'add', probe, check=False)
    if made.returncode != 0:
        return f'`ip netns add` failed here: {made.stderr.strip()}'
    try:
        veth = _ip('-n', probe, 'link', 'add', 'p0', 'type', 'veth', 'peer', 'name', 'p1',
                   check=False)
        if veth.returncode != 0:
            return f'cannot make a veth pair here: {veth.stderr.strip()}'
    finally:
        _ip('netns', 'del', probe, check=False)
    return None


class HostPair:
    """Namespaces ``<tag>c`` ("centre", 10.213.7.1) and ``<tag>r`` ("roadside", 10.213.7.2)."""

    def __init__(self, tag: Optional[str] = None, addrs=SUBNET_ADDRS):
        tag = tag or f'ttcx{os.getpid()}'
        self.names = (f'{tag}c', f'{tag}r')
        self.devs = (f'v{tag}c'[:15], f'v{tag}r'[:15])
        self.addrs = tuple(addrs)
        self.made: List[str] = []

    @property
    def centre(self) -> str:
        return self.names[0]

    @property
    def roadside(self) -> str:
        return self.names[1]

    def addr(self, ns: str) -> str:
        return self.addrs[self.names.index(ns)]

    def peer_addr(self, ns: str) -> str:
        return self.addrs[1 - self.names.index(ns)]

    def dev(self, ns: str) -> str:
        return self.devs[self.names.index(ns)]

    def __enter__(self) -> 'HostPair':
        try:
            for ns in self.names:
                _ip('netns', 'add', ns)
                self.made.append(ns)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
            # made inside the centre namespace, the peer end moved to the roadside one: the
            # pair never exists in the machine's own namespace
            _ip('-n', self.centre, 'link', 'add', self.devs[0], 'type', 'veth', 'peer', 'name',
                self.devs[1])
            _ip('-n', self.centre, 'link', 'set', self.devs[1], 'netns', self.roadside)
            for ns, dev, addr in zip(self.names, self.devs, self.addrs):
                _ip('-n', ns, 'addr', 'add', f'{addr}/{PREFIX}', 'dev', dev)
                _ip('-n', ns, 'link', 'set', dev, 'up')
                # SUBNET discovery multicasts (239.255.0.1): route it over the veth
                _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        except BaseException:
            self.remove()
            raise
        return self

    def __exit__(self, *exc):
        self.remove()

    def remove(self):
        for ns in reversed(self.made):
            _ip('netns', 'del', ns, check=False)
        self.made.clear()

    def command(self, ns: str, cmd: List[str]) -> List[str]:
        """``cmd`` run inside namespace ``ns`` (the environment passes through unchanged)."""
        return ['ip', 'netns', 'exec', ns, *cmd]

    def rx_bytes(self, ns: str) -> int:
        """Bytes received so far on the namespace's veth end."""
        out = _ip('-n', ns, '-s', '-j', 'link', 'show', self.dev(ns)).stdout
        import json
        return int(json.loads(out)[0]['stats64']['rx']['bytes'])

    def udp_sockets(self, ns: str) -> str:
        """``ss -ulpn`` in the namespace (for a failure message)."""
        r = subprocess.run(['ip', 'netns', 'exec', ns, 'ss', '-ulpn'], capture_output=True,
                           text=True, timeout=20)
        return r.stdout + r.stderr


# ---------------------------------------------------------------------------------------------
# a graph split over the two namespaces (tests/test_several_hosts.py, scripts/bench_hosts.py)

# the traffic centre: the twin, the predictor, the monitor (trace.npz), the route planner and
# three controllers; the roadside: the controllers of cameras 1-3 and, with vision, camera 1's
# detector (counting the twin's rendered frames, which then cross the network)
CENTRE_NODES = ('sumo_bridge', 'predictor', 'monitor', 'route_planner', 'controller_4',
                'controller_5', 'controller_6')
ROADSIDE_CONTROLLERS = ('controller_1', 'controller_2', 'controller_3')


def roadside_nodes(vision: bool) -> tuple:
    return (('detector_1',) if vision else ()) + ROADSIDE_CONTROLLERS


DISCOVERY_MODES = ('static_peers', 'subnet')
SEED = 3
BEGIN_MIN = 420.0


def launch_command(domain: int, steps: int = 12, vision: bool = False) -> List[str]:
    """The launcher and its options, the same for the one-host run and for each namespace's
    launcher (which adds ``--only`` and ``--log-dir``): Flatbush, seed 3, ``steps`` one-minute
    steps from 07:00, the persistence forecaster, the PATIENT waits; ``vision``: camera 1 seen
    by its detector on the twin's rendered frames."""
    import sys
    from pathlib import Path
    from conftest import PATIENT
    root = Path(__file__).resolve().parents[2]
    return [sys.executable, str(root / 'scripts/ttcx_launch.py'),
            str(root / 'graphs/flatbush.yaml'), *PATIENT,
            '--set', 'sumo_bridge.min_truth_subscribers=1', '--seed', str(SEED),
            '--arg', f'begin_min={BEGIN_MIN}', '--arg', f'end_min={BEGIN_MIN + steps}',
            '--arg', f'vision={"1" if vision else ""}', '--arg', 'model=',
            '--domain-id', str(domain)]


def discovery_env(env: dict, pair: HostPair, ns: str, mode: str,
                  transports: Optional[str] = 'UDPv4') -> dict:
    """``env`` for one namespace's launcher: discovery by static peers (LOCALHOST + the other
    host in ROS_STATIC_PEERS) or SUBNET multicast, and Fast DDS on UDPv4 only (the namespaces
    share /dev/shm: with its default transports Fast DDS could pick shared memory instead)."""
    env = dict(env)
    env.pop('ROS_STATIC_PEERS', None)
    if mode == 'static_peers':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['ROS_STATIC_PEERS'] = pair.peer_addr(ns)
    elif mode == 'subnet':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    elif mode == 'localhost':  # the control: no discovery beyond each namespace
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        raise ValueError(f'discovery mode {mode!r}: one of {DISCOVERY_MODES}')
    env.pop('FASTDDS_BUILTIN_TRANSPORTS', None)
    if transports:
        env['FASTDDS_BUILTIN_TRANSPORTS'] = transports
    return env


class SplitRun:
    """What one split run left: exit codes, output, veth bytes, the centre's run folder."""

    def __init__(self, run_dir, centre_rc, roadside_rc, centre_out, roadside_out, rx):
        self.run_dir = run_dir
        self.centre_rc = centre_rc
        self.roadside_rc = roadside_rc
        self.centre_out = centre_out
        self.roadside_out = roadside_out
        self.rx_bytes = rx  # per namespace, received on its veth end during the run

    def text(self) -> str:
        return (f'--- centre (rc {self.centre_rc}) ---\n{self.centre_out[-6000:]}\n'
                f'--- roadside (rc {self.roadside_rc}) ---\n{self.roadside_out[-4000:]}')


def _read(path) -> str:
    try:
        with open(path, errors='replace') as f:
            return f.read()
    except OSError:
        return ''


def run_split(pair: HostPair, launch: List[str], env: dict, mode: str, run_dir,
              vision: bool = False, timeout: float = 300.0,
              transports: Optional[str] = 'UDPv4') -> SplitRun:
    """One launcher per namespace (``launch`` + ``--only`` + ``--log-dir``): the roadside
    first, then the centre; the centre's bridge is required, so its launcher exits when the
    run is over; then the roadside launcher (no required node) gets SIGINT."""
    import signal
    import time
    from pathlib import Path
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    rx0 = {ns: pair.rx_bytes(ns) for ns in pair.names}
    procs = {}
    files = {}
    try:
        for ns, nodes, name in ((pair.roadside, roadside_nodes(vision), 'roadside'),
                                (pair.centre, CENTRE_NODES, 'centre')):
            files[name] = run_dir / f'{name}.out'
            cmd = pair.command(ns, launch + ['--only', ','.join(nodes),
                                             '--log-dir', str(run_dir / name)])
            with open(files[name], 'w') as out:
                procs[name] = subprocess.Popen(cmd, env=discovery_env(env, pair, ns, mode,
                                                                   transports),
                                               stdout=out, stderr=subprocess.STDOUT,
                                               stdin=subprocess.DEVNULL,
                                               start_new_session=True)
        try:
            centre_rc = procs['centre'].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            centre_rc = None
            procs['centre'].send_signal(signal.SIGINT)
            try:
                procs['centre'].wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass
        procs['roadside'].send_signal(signal.SIGINT)
        try:
            roadside_rc = procs['roadside'].wait(timeout=40)
        except subprocess.TimeoutExpired:
            roadside_rc = None
        time.sleep(0.1)
    finally:
        for p in procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, 9)
                except ProcessLookupError:
                    pass
                p.wait(timeout=10)
    rx = {ns: pair.rx_bytes(ns) - rx0[ns] for ns in pair.names}
    return SplitRun(run_dir / 'centre', centre_rc, roadside_rc, _read(files['centre']),
                    _read(files['roadside']), rx)


# a publisher in one namespace, a node in the other that waits for it in the ROS graph
_PROBE = r"""
import sys, time
import rclpy
from std_msgs.msg import UInt64
rclpy.init()
node = rclpy.create_node('ttcx_netns_probe_' + sys.argv[1])
if sys.argv[1] == 'pub':
    pub = node.create_publisher(UInt64, '/ttcx_netns_probe', 10)
    end = time.monotonic() + float(sys.argv[2])
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    sys.exit(0)
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
    if node.count_publishers('/ttcx_netns_probe') >= 1:
        print('HEARD', flush=True)
        sys.exit(0)
print('NOT HEARD', flush=True)
sys.exit(1)
"""


def hears_across(pair: HostPair, env: dict, mode: str, seconds: float = 8.0) -> bool:
    """Whether a node in the centre discovers a publisher in the roadside namespace within
    ``seconds`` under discovery ``mode`` (same domain, the environment of ``run_split``)."""
    import sys
    pub = subprocess.Popen(pair.command(pair.roadside, [sys.executable, '-c', _PROBE, 'pub',
                                                        str(seconds + 5)]),
                           env=discovery_env(env, pair, pair.roadside, mode),
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        sub = subprocess.run(pair.command(pair.centre, [sys.executable, '-c', _PROBE, 'sub',
                                                        str(seconds)]),
                             env=discovery_env(env, pair, pair.centre, mode),
                             capture_output=True, text=True, timeout=seconds + 30)
        return sub.returncode == 0 and 'HEARD' in sub.stdout
    finally:
        pub.kill()
        pub.wait(timeout=10)
