"""Shared fixtures: every test that starts processes gets its own free ROS_DOMAIN_ID and
localhost-only discovery, so test runs (and tests) never hear each other."""

import os
from pathlib import Path
import subprocess
import sys
import time

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'tests'))

from ttcx_bringup.launcher import pick_domain  # noqa: E402

# Launcher options for a lockstep graph test whose result must not depend on how fast the
# machine is: every wall-clock wait of the run (the bridge for the decisions, the controllers for
# their peers' actions, the predictor for the cameras' observations) becomes two minutes, so a
# slow or busy machine delays the run instead of changing it (a timeout there is then a real
# fault: a node that never answered).
PATIENT = ['--set', 'sumo_bridge.lockstep_timeout_s=120.0',
           '--set', 'controller_*.peer_timeout_s=120.0',
           '--set', 'predictor.step_timeout_s=120.0']


@pytest.fixture
def ros_env():
    """Environment for child processes: a domain nobody on this host uses, LOCALHOST discovery."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(pick_domain())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    return env


@pytest.fixture
def same_domain(ros_env, monkeypatch):
    """Put this test process on the children's domain (for in-test rclpy nodes)."""
    monkeypatch.setenv('ROS_DOMAIN_ID', ros_env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return ros_env


class LineWaiter:
    """Collects a child's output lines on a thread; ``wait_for`` blocks until a line matches."""

    def __init__(self, popen: subprocess.Popen):
        import threading
        self.popen = popen
        self.lines = []
        self.cv = threading.Condition()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for raw in iter(self.popen.stdout.readline, ''):
            with self.cv:
                self.lines.append(raw.rstrip('\n'))
                self.cv.notify_all()

    def wait_for(self, text: str, timeout: float = 30.0, count: int = 1) -> str:
        end = time.monotonic() + timeout
        with self.cv:
            while True:
                hits = [ln for ln in self.lines if text in ln]
                if len(hits) >= count:
                    return hits[count - 1]
                left = end - time.monotonic()
                if left <= 0 or (self.popen.poll() is not None and not self.thread.is_alive()):
                    raise AssertionError(f'no {count} line(s) with {text!r} within {timeout} s; '
                                         'output:\n' + '\n'.join(self.lines[-60:]))
                self.cv.wait(min(left, 0.2))

    def text(self) -> str:
        self.thread.join(timeout=5)
        return '\n'.join(self.lines)


@pytest.fixture
def spawn():
    """Start a child process with line capture; every child is killed at teardown."""
    children = []

    def _spawn(cmd, env, **kw):
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, start_new_session=True, cwd=kw.pop('cwd', ROOT), **kw)
        children.append(p)
        return p, LineWaiter(p)

    yield _spawn
    for p in children:
        if p.poll() is None:
            try:
                os.killpg(p.pid, 9)
            except ProcessLookupError:
                pass
            p.wait(timeout=10)
