"""The script launcher: a 2-node graph as separate processes over DDS, a killed node detected
(or respawned), a clean SIGINT shutdown, and bad graphs rejected before anything starts."""

import os
import re
import signal

from conftest import LAUNCHER, ROOT

LAUNCH = LAUNCHER
GRAPH = str(ROOT / 'tests/graphs/two_nodes.yaml')


def pid_of(out, node):
    line = out.wait_for(f'started {node} (pid', timeout=20)
    return int(re.search(r'pid (\d+)', line).group(1))


def start_graph(spawn, env, tmp_path, *extra):
    proc, out = spawn(LAUNCH + [GRAPH, '--log-dir', str(tmp_path / 'run'), *extra], env)
    # the controller only reports its camera after the network arrived from the other process
    out.wait_for('[network] [INFO]', timeout=30)
    out.wait_for('[controller_1] [INFO]', timeout=30)
    out.wait_for('camera 1 at node 1: policy round_robin', timeout=30)
    return proc, out


def test_two_nodes_talk_and_stop_cleanly_on_sigint(spawn, ros_env, tmp_path):
    proc, out = start_graph(spawn, ros_env, tmp_path)
    assert f'ROS_DOMAIN_ID={ros_env["ROS_DOMAIN_ID"]}' in out.wait_for('graph ')
    os.killpg(proc.pid, signal.SIGINT)  # like Ctrl-C in a terminal: the launcher's group only
    assert proc.wait(timeout=30) == 0, out.text()
    text = out.text()
    assert 'shutting down: SIGINT received' in text
    assert 'network=exit code 0' in text and 'controller_1=exit code 0' in text, text
    # per-node logs were kept
    assert 'policy round_robin' in (tmp_path / 'run/logs/controller_1.log').read_text()


def test_a_killed_node_is_detected_and_the_graph_exits_nonzero(spawn, ros_env, tmp_path):
    proc, out = start_graph(spawn, ros_env, tmp_path)
    os.kill(pid_of(out, 'controller_1'), signal.SIGKILL)
    assert proc.wait(timeout=30) == 1, out.text()
    text = out.text()
    assert 'controller_1 died unexpectedly (killed by SIGKILL)' in text
    assert 'network=exit code 0' in text  # the rest was shut down cleanly


def test_a_killed_node_is_respawned_with_respawn(spawn, ros_env, tmp_path):
    proc, out = start_graph(spawn, ros_env, tmp_path, '--respawn')
    first = pid_of(out, 'controller_1')
    os.kill(first, signal.SIGKILL)
    out.wait_for('respawn 1/5', timeout=20)
    started = out.wait_for('started controller_1 (pid', count=2)
    second = int(re.search(r'pid (\d+)', started).group(1))
    assert second != first
    out.wait_for('camera 1 at node 1: policy round_robin', timeout=30, count=2)
    # killed again: the next respawn waits twice as long (a node that keeps dying backs off)
    os.kill(second, signal.SIGKILL)
    out.wait_for('respawn 2/5 in 0.5 s', timeout=20)
    out.wait_for('camera 1 at node 1: policy round_robin', timeout=60, count=3)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 0, out.text()
    text = out.text()
    assert 'respawn 1/5 in 0.25 s' in text
    assert 'controller_1=exit code 0 (respawned 2x)' in text


def test_respawn_delays_double_from_the_first_and_stop_at_the_cap():
    from ttcx_bringup.launcher import respawn_delay, RESPAWN_DELAY_MAX_S
    assert [respawn_delay(0.25, n) for n in range(1, 6)] == [0.25, 0.5, 1.0, 2.0, 4.0]
    assert respawn_delay(1.0, 1) == 1.0
    assert respawn_delay(0.25, 20) == RESPAWN_DELAY_MAX_S
    assert respawn_delay(-1.0, 1) == 0.0


def run_and_fail(spawn, env, *args):
    proc, out = spawn(LAUNCH + list(args), env)
    assert proc.wait(timeout=30) == 2
    text = out.text()
    assert 'started' not in text, 'nothing may start when the graph is wrong'
    return text


def test_unknown_node_and_missing_params_file_are_rejected_before_starting(spawn, ros_env,
                                                                          tmp_path):
    text = run_and_fail(spawn, ros_env, GRAPH, '--only', 'network,controller_9')
    assert "--only: unknown node 'controller_9' (nodes: network, controller_1)" in text
    text = run_and_fail(spawn, ros_env, GRAPH, '--set', 'ghost.seed=1')
    assert "unknown node 'ghost'" in text
    text = run_and_fail(spawn, ros_env, GRAPH, '--params-file', f'network={tmp_path}/nope.yaml')
    assert 'parameters file' in text and 'nope.yaml' in text and 'not found' in text
    bad = tmp_path / 'bad.yaml'
    bad.write_text(open(GRAPH).read().replace('executable: controller_node',
                                              'executable: controler_node'))
    text = run_and_fail(spawn, ros_env, str(bad))
    assert "package 'ttcx_controller' has no executable 'controler_node'" in text
    assert 'controller_node' in text  # and it says what exists
    missing = tmp_path / 'missing_params.yaml'
    missing.write_text(open(GRAPH).read().replace('ttcx_controller/controller.yaml',
                                                  'ttcx_controller/nothere.yaml'))
    text = run_and_fail(spawn, ros_env, str(missing))
    assert "parameters file 'ttcx_controller/nothere.yaml' not found" in text


def test_dry_run_prints_commands_with_isolated_parameters(spawn, ros_env, tmp_path):
    proc, out = spawn(LAUNCH + [GRAPH, '--dry-run', '--log-dir', str(tmp_path),
                                '--set', 'controller_1.camera_id=1'], ros_env)
    assert proc.wait(timeout=30) == 0
    text = out.text()
    assert '__node:=controller_1' in text and '__node:=network' in text
    params = (tmp_path / 'params/controller_1.yaml').read_text()
    assert "camera_id: '1'" in params  # stays a string even though 1 parses as an integer


def test_nice_on_the_command_line_lowers_the_nodes_it_names_and_a_bad_one_is_refused(
        spawn, ros_env, tmp_path):
    """``--nice monitor,controller_*=10`` (names or patterns) sets what a graph's ``nice`` key
    would, for this run, also after ``--no-nice``; the others keep their priority."""
    flatbush = str(ROOT / 'graphs/flatbush.yaml')
    proc, out = spawn(LAUNCH + [flatbush, '--dry-run', '--log-dir', str(tmp_path), '--no-nice',
                                '--nice', 'monitor,controller_*=10', '--nice', 'dashboard=3'],
                      ros_env)
    assert proc.wait(timeout=30) == 0, out.text()
    starts = {re.search(r'__node:=(\w+)', ln).group(1): ln for ln in out.text().splitlines()
              if '__node:=' in ln}
    lowered = {n for n, ln in starts.items() if ln.startswith('nice -n 10 ')}
    assert lowered == {'monitor'} | {f'controller_{c}' for c in '123456'}, starts
    assert starts['dashboard'].startswith('nice -n 3 ')
    assert not starts['sumo_bridge'].startswith('nice') and \
        not starts['predictor'].startswith('nice')
    for bad, says in (('monitor=20', 'N from 0 to 19'), ('monitor=x', 'N from 0 to 19'),
                      ('=5', 'NODE[,NODE...]=N'), ('monitor', 'NODE[,NODE...]=N'),
                      ('nosuch,monitor=5', "no node matches 'nosuch'")):
        text = run_and_fail(spawn, ros_env, flatbush, '--dry-run', '--nice', bad)
        assert says in text, (bad, text)


def test_a_set_pattern_sets_the_parameter_of_every_matching_node_and_of_no_other(
        spawn, ros_env, tmp_path):
    flatbush = str(ROOT / 'graphs/flatbush.yaml')
    proc, out = spawn(LAUNCH + [flatbush, '--dry-run', '--log-dir', str(tmp_path),
                                '--set', 'controller_*.peer_timeout_s=30.0'], ros_env)
    assert proc.wait(timeout=30) == 0, out.text()
    for c in '123456':
        assert 'peer_timeout_s: 30.0' in (tmp_path / f'params/controller_{c}.yaml').read_text()
    assert 'peer_timeout_s' not in (tmp_path / 'params/predictor.yaml').read_text()
    proc, out = spawn(LAUNCH + [flatbush, '--dry-run', '--log-dir', str(tmp_path / 'b'),
                                '--set', 'camera_*.x=1'], ros_env)
    assert proc.wait(timeout=30) == 2
    assert "no node matches 'camera_*'" in out.text()


def test_vision_arg_starts_a_detector_per_listed_camera_and_renders_them(spawn, ros_env,
                                                                         tmp_path):
    flatbush = str(ROOT / 'graphs/flatbush.yaml')
    proc, out = spawn(LAUNCH + [flatbush, '--dry-run', '--log-dir', str(tmp_path),
                                '--arg', 'vision=1,3'], ros_env)
    assert proc.wait(timeout=30) == 0, out.text()
    text = out.text()
    assert '__node:=detector_1' in text and '__node:=detector_3' in text
    assert '__node:=detector_2' not in text
    assert 'render_cameras: 1,3' in (tmp_path / 'params/sumo_bridge.yaml').read_text()
    assert 'image_topic: /ttcx/camera_3/image' in \
        (tmp_path / 'params/detector_3.yaml').read_text()
    # the default: no detector at all
    proc, out = spawn(LAUNCH + [flatbush, '--dry-run', '--log-dir', str(tmp_path / 'b')],
                      ros_env)
    assert proc.wait(timeout=30) == 0 and '__node:=detector_' not in out.text()
    proc, out = spawn(LAUNCH + [flatbush, '--dry-run', '--log-dir', str(tmp_path / 'c'),
                                '--arg', 'vision=1,9'], ros_env)
    assert proc.wait(timeout=30) == 2
    assert 'names cameras 9 that the run does not have' in out.text()


def test_the_executor_option_reaches_every_node_and_only_allowed_nodes_spin_on_events(
        monkeypatch):
    from ttcx_bringup.launcher import build_env, parse_args
    from ttcx_core.names import ENV_EXECUTOR
    from ttcx_core.ros.ros_io import events_allowed
    from ttcx_sim_bridge.bridge_node import Bridge
    from ttcx_sim_bridge.monitor_node import Monitor
    assert build_env(parse_args([GRAPH]))[ENV_EXECUTOR] == 'events'
    assert build_env(parse_args([GRAPH, '--executor', 'single']))[ENV_EXECUTOR] == 'single'

    class Plain:  # a node class that does not say it can (a timer on /clock, say)
        pass

    monkeypatch.setenv(ENV_EXECUTOR, 'events')
    assert events_allowed([Bridge]) and events_allowed([Bridge, Monitor])
    assert not events_allowed([Bridge, Plain]) and not events_allowed([])
    monkeypatch.setenv(ENV_EXECUTOR, 'single')
    assert not events_allowed([Bridge])


def test_a_node_with_nice_runs_below_the_others_and_a_bad_nice_is_refused(spawn, ros_env,
                                                                            tmp_path):
    """Each node is its own session, so with autogroup scheduling its session's group carries
    the priority (/proc/<pid>/autogroup); the process's own nice is set too."""
    graph = tmp_path / 'nice.yaml'
    graph.write_text(open(GRAPH).read().replace(
        '    parameters: {scenario: "${scenario}"}',
        '    parameters: {scenario: "${scenario}"}\n    nice: 7'))
    proc, out = spawn(LAUNCH + [str(graph), '--log-dir', str(tmp_path / 'run')], ros_env)
    network, controller = pid_of(out, 'network'), pid_of(out, 'controller_1')
    out.wait_for('camera 1 at node 1: policy round_robin', timeout=30)
    for pid, nice in ((network, 7), (controller, 0)):
        autogroup = f'/proc/{pid}/autogroup'
        if os.path.exists(autogroup):
            assert open(autogroup).read().split()[-1] == str(nice)
        assert os.getpriority(os.PRIO_PROCESS, pid) == nice
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=30) == 0, out.text()
    # --dry-run shows it as a shell would start it; --no-nice drops it
    for extra, shown in (((), True), (('--no-nice',), False)):
        p, o = spawn(LAUNCH + [str(graph), '--dry-run', '--log-dir', str(tmp_path / 'dry'),
                               *extra], ros_env)
        assert p.wait(timeout=30) == 0
        lines = [ln for ln in o.text().splitlines() if '__node:=network' in ln]
        assert lines and lines[0].startswith('nice -n 7 ') == shown, lines
    for bad in ('25', 'high', 'true'):
        graph.write_text(open(GRAPH).read().replace(
            '    parameters: {scenario: "${scenario}"}',
            f'    parameters: {{scenario: "${{scenario}}"}}\n    nice: {bad}'))
        text = run_and_fail(spawn, ros_env, str(graph))
        assert 'nodes[0].nice' in text and 'not an integer from 0 to 19' in text, text
