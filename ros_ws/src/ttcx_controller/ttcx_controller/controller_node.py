"""One controller per pan-tilt camera: decides the camera's orientation every control step,
publishes the decision (CameraAction) and commands the camera through SetTilt.

Policies: PiCOL (default; ``task`` network | route | link), LookAhead (PiCOL on the expected
next-step state with a staleness ``bonus``; beyond the paper) and the baselines static,
round_robin, uniform, greedy. With ``trigger: fused_state`` it decides step t + 1 when the fused
state of step t arrives; PiCOL, LookAhead and greedy also need the other cameras' step-t actions
(/ttcx/camera_actions) and wait up to ``peer_timeout_s`` for them (a peer still missing then is
taken at its last known orientation, counted and logged).

Bad input is refused with a logged reason and a counter (``/diagnostics``) and the controller
keeps its last good policy: a fused state with unknown links, wrong array lengths or NaN where a
value is claimed (``ttcx_core.validate``); another camera's action that the same module
refuses (unknown camera, an orientation it does not have, ...) or an action in this camera's name
that it did not send; a policy file that does not parse or belongs to another camera, network,
policy or task (then it starts fresh). A refused message changes nothing, with one exception
that keeps the lockstep going: when the fused state this camera waits for is refused and no good
one of that step arrives within ``peer_timeout_s``, it decides the step without an update.

The node only converts messages; the policies are ``ttcx_controller.picol`` and
``ttcx_controller.baselines``, the policy file ``ttcx_controller.persist``.
"""

from collections import Counter
import os
from pathlib import Path
import sys
import time

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from ttcx_core import validate
from ttcx_core.network import coverage, orientation_masks
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth
from ttcx_core.ros.network_msgs import in_network_order, network_from_msg
from ttcx_msgs.msg import CameraAction, LinkState, NetworkDescription
from ttcx_msgs.srv import SetTilt

from . import persist
from .baselines import camera_rng, LEARNING, make_policy, PolicyConfig, POLICIES
from .picol import Feedback, make_loss, TASKS

# statuses that mean "measured at this step" (the look-ahead's running means use them)
OBSERVED_STATUSES = (LinkState.STATUS_OBSERVED, LinkState.STATUS_FUSED)


def check_state(msg: LinkState, index) -> str:
    """'' when the fused state is usable, else why not."""
    why = validate.link_state_cause(msg, index, ground_truth=False)
    if why == 'non-finite or negative volume':
        why += ' on a link with a value'
    return why


class Controller(Node):
    # the controllers may spin on rclpy's EventsExecutor (the default): the default trigger's
    # timers run on the wall clock; trigger=timer's decision timer follows the node's clock,
    # which that executor runs on the wall clock's schedule: refused on simulated time
    EVENTS_EXECUTOR = True

    def __init__(self, **node_options):
        # node_options (cli_args, use_global_arguments): several controllers in one process
        # (ttcx_bringup.node_group), each with its own name and parameters
        super().__init__('controller', **node_options)
        d = self.declare_parameter
        d('camera_id', '', ParameterDescriptor(description='camera this controller drives'))
        d('policy', 'picol', ParameterDescriptor(description=f'one of {POLICIES}'))
        d('task', 'network', ParameterDescriptor(description=f'picol/greedy loss: {TASKS}'))
        d('gamma', 1.0, ParameterDescriptor(description='picol learning rate (paper: 1)',
                                          dynamic_typing=True))
        d('epsilon', 0.0, ParameterDescriptor(
            description='picol exploration (paper: 0 network, 0.3 route/link)',
            dynamic_typing=True))
        d('warmup_steps', 60, ParameterDescriptor(description='uniform random steps first'))
        d('forget', 0.0, ParameterDescriptor(
            description='picol: discount of old log-weights; 0 = the paper', dynamic_typing=True))
        d('bonus', 0.0, ParameterDescriptor(
            description="lookahead: weight of a link's staleness; 0 = expected capture only",
            dynamic_typing=True))
        d('origin', '', ParameterDescriptor(description='task=route: origin node'))
        d('destination', '', ParameterDescriptor(description='task=route: destination node'))
        d('static_orientation', 0, ParameterDescriptor(description="orientation for 'static'"))
        d('dwell_steps', 5, ParameterDescriptor(description='steps per orientation, round_robin'))
        d('seed', 0, ParameterDescriptor(description="seed of this camera's random generator"))
        d('step_s', 0.0, ParameterDescriptor(
            description='trigger=timer: control period [s]; 0 takes the network step'))
        d('trigger', 'fused_state', ParameterDescriptor(
            description='fused_state: decide step t+1 when the fused state of step t arrives '
                        '(lockstep with the bridge); timer: decide on a clock'))
        d('peer_timeout_s', 2.0, ParameterDescriptor(
            description="wall seconds to wait for the other cameras' actions of a step"))
        d('policy_file', '', ParameterDescriptor(
            description='JSON file the policy is saved to every step and resumed from (a folder'
                        ' ending in / holds policy_<camera_id>.json); "" = none'))
        self.camera_id = str(self.get_parameter('camera_id').value)
        if not self.camera_id:
            self._fatal('parameter camera_id is required')
        self.policy_name = self.get_parameter('policy').value
        self.task = self.get_parameter('task').value
        if self.get_parameter('trigger').value not in ('fused_state', 'timer'):
            self._fatal('trigger must be fused_state or timer')
        if self.get_parameter('trigger').value == 'timer':
            ros_io.refuse_sim_time_timer(self)
        if self.policy_name not in POLICIES:
            self._fatal(f'policy {self.policy_name!r} unknown; known: {", ".join(POLICIES)}')
        if self.task not in TASKS:
            self._fatal(f'task {self.task!r} unknown; known: {", ".join(TASKS)}')
        self.policy = None
        self.camera = None
        self.step = 0
        self.last_decided = -1  # a replayed (transient-local) fused state must not decide again
        self.rejected = 0
        self.refused = Counter()  # bad input by cause
        self.sent = {}  # step -> orientation of this camera's own recent actions
        self.health = NodeHealth(self, extra=lambda: {
            'camera_id': self.camera_id, 'policy': self.policy_name, 'step': self.step,
            'peer_timeouts': self.peer_timeouts, 'set_tilt_rejected': self.rejected})
        for name in ('network', 'fused_state', 'camera_actions'):
            self.health.input(name)
        self.peer_timeouts = 0
        self.peer_actions = {}  # step -> {camera: orientation}
        self.last_known = {}  # camera -> (step, orientation) of its latest action heard
        self.waiting = None  # (step to decide, fused LinkState, deadline)
        self.latest = None  # trigger=timer: the latest good fused state
        self.tilt = self.create_client(SetTilt, ros_io.SRV_SET_TILT,
                                       qos_profile=ros_io.QOS_SERVICE)
        self.queued = None
        # runs only while something waits (a command for an undiscovered service, a wait for
        # peers): idle controllers take no wake-ups (a node group of 100 would take 5,000 a s)
        self.flush_timer = self.create_timer(0.02, self.flush, clock=ros_io.wall_clock())
        self.flush_timer.cancel()
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)
        self.get_logger().info(f'camera {self.camera_id}: waiting for {ros_io.TOPIC_NETWORK}')

    def _fatal(self, text: str):
        self.get_logger().fatal(text)
        raise SystemExit(2)

    def _refuse(self, cause: str, detail: str = ''):
        self.refused[cause] += 1
        if self.health.core.reject(cause):  # once per cause; the counter keeps the rest
            self.get_logger().warn(f'camera {self.camera_id}: refused {cause}{detail} (further '
                                   'ones are only counted)')

    def on_network(self, msg: NetworkDescription):
        self.health.heard('network')
        if self.policy is not None:
            return
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        try:
            self.net = network_from_msg(msg)
            self.camera = self.net.camera(self.camera_id)
            self.index = self.net.link_index()
            self.config = PolicyConfig(num_orientations=self.camera.num_orientations,
                                       static_orientation=g('static_orientation'),
                                       dwell_steps=g('dwell_steps'), gamma=float(g('gamma')),
                                       epsilon=float(g('epsilon')),
                                       warmup_steps=g('warmup_steps'),
                                       forget=float(g('forget')),
                                       bonus=float(g('bonus')))
            self.policy = self._new_policy()
        except (KeyError, ValueError) as e:
            self._fatal(f'camera {self.camera_id}: {e}')
        self.peers = [c.camera_id for c in self.net.cameras if c.camera_id != self.camera_id]
        self.meta = {'camera_id': self.camera_id, 'fingerprint': self.net.fingerprint(),
                     'policy': self.policy_name, 'task': self.task,
                     'run_id': os.environ.get('TTCX_RUN_ID', '')}
        self.policy_file = Path(g('policy_file')) if g('policy_file') else None
        if self.policy_file is not None and (self.policy_file.is_dir()
                                             or g('policy_file').endswith('/')):
            self.policy_file = self.policy_file / f'policy_{self.camera_id}.json'
        resend = None  # the decision saved last: its command may not have gone out
        if self.policy_file is not None:
            step, why = persist.load(self.policy_file, self.meta, self.policy)
            if step is None:
                self.policy = self._new_policy()  # whatever a failed load touched is dropped
                if why != 'no policy file yet':
                    self._refuse('policy file', f' {self.policy_file}: {why}; starting fresh')
            else:
                self.step = step
                self.last_decided = step - 1
                self.get_logger().info(f'camera {self.camera_id}: resumed the policy from '
                                       f'{self.policy_file} at step {step}')
                last = persist.last_decision(self.policy_file, self.meta) if step > 0 \
                    else None
                if last is not None and 0 <= last['orientation'] < self.camera.num_orientations:
                    resend = (step - 1, int(last['orientation']),
                              [float(p) for p in last.get('probabilities', [])])
        # created only now: the bridge counts these publishers to know the controllers are ready
        self.pub = self.create_publisher(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS,
                                         ros_io.QOS_STEP)
        self.bus = ControllerBus.join(self)
        if resend is not None:  # the bridge refuses it as stale if it had it already
            self.send(*resend)
        if g('trigger') == 'timer':
            period = g('step_s') or self.net.step_s
            self.create_timer(period, self.on_timer)
            self.bus.follow_fused(self, self.on_fused_timer)
            how = f'every {period} s'
        else:
            self.bus.follow_fused(self, self.on_fused)
            how = f'on {ros_io.TOPIC_FUSED_STATE}'
        extra = (f', task {self.task}, gamma {self.config.gamma}, epsilon '
                 f'{self.config.epsilon}, warm-up {self.config.warmup_steps} steps'
                 if self.policy_name == 'picol' else '')
        self.get_logger().info(f'camera {self.camera_id} at node {self.camera.node_id}: policy '
                               f'{self.policy_name}{extra}, {self.config.num_orientations} '
                               f'orientations, deciding {how}')

    def _new_policy(self):
        loss = make_loss(self.task, self.net, self.get_parameter('origin').value,
                         self.get_parameter('destination').value) \
            if self.policy_name in LEARNING else None
        return make_policy(self.policy_name, self.config,
                           camera_rng(self.get_parameter('seed').value, self.camera_id),
                           orientation_masks(self.net, self.camera_id), loss)

    # -- inputs -----------------------------------------------------------------------------
    _ACTION_CAUSES = {'unknown camera': 'action from an unknown camera',
                      'orientation out of range': 'action naming an orientation its camera '
                                                  'does not have'}

    def on_action(self, msg: CameraAction, why=None):
        """A camera's action; ``why``: the verdict of ``validate.action_cause`` when the
        process's :class:`ControllerBus` has it already."""
        self.health.heard('camera_actions')
        if why is None:
            why = validate.action_cause(msg, self.net)
        if msg.camera_id == self.camera_id:
            if self.sent.get(msg.step) != msg.orientation or why:
                self._refuse('action in the name of this camera that it did not send',
                             f' (step {msg.step}, orientation {msg.orientation})')
            return
        if why:
            detail = f' {msg.camera_id!r}'
            if why == 'orientation out of range':
                n = self.net.camera(msg.camera_id).num_orientations
                detail = (f' (camera {msg.camera_id}: {msg.orientation}, has 0..{n - 1})')
            self._refuse(self._ACTION_CAUSES.get(why, f'action: {why}'), detail)
            return
        self.peer_actions.setdefault(msg.step, {})[msg.camera_id] = int(msg.orientation)
        if msg.step >= self.last_known.get(msg.camera_id, (-1, 0))[0]:
            self.last_known[msg.camera_id] = (msg.step, int(msg.orientation))
        self.try_decide()

    def on_timer(self):
        """trigger=timer: decide on the clock with the latest fused state not yet learnt from
        (none: the policy decides without an update)."""
        msg, self.latest = self.latest, None
        self.decide(self.step, self.feedback(msg) if msg is not None else None)
        self.step += 1

    def on_fused_timer(self, msg: LinkState, why=None):
        self.health.heard('fused_state')
        if self._usable(msg, why):
            self.latest = msg

    def _usable(self, msg: LinkState, why=None) -> bool:
        """``why``: ``check_state``'s verdict when the process's bus has it already."""
        if why is None:
            why = check_state(msg, self.index)
        if why:
            self._refuse('fused state', f' of step {msg.step}: {why}; keeping the last good '
                                        'policy')
        return not why

    def on_fused(self, msg: LinkState, why=None):
        self.health.heard('fused_state')
        if not self._usable(msg, why):
            # refused: no effect, except that the state this camera waits for (step
            # self.step) is decided without an update if no good one comes within the timeout
            if msg.step == self.step and self.waiting is None:
                self.waiting = (msg.step + 1, None, time.monotonic()
                                + self.get_parameter('peer_timeout_s').value)
                self._arm()
            return
        # the good state of the step a refused one stood in for replaces it
        replaces = self.waiting is not None and self.waiting[1] is None and \
            self.waiting[0] == msg.step + 1
        if msg.step + 1 <= self.last_decided or (self.waiting and self.waiting[0] >= msg.step + 1
                                                 and not replaces):
            return  # an old or repeated state (a respawned predictor replays its history)
        if self.waiting is not None and not replaces:  # a newer state arrived: decide the
            self.try_decide(force=True)                 # pending step now
        self.waiting = (msg.step + 1, msg, time.monotonic()
                        + self.get_parameter('peer_timeout_s').value)
        self.try_decide()
        self._arm()

    # -- deciding ---------------------------------------------------------------------------
    def try_decide(self, force: bool = False):
        if self.waiting is None:
            return
        step, msg, deadline = self.waiting
        if msg is None:
            if not force and time.monotonic() < deadline:
                return
            self.waiting = None
            self.decide(step, None)
            return
        t = msg.step
        acts = self.peer_actions.get(t, {})  # peers' actions only: a count says if all came
        incomplete = self.policy.needs_others and t >= 1 and len(acts) < len(self.peers)
        if incomplete and not force and time.monotonic() < deadline:
            return
        missing = [c for c in self.peers if c not in acts] if incomplete else []
        if missing:
            self.peer_timeouts += 1
            self.get_logger().warn(f'camera {self.camera_id}: step {t}: no action from cameras '
                                   f'{missing} within peer_timeout_s; taking their last known '
                                   f'orientation ({self.peer_timeouts} so far)')
        self.waiting = None
        fb = self.feedback(msg)
        self.peer_actions = {s: a for s, a in self.peer_actions.items() if s > t}
        self.decide(step, fb)

    def feedback(self, msg: LinkState) -> Feedback:
        """What the policy learns from a (checked) fused state and the peers' actions of its
        step (a peer not heard for that step: its last known orientation)."""
        t = msg.step
        known = {c: 0 for c in self.peers}  # step 0: every camera at its initial orientation
        if t >= 1:
            known.update({c: self.last_known[c][1] for c in self.peers if c in self.last_known})
            known.update(self.peer_actions.get(t, {}))
        vol, tt, st = in_network_order(msg.link_ids, self.index, msg.volumes, msg.travel_times,
                                       msg.statuses)
        return Feedback(t, vol, tt, coverage(self.net, known, exclude=self.camera_id),
                        observed=np.isin(st, OBSERVED_STATUSES))

    def decide(self, step: int, fb):
        self.step = step
        self.last_decided = max(self.last_decided, step)
        k, probs = self.policy.decide(step, fb)
        if self.policy_file is not None:  # on disk before the command goes out
            try:
                persist.save(self.policy_file, self.meta, step + 1, self.policy,
                             {'orientation': int(k), 'probabilities': [float(p) for p in probs]})
            except OSError as e:
                self._refuse('policy file write', f' {self.policy_file}: {e}')
        self.send(step, k, probs)
        if step % 60 == 0 and (self.refused or self.peer_timeouts):
            self.get_logger().info(f'camera {self.camera_id}: step {step}; refused so far '
                                   f'{dict(self.refused)}, peer timeouts {self.peer_timeouts}')

    def send(self, step: int, k: int, probs):
        """Publish the decision for ``step`` and command the camera."""
        links = list(self.camera.orientations[k].link_ids)
        msg = CameraAction(camera_id=self.camera_id, step=step, orientation=k,
                           covered_link_ids=links, probabilities=[float(p) for p in probs],
                           policy=self.policy_name)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.sent[step] = k
        self.sent = {s: o for s, o in self.sent.items() if s > step - 10}
        self.queued = SetTilt.Request(camera_id=self.camera_id, orientation=k, step=step,
                                      probabilities=msg.probabilities)
        self.flush()  # the command first: the camera waits for it, the action's readers do not
        self.bus.post(self.pub, msg)

    def flush(self):
        """Send the latest command once the set-tilt service is discovered (a newer decision
        replaces one that could not be sent yet); also ends a wait for peers that timed out.
        The timer that calls it runs only while one of them is pending."""
        if self.waiting is not None:
            self.try_decide()
        if self.queued is not None and self.tilt.service_is_ready():
            self.tilt.call_async(self.queued).add_done_callback(self.on_tilt_done)
            self.queued = None
        self._arm()

    def _arm(self):
        """The flush timer runs while a command or a wait is pending, and only then."""
        pending = self.queued is not None or self.waiting is not None
        if pending and self.flush_timer.is_canceled():
            self.flush_timer.reset()
        elif not pending and not self.flush_timer.is_canceled():
            self.flush_timer.cancel()

    def destroy_node(self):
        bus = getattr(self, 'bus', None)
        if bus is not None:
            bus.publish_posted()  # nothing decided is lost at the stop
        super().destroy_node()

    def on_tilt_done(self, future):
        res = future.result()
        if res is not None and not res.accepted:
            self.rejected += 1
            self.get_logger().warn(f'set_tilt rejected ({self.rejected} so far): {res.message}')


class ControllerBus:
    """What the controllers of one process (a node group) share: one /ttcx/camera_actions
    subscription and one /ttcx/fused_state subscription. Each action and each fused state is
    taken from DDS, decoded and checked once (per network) and handed to every member, instead of
    N subscriptions each taking every message (N² action deliveries a step, N decodings of a
    fused state of every link, each a pass of the executor). A controller alone in its process
    has a bus of its own.

    The bus also publishes its members' actions (:meth:`post`), after the callbacks already
    waiting in the executor: when a fused state arrives, every member decides and sends its
    set-tilt command first, and the actions (one DDS write to every reader in the graph, the
    costliest part of a decision, and the readers' wake-ups) follow, off the decision path.
    Nothing waits for an action sooner: a peer needs it for the next step."""

    def __init__(self, owner: Node):
        self.owner = owner
        self.members = []
        self.posted = []  # (publisher, CameraAction) not yet published
        self.fused = []  # (member, its callback) of the fused-state subscription
        self.fused_sub = None
        owner.create_subscription(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS, self.on_action,
                                  ros_io.QOS_STEP)
        # a one-shot wake-up (the EventsExecutor has no guard conditions): its event queues
        # behind those already waiting, such as the other members' copies of the fused state
        self.wake = owner.create_timer(1e-6, self._on_wake, clock=ros_io.wall_clock())
        self.wake.cancel()

    def follow_fused(self, member: 'Controller', callback):
        """Hand ``member`` every fused state from now on: ``callback(msg, why)``, ``why`` as
        ``check_state`` gives it (made, with the subscription on the owner, by the first)."""
        if self.fused_sub is None:
            self.fused_sub = self.owner.create_subscription(
                LinkState, ros_io.TOPIC_FUSED_STATE, self.on_fused, ros_io.QOS_STEP)
        self.fused.append((member, callback))

    def on_fused(self, msg: LinkState):
        self._hand_out(msg, self.fused, lambda m: check_state(msg, m.index))

    @staticmethod
    def _hand_out(msg, targets, check):
        """``callback(msg, verdict)`` for each (member, callback) of ``targets``; the verdict
        ``check(member)`` is computed once per network fingerprint (members of one graph share
        one network)."""
        verdicts = {}
        for member, callback in list(targets):
            key = member.meta['fingerprint']
            if key not in verdicts:
                verdicts[key] = check(member)
            callback(msg, verdicts[key])

    def post(self, publisher, msg: CameraAction):
        """Publish ``msg`` once the callbacks already waiting have run."""
        self.posted.append((publisher, msg))
        if self.wake.is_canceled():
            self.wake.reset()

    def _on_wake(self):
        self.wake.cancel()
        self.publish_posted()

    def publish_posted(self):
        """Publish what was posted (also at the stop: the first member destroyed, while every
        member's publisher is still there; the wake-up may be gone already)."""
        posted, self.posted = self.posted, []
        for publisher, msg in posted:
            publisher.publish(msg)

    @classmethod
    def join(cls, node: 'Controller') -> 'ControllerBus':
        """The bus of ``node``'s executor (made, with its subscription on ``node``, by the
        first controller that joins)."""
        executor = node.executor
        bus = ros_io.shared(executor, 'action_bus') if executor is not None else None
        if bus is None or bus.owner not in executor.get_nodes():
            bus = cls(node)
            if executor is not None:
                ros_io.shared(executor, 'action_bus', bus)
        bus.members.append(node)
        return bus

    def on_action(self, msg: CameraAction):
        self._hand_out(msg, [(m, m.on_action) for m in self.members],
                       lambda m: validate.action_cause(msg, m.net))


def main(args=None):
    sys.exit(ros_io.run(Controller, args))
