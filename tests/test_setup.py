"""The set-up path: a no-op when nothing changed, clear errors, and repair of a damaged install."""

import os
from pathlib import Path
import shutil
import subprocess

import pytest

from conftest import ROOT

SETUP = ROOT / 'scripts/setup.sh'
VENV = Path(os.environ.get('TTCX_VENV', ROOT / '.venv'))


def clean_env(**extra):
    """What a new shell has: no venv, no overlay, no ROS variables."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('ROS_', 'AMENT_', 'COLCON_', 'CMAKE_', 'PYTHON', 'VIRTUAL_ENV',
                                 '_ROS_WHEELS'))
           and k not in ('LD_LIBRARY_PATH',)}
    env['PATH'] = ':'.join(p for p in env['PATH'].split(':') if str(VENV) not in p)
    env.update(extra)
    return env


def run(cmd, env, cwd=ROOT, timeout=900):
    return subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_setup_is_a_no_op_when_nothing_changed():
    r = run(['bash', str(SETUP)], clean_env())
    assert r.returncode == 0, r.stderr
    assert 'venv up to date' in r.stderr and 'workspace up to date' in r.stderr


def test_setup_rejects_an_unknown_option():
    r = run(['bash', str(SETUP), '--frobnicate'], clean_env())
    assert r.returncode == 2 and "unknown option '--frobnicate'" in r.stderr


def test_setup_refuses_a_wrong_python_with_a_clear_message(tmp_path):
    fake = tmp_path / 'python3.9'
    fake.write_text('#!/bin/sh\necho "Python 3.9.2" >&2; exit 1\n')
    fake.chmod(0o755)
    r = run(['bash', str(SETUP)], clean_env(PYTHON=str(fake)))
    assert r.returncode != 0 and 'prerequisites not met' in r.stderr


def copy_checkout(dest: Path) -> Path:
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dest / f)
    return dest


@pytest.mark.slow
def test_an_interrupted_or_damaged_workspace_is_repaired_by_rerunning(tmp_path):
    """A copy of the checkout sharing this venv: build it, damage it two ways, re-run."""
    repo = copy_checkout(tmp_path / 'repo')
    env = clean_env(TTCX_VENV=str(VENV))
    setup = ['bash', str(repo / 'scripts/setup.sh')]
    first = run(setup, env)
    assert first.returncode == 0, first.stderr[-3000:]
    assert 'building ros_ws' in first.stderr
    # 1. files deleted from the install tree: the stamp still matches, the health check catches it
    lib = repo / 'ros_ws/install/ttcx_msgs/lib'
    shutil.rmtree(next(lib.glob('python3*/site-packages/ttcx_msgs')))
    r = run(setup, env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert 'health check failed' in r.stderr and 'rebuilding it' in r.stderr
    # 2. a build interrupted half-way: no stamp, half a build tree
    (repo / 'ros_ws/install/.ttcx-ws-stamp').unlink()
    (repo / 'ros_ws/build/.ttcx-ok').unlink()
    shutil.rmtree(repo / 'ros_ws/build/ttcx_msgs/rosidl_generator_py')
    r = run(setup, env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert 'building ros_ws' in r.stderr
    ok = run(['bash', '-c', '. scripts/env.sh && python -c "import ttcx_msgs.msg as m; '
              'print(m.LinkState.STATUS_FUSED)"'], env, cwd=repo)
    assert ok.returncode == 0 and ok.stdout.strip() == '2', ok.stderr
