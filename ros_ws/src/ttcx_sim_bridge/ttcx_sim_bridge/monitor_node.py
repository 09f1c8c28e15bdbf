"""Monitor node: records the ground truth, the fused state and the camera actions of a simulated
run and, when the graph shuts down, writes ``summary.json`` and ``summary.png`` (hourly ObsMAPE,
FusionMAPE, network volume, camera 1's orientation) and ``trace.npz`` into ``output_dir``. The
metrics and the plot are ``ttcx_sim_bridge.monitor``.

Every input is checked at the boundary (``ttcx_core.validate``): a malformed message, or
a second ground truth / fused state / forecast for a step already recorded, is refused with a
log line and a counter (``/diagnostics``) and changes nothing in the trace.
"""

import os
from pathlib import Path
import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from ttcx_core import validate
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth
from ttcx_msgs.msg import CameraObservation, LinkForecast, LinkState, NetworkDescription

from .monitor import RunSummary


class Monitor(Node):
    EVENTS_EXECUTOR = True  # subscriptions and wall-clock timers only
    DRAIN_AT_EXIT = True  # what it was sent before the stop is in the trace (ros_io.drain_inputs)

    def __init__(self):
        super().__init__('monitor')
        self.declare_parameter('output_dir', 'runs/latest', ParameterDescriptor(
            description='folder for summary.json and summary.png'))
        self.declare_parameter('title', '', ParameterDescriptor(description='plot title'))
        self.declare_parameter('checkpoint_every', 20, ParameterDescriptor(
            description='steps between saves of what was recorded (monitor_state.pkl in '
                        'output_dir; a respawned monitor of the same run resumes it); 0 = never'))
        self.summary = None
        self.written = False
        self.health = NodeHealth(self, extra=lambda: {
            'steps_recorded': len(self.summary.steps()) if self.summary else 0})
        for name in ('ground_truth', 'fused_state', 'observations', 'forecast'):
            self.health.input(name)
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)

    def on_network(self, msg: NetworkDescription):
        if self.summary is not None:
            return
        self.net = ros_io.network_or_exit(self, msg)
        self.index = self.net.link_index()
        self.summary = RunSummary(link_ids=list(self.net.link_ids), step_s=self.net.step_s)
        self.run_id = os.environ.get('TTCX_RUN_ID', '')
        self.state_file = Path(self.get_parameter('output_dir').value) / 'monitor_state.pkl'
        why = self.summary.load_state(self.state_file, self.run_id)
        if not why:
            self.get_logger().info(f'resumed {len(self.summary.truth)} recorded steps from '
                                   f'{self.state_file}')
        elif why != 'no saved state':
            self.get_logger().warn(f'{self.state_file}: {why}; starting fresh')
        # subscribed once the network is known; the bridge can wait for this ground-truth
        # subscriber (min_truth_subscribers) so that no step is missed
        self.create_subscription(LinkState, ros_io.TOPIC_FUSED_STATE, self.on_fused,
                                 ros_io.QOS_STEP)
        self.create_subscription(CameraObservation, ros_io.TOPIC_OBSERVATIONS, self.on_obs,
                                 ros_io.QOS_OBSERVATIONS)
        self.create_subscription(LinkState, ros_io.TOPIC_GROUND_TRUTH, self.on_truth,
                                 ros_io.QOS_STEP)
        self.create_subscription(LinkForecast, ros_io.TOPIC_FORECAST, self.on_forecast,
                                 ros_io.QOS_STEP)

    def _state_ok(self, topic: str, msg: LinkState, recorded) -> bool:
        self.health.heard(topic)
        why = validate.link_state_cause(msg, self.index, ground_truth=topic == 'ground_truth')
        if not why and msg.step in recorded:
            why = 'repeated step'
        if why:
            self.health.reject(f'{topic}: {why}', f' (step {msg.step})')
        return not why

    def on_truth(self, msg: LinkState):
        if not self._state_ok('ground_truth', msg, self.summary.truth):
            return
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        order = lambda a: validate.in_order(msg.link_ids, self.index, a)  # noqa: E731
        self.summary.add_truth(msg.step, order(msg.volumes), stamp, order(msg.travel_times))
        every = self.get_parameter('checkpoint_every').value
        if every > 0 and msg.step % every == every - 1:
            try:
                self.summary.save_state(self.state_file, self.run_id)
            except OSError as e:
                self.get_logger().warn(f'{self.state_file}: {e}')

    def on_fused(self, msg: LinkState):
        # the first wins (a respawned predictor re-fuses the steps replayed to it: refused as
        # repeated)
        if not self._state_ok('fused_state', msg, self.summary.fused):
            return
        order = lambda a: validate.in_order(msg.link_ids, self.index, a)  # noqa: E731
        observed = [s == LinkState.STATUS_OBSERVED for s in msg.statuses]
        self.summary.add_fused(msg.step, order(msg.volumes), order(observed).astype(bool),
                               order(msg.travel_times))

    def on_forecast(self, msg: LinkForecast):
        self.health.heard('forecast')
        n = len(msg.link_ids)
        why = validate.step_cause(msg.step) or validate.stamp_cause(msg.header.stamp)
        if not why and (n != len(self.index) or len(set(msg.link_ids)) != n
                        or any(lid not in self.index for lid in msg.link_ids)):
            why = 'unknown, duplicate or missing links'
        if not why and (msg.horizon < 1 or len(msg.volumes) != msg.horizon * n):
            why = 'volumes not [horizon, links]'
        if not why:
            first = [v for v in msg.volumes[:n]]
            if any(v < 0 or v == float('inf') for v in first):
                why = 'negative or infinite volume'
        if not why and msg.step in self.summary.forecasts:
            why = 'repeated step'
        if why:
            self.health.reject(f'forecast: {why}', f' (step {msg.step})')
            return
        self.summary.add_forecast(msg.step, validate.in_order(msg.link_ids, self.index,
                                                              msg.volumes[:n]))

    def on_obs(self, msg: CameraObservation):
        self.health.heard('observations')
        why = validate.observation_cause(msg, self.net)
        if why:
            self.health.reject(f'observation: {why}', f' (camera {msg.camera_id!r})')
            return
        self.summary.add_orientation(msg.camera_id, msg.step, msg.orientation)

    def write(self):
        if self.written or self.summary is None:
            return
        self.written = True
        out = self.get_parameter('output_dir').value
        s = self.summary.write(Path(out), self.get_parameter('title').value)
        rows = s['hourly']
        if rows:
            mean = {k: sum(r[k] for r in rows) / len(rows)
                    for k in ('obs_mape', 'fusion_mape', 'network_volume')}
            # printed, not logged: this runs while the node shuts down (no /rosout any more)
            print(
                f'{s["steps"]} steps: mean ObsMAPE {100 * mean["obs_mape"]:.1f} %, '
                f'FusionMAPE {100 * mean["fusion_mape"]:.1f} %, network volume '
                f'{mean["network_volume"]:.0f} veh/h; wrote {out}/summary.json and summary.png',
                flush=True)

    def destroy_node(self):
        self.write()
        super().destroy_node()


def main(args=None):
    sys.exit(ros_io.run(Monitor, args))
