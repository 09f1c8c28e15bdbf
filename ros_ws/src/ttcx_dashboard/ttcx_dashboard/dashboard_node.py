"""Dashboard node: the operator's live web page of the graph (executable ``dashboard``).

A thin adapter: it subscribes to what the page shows, checks every message at the boundary
(``ttcx_core.validate``; a bad one is logged once per cause, counted in ``/diagnostics`` and
changes nothing), feeds the pure :class:`~ttcx_dashboard.state.DashboardState`, and runs the
pure :class:`~ttcx_dashboard.server.DashboardServer` on its own threads. It prints its address
at start. Until ``/ttcx/network`` arrives it waits, logs so every ``wait_log_period_s`` and the
page says so. Operator actions (only with ``token_file``) call ``/ttcx/set_tilt`` and
``/ttcx/inject_incident``, so the bridge's (or a real-camera adapter's) checks apply. With
``foxglove_port`` >= 0 it also serves the graph's main topics to the Foxglove app
(:mod:`~ttcx_dashboard.foxglove_live`, read-only).
"""

import math
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from ttcx_core import validate
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth
from ttcx_core.ros.network_msgs import network_from_msg
from ttcx_msgs.msg import (CameraAction, CameraObservation, CameraState, Incident, LinkState,
                           NetworkDescription, RouteRecommendation)
from ttcx_msgs.srv import InjectIncident, SetTilt

from .foxglove_live import FoxgloveLive, FoxgloveUnavailable
from .server import ActionUnavailable, Actions, DashboardServer
from .state import DashboardState

MAX_TEXT = 256  # a diagnostic's name / message / value beyond this is cut


class ServiceActions(Actions):
    """The operator's actions as calls of the graph's services (from the HTTP threads; the
    node's executor completes the futures)."""

    def __init__(self, node: 'Dashboard'):
        self.node = node
        self.tilt = node.create_client(SetTilt, ros_io.SRV_SET_TILT,
                                       qos_profile=ros_io.QOS_SERVICE)
        self.incident = node.create_client(InjectIncident, ros_io.SRV_INJECT_INCIDENT,
                                           qos_profile=ros_io.QOS_SERVICE)

    def _call(self, client, request, name: str):
        if not client.service_is_ready():
            raise ActionUnavailable(f'{name} is not served in this graph (yet)')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        timeout = self.node.get_parameter('service_timeout_s').value
        if not done.wait(timeout):
            future.cancel()
            raise ActionUnavailable(f'{name} did not answer within {timeout} s')
        return future.result()

    def set_tilt(self, camera_id: str, orientation: int):
        req = SetTilt.Request(camera_id=camera_id, orientation=int(orientation),
                              step=self.node.state.deciding_step())
        res = self._call(self.tilt, req, ros_io.SRV_SET_TILT)
        return {'accepted': bool(res.accepted), 'result': int(res.result),
                'message': res.message, 'step': int(req.step),
                'slew_time_s': res.slew_time_s if math.isfinite(res.slew_time_s) else None,
                'covered_link_ids': list(res.covered_link_ids)}

    def inject_incident(self, link_id: str, lanes, start_s, duration_s: float):
        sim = self.node.state.sim_time_s
        start = float(start_s) if start_s is not None else (sim if sim is not None else 0.0)
        req = InjectIncident.Request(incident=Incident(
            kind=Incident.KIND_LANE_CLOSURE, link_id=link_id, lanes=[int(x) for x in lanes],
            start_s=start, duration_s=float(duration_s)))
        res = self._call(self.incident, req, ros_io.SRV_INJECT_INCIDENT)
        if res.accepted:
            self.node.state.add_closure(res.incident_id, link_id, max(start, sim or 0.0),
                                        duration_s)
            self.node.closures_to_foxglove()
        return {'accepted': bool(res.accepted), 'message': res.message,
                'incident_id': res.incident_id}


class Dashboard(Node):
    EVENTS_EXECUTOR = True  # it hears every message of the graph: no wait set rebuilt for each

    def __init__(self):
        super().__init__('dashboard')
        d = self.declare_parameter
        d('host', '127.0.0.1', ParameterDescriptor(
            description='address to listen on (localhost unless told otherwise)'))
        d('port', 8765, ParameterDescriptor(
            description='TCP port; 0 = any free port; a taken port falls back to a free one '
                        '(the address is printed)'))
        d('token_file', '', ParameterDescriptor(
            description="file holding the operator's token; '' = read-only (no actions)"))
        d('push_period_s', 0.2, ParameterDescriptor(
            description='shortest time between two pushes of the state to a page [s]'))
        d('stale_after_s', 10.0, ParameterDescriptor(
            description='no message for this long: the page says so [s]'))
        d('service_timeout_s', 5.0, ParameterDescriptor(
            description='operator action: wait this long for the service [s]'))
        d('wait_log_period_s', 5.0, ParameterDescriptor(
            description='while no network arrived: log that it waits this often [s]'))
        d('foxglove_port', -1, ParameterDescriptor(
            description='Foxglove WebSocket server (read-only, on host) on this port; -1 = off, '
                        '0 = any free port; a taken port falls back to a free one'))
        self.state = DashboardState(self.get_parameter('stale_after_s').value)
        self.net = None
        self.fox = None
        self.health = NodeHealth(self, extra=lambda: {
            'url': self.server.url, 'network': self.net.name if self.net else '',
            'refused_requests': self.server.refused,
            'foxglove': self.fox.url if self.fox else 'off'})
        for name in ('network', 'fused_state', 'ground_truth', 'observations',
                     'camera_actions', 'camera_states', 'route', 'diagnostics', 'clock'):
            self.health.input(name)
        self.actions = ServiceActions(self)
        p = self.get_parameter
        self.server = DashboardServer(
            self.state, p('host').value, p('port').value, p('token_file').value, self.actions,
            p('push_period_s').value, fallback=True,
            log=lambda line: self.get_logger().info(line))
        self.server.start()
        if self.server.fell_back:
            self.get_logger().warn(f'port {p("port").value} is taken: serving on '
                                   f'{self.server.port} instead')
        mode = 'operator actions with the token of ' + p('token_file').value \
            if p('token_file').value else 'read-only'
        # printed: the line a newcomer looks for (and tests wait for)
        print(f'TTC-X live view: {self.server.url} ({mode}; open it in a browser)', flush=True)
        self.start_foxglove(p('host').value, p('foxglove_port').value)
        self.t0 = time.monotonic()
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)
        self.wait_timer = self.create_timer(p('wait_log_period_s').value, self.say_waiting,
                                            clock=ros_io.wall_clock())
        self.say_waiting()

    def start_foxglove(self, host: str, port: int):
        if port < 0:
            return
        try:
            self.fox = FoxgloveLive(host, port, name=f'TTC-X {self.get_fully_qualified_name()}',
                                    fallback=True)
        except (FoxgloveUnavailable, OSError) as e:
            # optional: the web page goes on without it
            self.get_logger().error(f'no Foxglove live connection: {e}')
            return
        if self.fox.fell_back:
            self.get_logger().warn(f'Foxglove port {port} is taken: serving on '
                                   f'{self.fox.port} instead')
        print(f'TTC-X Foxglove live connection: {self.fox.url} (read-only; in the Foxglove app: '
              'Open connection, Foxglove WebSocket)', flush=True)

    def say_waiting(self):
        if self.net is None:
            self.get_logger().info(f'waiting for {ros_io.TOPIC_NETWORK} '
                                   f'({time.monotonic() - self.t0:.0f} s): the page says so')
        else:
            self.wait_timer.cancel()

    # -- the network, then everything else ---------------------------------------------------
    def on_network(self, msg: NetworkDescription):
        self.health.heard('network')
        try:
            net = network_from_msg(msg)
        except ValueError as e:
            self.health.reject('network: invalid description', f': {e}')
            return
        if self.net is not None and net.fingerprint() != self.net.fingerprint():
            self.get_logger().warn(f'a new network ({net.name}): drawing it instead')
        first = self.net is None
        self.net, self.index = net, net.link_index()
        self.link_ids = [lk.id for lk in net.links]
        if self.state.set_network(net):
            self.get_logger().info(f'network {net.name}: {len(net.nodes)} nodes, '
                                   f'{len(net.links)} links, {len(net.cameras)} cameras')
            if self.fox:
                self.fox.network(self.state.network())
        if not first:
            return
        q, sub = ros_io.QOS_STEP, self.create_subscription
        sub(LinkState, ros_io.TOPIC_FUSED_STATE, self.on_fused, q)
        sub(LinkState, ros_io.TOPIC_GROUND_TRUTH, self.on_truth, q)
        sub(CameraObservation, ros_io.TOPIC_OBSERVATIONS, self.on_observation, q)
        sub(CameraAction, ros_io.TOPIC_CAMERA_ACTIONS, self.on_action, q)
        sub(CameraState, ros_io.TOPIC_CAMERA_STATES, self.on_camera_state, q)
        sub(RouteRecommendation, ros_io.TOPIC_ROUTE, self.on_route, q)
        sub(DiagnosticArray, ros_io.TOPIC_DIAGNOSTICS, self.on_diagnostics, 100)
        sub(Clock, ros_io.TOPIC_CLOCK, self.on_clock, 10)

    def _state_ok(self, topic: str, msg: LinkState, truth: bool) -> bool:
        self.health.heard(topic)
        why = validate.link_state_cause(msg, self.index, ground_truth=truth)
        if why:
            self.health.reject(f'{topic}: {why}', f' (step {msg.step})')
        return not why

    def on_fused(self, msg: LinkState):
        if not self._state_ok('fused_state', msg, False):
            return
        order = lambda a: validate.in_order(msg.link_ids, self.index, a)  # noqa: E731
        vol, tt, st = order(msg.volumes), order(msg.travel_times), order(msg.statuses).astype(int)
        self.state.on_fused(msg.step, vol, tt, st, msg.warmup)
        if self.fox:
            self.fox.fused(msg.step, self.link_ids, vol, tt, st, msg.warmup,
                           self.state.sim_time_s)

    def on_truth(self, msg: LinkState):
        if not self._state_ok('ground_truth', msg, True):
            return
        end = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.state.on_truth(msg.step, validate.in_order(msg.link_ids, self.index, msg.volumes),
                            end, msg.interval_s)

    def on_observation(self, msg: CameraObservation):
        self.health.heard('observations')
        why = validate.observation_cause(msg, self.net)
        if why:
            self.health.reject(f'observation: {why}', f' (camera {msg.camera_id[:40]!r})')
            return
        self.state.on_observation(msg.camera_id, msg.step)

    def on_action(self, msg: CameraAction):
        self.health.heard('camera_actions')
        why = validate.action_cause(msg, self.net)
        if why:
            self.health.reject(f'camera_action: {why}', f' (camera {msg.camera_id[:40]!r})')
            return
        self.state.on_action(msg.camera_id, msg.step, msg.orientation, list(msg.probabilities),
                             msg.policy[:64])

    def on_camera_state(self, msg: CameraState):
        self.health.heard('camera_states')
        why = validate.stamp_cause(msg.header.stamp) or \
            validate.camera_cause(self.net, msg.camera_id, msg.orientation)
        if not why and msg.state > CameraState.STATE_DOWN:
            why = 'unknown state'
        if not why:
            cam = self.net.camera(msg.camera_id)
            if list(msg.covered_link_ids) != list(cam.orientations[msg.orientation].link_ids):
                why = 'covered links differ from the orientation'
            elif len(msg.probabilities) and not validate.is_distribution(
                    msg.probabilities, cam.num_orientations):
                why = 'probabilities not a distribution'
            elif not (math.isfinite(msg.slew_remaining_s) and msg.slew_remaining_s >= 0):
                why = 'invalid slew time'
        if why:
            self.health.reject(f'camera_state: {why}', f' (camera {msg.camera_id[:40]!r})')
            return
        self.state.on_camera_state(msg.camera_id, msg.state, msg.orientation,
                                   list(msg.covered_link_ids), list(msg.probabilities),
                                   msg.slew_remaining_s)
        if self.fox:
            self.fox.camera_state(msg.camera_id, msg.state, msg.orientation,
                                  cam.orientations[msg.orientation].name,
                                  list(msg.covered_link_ids), list(msg.probabilities),
                                  msg.slew_remaining_s, self.state.sim_time_s)

    def on_route(self, msg: RouteRecommendation):
        self.health.heard('route')
        nodes = {nd.id for nd in self.net.nodes}
        why = validate.step_cause(msg.step) or validate.stamp_cause(msg.header.stamp)
        if not why and (msg.origin not in nodes or msg.destination not in nodes):
            why = 'unknown origin or destination'
        if not why and (len(msg.node_ids) > len(nodes) + 1
                        or any(n not in nodes for n in msg.node_ids)
                        or any(lk not in self.index for lk in msg.link_ids)):
            why = 'unknown nodes or links'
        if not why and not (math.isnan(msg.eta_s) or (math.isfinite(msg.eta_s)
                                                      and msg.eta_s >= 0)):
            why = 'invalid eta'
        if why:
            self.health.reject(f'route: {why}', f' (step {msg.step})')
            return
        self.state.on_route(msg.step, msg.origin, msg.destination, msg.reachable,
                            list(msg.node_ids), list(msg.link_ids), msg.eta_s)
        if self.fox:
            self.fox.route(msg.step, msg.origin, msg.destination, msg.reachable,
                           list(msg.node_ids), list(msg.link_ids), msg.eta_s,
                           self.state.sim_time_s)

    def on_diagnostics(self, arr: DiagnosticArray):
        self.health.heard('diagnostics')
        for st in arr.status[:200]:
            if not st.name.startswith('ttcx ') or ':' in st.name:
                continue  # a node's own status only (not its sub-statuses)
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            values = {kv.key[:MAX_TEXT]: kv.value[:4 * MAX_TEXT] for kv in st.values[:100]}
            self.state.on_diagnostic(st.name[:MAX_TEXT], level, st.message[:MAX_TEXT], values)
        self.closures_to_foxglove()

    def closures_to_foxglove(self):
        if self.fox and self.net is not None:
            self.fox.closures(self.state.closure_list(), self.state.sim_time_s)

    def on_clock(self, msg: Clock):
        self.health.heard('clock')
        if validate.stamp_cause(msg.clock):
            self.health.reject('clock: invalid stamp')
            return
        self.state.on_clock(msg.clock.sec + msg.clock.nanosec * 1e-9)

    def destroy_node(self):
        self.server.stop()
        if self.fox:
            self.fox.stop()
        super().destroy_node()


def main(args=None):
    # the events executor: a fraction of the CPU of the default one for the ~25 small messages
    # a step brings (docs/dashboard.md#measured)
    sys.exit(ros_io.run(Dashboard, args))
