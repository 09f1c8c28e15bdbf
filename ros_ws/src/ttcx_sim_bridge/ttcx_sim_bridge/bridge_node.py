"""SUMO bridge node: the digital twin inside the graph.

Every control step it publishes ``/clock``, the ground-truth LinkState (``/ttcx/ground_truth``),
one CameraObservation per simulated camera (ideal detector: exactly the links its orientation
covers, nothing while it slews) and the CameraStates; it serves SetTilt (slew time, minimum
dwell, unknown cameras/orientations rejected), InjectIncident and GetNetwork, and publishes the
NetworkDescription (latched).

Modes:

- ``lockstep`` (experiments): after publishing step t it waits until every controller has sent
  its SetTilt for step t + 1 (or ``lockstep_timeout_s`` passed: the camera keeps its orientation
  and the bridge logs it), so a run is reproducible from its seed. Before step 0 it waits until
  the predictor and the controllers are connected. With ``lockstep_hold`` it also takes no step
  that a hold on ``/ttcx/lockstep_hold`` (std_msgs/UInt64: publish the steps before this index)
  forbids: test harnesses (fault drill, fuzzer) act on the run at given steps without racing it.
  The loop itself is the pure state machine ``ttcx_sim_bridge.lockstep``.
  With ``simulate_ahead`` (the default) SUMO simulates step t + 1 in a worker thread while the
  controllers decide it: the twin's traffic does not depend on where the cameras look (their
  observations are cut from the vehicles that entered each link, after the step, with the
  orientations decided for it), so the run is the same and a step costs about max(SUMO, the
  decision path) instead of their sum. Not for a step that is snapshotted, re-simulated after a
  respawn, or has rendered cameras (their frames need the decided orientations); a closure
  injected live starts with the first step not yet simulated.
- ``free_run`` (demos): one step every ``step_s / real_time_factor`` wall seconds.

The node only converts messages; the twin is ``ttcx_sim_bridge.sumo_sim`` and the cameras and
closures are ``ttcx_sim_bridge.cameras``.
"""

from concurrent.futures import ThreadPoolExecutor
import math
import os
from pathlib import Path
import sys
import time

from builtin_interfaces.msg import Time
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import UInt64
from ttcx_core import validate
from ttcx_core.health import respawn_count
from ttcx_core.network import NetworkError
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth
from ttcx_core.ros.network_msgs import network_to_msg
from ttcx_msgs.msg import (CameraAction, CameraObservation, CameraState, Incident, LinkState,
                           NetworkDescription)
from ttcx_msgs.srv import GetNetwork, InjectIncident, SetTilt
import yaml

from .allocator import reexec_on_mimalloc, running_on_mimalloc
from .cameras import camera_list, Closure, closures_from_yaml, ClosureSchedule, SimCameras
from .demand import DemandConfig
from .lockstep import FINISH, Lockstep, LockstepConfig, STEP
from .sumo_import import load_scenario
from .snapshot import Journal, resume_decision, SnapshotStore, SUMO_FILE
from .sumo_sim import SimConfig, SimError, SumoSim


def sim_time(seconds: float) -> Time:
    sec = int(math.floor(seconds))
    return Time(sec=sec, nanosec=int(round((seconds - sec) * 1e9)))


class Bridge(Node):
    EVENTS_EXECUTOR = True  # wall-clock timers, services and subscriptions only

    def __init__(self):
        super().__init__('sumo_bridge')
        p = self.declare_parameter
        p('scenario', 'flatbush', ParameterDescriptor(
            description='shipped scenario name, network YAML path, or a .sumocfg'))
        p('cameras_file', '', ParameterDescriptor(
            description="YAML with a cameras: mapping (overrides the scenario's cameras)"))
        p('auto_cameras', 0, ParameterDescriptor(
            description='.sumocfg without cameras_file: place this many cameras automatically'))
        p('camera_placement', 'degree', ParameterDescriptor(
            description='auto_cameras: degree (highest-degree junctions) | busiest | signals'))
        p('seed', 0, ParameterDescriptor(description='demand and SUMO seed'))
        p('step_s', 60.0, ParameterDescriptor(description='control step [s]'))
        p('begin_min', 0.0, ParameterDescriptor(description='start, minutes after midnight'))
        p('end_min', 1440.0, ParameterDescriptor(description='end, minutes after midnight'))
        p('peak_inflow', 2400.0, ParameterDescriptor(description='peak network inflow [veh/h]'))
        p('meso', False, ParameterDescriptor(description='mesoscopic SUMO model'))
        p('mode', 'lockstep', ParameterDescriptor(description='lockstep | free_run'))
        p('real_time_factor', 60.0, ParameterDescriptor(
            description='free_run: simulated seconds per wall second; 0 = as fast as possible'))
        p('lockstep_timeout_s', 5.0, ParameterDescriptor(
            description='lockstep: wall seconds to wait for the controllers each step'))
        p('lockstep_min_step_s', 0.0, ParameterDescriptor(
            description='lockstep: at least this many wall seconds per step (a slower run for '
                        'watching or for interleaving test input; the run itself is unchanged)'))
        p('startup_timeout_s', 60.0, ParameterDescriptor(
            description='lockstep: wall seconds to wait for predictor/controllers at start'))
        p('simulate_ahead', True, ParameterDescriptor(
            description='lockstep: SUMO simulates the next step while the controllers decide it '
                        '(the same run, a shorter day; the set-tilt calls wait for the GIL a '
                        'little); false = strictly after the decisions'))
        p('lockstep_hold', False, ParameterDescriptor(
            description='lockstep: obey holds on /ttcx/lockstep_hold (std_msgs/UInt64, publish '
                        'only the steps before that index; test harnesses); false = ignore it'))
        p('controllers', [''], ParameterDescriptor(
            description='camera ids whose controllers lockstep waits for; [""] = every camera'))
        p('wait_for_predictor', True, ParameterDescriptor(
            description='lockstep: wait for the predictor (a fused-state publisher) before '
                        'step 0'))
        p('min_truth_subscribers', 0, ParameterDescriptor(
            description='lockstep: also wait for this many ground-truth subscribers (recorders, '
                        'evaluators) before step 0'))
        p('incidents_file', '', ParameterDescriptor(
            description='YAML file with an incidents: list (link, lanes, start_min, '
                        'duration_min)'))
        p('initial_orientation', 0, ParameterDescriptor(description='orientation at start'))
        p('render_cameras', '', ParameterDescriptor(
            dynamic_typing=True,
            description='cameras whose view is rendered and published as sensor_msgs/Image on '
                        '/ttcx/camera_<id>/image (mono8), with the exact crossings per link on '
                        '/ttcx/camera_<id>/render_truth: a list of ids or a comma-separated '
                        'string ("1,3", "all"); "" = none'))
        p('render_fps', 5.0, ParameterDescriptor(description='rendered frames per second [Hz]'))
        p('render_width', 320, ParameterDescriptor(description='rendered frame width [px]'))
        p('render_height', 180, ParameterDescriptor(description='rendered frame height [px]'))
        p('ideal_for_rendered', False, ParameterDescriptor(
            description='also publish the ideal observation of a rendered camera (false: its '
                        'detector node is the camera)'))
        p('snapshot_every', 30, ParameterDescriptor(
            description='lockstep: steps between snapshots of the twin (SUMO state, cameras, '
                        'closures, lockstep) into snapshot_dir; a respawned bridge of the same '
                        'launch resumes the newest; 0 = off'))
        p('snapshot_dir', '', ParameterDescriptor(
            description='folder for the snapshots and the tilt journal (the graph passes '
                        '${run_dir}/bridge_state); "" = no snapshots'))
        p('output_dir', '', ParameterDescriptor(
            description="a .sumocfg's own outputs (tripinfo, detectors, logs...) go here, never "
                        "into the user's folder (the graph passes ${run_dir}/sumo); \"\" = the "
                        "twin's temporary folder"))
        self.mode = self.get_parameter('mode').value
        if self.mode not in ('lockstep', 'free_run'):
            self._fatal(f'mode must be lockstep or free_run, not {self.mode!r}', 2)
        step_s = float(self.get_parameter('step_s').value)
        try:
            self.net, sumocfg, self.net_file = load_scenario(
                self.get_parameter('scenario').value, step_s,
                self.get_parameter('cameras_file').value,
                int(self.get_parameter('auto_cameras').value),
                self.get_parameter('camera_placement').value)
        except NetworkError as e:
            self._fatal(str(e), 2)
        try:
            config = SimConfig(seed=int(self.get_parameter('seed').value), step_s=step_s,
                               begin_s=60.0 * self.get_parameter('begin_min').value,
                               end_s=60.0 * self.get_parameter('end_min').value,
                               meso=bool(self.get_parameter('meso').value), sumocfg=sumocfg,
                               output_dir=self.get_parameter('output_dir').value,
                               demand=DemandConfig(
                                   peak_inflow=self.get_parameter('peak_inflow').value))
        except ValueError as e:
            self._fatal(f'bad simulation parameters: {e}', 2)
        self.cameras = SimCameras(self.net, {c.camera_id: 0 for c in self.net.cameras})
        k0 = int(self.get_parameter('initial_orientation').value)
        for cam in self.cameras.cams.values():
            cam.orientation = min(max(k0, 0), cam.spec.num_orientations - 1)
        self.closures = ClosureSchedule(self.net)
        self._load_incidents(self.get_parameter('incidents_file').value)
        wanted = [c for c in self.get_parameter('controllers').value if c]
        unknown = [c for c in wanted if c not in self.cameras.cams]
        if unknown:
            self._fatal(f'controllers: unknown camera ids {unknown}', 2)
        self.expected = wanted or list(self.cameras.cams)
        try:
            self.sim = SumoSim(self.net, config, net_file=self.net_file)
        except SimError as e:  # e.g. a .sumocfg's step length that does not divide the step
            self._fatal(str(e), 2)
        config = self.sim.config  # a .sumocfg's own step length
        snap, state = self._find_snapshot(config)
        try:
            if snap is not None:
                self.sim.start(snap / SUMO_FILE, state['sim'])
            else:
                self.sim.start()
        except SimError as e:
            self._fatal(str(e), 1)
        self.desc = network_to_msg(self.net)
        self.pub_net = self.create_publisher(NetworkDescription, ros_io.TOPIC_NETWORK,
                                             ros_io.QOS_LATCHED)
        self.pub_clock = self.create_publisher(Clock, ros_io.TOPIC_CLOCK, 10)
        self.pub_truth = self.create_publisher(LinkState, ros_io.TOPIC_GROUND_TRUTH,
                                               ros_io.QOS_STEP)
        self.pub_obs = self.create_publisher(CameraObservation, ros_io.TOPIC_OBSERVATIONS,
                                             ros_io.QOS_OBSERVATIONS)
        self.pub_cam = self.create_publisher(CameraState, ros_io.TOPIC_CAMERA_STATES,
                                             ros_io.QOS_STEP)
        try:
            self.render = camera_list(self.get_parameter('render_cameras').value,
                                      list(self.cameras.cams))
        except ValueError as e:
            self._fatal(f'render_cameras: {e}', 2)
        self.twin_cams = None  # rendering (twin_camera.TwinCameras), made at the first frame
        self.pub_img = {c: self.create_publisher(Image, ros_io.topic_camera_image(c),
                                                 ros_io.QOS_FRAMES) for c in self.render}
        self.pub_render_truth = {c: self.create_publisher(
            CameraObservation, ros_io.topic_render_truth(c), ros_io.QOS_STEP)
            for c in self.render}
        self.allocator = 'mimalloc' if running_on_mimalloc() else 'glibc'  # see main()
        self.health = NodeHealth(self, extra=lambda: {
            'step': self.deciding_step, 'malloc': self.allocator, 'loop_state': self.loop.state,
            'lockstep_timeouts': self.loop.timeouts, 'rejected_tilts': self.rejected,
            # scheduled and active closures, for the dashboard: "id|link|start_s|end_s;..."
            'closures': ';'.join(f'{c.incident_id}|{c.link_id}|{c.start_s:.0f}|{c.end_s:.0f}'
                                 for c in self.closures.pending + self.closures.active)})
        for name in ('set_tilt', 'inject_incident', 'get_network'):
            self.health.input(name)
        self.create_service(SetTilt, ros_io.SRV_SET_TILT, self.on_set_tilt,
                            qos_profile=ros_io.QOS_SERVICE)
        self.create_service(InjectIncident, ros_io.SRV_INJECT_INCIDENT, self.on_incident,
                            qos_profile=ros_io.QOS_SERVICE)
        self.create_service(GetNetwork, ros_io.SRV_GET_NETWORK, self.on_get_network)
        self.desc.header.stamp = sim_time(self.sim.time_s)
        # the step the controllers decide now and its start: the twin itself may already be a
        # step further (simulate_ahead); nothing but that worker touches SUMO meanwhile
        self.deciding_step, self.deciding_s = self.sim.step, self.sim.time_s
        self.unsimulated_s = self.deciding_s  # start of the first step SUMO has not simulated
        self.ahead = None  # Future of step deciding_step's measurement, simulated meanwhile
        self.simulate_ahead = self.mode == 'lockstep' and not self.render and \
            bool(self.get_parameter('simulate_ahead').value)
        self._ahead_pool = None
        self.pub_net.publish(self.desc)
        self.published_at = None  # wall time the last step's observations went out
        self.latency_ms = []  # observations of step t -> every SetTilt of step t + 1
        self.rejected = 0
        self.stale = 0  # lockstep: SetTilt for a step already taken, not applied
        self.wall_start = None
        try:
            self.loop = Lockstep(LockstepConfig(
                lockstep=self.mode == 'lockstep',
                timeout_s=float(self.get_parameter('lockstep_timeout_s').value),
                min_step_s=float(self.get_parameter('lockstep_min_step_s').value),
                startup_timeout_s=float(self.get_parameter('startup_timeout_s').value),
                hold=self.mode == 'lockstep' and self.get_parameter('lockstep_hold').value),
                self.expected, time.monotonic())
        except ValueError as e:
            self._fatal(f'bad lockstep parameters: {e}', 2)
        self._resume(snap, state)
        if self.loop.config.hold:
            self.create_subscription(UInt64, ros_io.TOPIC_LOCKSTEP_HOLD,
                                     lambda msg: self.loop.hold_before(msg.data),
                                     ros_io.QOS_LATCHED)
        rtf = float(self.get_parameter('real_time_factor').value)
        # lockstep: the step is taken the moment the last decision arrives (a one-shot timer the
        # set-tilt service re-arms: the response goes out first; the EventsExecutor has no guard
        # conditions); the 10 ms timer only watches the start, timeouts and holds (a 1 ms polling
        # timer cost a share of a core on a 2-core machine)
        period = 0.01 if self.mode == 'lockstep' else (0.001 if rtf <= 0 else step_s / rtf)
        self.wake = self.create_timer(1e-6, self._on_wake, clock=ros_io.wall_clock())
        self.wake.cancel()
        # the bridge drives /clock itself: its loop always runs on the wall clock
        self.create_timer(period, self.on_timer, clock=ros_io.wall_clock())
        self.get_logger().info(
            f'SUMO {"meso" if config.meso else "micro"} twin of {self.net.name!r} started: '
            f'{len(self.net.links)} links, {len(self.net.cameras)} cameras, seed {config.seed}, '
            f'{config.begin_s / 60:.0f}-{config.end_s / 60:.0f} min, step {step_s} s, '
            f'{self.mode}' + (f' (waits for controllers {self.expected})'
                              if self.mode == 'lockstep' else f' x{rtf}') +
            f'; malloc: {self.allocator}')
        if self.sim.redirected:
            where = sorted({str(Path(f).parent) for f in self.sim.redirected.values()})
            self.get_logger().info(
                f'the outputs {sumocfg} names ({len(self.sim.redirected)} files) go to '
                f'{", ".join(where)}; the scenario folder is not written')

    # -- snapshots and resume ------------------------------------------------------------------
    def _find_snapshot(self, config):
        self.run_id = os.environ.get('TTCX_RUN_ID', '')
        self.every = int(self.get_parameter('snapshot_every').value)
        folder = self.get_parameter('snapshot_dir').value
        on = self.every > 0 and bool(folder) and self.mode == 'lockstep'
        self.snapshots = SnapshotStore(Path(folder)) if on else None
        self.journal = Journal(Path(folder), self.run_id) if on else None
        self.identity = {'run_id': self.run_id, 'seed': config.seed, 'begin_s': config.begin_s,
                         'end_s': config.end_s, 'step_s': config.step_s,
                         'scenario': str(self.get_parameter('scenario').value),
                         'cameras': sorted(self.cameras.cams)}
        self.tilts = []  # the commands applied for the step being decided (journaled)
        self.replay = {}  # step -> journaled commands: steps re-simulated after a resume
        self.replay_last = -1  # the last step published before the kill
        self.journal_last = -1
        if not on:
            return None, None
        why = resume_decision(respawn_count(), self.run_id, self.every)
        snap = state = None
        if not why:
            snap, state, why = self.snapshots.latest(self.identity)
            journal = self.journal.read()
            if snap is None and journal:  # killed before the first snapshot: from step 0
                self.replay, self.journal_last = journal, max(journal)
                self.replay_last = self.journal_last
                self.get_logger().warn(f'{why}; re-simulating from step 0 with the journal')
                return None, None
        if snap is None:
            self.get_logger().info(f'snapshots every {self.every} steps into {folder}; '
                                   f'starting the day ({why})')
            self.journal.reset()
        return snap, state

    def _resume(self, snap, state):
        self.resume_actions = {}  # camera -> its action for step replay_last + 1
        if snap is None:
            if self.replay_last >= 0:  # journal only: re-simulated from step 0
                self._listen_for_actions()
            return
        s = int(state['step'])
        self.cameras.load_state_dict(state['cameras'])
        self.closures.load_state_dict(state['closures'])
        self.loop.next_step, self.loop.timeouts = s, int(state['lockstep_timeouts'])
        self.rejected, self.stale = int(state['rejected']), int(state['stale'])
        journal = self.journal.read()
        self.journal_last = max(journal) if journal else s - 1
        self.replay = {k: v for k, v in journal.items() if k > s}
        self.replay_last = self.journal_last
        self.get_logger().info(
            f'resumed from step {s} (snapshot {snap}); steps {s}..{self.replay_last} were '
            'published before the kill: re-simulated with the journaled commands and sent again '
            '(subscribers keep the first message of a step), /clock not sent again before step '
            f'{self.replay_last} (it never goes back)')
        self._listen_for_actions()

    def _listen_for_actions(self):
        # a decision for the step being decided at the kill may have been lost with the old
        # process: the controllers' actions (transient-local) stand in for their set-tilt
        self.create_subscription(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS, self.on_action,
                                 ros_io.QOS_STEP)

    def _snapshot_state(self) -> dict:
        return {'sim': self.sim.state_dict(), 'cameras': self.cameras.state_dict(),
                'closures': self.closures.state_dict(), 'step': self.sim.step,
                'lockstep_timeouts': self.loop.timeouts, 'rejected': self.rejected,
                'stale': self.stale}

    def _before_step(self):
        """Replay the journaled commands of a re-simulated step; journal and snapshot."""
        s = self.deciding_step
        for t in self.replay.pop(s, ()):
            self.cameras.set_tilt(t['camera'], int(t['orientation']), self.deciding_s,
                                  t['probabilities'])
        if self.journal is None:
            return
        if s > self.journal_last:
            self.journal.append(s, self.tilts)
            self.journal_last = s
        self.tilts = []
        if self._snapshot_due(s):
            try:
                self.snapshots.write(s, self.identity, self._snapshot_state(),
                                     self.sim.save_state)
            except OSError as e:
                self.get_logger().warn(f'snapshot of step {s} failed: {e}')

    def _snapshot_due(self, s: int) -> bool:
        return self.snapshots is not None and s > 0 and s % self.every == 0 and \
            s > self.replay_last

    def on_action(self, msg: CameraAction):
        # the replay arrives while the bridge re-simulates: kept until that step is decided
        if msg.step != self.replay_last + 1 or msg.camera_id not in self.expected or \
                msg.camera_id in self.resume_actions or validate.action_cause(msg, self.net):
            return
        self.resume_actions[msg.camera_id] = msg
        self._apply_resume_actions()

    def _apply_resume_actions(self):
        if self.deciding_step != self.replay_last + 1:
            return
        for cid, msg in self.resume_actions.items():
            if cid not in self.loop.decided:
                self._apply_tilt(cid, msg.orientation, msg.probabilities)
                self.loop.decide(cid)

    def _apply_tilt(self, camera_id, orientation, probabilities):
        res = self.cameras.set_tilt(camera_id, orientation, self.deciding_s, probabilities)
        if self.mode == 'lockstep' and camera_id in self.cameras.cams:
            self.tilts.append({'camera': camera_id, 'orientation': int(orientation),
                               'probabilities': [float(p) for p in probabilities]})
        return res

    def _fatal(self, text: str, code: int):
        self.get_logger().fatal(text)
        raise SystemExit(code)

    def _load_incidents(self, path: str):
        if not path:
            return
        try:
            data = yaml.safe_load(Path(path).read_text())
            items = closures_from_yaml((data or {}).get('incidents'), f'{path}: incidents')
            for c in items:
                self.closures.add(c)
        except (OSError, yaml.YAMLError, ValueError, AttributeError) as e:
            self._fatal(f'incidents_file {path}: {e}', 2)

    # -- stepping ------------------------------------------------------------------------------
    def _on_wake(self):
        self.wake.cancel()
        self.on_timer()

    def on_timer(self):
        startup = self.loop.state == 'startup'
        tick = self.loop.poll(time.monotonic(), self._peers_ready() if startup else True)
        if tick.warning:
            self.get_logger().warn(tick.warning)
        if tick.action == STEP:
            self._do_step()
            if self.mode == 'free_run' and self.sim.finished:
                self.on_timer()  # nobody to wait for: exit now
        elif tick.action == FINISH:
            self._finish()

    def _finish(self):
        # the last step must reach every reliable subscriber (recorders, the monitor) before
        # this process and its DDS writers are gone
        if ros_io.stopping():
            return  # finished already: the spin loop ends after this callback
        for pub in (self.pub_truth, self.pub_obs, self.pub_cam):
            pub.wait_for_all_acked(Duration(seconds=2.0))
        ros_io.finish(0)

    def _peers_ready(self) -> bool:
        ctrl = self.count_publishers(ros_io.TOPIC_CAMERA_ACTIONS)
        # the predictor creates its fused-state publisher once its model is loaded
        pred = self.count_publishers(ros_io.TOPIC_FUSED_STATE) if \
            self.get_parameter('wait_for_predictor').value else 1
        truth = self.count_subscribers(ros_io.TOPIC_GROUND_TRUTH)
        # a rendered camera without its ideal observation: its detector must be reading the
        # frames (a matched reader: the frames are volatile) or step 0 would be lost to it
        frames = self.get_parameter('ideal_for_rendered').value or \
            all(pub.get_subscription_count() >= 1 for pub in self.pub_img.values())
        return (ctrl >= len(self.expected) and pred >= 1 and frames
                and truth >= self.get_parameter('min_truth_subscribers').value)

    def _do_step(self):
        if self.wall_start is None:
            self.wall_start = time.monotonic()
        self._before_step()
        replayed = self.deciding_step < self.replay_last
        if self.ahead is None:
            self._apply_closures()
            try:
                m = self.sim.advance(on_substep=self._render if self.render else None)
            except SimError as e:
                self._sim_failed(e)
        else:
            m = self._ahead_result()
        self.deciding_step, self.deciding_s = m.step + 1, m.time_s
        self.unsimulated_s = m.time_s
        stamp = sim_time(m.time_s)
        if not replayed:
            self.pub_clock.publish(Clock(clock=stamp))
        n = len(self.net.links)
        truth = LinkState(step=m.step, interval_s=self.sim.config.step_s, ground_truth=True,
                          warmup=False, link_ids=list(self.net.link_ids),
                          volumes=m.volumes.tolist(), speeds=m.speeds.tolist(),
                          travel_times=m.travel_times.tolist(),
                          statuses=[LinkState.STATUS_OBSERVED] * n)
        truth.header.stamp = stamp
        self.pub_truth.publish(truth)
        step_start = m.time_s - self.sim.config.step_s
        ideal_rendered = self.get_parameter('ideal_for_rendered').value
        for cid in self.cameras.cams:
            if cid in self.render:
                self._publish_render_truth(cid, m.step, step_start, stamp)
                if not ideal_rendered:
                    self._publish_camera_state(cid, m.time_s)
                    continue  # its detector node reports what it counted in the frames
            o = self.cameras.observe(cid, step_start, self.sim.config.sim_step_s, m.entered,
                                     m.speeds)
            msg = CameraObservation(camera_id=cid, source=CameraObservation.SOURCE_IDEAL,
                                    step=m.step, interval_s=o.interval_s,
                                    orientation=o.orientation, slewing=o.slewing,
                                    link_ids=list(o.link_ids), volumes=list(o.volumes),
                                    speeds=list(o.speeds), counts=list(o.counts))
            msg.header.stamp = stamp
            msg.header.frame_id = f'camera_{cid}'
            self.pub_obs.publish(msg)
            self._publish_camera_state(cid, m.time_s)
        self.published_at = time.monotonic()
        if m.step % 60 == 59:
            wall = time.monotonic() - self.wall_start
            self.get_logger().info(
                f'step {m.step + 1} (t={m.time_s / 3600:.2f} h): {m.vehicles} vehicles, '
                f'network volume {m.volumes.sum():.0f} veh/h, teleports {self.sim.total_teleports}'
                f', {wall:.1f} s wall')
        if self.sim.finished:
            self.get_logger().info(
                f'done: {self.sim.step} steps in {time.monotonic() - self.wall_start:.1f} s wall;'
                f' arrived {self.sim.total_arrived}, teleports {self.sim.total_teleports}, '
                f'diverted {self.sim.diverted}, unroutable {self.sim.unroutable}, '
                f'lockstep timeouts {self.loop.timeouts}, '
                f'rejected tilts {self.rejected}, stale tilts {self.stale}'
                + self._latency_text())
        # lockstep, after the last step: the controllers decide on its fused state; once they
        # have (or lockstep_timeout_s passed), that state has reached the monitor too, so the
        # graph, which stops when this node exits, loses no step
        self.loop.stepped(time.monotonic(), self.sim.finished)
        if self.sim.step <= self.replay_last:  # re-simulated: decided before the kill
            for c in self.expected:
                self.loop.decide(c)
        elif self.sim.step == self.replay_last + 1 and self.replay_last >= 0:
            self._apply_resume_actions()
        self._simulate_ahead()

    def _apply_closures(self):
        now = self.sim.time_s
        started, lifted = self.closures.apply(self.sim)
        for c in lifted:
            self.get_logger().info(f'{c.incident_id}: link {c.link_id} reopened at {now:.0f} s')
        for c, lanes in started:
            self.get_logger().info(f'{c.incident_id}: link {c.link_id} lanes {lanes} closed at '
                                   f'{now:.0f} s for {c.duration_s / 60:.0f} min')

    def _sim_failed(self, e: SimError):
        self.get_logger().fatal(str(e))
        raise SystemExit(1) from e

    def _simulate_ahead(self):
        """simulate_ahead: start SUMO on the step being decided, in the worker thread."""
        s = self.deciding_step
        if not self.simulate_ahead or self.sim.finished or s <= self.replay_last + 1 or \
                self._snapshot_due(s):
            return
        self._apply_closures()  # due closures first, as a step after the decisions would
        if self._ahead_pool is None:
            self._ahead_pool = ThreadPoolExecutor(1, thread_name_prefix='sumo_ahead')
            # libsumo keeps the GIL inside each SUMO step; give it back quickly in between so
            # the set-tilt calls are served while SUMO runs
            sys.setswitchinterval(0.0005)
        self.unsimulated_s = self.deciding_s + self.sim.config.step_s
        self.ahead = self._ahead_pool.submit(self.sim.advance)

    def _ahead_result(self):
        future, self.ahead = self.ahead, None
        try:
            return future.result()
        except SimError as e:
            self._sim_failed(e)

    def _rendering(self):
        if self.twin_cams is None:  # cv2 and the renderer only when a camera is rendered
            from .twin_camera import TwinCameras
            g = self.get_parameter
            self.twin_cams = TwinCameras(self.sim, self.cameras, self.render,
                                         g('render_fps').value, g('render_width').value,
                                         g('render_height').value)
        return self.twin_cams

    def _render(self, t: float):
        """After each SUMO step: the rendered cameras' frames of the second that just ended."""
        for cid, stamp_s, gray in self._rendering().after_substep(t):
            msg = Image(height=gray.shape[0], width=gray.shape[1], encoding='mono8',
                        is_bigendian=0, step=gray.shape[1], data=gray.tobytes())
            msg.header.stamp = sim_time(stamp_s)
            msg.header.frame_id = f'camera_{cid}'
            self.pub_img[cid].publish(msg)

    def _publish_render_truth(self, cid: str, step: int, step_start: float, stamp):
        """The exact crossings of a rendered camera's view in this step (twin_camera)."""
        o = self._rendering().step_truth(cid, step_start)
        msg = CameraObservation(
            camera_id=cid, source=CameraObservation.SOURCE_IDEAL, step=step,
            interval_s=o.interval_s, orientation=o.orientation, slewing=o.slewing,
            link_ids=o.link_ids, volumes=o.volumes, speeds=o.speeds, counts=o.counts)
        msg.header.stamp = stamp
        msg.header.frame_id = f'camera_{cid}'
        self.pub_render_truth[cid].publish(msg)

    def _latency_text(self) -> str:
        if not self.latency_ms:
            return ''
        p50, p95, p99 = np.percentile(self.latency_ms, [50, 95, 99])
        return (f'; observation-to-all-tilt latency p50 {p50:.1f} ms, p95 {p95:.1f} ms, p99 '
                f'{p99:.1f} ms, max {max(self.latency_ms):.1f} ms over {len(self.latency_ms)} '
                'steps')

    def _publish_camera_state(self, cid: str, now: float):
        cam = self.cameras.cams[cid]
        slewing = cam.slewing(now)
        msg = CameraState(camera_id=cid,
                          state=CameraState.STATE_SLEWING if slewing else CameraState.STATE_READY,
                          orientation=cam.orientation,
                          num_orientations=cam.spec.num_orientations,
                          covered_link_ids=list(cam.spec.orientations[cam.orientation].link_ids),
                          slew_remaining_s=max(0.0, cam.slew_until_s - now),
                          probabilities=list(cam.probabilities))
        msg.header.stamp = sim_time(now)
        self.pub_cam.publish(msg)

    # -- services -------------------------------------------------------------------------------
    _TILT_CAUSES = {SetTilt.Response.RESULT_UNKNOWN_CAMERA: 'set_tilt: unknown camera',
                    SetTilt.Response.RESULT_UNKNOWN_ORIENTATION: 'set_tilt: unknown orientation',
                    SetTilt.Response.RESULT_TOO_SOON: 'set_tilt: within the minimum dwell',
                    SetTilt.Response.RESULT_INVALID: 'set_tilt: invalid probabilities'}

    def on_set_tilt(self, request, response):
        self.health.heard('set_tilt')
        if self.mode == 'lockstep' and request.step != self.deciding_step:
            # in lockstep a command belongs to the step being decided: one for a step already
            # taken (its lockstep timeout passed, or a respawned controller catching up on
            # replayed states) is stale, any other is forged; applying either would make the
            # run depend on when it arrived, so the camera stays put
            response.accepted, response.result = False, SetTilt.Response.RESULT_INVALID
            self.rejected += 1
            if request.step < self.deciding_step:
                self.stale += 1
                response.message = (f'stale: camera {request.camera_id} for step '
                                    f'{request.step}, the twin is at step '
                                    f'{self.deciding_step}')
                self.health.reject('set_tilt: stale (a step already taken)',
                                   f': {response.message}')
            else:
                response.message = (f'command for step {request.step} while the twin decides '
                                    f'step {self.deciding_step}')
                self.health.reject('set_tilt: not for the step being decided',
                                   f': {response.message}')
            return response
        res = self._apply_tilt(request.camera_id, request.orientation, request.probabilities)
        res.fill(response)
        if not res.accepted:
            self.rejected += 1
            self.health.reject(self._TILT_CAUSES.get(res.result, 'set_tilt: other'),
                               f': {res.message}')
        elif res.slew_time_s > 0:  # a state change: the camera starts slewing now
            self._publish_camera_state(request.camera_id, self.deciding_s)
        if request.camera_id in self.cameras.cams and request.step == self.deciding_step and \
                res.result in (SetTilt.Response.RESULT_OK, SetTilt.Response.RESULT_TOO_SOON):
            # a well-formed decision, accepted or too soon: that controller has decided (a
            # malformed request in its name is not its decision)
            if self.loop.decide(request.camera_id):
                if self.published_at is not None:
                    self.latency_ms.append(1000.0 * (time.monotonic() - self.published_at))
                    self.published_at = None
                self.wake.reset()  # every decision is in: step now, not at the next tick
        return response

    def on_incident(self, request, response):
        self.health.heard('inject_incident')
        inc = request.incident
        if inc.kind != Incident.KIND_LANE_CLOSURE:
            response.accepted, response.message = False, f'unknown incident kind {inc.kind}'
            self.health.reject('inject_incident: unknown kind', f' {inc.kind}')
            return response
        if not math.isfinite(inc.start_s):
            response.accepted, response.message = False, 'start_s must be a finite time'
            self.health.reject('inject_incident: invalid times', f': {response.message}')
            return response
        # not before the first step SUMO has not simulated yet (simulate_ahead: the one after
        # the step being decided)
        start = max(inc.start_s, self.unsimulated_s)
        try:
            c = self.closures.add(Closure(start_s=start, link_id=inc.link_id,
                                          lanes=tuple(inc.lanes), duration_s=inc.duration_s,
                                          incident_id=inc.incident_id))
        except ValueError as e:
            response.accepted, response.message = False, str(e)
            self.health.reject('inject_incident: invalid incident', f': {e}')
            return response
        response.accepted, response.incident_id = True, c.incident_id
        self.get_logger().info(f'{c.incident_id}: closure of {c.link_id} scheduled at '
                               f'{c.start_s:.0f} s for {c.duration_s:.0f} s')
        return response

    def on_get_network(self, request, response):
        self.health.heard('get_network')
        response.success = True
        response.network = self.desc
        return response

    def destroy_node(self):
        if getattr(self, '_ahead_pool', None) is not None:
            self._ahead_pool.shutdown(wait=True)  # SUMO's step ends before SUMO is closed
        if getattr(self, 'sim', None) is not None:
            self.sim.close()
        super().destroy_node()


def main(args=None):
    if args is None:  # the executable (a caller in-process, or a node group, keeps its malloc)
        reexec_on_mimalloc()  # the same command line again on mimalloc: ttcx_sim_bridge.allocator
    sys.exit(ros_io.run(Bridge, args))
