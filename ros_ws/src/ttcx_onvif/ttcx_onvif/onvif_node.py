"""ONVIF camera adapter: real PTZ cameras behind the same set-tilt service and camera states as
the simulated PTCs.

It reads the cameras file (``cameras_file``: address, user, password_env/password_file,
profile, one preset per orientation; see ``config/onvif_cameras.example.yaml``), waits for the
network description (``/ttcx/network``) to know each camera's orientations and covered links,
then probes every camera (profiles, presets, PTZ service) and serves SetTilt on
``set_tilt_service`` (default ``/ttcx/set_tilt``): an accepted command is a GotoPreset, done when
the camera's MoveStatus is IDLE. It publishes a CameraState per camera on change and every
``state_period_s`` (DOWN with no covered links while a camera is down or a move failed) and a
diagnostic_msgs/DiagnosticArray on ``/diagnostics`` (up/down, reason, last answer age, counters).
With ``state_file`` it keeps each camera's commanded orientation on disk (``ttcx_onvif.resume``)
and, respawned within the same launch, sends every camera back there instead of to
``initial_orientation``.

A bad cameras file (or one that does not match the network) stops the node (exit 2); a camera
that refuses the credentials, lacks a configured preset or stops answering is marked down and
probed again every ``retry_s`` while the other cameras keep working. Passwords are read from the
environment or a file and never logged.

The node only converts messages; the logic is ``ttcx_onvif.onvif_camera`` and the ONVIF
client ``ttcx_onvif.onvif_client``.
"""

import os
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth
from ttcx_core.ros.network_msgs import network_from_msg
from ttcx_core.tilt import UNKNOWN_CAMERA
from ttcx_msgs.msg import CameraState, NetworkDescription
from ttcx_msgs.srv import SetTilt

from . import resume
from .onvif_camera import (check_against_network, ConfigError, DOWN, FAULT, load_cameras_file,
                           OnvifCamera, READY, SLEWING, Timing)

EXIT = {'code': 0}  # set by a fatal error inside a callback
STATES = {READY: CameraState.STATE_READY, SLEWING: CameraState.STATE_SLEWING,
          DOWN: CameraState.STATE_DOWN, FAULT: CameraState.STATE_DOWN}


def _seconds(description: str, low: float = 0.01) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=True, floating_point_range=[
        FloatingPointRange(from_value=low, to_value=3600.0)])


class OnvifAdapter(Node):

    def __init__(self):
        super().__init__('onvif_adapter')
        d = self.declare_parameter
        d('cameras_file', '', ParameterDescriptor(
            description='YAML file with the cameras: mapping (address, username, password_env or '
                        'password_file, profile, presets per orientation)', read_only=True))
        d('set_tilt_service', ros_io.SRV_SET_TILT, ParameterDescriptor(
            description='SetTilt service name (a graph with simulated cameras too needs its own '
                        "name and the real cameras' controllers remapped to it)", read_only=True))
        d('poll_s', 0.2, _seconds('status polling period while a camera moves [s]'))
        d('heartbeat_s', 1.0, _seconds('status polling period while a camera holds [s]'))
        d('down_after_s', 3.0, _seconds('no answer for this long: the camera is down [s]'))
        d('retry_s', 5.0, _seconds('a camera that stopped answering is probed again this '
                                   'often [s]'))
        d('refused_retry_s', 30.0, _seconds('a camera that refused the credentials or lacks a '
                                            'configured preset is probed again this often [s]'))
        d('state_period_s', 1.0, _seconds('CameraState republished this often [s]'))
        d('diagnostics_period_s', 1.0, _seconds('/diagnostics published this often [s]'))
        d('initial_orientation', 0, ParameterDescriptor(
            description='orientation each camera is sent to when it first answers',
            read_only=True))
        d('state_file', '', ParameterDescriptor(
            description='file keeping the commanded orientation of each camera, read back by a '
                        'respawned adapter of the same launch; "" = none', read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.state_file = g('state_file')
        self.commanded = {}  # camera -> orientation last accepted (what state_file holds)
        self.state_lock = threading.Lock()  # set-tilt requests are served concurrently
        path = g('cameras_file')
        if not path:
            self._fatal('parameter cameras_file is required')
        try:
            self.configs = load_cameras_file(path)
            for cfg in self.configs.values():
                cfg.password()  # present now, not at the first probe; never printed
        except ConfigError as e:
            self._fatal(str(e))
        self.timing = Timing(poll_s=float(g('poll_s')), heartbeat_s=float(g('heartbeat_s')),
                             down_after_s=float(g('down_after_s')),
                             retry_s=float(g('retry_s')),
                             refused_retry_s=float(g('refused_retry_s')))
        self.cams = {}
        self.published = {}  # camera -> last published (state, orientation)
        self.rejected_unknown = 0
        self.clock = ros_io.wall_clock()
        self.pub_state = self.create_publisher(CameraState, ros_io.TOPIC_CAMERA_STATES,
                                               ros_io.QOS_STEP)
        # the shared node status (respawns, rejected requests by cause) leads the array
        self.health = NodeHealth(self, period_s=None)
        self.health.input('set_tilt')
        self.service_group = ReentrantCallbackGroup()
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)
        self.create_timer(float(g('state_period_s')), self.publish_states, clock=self.clock)
        self.create_timer(float(g('diagnostics_period_s')), self.publish_diagnostics,
                          clock=self.clock)
        self.get_logger().info(f'{len(self.configs)} ONVIF cameras in {path} '
                               f'({", ".join(self.configs)}); waiting for '
                               f'{ros_io.TOPIC_NETWORK}')
        # onvif-zeep's imports (zeep, lxml, requests: seconds on a busy machine) while DDS
        # discovers the graph, not at the first probe: a (re)started adapter is back sooner
        threading.Thread(target=_preload_client, name='preload_client', daemon=True).start()

    def _fatal(self, text: str):
        self.get_logger().fatal(text)
        raise SystemExit(2)

    def _fatal_in_callback(self, text: str):
        """Stop with exit code 2 from an executor thread (a SystemExit raised there would only
        end that thread)."""
        self.get_logger().fatal(text)
        EXIT['code'] = 2
        self.context.try_shutdown()

    def _log(self, level: str, text: str):
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == 'error':
            self.get_logger().error(text)
        elif level == 'warn':
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def on_network(self, msg: NetworkDescription):
        if self.cams:
            return
        try:
            net = network_from_msg(msg)
            check_against_network(self.configs, net)
        except ValueError as e:  # ConfigError included
            self._fatal_in_callback(str(e))
            return
        from .onvif_client import make_client
        k0 = int(self.get_parameter('initial_orientation').value)
        self.commanded = self._resume({cid: net.camera(cid).num_orientations
                                       for cid in self.configs})
        for cid, cfg in self.configs.items():
            cam = OnvifCamera(cfg, net.camera(cid), make_client, self.timing, self._log,
                              self.commanded.get(cid, k0))
            self.cams[cid] = cam
            # each camera's requests block for up to its request timeout: one group each
            self.create_timer(min(self.timing.poll_s, 0.1), lambda c=cam: self.poll(c),
                              callback_group=MutuallyExclusiveCallbackGroup(), clock=self.clock)
        self.create_service(SetTilt, self.get_parameter('set_tilt_service').value,
                            self.on_set_tilt, callback_group=self.service_group,
                            qos_profile=ros_io.QOS_SERVICE)
        self.get_logger().info(f'network {net.name!r}: serving set-tilt for cameras '
                               f'{", ".join(self.cams)} on '
                               f'{self.get_parameter("set_tilt_service").value}')

    def _resume(self, num_orientations):
        """The orientations a respawned adapter sends its cameras back to (state_file)."""
        if not self.state_file:
            return {}
        found, refused = resume.load(self.state_file, os.environ.get('TTCX_RUN_ID', ''),
                                     num_orientations)
        for why in refused:
            self.health.core.reject('state file')
            self.get_logger().warn(f'state_file: {why}; those cameras start from '
                                   'initial_orientation')
        if found:
            self.get_logger().info(f'resumed the commanded orientations from {self.state_file}: '
                                   + ', '.join(f'camera {c} -> {k}' for c, k in found.items()))
        return found

    def poll(self, cam: OnvifCamera):
        cam.poll(time.monotonic())
        snap = cam.snapshot(time.monotonic())
        before = self.published.get(snap.camera_id)
        if before != (snap.state, snap.orientation):
            self._publish(snap)
            if before is not None and before[0] != snap.state:
                # a fault shorter than the diagnostics period is reported too (what
                # diagnostic_updater's force_update is for)
                self.publish_diagnostics()

    def on_set_tilt(self, request, response):
        self.health.heard('set_tilt')
        cam = self.cams.get(request.camera_id)
        if cam is None:
            self.rejected_unknown += 1
            self.health.core.reject('set_tilt: unknown camera')
            response.accepted, response.result = False, UNKNOWN_CAMERA
            response.message = (f'unknown camera {request.camera_id!r} (ONVIF cameras: '
                                f'{", ".join(self.cams)})')
            self.get_logger().warn(f'set_tilt rejected: {response.message}')
            return response
        res = cam.set_tilt(request.orientation, time.monotonic(), request.probabilities)
        res.fill(response)
        if res.accepted and self.state_file:
            with self.state_lock:
                self.commanded[request.camera_id] = int(request.orientation)
                try:
                    resume.save(self.state_file, os.environ.get('TTCX_RUN_ID', ''),
                                self.commanded)
                except OSError as e:
                    self.health.core.reject('state file write')
                    self.get_logger().warn(f'state_file {self.state_file}: {e}')
        if not res.accepted:
            self.health.core.reject(f'set_tilt: result {res.result}')
            self.get_logger().warn(f'set_tilt rejected: {res.message}')
        self._publish(cam.snapshot(time.monotonic()))
        return response

    def _publish(self, snap):
        self.published[snap.camera_id] = (snap.state, snap.orientation)
        msg = CameraState(camera_id=snap.camera_id, state=STATES[snap.state],
                          orientation=snap.orientation, num_orientations=snap.num_orientations,
                          covered_link_ids=list(snap.link_ids),
                          slew_remaining_s=snap.slew_remaining_s,
                          probabilities=list(snap.probabilities))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_state.publish(msg)

    def publish_states(self):
        now = time.monotonic()
        for cam in self.cams.values():
            self._publish(cam.snapshot(now))

    def publish_diagnostics(self):
        now = time.monotonic()
        out = []
        for cid, cfg in self.configs.items():
            cam = self.cams.get(cid)
            st = DiagnosticStatus(name=f'ttcx onvif_adapter: camera {cid}',
                                  hardware_id=cfg.address)
            if cam is None:
                st.level, st.message = DiagnosticStatus.STALE, 'waiting for the network'
            else:
                snap = cam.snapshot(now)
                st.level = {READY: DiagnosticStatus.OK, SLEWING: DiagnosticStatus.OK,
                            FAULT: DiagnosticStatus.WARN}.get(snap.state, DiagnosticStatus.ERROR)
                st.message = snap.state + (f': {snap.reason}' if snap.reason else '')
                age = snap.answer_age_s
                values = {'state': snap.state, 'orientation': str(snap.orientation),
                          'last_answer_age_s': f'{age:.2f}' if age < 1e9 else 'never',
                          'profile': cfg.profile}
                values.update({k: str(v) for k, v in sorted(snap.counters.items())})
                st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            out.append(st)
        out.append(DiagnosticStatus(
            name='ttcx onvif_adapter: set_tilt', level=DiagnosticStatus.OK,
            message='requests for cameras it does not drive',
            values=[KeyValue(key='rejected_unknown_camera', value=str(self.rejected_unknown))]))
        self.health.publish(more=out)


def _preload_client():
    try:
        import onvif  # noqa: F401
        import zeep.transports  # noqa: F401
    except ImportError:
        pass  # the first probe says so


def main(args=None):
    # a silent camera's poll holds a thread for up to its request timeout: room for several
    code = ros_io.run(OnvifAdapter, args, threads=8)
    sys.exit(code or EXIT['code'])
