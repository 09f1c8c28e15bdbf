"""Predictor node: each control step fuses the cameras' observations with the forecast
(s^f = s^c + s_hat * (1 - a)) and publishes the fused LinkState; when a block of
``forecast_every`` steps closes it publishes a K-step LinkForecast.

The forecast is made after the block's last fused state is out, once every camera that acted in
that step has sent its action for the next (the decisions are made: the controllers send their
set-tilt commands before their actions), or when the next step's first observation arrives,
whichever comes first: off the decision path, and always before the next fusion, which needs it.

The forecaster is STGP (``model_path``) or persistence. The node only converts messages; one
step is ``ttcx_predictor.core.PredictorCore`` (the in-process experiments run the same core), the
minute of day it is given is the observations' stamp (deterministic in lockstep).

Bad input is refused at the boundary with a log line (once per cause) and a counter on
``/diagnostics``, and changes nothing: an observation from an unknown camera, for an orientation
it does not have or links that orientation does not cover, with a step out of range or values
``ObservationValidator`` refuses; a camera action that ``ttcx_core.validate`` refuses.
"""

import sys
import time

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from ttcx_msgs.msg import (CameraAction, CameraObservation, LinkForecast, LinkState,
                           NetworkDescription)
from ttcx_core import validate
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth

from .core import make_forecaster, PredictorCore
from .fusion import ObservationValidator, StepAssembler


class Predictor(Node):
    EVENTS_EXECUTOR = True  # trigger=timer on simulated time refuses it (refuse_sim_time_timer)

    def __init__(self):
        super().__init__('predictor')
        self.declare_parameter('horizon', 12, ParameterDescriptor(description='forecast steps K'))
        self.declare_parameter('forecast_every', 5, ParameterDescriptor(
            description='control steps per predictor cycle (paper: 5)'))
        self.declare_parameter('step_s', 0.0, ParameterDescriptor(
            description='trigger=timer: control period [s]; 0 takes the network step'))
        self.declare_parameter('model_path', '', ParameterDescriptor(
            description='STGP checkpoint (python -m ttcx_predictor.train); "" = persistence'))
        self.declare_parameter('trigger', 'observations', ParameterDescriptor(
            description='observations: a step closes when every camera reported for it (or a '
                        'later step began, or step_timeout_s passed); timer: on a clock'))
        self.declare_parameter('step_timeout_s', 2.0, ParameterDescriptor(
            description='trigger=observations: wall seconds a partial step waits'))
        self.declare_parameter('blind_after_step', -1, ParameterDescriptor(
            description='>= 0: predictor-only baseline, observations discarded from this step on'))
        self.trigger = self.get_parameter('trigger').value
        if self.trigger not in ('observations', 'timer'):
            self.get_logger().fatal(f'trigger must be observations or timer, not {self.trigger!r}')
            raise SystemExit(2)
        if self.trigger == 'timer':
            ros_io.refuse_sim_time_timer(self)
        self.horizon = int(self.get_parameter('horizon').value)
        self.every = int(self.get_parameter('forecast_every').value)
        if self.horizon < 1 or self.every < 1:
            self.get_logger().fatal('horizon and forecast_every must be >= 1')
            raise SystemExit(2)
        self.net = None
        self.pending = {}
        self.step = 0
        self.actions = {}  # step -> {camera: covered links} from /ttcx/camera_actions
        self.acting = set()  # cameras that acted in the step fused last
        self.forecast_due = None  # (step, stamp, history steps, warm-up): a forecast to make
        self.unconfirmed = 0  # links a camera was commanded to cover but no observation showed
        self.health = NodeHealth(self, extra=lambda: {
            'step': self.step, 'network': 'loaded' if self.net is not None else 'waiting',
            'commanded_unobserved_links': self.unconfirmed})
        self.health.input('network')
        self.health.input('observations')
        self.health.input('camera_actions')
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)

    def on_network(self, msg):
        self.health.heard('network')
        if self.net is not None:
            return
        self.net = ros_io.network_or_exit(self, msg)
        self.validator = ObservationValidator(self.net.link_ids)
        try:
            model = make_forecaster(self.net, self.get_parameter('model_path').value)
        except (ValueError, OSError) as e:
            self.get_logger().fatal(f'model_path: {e}')
            raise SystemExit(2) from e
        self.core = PredictorCore(self.net, model, self.horizon, self.every,
                                  self.get_parameter('blind_after_step').value)
        self.model, self.horizon = model, self.core.horizon
        self.stamps = {}  # step -> end-of-step time [s] from the observations' stamps
        self.assembler = StepAssembler([c.camera_id for c in self.net.cameras],
                                       self.get_parameter('step_timeout_s').value)
        if self.trigger == 'timer':
            self.create_timer(self.get_parameter('step_s').value or self.net.step_s,
                              self.on_timer)
        else:
            self.create_timer(0.05, self.on_expire, clock=ros_io.wall_clock())
        self.create_subscription(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS, self.on_action,
                                 ros_io.QOS_STEP)
        # created only now, once the model is loaded: the bridge counts fused-state publishers
        # to know the predictor is ready, and a subscriber seen on observations has the network
        self.pub_state = self.create_publisher(LinkState, ros_io.TOPIC_FUSED_STATE,
                                               ros_io.QOS_STEP)
        self.pub_fc = self.create_publisher(LinkForecast, ros_io.TOPIC_FORECAST, ros_io.QOS_STEP)
        self.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS, self.on_observation,
                                 ros_io.QOS_OBSERVATIONS)
        speeds = '; speeds forecast (speed head): travel times of unobserved links from the ' \
            'forecast' if getattr(self.model, 'has_speed', False) else ''
        self.get_logger().info(f'network {self.net.name!r}: {len(self.net.links)} links; '
                               f'forecaster {self.model.name}, K={self.horizon}{speeds}')

    def on_observation(self, msg: CameraObservation):
        self.health.heard('observations')
        if self.net is None:
            return
        cause = validate.observation_cause(msg, self.net)
        if cause:
            self.validator.rejected[cause] += 1
        else:
            obs, cause = self.validator.check(msg.camera_id, msg.step, msg.slewing,
                                              msg.link_ids, msg.volumes, msg.speeds, msg.counts)
        if cause:
            self.health.reject(f'observation: {cause}', f' from camera {msg.camera_id!r}')
            return
        self.stamps[msg.step] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.forecast_now()  # a new step's observation: the fusion will need it
        if self.trigger == 'timer':
            self.pending[obs.camera_id] = obs
            return
        for step, heard in self.assembler.add(obs, time.monotonic()):
            self.on_step(step, heard)

    def on_action(self, msg: CameraAction):
        """The joint action a_t. The fusion takes a from the observations that arrived (a
        commanded camera that slewed, or whose message was lost, saw nothing); the actions are
        kept to count such links, a health signal for the camera path."""
        self.health.heard('camera_actions')
        if self.net is None:
            return
        cause = validate.action_cause(msg, self.net)
        if cause:
            self.health.reject(f'camera action: {cause}', f' from camera {msg.camera_id!r}')
            return
        if msg.step + 1 < self.step:
            return  # for a step already fused: nothing left to count
        self.actions.setdefault(msg.step, {})[msg.camera_id] = set(msg.covered_link_ids)
        if self.forecast_due is not None and self.acting and \
                self.acting <= self.actions.get(self.forecast_due[0] + 1, {}).keys():
            self.forecast_now()  # every camera has decided the next step

    def on_expire(self):
        for step, heard in self.assembler.expire(time.monotonic()):
            self.on_step(step, heard)

    def on_timer(self):
        heard, self.pending = self.pending, {}
        self.on_step(self.step, heard)

    def on_step(self, step, heard):
        self.forecast_now()
        self.step = step
        n = len(self.net.links)
        acted = self.actions.pop(step, {})
        self.acting = set(acted)
        commanded = set().union(*acted.values())
        self.actions = {k: v for k, v in self.actions.items() if k > step}
        end_s = self.stamps.pop(step, None)
        if end_s is None:  # nothing heard for this step: the clock
            end_s = self.get_clock().now().nanoseconds / 1e9
        self.stamps = {k: v for k, v in self.stamps.items() if k > step}
        out = self.core.step(step, heard, (end_s % 86400.0) / 60.0, defer_forecast=True)
        index = self.net.link_index()
        self.unconfirmed += sum(1 for lid in commanded
                                if lid in index and not out.observed[index[lid]])
        stamp = self.get_clock().now().to_msg()
        state = LinkState(step=step, interval_s=float(self.net.step_s), ground_truth=False,
                          warmup=out.warmup, link_ids=list(self.net.link_ids),
                          volumes=out.volumes.tolist(), speeds=out.speeds.tolist(),
                          travel_times=out.travel_times.tolist(), statuses=out.status.tolist())
        state.header.stamp = stamp
        self.pub_state.publish(state)
        if self.core.due:  # made once the controllers have decided (see the module's text)
            self.forecast_due = (step, stamp, out.history_steps, out.warmup)
        if step % 60 == 0:
            counts = np.bincount(out.status, minlength=4)
            self.get_logger().info(
                f'step {step}: {len(heard)} camera(s) heard, links observed {counts[0]}, '
                f'predicted {counts[1]}, unknown {counts[3]} of {n}'
                + (f' (warm-up {out.history_steps}/{self.horizon} forecast steps)'
                   if out.warmup else '')
                + (' (predictor-only: observations discarded)' if self.core.blind(step) else '')
                + (f'; commanded but unobserved links so far: {self.unconfirmed}'
                   if self.unconfirmed else '')
                + (f'; rejected so far: {dict(self.validator.rejected)}'
                   if self.validator.rejected else ''))
        self.step = step + 1

    def forecast_now(self):
        """Make and publish the forecast due (if one is)."""
        if self.forecast_due is None:
            return
        (step, stamp, history_steps, warmup), self.forecast_due = self.forecast_due, None
        forecast = self.core.run_forecast()
        step_min = getattr(self.model, 'step_min', self.net.step_s * self.every / 60.0)
        msg = LinkForecast(step=step, forecast_step_s=float(60.0 * step_min),
                           horizon=self.horizon, history_steps=history_steps, warmup=warmup,
                           model=self.model.name, link_ids=list(self.net.link_ids),
                           volumes=forecast.ravel().tolist())
        msg.header.stamp = stamp
        self.pub_fc.publish(msg)

    def destroy_node(self):
        if getattr(self, 'forecast_due', None) is not None:
            self.forecast_now()  # the last block's forecast is not lost at the stop
        super().destroy_node()


def main(args=None):
    sys.exit(ros_io.run(Predictor, args))
