"""Launch a graph on a free ROS domain and watch it: the one harness of the fault drill
(``scripts/fault_drill.py``), the fuzzer (``scripts/fuzz_graph.py``) and the graph tests.

- :class:`ProcessOutput` keeps a child's output lines with the wall time each arrived (and a
  copy in a file); tests wait for a line, the drill times its events from them.
- :func:`start_graph` starts ``python -m ttcx_bringup.launcher GRAPH`` on a free
  ``ROS_DOMAIN_ID`` (localhost discovery) in its own process group: :class:`GraphProcess`.
- :class:`Watcher` is an rclpy node of this process on that domain, spinning on its own thread
  (its own rclpy context, so one process can watch several graphs one after the other). It
  records what the graph publishes (ground truth steps, observations, fused states, camera
  actions, forecasts, routes, each node's ``rejected_total`` on /diagnostics) and *holds* a bridge
  started with ``lockstep_hold``: :meth:`Watcher.hold_before` lets it publish only the steps
  before an index, so a harness acts at a given step without racing the run.

rclpy and the message packages are imported when a :class:`Watcher` is made, never at the top,
so the launcher side works without a ROS context.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional, Sequence

from .launcher import pick_domain

HOLD_OPEN = 2 ** 63 - 1  # a hold past every step


def graph_env(env: Optional[Dict[str, str]] = None, domain: Optional[int] = None) -> Dict:
    """``env`` (default: this process's) on a free ROS domain with localhost discovery and
    unbuffered child output."""
    out = dict(os.environ if env is None else env)
    out['ROS_DOMAIN_ID'] = str(pick_domain() if domain is None else domain)
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = out.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or \
        'LOCALHOST'
    out['PYTHONUNBUFFERED'] = '1'
    out['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    return out


class ProcessOutput:
    """The output lines of ``popen`` (text or bytes), each with the ``time.monotonic()`` it was
    read at, copied to ``copy_to`` when given."""

    def __init__(self, popen: subprocess.Popen, copy_to: Optional[Path] = None):
        self.popen = popen
        self.lines: List[tuple] = []  # (wall, text)
        self.cv = threading.Condition()
        self.file = open(copy_to, 'w') if copy_to is not None else None
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        empty = b'' if not isinstance(getattr(self.popen.stdout, 'encoding', None), str) \
            else ''
        for raw in iter(self.popen.stdout.readline, empty):
            text = raw.decode(errors='replace') if isinstance(raw, bytes) else raw
            text = text.rstrip('\n')
            with self.cv:
                self.lines.append((time.monotonic(), text))
                self.cv.notify_all()
            if self.file is not None:
                self.file.write(text + '\n')
                self.file.flush()
        if self.file is not None:
            self.file.close()

    def _done(self) -> bool:
        return self.popen.poll() is not None and not self.thread.is_alive()

    def wait_for(self, text: str, timeout: float = 30.0, count: int = 1) -> str:
        """The ``count``-th line holding ``text``; AssertionError (with the last lines) when it
        did not come within ``timeout`` s or the process ended without it."""
        end = time.monotonic() + timeout
        with self.cv:
            while True:
                hits = [ln for _, ln in self.lines if text in ln]
                if len(hits) >= count:
                    return hits[count - 1]
                left = end - time.monotonic()
                if left <= 0 or self._done():
                    raise AssertionError(
                        f'no {count} line(s) with {text!r} within {timeout} s; output:\n' +
                        '\n'.join(ln for _, ln in self.lines[-60:]))  # (cv held: no tail())
                self.cv.wait(min(left, 0.2))

    def first(self, pattern: str, after: float = 0.0):
        """(wall, match) of the first line after ``after`` matching the regex, or None."""
        with self.cv:
            lines = list(self.lines)
        for t, text in lines:
            if t >= after:
                m = re.search(pattern, text)
                if m:
                    return t, m
        return None

    def all(self, pattern: str) -> List[tuple]:
        """Every (wall, match) of the regex ``pattern``."""
        with self.cv:
            lines = list(self.lines)
        return [(t, m) for t, text in lines for m in [re.search(pattern, text)] if m]

    def tail(self, n: int = 60) -> str:
        """The last ``n`` lines so far."""
        with self.cv:
            return '\n'.join(ln for _, ln in self.lines[-n:])

    def text(self) -> str:
        """Every line, once the process closed its output (or after 5 s)."""
        self.thread.join(timeout=5)
        with self.cv:
            return '\n'.join(ln for _, ln in self.lines)


class GraphProcess:
    """A launcher process (see :func:`start_graph`)."""

    def __init__(self, popen, output: ProcessOutput, env: Dict[str, str], run_dir: Path):
        self.popen, self.output, self.env, self.run_dir = popen, output, env, run_dir
        self.domain = int(env['ROS_DOMAIN_ID'])

    def alive(self) -> bool:
        return self.popen.poll() is None

    def pid_of(self, name: str, after: float = 0.0):
        """(wall, pid) of the newest start of node ``name`` after ``after``, or None."""
        hit = None
        for t, m in self.output.all(rf'\[ttcx_launch\] started {re.escape(name)} \(pid (\d+)\)'):
            if t >= after:
                hit = (t, int(m.group(1)))
        return hit

    def wait(self, timeout: float) -> Optional[int]:
        """The launcher's exit code, or None when it still runs after ``timeout`` s."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 60.0) -> int:
        """SIGINT to the graph (the launcher stops every node), SIGKILL after ``timeout``."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        self.output.thread.join(timeout=5)
        return self.popen.returncode

    def trace(self):
        """The monitor's ``trace.npz`` as a dict of arrays, or None."""
        import numpy as np
        f = self.run_dir / 'trace.npz'
        return dict(np.load(f)) if f.is_file() else None


def _has_arg(graph, name: str) -> bool:
    import yaml
    try:
        return name in ((yaml.safe_load(Path(graph).read_text()) or {}).get('args') or {})
    except (OSError, yaml.YAMLError, AttributeError):
        return False


def start_graph(graph, options: Sequence[str] = (), run_dir: Optional[Path] = None,
                env: Optional[Dict[str, str]] = None, log_name: str = 'launcher.log',
                stdout=None) -> GraphProcess:
    """Start the launcher on ``graph`` (a graph file) with launcher ``options`` on a free
    domain (``env``'s ROS_DOMAIN_ID when it has one from :func:`graph_env`); its run folder is
    ``run_dir``, its output goes to ``run_dir/log_name`` (or the open file ``stdout``)."""
    env = graph_env() if env is None else env
    run_dir = Path(run_dir) if run_dir is not None else Path(
        'runs') / time.strftime('graph-%Y%m%d-%H%M%S')
    run_dir.mkdir(parents=True, exist_ok=True)
    if _has_arg(graph, 'dashboard_port') and not any('dashboard_port=' in str(o)
                                                     for o in options):
        options = ['--arg', 'dashboard_port=0', *options]  # a drill never takes the demo's port
    cmd = [sys.executable, '-m', 'ttcx_bringup.launcher', str(graph),
           '--domain-id', env['ROS_DOMAIN_ID'], '--log-dir', str(run_dir), *options]
    popen = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, start_new_session=True)
    return GraphProcess(popen, ProcessOutput(popen, run_dir / log_name), env, run_dir)


class Watcher:
    """An rclpy node (own context) on ``domain`` that records what a graph publishes, with the
    ``time.monotonic()`` each message arrived, and holds its bridge (``hold``: start with the
    bridge held before step ``hold``; None = publish no hold)."""

    def __init__(self, domain: int, name: str = 'ttcx_watcher', network=None,
                 hold: Optional[int] = None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import UInt64
        from ttcx_core import names, validate
        from ttcx_core.ros import ros_io
        from ttcx_msgs.msg import (CameraAction, CameraObservation, CameraState, LinkForecast,
                                   LinkState, RouteRecommendation)
        self.rclpy, self._validate, self._hold_msg = rclpy, validate, UInt64
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain))
        self.node = rclpy.create_node(name, context=self.context)
        self.index = None if network is None else network.link_index()
        self.lock = threading.Lock()
        self.truth: Dict[int, float] = {}  # step -> wall time first heard
        self.fused: List[tuple] = []  # (wall, step)
        # (wall, camera, step, orientation, wall when it was published): the publication time
        # tells an instance's actions from its successor's even when the first arrive late
        self.actions: List[tuple] = []
        self.forecasts: List[tuple] = []  # (wall, step, warmup)
        self.routes: List[float] = []  # wall
        self.observations: List[tuple] = []  # (wall, camera, step, source)
        self.states: List[tuple] = []  # (wall, camera, state, orientation): CameraState
        self.rejected: Dict[str, int] = {}  # node -> highest rejected_total heard
        q = ros_io.QOS_STEP
        sub = self.node.create_subscription
        sub(LinkState, names.TOPIC_GROUND_TRUTH, self._truth, q)
        sub(LinkState, names.TOPIC_FUSED_STATE, self._fused, q)
        sub(CameraAction, names.TOPIC_CAMERA_ACTIONS, self._action, q)
        sub(RouteRecommendation, names.TOPIC_ROUTE, self._route, q)
        sub(LinkForecast, names.TOPIC_FORECAST, self._forecast, q)
        sub(CameraObservation, names.TOPIC_OBSERVATIONS, self._observation, ros_io.QOS_STEP)
        sub(CameraState, names.TOPIC_CAMERA_STATES, self._state, ros_io.QOS_STEP)
        sub(DiagnosticArray, '/diagnostics', self._diagnostics, 100)
        self.hold_pub = self.node.create_publisher(UInt64, names.TOPIC_LOCKSTEP_HOLD,
                                                   ros_io.QOS_LATCHED)
        self.held_before = -1
        if hold is not None:
            self.hold_before(hold)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        try:
            while self.running and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass

    # -- what it hears ---------------------------------------------------------------------
    def _truth(self, msg):
        # a harness that sends garbage on this topic hears it too: only a message the monitor
        # would accept is the bridge's
        if self.index is not None and self._validate.link_state_cause(msg, self.index, True):
            return
        with self.lock:
            self.truth.setdefault(int(msg.step), time.monotonic())

    def _fused(self, msg):
        with self.lock:
            self.fused.append((time.monotonic(), msg.step))

    def _action(self, msg, info):
        now, real = time.monotonic(), time.time_ns()
        # DDS's source timestamp (the writer's system clock at publication) on this process's
        # monotonic axis; without one (an RMW that gives none), the arrival
        src = info.get('source_timestamp') if isinstance(info, dict) else None
        published = now - max(0, real - src) / 1e9 if src else now
        with self.lock:
            self.actions.append((now, msg.camera_id, msg.step, msg.orientation, published))

    def _forecast(self, msg):
        with self.lock:
            self.forecasts.append((time.monotonic(), msg.step, msg.warmup))

    def _observation(self, msg):
        with self.lock:
            self.observations.append((time.monotonic(), msg.camera_id, msg.step, msg.source))

    def _state(self, msg):
        with self.lock:
            self.states.append((time.monotonic(), msg.camera_id, msg.state, msg.orientation))

    def _route(self, _msg):
        with self.lock:
            self.routes.append(time.monotonic())

    def _diagnostics(self, arr):
        for st in arr.status:
            if st.name.startswith('ttcx ') and ':' not in st.name:
                v = {kv.key: kv.value for kv in st.values}.get('rejected_total')
                if v is not None:
                    with self.lock:
                        name = st.name[5:]
                        self.rejected[name] = max(self.rejected.get(name, 0), int(v))

    def step(self) -> int:
        """The newest ground-truth step heard (-1: none yet)."""
        with self.lock:
            return max(self.truth) if self.truth else -1

    def wait_step(self, step: int, timeout: float, alive=lambda: True) -> bool:
        """Wait until step ``step`` was heard (False: ``timeout`` s passed or ``alive()`` went
        false first)."""
        end = time.monotonic() + timeout
        while self.step() < step:
            if time.monotonic() > end or not alive():
                return self.step() >= step
            time.sleep(0.02)
        return True

    def wait_fused(self, step: int, timeout: float, alive=lambda: True) -> Optional[float]:
        """Wait until the fused state of ``step`` was heard; :return: when it was first heard
        (``time.monotonic()``), None when ``timeout`` s passed or ``alive()`` went false."""
        end = time.monotonic() + timeout
        while True:
            with self.lock:
                heard = [t for t, s in self.fused if s == step]
            if heard:
                return min(heard)
            if time.monotonic() > end or not alive():
                return None
            time.sleep(0.02)

    def in_graph(self, name: str) -> bool:
        return name in self.node.get_node_names()

    # -- holding the bridge ----------------------------------------------------------------
    def hold_before(self, step: int):
        """Let the bridge publish the steps before index ``step`` (holds only open)."""
        step = min(int(step), HOLD_OPEN)
        if step > self.held_before:
            self.held_before = step
            self.hold_pub.publish(self._hold_msg(data=step))

    def release(self):
        """Let the run go to its end."""
        self.hold_before(HOLD_OPEN)

    def close(self):
        self.running = False
        self.thread.join(timeout=2)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
