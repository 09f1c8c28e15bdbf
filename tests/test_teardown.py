"""The teardown watchdog (ttcx_core.ros.ros_io.arm_teardown_watchdog): a node whose stop hangs
(in its teardown, in a callback the executor never comes back from, or, after it ended itself,
in its exit) still exits within its grace, says where it hung, and the launcher keeps the exit
code it meant."""

import signal
import sys
from types import SimpleNamespace

import pytest

from conftest import ROOT

STUCK = [sys.executable, str(ROOT / 'tests/helpers/stuck_node.py')]


@pytest.mark.parametrize('mode, frame', [('teardown', 'in destroy_node'), ('spin', 'in tick')])
def test_a_node_stuck_after_sigint_is_ended_by_its_watchdog_with_its_stacks(
        spawn, ros_env, tmp_path, mode, frame):
    env = dict(ros_env, TTCX_TEARDOWN_GRACE_S='6', TTCX_EXIT_NOTE=str(tmp_path / 'note'))
    proc, out = spawn(STUCK + [mode], env)
    out.wait_for('READY', timeout=60)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == -signal.SIGALRM, out.text()
    out.wait_for(frame, timeout=60)  # the output is read on a thread of its own: until its end
    assert 'Timeout (0:00:03)!' in out.text()  # the stacks half-way
    assert not (tmp_path / 'note').exists()  # stopped on request: it meant exit code 0


def test_a_node_that_ends_itself_and_hangs_leaves_the_code_it_meant(spawn, ros_env, tmp_path):
    """Past its nodes' own last work a process has RCL_TEARDOWN_S, however long its grace."""
    from ttcx_core.ros.ros_io import RCL_TEARDOWN_S
    note = tmp_path / 'note'
    env = dict(ros_env, TTCX_TEARDOWN_GRACE_S='300', TTCX_EXIT_NOTE=str(note))
    proc, out = spawn(STUCK + ['exit3'], env)  # SystemExit(3) from a callback, then its exit
    assert proc.wait(timeout=120) == -signal.SIGALRM, out.text()  # hangs (an atexit function)
    out.wait_for('in hang_at_exit', timeout=60)
    assert f'Timeout (0:00:0{RCL_TEARDOWN_S / 2:.6f})!' in out.text()
    assert note.read_text().strip() == '3'


def test_the_launcher_reads_a_watchdog_exit_as_the_code_the_node_meant(tmp_path, capsys):
    from ttcx_bringup.launcher import Launcher, teardown_grace
    (tmp_path / 'logs').mkdir()
    launcher = Launcher([], {}, tmp_path, max_respawns=0, sigint_timeout=10.0, color=False)
    assert launcher.teardown_grace_s == teardown_grace(10.0) == 8.0
    assert teardown_grace(1.0) == 1.0  # never below a second
    proc = SimpleNamespace(spec=SimpleNamespace(name='dashboard'),
                           popen=SimpleNamespace(returncode=-signal.SIGALRM))
    assert launcher.exit_code(proc) == 0  # no note: it was stopping on request
    assert 'WARNING: dashboard was still tearing down 8 s after it stopped' in \
        capsys.readouterr().out
    (tmp_path / 'logs/dashboard.exit').write_text('3\n')
    assert launcher.exit_code(proc) == 3
    assert 'meant: exit code 3' in capsys.readouterr().out
    proc.popen.returncode = -signal.SIGKILL  # anything else is what it is
    assert launcher.exit_code(proc) == -signal.SIGKILL


LAGGING = [sys.executable, str(ROOT / 'tests/helpers/lagging_recorder.py')]


@pytest.mark.parametrize('executor', ['events', 'single'])
@pytest.mark.parametrize('drain', ['drain', 'nodrain'])
def test_a_recording_node_stopped_while_it_lags_still_handles_what_it_was_sent(
        spawn, ros_env, tmp_path, executor, drain):
    """The monitor and the recorder (DRAIN_AT_EXIT) handle, after the stop, what their readers
    already hold: a monitor behind the graph on a busy machine once wrote a trace 5 steps short.
    The control (nodrain) is how every node stopped before: at once, the queue unread."""
    proc, out = spawn(LAGGING + [drain, executor], ros_env)
    out.wait_for('SENT 50', timeout=120)  # acknowledged: all 50 are in its reader's queue
    proc.send_signal(signal.SIGINT)  # the callback it lags in returns only now
    assert proc.wait(timeout=120) == 0, out.text()
    out.wait_for('HANDLED', timeout=60)
    handled = int(out.text().split('HANDLED ')[1].split()[0])
    assert handled == (50 if drain == 'drain' else 0), out.text()
    assert ('handled 50 messages that had arrived before the stop' in out.text()) == \
        (drain == 'drain'), out.text()
