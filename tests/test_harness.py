"""The graph harness (ttcx_bringup.harness) that the fault drill, the fuzzer and the graph tests
share: output lines with their times, the launcher's pids, a watcher's hold reaching a late
bridge-side subscriber."""

import subprocess
import sys
import time

from ttcx_bringup.harness import graph_env, GraphProcess, HOLD_OPEN, ProcessOutput, Watcher


def lines_of(script: str, text_mode: bool = True):
    p = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=text_mode)
    return p, ProcessOutput(p)


def test_output_lines_are_waited_for_found_after_a_time_and_copied(tmp_path):
    p = subprocess.Popen([sys.executable, '-c', 'import time\nprint("a 1", flush=True)\n'
                          'time.sleep(0.3)\nprint("b 2", flush=True)\nprint("a 3")'],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # bytes
    out = ProcessOutput(p, tmp_path / 'copy.log')
    assert out.wait_for('b ', timeout=20) == 'b 2'
    t_b = out.first(r'^b (\d)')[0]
    assert out.wait_for('a ', timeout=20, count=2) == 'a 3'
    assert out.first(r'^a (\d)', after=t_b)[1].group(1) == '3'
    assert [m.group(1) for _, m in out.all(r'^a (\d)')] == ['1', '3']
    assert p.wait(timeout=20) == 0
    assert out.text() == 'a 1\nb 2\na 3' and out.tail(1) == 'a 3'
    assert (tmp_path / 'copy.log').read_text() == 'a 1\nb 2\na 3\n'


def test_waiting_for_a_line_that_never_comes_fails_with_the_output():
    p, out = lines_of('print("only this")')
    try:
        out.wait_for('never', timeout=20)
    except AssertionError as e:
        assert 'only this' in str(e)  # the process ended: no need to wait the 20 s
    else:
        raise AssertionError('wait_for returned')
    p.wait(timeout=20)


def test_the_newest_start_of_a_node_gives_its_pid():
    p, out = lines_of('print("[ttcx_launch] started predictor (pid 11)")\n'
                      'print("[ttcx_launch] started predictor_2 (pid 12)")\n'
                      'print("[ttcx_launch] started predictor (pid 13)")')
    p.wait(timeout=20)
    out.text()
    g = GraphProcess(p, out, graph_env(domain=7), None)
    assert g.domain == 7 and g.pid_of('predictor')[1] == 13
    assert g.pid_of('predictor_2')[1] == 12 and g.pid_of('monitor') is None
    assert g.pid_of('predictor', after=time.monotonic() + 1) is None


def test_a_hold_reaches_a_subscriber_that_joins_later_and_only_opens(ros_env):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import UInt64
    from ttcx_core import names
    from ttcx_core.ros import ros_io
    domain = int(ros_env['ROS_DOMAIN_ID'])
    w = Watcher(domain, 'ttcx_test_watcher', hold=3)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('ttcx_test_bridge_side', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got = []
    try:
        w.hold_before(5)
        w.hold_before(4)  # lower: not sent
        node.create_subscription(UInt64, names.TOPIC_LOCKSTEP_HOLD,
                                 lambda m: got.append(m.data), ros_io.QOS_LATCHED)
        end = time.monotonic() + 30
        while not got and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert got == [5]  # latched: the last hold, for a late joiner
        w.release()
        end = time.monotonic() + 30
        while got[-1] != HOLD_OPEN and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert got[-1] == HOLD_OPEN and w.held_before == HOLD_OPEN
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        w.close()


def test_a_late_action_keeps_the_time_it_was_published(ros_env):
    """The fault drill tells a killed controller's actions from its successor's by when they
    were published (DDS's source timestamp), not when the watcher heard them: an action that
    waits 0.5 s to be taken keeps the time of its publication."""
    import rclpy
    from ttcx_core import names
    from ttcx_core.ros import ros_io
    from ttcx_msgs.msg import CameraAction
    domain = int(ros_env['ROS_DOMAIN_ID'])
    w = Watcher(domain, 'ttcx_test_watcher_actions')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('ttcx_test_controller_side', context=ctx)
    pub = node.create_publisher(CameraAction, names.TOPIC_CAMERA_ACTIONS, ros_io.QOS_STEP)
    try:
        end = time.monotonic() + 30
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.05)
        w.running = False  # the watcher stops taking messages
        w.thread.join(timeout=5)
        sent = time.monotonic()
        pub.publish(CameraAction(camera_id='2', step=7, orientation=1))
        time.sleep(0.5)
        end = time.monotonic() + 30
        while not w.actions and time.monotonic() < end:
            w.executor.spin_once(timeout_sec=0.05)
        (heard, camera, step, orientation, published), = w.actions
        assert (camera, step, orientation) == ('2', 7, 1)
        assert heard >= sent + 0.5 and abs(published - sent) < 0.2, (sent, published, heard)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        w.close()
