"""Recording and replaying over DDS (ttcx_record): a short lockstep run of the Flatbush graph is
recorded into a rosbag2/MCAP bag (message count per topic = what was published), evaluated from
the bag (the monitor's own trace, array for array), and replayed into a fresh predictor, which
gives the same fused states as the recorded one; a recorder killed with SIGKILL leaves a bag
that recovers to a contiguous prefix of a publisher's sequence, losing at most one chunk."""

import math
import os
from pathlib import Path
import signal
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from conftest import FLATBUSH, LineWaiter, PATIENT, ROOT
from ttcx_bringup.launcher import pick_domain

LAUNCH = FLATBUSH
CLI = [sys.executable, '-m', 'ttcx_record.cli']
BEGIN, END = 420.0, 430.0
STEPS = int(END - BEGIN)
CAMERAS = 6


def exe(pkg, name):
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix(pkg), 'lib', pkg, name)


def share(pkg, *parts):
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory(pkg), *parts)


def new_env():
    env = dict(os.environ, ROS_DOMAIN_ID=str(pick_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
               RCUTILS_LOGGING_BUFFERED_STREAM='0')
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']  # for rclpy in this process
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def start(cmd, env):
    import subprocess
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, start_new_session=True, cwd=ROOT)
    return p, LineWaiter(p)


def stop(procs):
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


class Listener:
    """rclpy in this test process: keeps what each topic carries (raw CDR or messages)."""

    def __init__(self, topics, raw=True):
        from ttcx_record import bag
        from ttcx_record.recorder_node import message_class, rclpy_qos
        rclpy.init()
        self.node = rclpy.create_node('ttcx_test_listener')
        self.got = {t: [] for t in topics}
        for t in topics:
            msgtype, kind = bag.TOPICS[t]
            qos = rclpy_qos(kind)
            if kind == 'step':  # deeper than the graph's history: a whole test run
                qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.node.create_subscription(message_class(msgtype), t, self.got[t].append, qos,
                                          raw=raw)
        from diagnostic_msgs.msg import DiagnosticArray
        self.written = 0  # the recorder's messages_written, from its /diagnostics
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, 10)

    def spin_while(self, proc, timeout):
        end = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def _diagnostics(self, arr):
        for st in arr.status:
            if st.name == 'ttcx recorder':
                v = {kv.key: kv.value for kv in st.values}.get('messages_written')
                self.written = max(self.written, int(v or 0))

    def wait_recorded(self, expected, timeout: float, alive):
        """Until this listener heard ``expected`` (topic -> count) and the recorder's
        /diagnostics say it wrote as many messages as this listener heard in all."""
        end = time.monotonic() + timeout
        while True:
            heard = sum(len(v) for v in self.got.values())
            if all(len(self.got[t]) >= n for t, n in expected.items()) and \
                    self.written >= heard:
                return
            assert time.monotonic() < end and alive.poll() is None, \
                ({t: len(v) for t, v in self.got.items()}, self.written)
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """A 10-step lockstep run (bridge, STGP predictor, 6 PiCOL controllers, route planner,
    monitor) recorded by the recorder node; also heard by a listener in this process."""
    from ttcx_record import bag
    tmp = tmp_path_factory.mktemp('record')
    env = new_env()
    procs = []
    listener = Listener(list(bag.TOPICS))
    try:
        rec, rec_out = start([exe('ttcx_record', 'recorder'), '--ros-args',
                              '-p', f'output:={tmp / "day"}'], env)
        procs.append(rec)
        rec_out.wait_for('recording 9 topic(s)', timeout=30)
        t0 = time.monotonic()
        graph, graph_out = start(LAUNCH + PATIENT + ['--arg', f'begin_min={BEGIN}', '--arg',
                                           f'end_min={END}', '--log-dir', str(tmp / 'run'),
                                           # the monitor, the recorder and the listener
                                           '--set', 'sumo_bridge.min_truth_subscribers=3'], env)
        procs.append(graph)
        listener.spin_while(graph, 600)  # until the graph ends (the bound: a hung graph only)
        assert graph.wait(timeout=30) == 0, graph_out.text()
        graph_s = time.monotonic() - t0
        assert 'lockstep timeouts 0' in graph_out.text()
        # stop the recorder once it has written every message the listener heard (its
        # /diagnostics) and the listener has every step's messages; a busy machine makes that
        # later, never different
        listener.wait_recorded({'/ttcx/ground_truth': STEPS, '/ttcx/fused_state': STEPS,
                                '/ttcx/observations': STEPS * CAMERAS, '/clock': STEPS},
                               timeout=120, alive=rec)
        rec.send_signal(signal.SIGINT)
        assert rec.wait(timeout=20) == 0, rec_out.text()
        # the last message of the run (the forecast made when the last block closes) may still
        # be on its way to the listener: wait for what the bag holds, then compare in the test
        from ttcx_record import bag as _bag
        with _bag.BagReader(tmp / 'day') as r:
            in_bag = {t: n for t, (_, n) in r.info.topics.items()}
        end = time.monotonic() + 120
        while any(len(listener.got.get(t, ())) < n for t, n in in_bag.items()) and \
                time.monotonic() < end:
            rclpy.spin_once(listener.node, timeout_sec=0.05)
        heard = {t: len(v) for t, v in listener.got.items()}
    finally:
        listener.close()
        stop(procs)
    return {'bag': tmp / 'day', 'run': tmp / 'run', 'heard': heard, 'graph_s': graph_s,
            'recorder_log': rec_out.text()}


def test_a_recorded_lockstep_run_has_every_published_message(recorded):
    from ttcx_record import bag
    assert 'wrote' in recorded['recorder_log']
    with bag.BagReader(recorded['bag']) as r:
        info = r.info
        counts = {t: n for t, (_, n) in info.topics.items()}
        assert info.storage == 'mcap'
        # every topic of the graph, with its type
        assert {t: typ for t, (typ, _) in info.topics.items()} == \
            {t: typ for t, (typ, _) in bag.TOPICS.items()}
        steps = sorted(r.decode(raw, typ).step
                       for _, _, raw, typ in r.messages(['/ttcx/ground_truth']))
    print(f'bag counts {counts}; graph {recorded["graph_s"]:.1f} s')
    assert counts == recorded['heard']  # what the graph published, as a listener heard it
    assert steps == list(range(STEPS))
    assert counts['/ttcx/ground_truth'] == counts['/ttcx/fused_state'] == STEPS
    assert counts['/ttcx/observations'] == STEPS * CAMERAS
    assert counts['/ttcx/network'] >= 1
    assert counts['/clock'] == STEPS
    # what a standard rosbag2 tool needs: metadata.yaml naming the MCAP file, readable by
    # rosbags' AnyReader with nothing but the bag's own message definitions
    meta = (recorded['bag'] / 'metadata.yaml').read_text()
    assert 'storage_identifier: mcap' in meta and 'day.mcap' in meta
    from rosbags.highlevel import AnyReader
    with AnyReader([recorded['bag']]) as ar:
        conn = [c for c in ar.connections if c.topic == '/ttcx/fused_state']
        msgs = [ar.deserialize(raw, c.msgtype) for c, _, raw in ar.messages(connections=conn)]
    assert [m.step for m in msgs] == list(range(STEPS))


def test_the_evaluation_of_a_bag_is_the_monitors_trace_and_the_experiment_metrics(recorded,
                                                                                  tmp_path):
    import json
    import subprocess
    out = tmp_path / 'eval'
    res = subprocess.run(CLI + ['evaluate', str(recorded['bag']), '--out', str(out),
                                '--warmup-steps', '2'], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    live = np.load(recorded['run'] / 'trace.npz')
    mine = np.load(out / 'trace.npz')
    assert sorted(live.files) == sorted(mine.files)
    for k in live.files:
        assert np.array_equal(live[k], mine[k], equal_nan=live[k].dtype.kind == 'f'), k
    r = json.loads((out / 'eval.json').read_text())
    assert r['steps'] == STEPS and r['warmup_steps'] == 2
    assert 0 < r['network']['captured'] <= r['network']['oracle_bound'] <= 1
    assert set(r['links']) == set(str(x) for x in live['link_ids'])
    assert (out / 'eval.md').read_text().startswith('# Evaluation of')
    info = subprocess.run(CLI + ['info', str(recorded['bag'])], capture_output=True, text=True,
                          timeout=60)
    assert info.returncode == 0 and '/ttcx/observations' in info.stdout


def test_bad_bags_are_refused_with_one_line(tmp_path):
    import subprocess
    (tmp_path / 'notabag').mkdir()
    (tmp_path / 'notabag' / 'x.txt').write_text('hello')
    for cmd in (['evaluate', str(tmp_path / 'notabag')], ['info', str(tmp_path / 'missing')],
                ['reindex', str(tmp_path / 'notabag')]):
        res = subprocess.run(CLI + cmd, capture_output=True, text=True, timeout=60)
        assert res.returncode == 2, res.stdout + res.stderr
        assert res.stderr.startswith('error: ') and 'Traceback' not in res.stderr, res.stderr


def test_a_replay_through_a_fresh_predictor_gives_the_recorded_fused_states(recorded):
    from ttcx_msgs.msg import LinkForecast, LinkState
    from ttcx_record import bag
    with bag.BagReader(recorded['bag']) as r:
        stamps = {t: [ts for _, ts, _, _ in r.messages([t])]
                  for t in ('/ttcx/network', '/ttcx/observations')}
        first = r.info.start_ns
        # the replay ends with the last message it plays (the bag's very last one may be of
        # another topic: the forecast made when the last block closes)
        last = max(ts for _, ts, _, _ in r.messages(list(bag.INPUT_TOPICS)))
    # skip the start-up wait of the recorded graph (the network is older: it still goes out
    # first, being latched) and play twice as fast
    offset = max(0.0, (stamps['/ttcx/observations'][0] - first) / 1e9 - 0.3)
    assert stamps['/ttcx/network'][0] < first + offset * 1e9
    rate = 2.0
    env = new_env()
    procs = []
    listener = Listener(['/ttcx/fused_state', '/ttcx/forecast'], raw=False)
    try:
        pred, pred_out = start([exe('ttcx_predictor', 'predictor_node'), '--ros-args',
                                '--params-file', share('ttcx_predictor', 'config',
                                                       'predictor.yaml'),
                                '-p', 'predictor:use_sim_time:=true',
                                '-p', 'predictor:model_path:=flatbush_stgp',
                                # a step closes when its six cameras were heard, never on time
                                '-p', 'predictor:step_timeout_s:=120.0'], env)
        procs.append(pred)
        inputs = ','.join(f"'{t}'" for t in bag.INPUT_TOPICS)
        t0 = time.monotonic()
        play, play_out = start([exe('ttcx_record', 'replayer'), '--ros-args',
                                '-p', f'bag:={recorded["bag"]}', '-p', f'topics:=[{inputs}]',
                                '-p', f'rate:={rate}', '-p', f'start_offset_s:={offset}',
                                '-p', "wait_for_subscribers:=['/ttcx/observations']"], env)
        procs.append(play)
        listener.spin_while(play, 600)  # until the replay ends (the bound: a hung one only)
        assert play.wait(timeout=20) == 0, play_out.text()
        replay_s = time.monotonic() - t0
        with bag.BagReader(recorded['bag']) as r:
            n_fc = len(list(r.messages(['/ttcx/forecast'])))
        # the predictor builds STGP once the replayed network arrived (two minutes and more at
        # a load average of 25), then fuses what it has queued; the last forecast (made when
        # the step-9 block closes) comes after the last fused state
        end = time.monotonic() + 400
        while (len(listener.got['/ttcx/fused_state']) < STEPS or
               len(listener.got['/ttcx/forecast']) < n_fc) and time.monotonic() < end \
                and pred.poll() is None:
            rclpy.spin_once(listener.node, timeout_sec=0.05)
        done = play_out.wait_for('replay done', timeout=1)
        played_s = float(done.split(' messages in ')[1].split(' s')[0])
        span_s = (last - first) / 1e9 - offset
        # paced at the rate: never faster than the recording at ``rate`` (a busy machine may make
        # it slower; how close it keeps is the replayer benchmark's business, not a test's)
        assert played_s >= span_s / rate - 0.25, (played_s, span_s, rate)
    finally:
        listener.close()
        stop(procs)
    with bag.BagReader(recorded['bag']) as r:
        want = [r.decode(raw, t) for _, _, raw, t in r.messages(['/ttcx/fused_state'])]
        want_fc = [r.decode(raw, t) for _, _, raw, t in r.messages(['/ttcx/forecast'])]
    got = listener.got['/ttcx/fused_state']
    print(f'replay {replay_s:.1f} s (bag span {span_s:.2f} s played in {played_s:.2f} s at '
          f'rate {rate}); fused states recorded {len(want)}, replayed {len(got)}')
    assert [m.step for m in got] == [m.step for m in want] == list(range(STEPS))
    for a, b in zip(got, want):
        assert isinstance(a, LinkState)
        assert list(a.link_ids) == list(b.link_ids) and a.warmup == b.warmup
        for field in ('volumes', 'speeds', 'travel_times', 'statuses'):
            x, y = np.asarray(getattr(a, field)), np.asarray(getattr(b, field))
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == 'f'), (a.step, field)
    got_fc = listener.got['/ttcx/forecast']
    # every recorded forecast is replayed (the replay may also make the last block's, which the
    # recording can miss when the graph shuts down right after the last step)
    assert want_fc and [m.step for m in got_fc][:len(want_fc)] == [m.step for m in want_fc]
    for a, b in zip(got_fc, want_fc):
        assert isinstance(a, LinkForecast)
        assert np.array_equal(np.asarray(a.volumes), np.asarray(b.volumes), equal_nan=True)


def test_a_recorder_killed_with_sigkill_leaves_a_bag_that_recovers_a_prefix(tmp_path):
    """A publisher's sequence counter (CameraAction.step) at ~1 kHz, recorded with 4 KiB chunks
    (after probe messages that make sure the recorder hears the publisher); once the recorder
    has written everything (its /diagnostics), SIGKILL: the recovered bag holds 0..k-1 and
    loses at most one chunk's worth of messages."""
    import subprocess
    from diagnostic_msgs.msg import DiagnosticArray
    from ttcx_msgs.msg import CameraAction
    from ttcx_record import bag
    env = new_env()
    chunk = 4096
    topic = '/ttcx_test/sequence'
    out = tmp_path / 'killed'
    rec, rec_out = start([exe('ttcx_record', 'recorder'), '--ros-args',
                          '-p', f'output:={out}', '-p', f"topics:=['{topic}']",
                          '-p', f'chunk_size_bytes:={chunk}', '-p', 'flush_every_s:=0.0'], env)
    rclpy.init()
    node = rclpy.create_node('ttcx_test_sequence')
    try:
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        pub = node.create_publisher(CameraAction, topic, qos)
        written = [0]

        def on_diagnostics(arr):
            for st in arr.status:
                if st.name == 'ttcx recorder':
                    v = {kv.key: kv.value for kv in st.values}.get('messages_written')
                    written[0] = max(written[0], int(v or 0))
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        end = time.monotonic() + 30
        while pub.get_subscription_count() == 0:  # the recorder discovers the topic's type
            assert time.monotonic() < end and rec.poll() is None, rec_out.text()
            rclpy.spin_once(node, timeout_sec=0.05)
        rec_out.wait_for(f'recording {topic}', timeout=10)
        # the writer may match the recorder before the recorder matches the writer, and a
        # volatile reader never gets what came before: probe until the recorder has written
        # some, then take its count once two of its diagnostics agree (probes are not counted
        # into the sequence below; one writer's reliable stream keeps them ahead of it)
        end = time.monotonic() + 120
        while written[0] < 1:
            assert time.monotonic() < end and rec.poll() is None, rec_out.text()
            pub.publish(CameraAction(camera_id='1', step=0, orientation=0, policy='probe'))
            for _ in range(4):
                rclpy.spin_once(node, timeout_sec=0.05)
        probes, end = -1, time.monotonic() + 60
        while probes != written[0] and time.monotonic() < end:
            probes = written[0]
            t_settle = time.monotonic() + 2.5  # > 2 diagnostics periods
            while time.monotonic() < t_settle:
                rclpy.spin_once(node, timeout_sec=0.05)
        n = 1500
        sample = None
        t0 = time.monotonic()
        for seq in range(n):
            msg = CameraAction(camera_id='1', step=seq, orientation=seq % 4,
                               covered_link_ids=['2-1', '3-1'], probabilities=[0.25] * 4,
                               policy='sequence')
            pub.publish(msg)
            sample = sample or msg
            if seq % 10 == 9:
                time.sleep(0.01)
        pub_s = time.monotonic() - t0
        # once the recorder has written everything (its /diagnostics say so; a busy machine
        # makes that later, not different), what a SIGKILL loses is its pending chunk
        end = time.monotonic() + 120
        while written[0] < probes + n and time.monotonic() < end and rec.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert written[0] >= probes + n, (written[0], probes, rec_out.text()[-3000:])
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait(timeout=10)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop([rec])
    from rclpy.serialization import serialize_message
    record_bytes = len(serialize_message(sample)) + 31  # MCAP message record overhead
    per_chunk = math.ceil(chunk / record_bytes) + 1
    with pytest.raises(bag.BagError, match='reindex'):
        bag.BagReader(out)
    res = subprocess.run(CLI + ['reindex', str(out)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    with bag.BagReader(out) as r:
        msgs = [r.decode(raw, t) for _, _, raw, t in r.messages([topic])]
    seqs = [m.step for m in msgs if m.policy == 'sequence']
    lost = n - len(seqs)
    print(f'published {n} in {pub_s:.2f} s; recovered {len(seqs)}, lost {lost} '
          f'(one chunk holds {per_chunk}); {res.stdout.strip().splitlines()[0]}')
    assert seqs == list(range(len(seqs)))  # a contiguous prefix, nothing reordered or doubled
    assert 0 <= lost <= per_chunk
    assert len(seqs) > 0 and Path(out, 'unfinished').is_dir()


def test_the_dashboard_shows_a_replayed_bag(recorded):
    """The live view during a replay (docs/dashboard.md): the bag's network, every fused state
    up to the last step, the cameras' states and the bag's simulated clock."""
    import json
    import re
    import urllib.request
    env = new_env()
    procs = []
    try:
        dash, dash_out = start([exe('ttcx_dashboard', 'dashboard'), '--ros-args',
                                '-p', 'port:=0'], env)
        procs.append(dash)
        url = re.search(r'live view: (http://\S+)',
                        dash_out.wait_for('live view: http', timeout=60)).group(1)
        play, play_out = start([exe('ttcx_record', 'replayer'), '--ros-args',
                                '-p', f'bag:={recorded["bag"]}', '-p', 'rate:=4.0',
                                '-p', "wait_for_subscribers:=['/ttcx/network']"], env)
        procs.append(play)
        assert play.wait(timeout=120) == 0, play_out.text()
        end = time.monotonic() + 60
        while True:
            with urllib.request.urlopen(url + 'api/state', timeout=20) as r:
                s = json.load(r)
            if s['fused_step'] == STEPS - 1 or time.monotonic() > end:
                break
            time.sleep(0.2)
        assert s['fused_step'] == STEPS - 1 and len(s['network']['links']) == 19, s['counts']
        assert s['clock']['sim_s'] is not None and s['clock']['sim_s'] >= BEGIN * 60
        assert all(c['state'] != 'UNKNOWN' for c in s['cameras'].values()), s['cameras']
        assert s['hourly'] and s['counts']['ground_truth'] >= STEPS
    finally:
        stop(procs)
