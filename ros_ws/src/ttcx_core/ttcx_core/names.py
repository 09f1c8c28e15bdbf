"""Topic and service names of the TTC-X graph and the QoS kind of each stream, as plain data.

No rclpy here: pure code (the recorder's bag format, fuzzers, tests) uses the names directly;
``ttcx_core.ros.ros_io`` builds the rclpy QoS profiles from :data:`QOS_KINDS`.
"""

from dataclasses import dataclass
import hashlib
import re

NS = '/ttcx'
TOPIC_NETWORK = f'{NS}/network'  # ttcx_msgs/NetworkDescription, latched
TOPIC_OBSERVATIONS = f'{NS}/observations'  # ttcx_msgs/CameraObservation, every camera/sensor
TOPIC_GROUND_TRUTH = f'{NS}/ground_truth'  # ttcx_msgs/LinkState, simulator truth (evaluation)
TOPIC_FUSED_STATE = f'{NS}/fused_state'  # ttcx_msgs/LinkState, predictor's fusion
TOPIC_FORECAST = f'{NS}/forecast'  # ttcx_msgs/LinkForecast
TOPIC_CAMERA_ACTIONS = f'{NS}/camera_actions'  # ttcx_msgs/CameraAction, every controller
TOPIC_CAMERA_STATES = f'{NS}/camera_states'  # ttcx_msgs/CameraState, every camera
TOPIC_ROUTE = f'{NS}/route'  # ttcx_msgs/RouteRecommendation
# std_msgs/UInt64, latched: a test harness's hold on a lockstep bridge (publish the steps
# before this index; bridge parameter lockstep_hold)
TOPIC_LOCKSTEP_HOLD = f'{NS}/lockstep_hold'
TOPIC_CLOCK = '/clock'  # rosgraph_msgs/Clock, the twin's simulated time (or a replay's)
TOPIC_DIAGNOSTICS = '/diagnostics'  # diagnostic_msgs/DiagnosticArray, every node (NodeHealth)


def ros_token(camera_id: str) -> str:
    """A camera id as it appears in ROS names (node names, topic names): the id itself when it
    is letters and digits, single underscores between them (``"1"``, ``"A0"``, ``"cluster_1"``);
    otherwise each run of other characters replaced by one ``_`` and 6 hex digits of the id's
    SHA-1 appended, so that two ids never share a token (SUMO's ``"2084-A"`` ->
    ``"2084_A_fe6d4f"``; OSM-made nets are full of ``-``, ``#`` and ``.``). No ``__``: rcl reads
    it as the start of a special token (``__node``) and refuses the remap rule. Messages carry
    the id itself."""
    camera_id = str(camera_id)
    if re.fullmatch(r'[A-Za-z0-9]+(?:_[A-Za-z0-9]+)*', camera_id):
        return camera_id
    digest = hashlib.sha1(camera_id.encode()).hexdigest()[:6]
    clean = re.sub(r'[^A-Za-z0-9]+', '_', camera_id).strip('_')
    return f'{clean}_{digest}' if clean else digest


def topic_camera_image(camera_id: str) -> str:
    """sensor_msgs/Image: a (rendered or real) camera's frames."""
    return f'{NS}/camera_{ros_token(camera_id)}/image'


def topic_camera_debug_image(camera_id: str) -> str:
    """sensor_msgs/Image: a detector's annotated frames (its ``debug_image`` parameter)."""
    return f'{NS}/camera_{ros_token(camera_id)}/debug_image'


def topic_render_truth(camera_id: str) -> str:
    """ttcx_msgs/CameraObservation: the exact crossings of a rendered camera's view per step."""
    return f'{NS}/camera_{ros_token(camera_id)}/render_truth'


# environment variables the launcher sets for the nodes' teardown watchdog (ttcx_core.ros.ros_io)
ENV_TEARDOWN_GRACE_S = 'TTCX_TEARDOWN_GRACE_S'  # seconds from SIGINT/SIGTERM to the exit
ENV_EXIT_NOTE = 'TTCX_EXIT_NOTE'  # a file: the exit code the node meant, when not 0
# single: every process spins rclpy's single-threaded executor; events (the default): the
# EventsExecutor where every node of the process allows it (its class's EVENTS_EXECUTOR)
ENV_EXECUTOR = 'TTCX_EXECUTOR'

SRV_SET_TILT = f'{NS}/set_tilt'  # ttcx_msgs/SetTilt
SRV_PLAN_ROUTE = f'{NS}/plan_route'  # ttcx_msgs/PlanRoute
SRV_INJECT_INCIDENT = f'{NS}/inject_incident'  # ttcx_msgs/InjectIncident
SRV_GET_NETWORK = f'{NS}/get_network'  # ttcx_msgs/GetNetwork


@dataclass(frozen=True)
class QosKind:
    """A QoS as plain data (history is always keep-last).

    :param reliable: reliable (True) or best effort
    :param transient_local: transient-local durability (late joiners get the last ``depth``)
        or volatile
    :param depth: history depth [messages]
    """

    reliable: bool
    transient_local: bool
    depth: int


QOS_KINDS = {
    # things a late joiner needs (the network description)
    'latched': QosKind(reliable=True, transient_local=True, depth=1),
    # per-step streams that feed the learning loop: deep enough for a burst of 100 cameras, and
    # transient-local so that a subscriber matched a moment after a publish (DDS matching takes
    # 0.05-1.2 s here) still gets that step: the lockstep protocol never waits on a lost message
    'step': QosKind(reliable=True, transient_local=True, depth=200),
    # the observations as the bridge publishes them and the predictor and the monitor read them:
    # deeper, so that a respawned predictor rebuilds its forecast history from the replay (1000 =
    # 166 steps of 6 cameras; STGP needs K x forecast_every = 60 steps) and a respawned monitor
    # the camera orientations since its last checkpoint; compatible with 'step' readers
    'observations': QosKind(reliable=True, transient_local=True, depth=1000),
    # rendered camera frames in lockstep: one control step of frames deep (60 s x 5 fps)
    'frames': QosKind(reliable=True, transient_local=False, depth=400),
    # /clock and anything else (what a recorder offers for a topic it does not know)
    'default': QosKind(reliable=True, transient_local=False, depth=100),
    # the services every camera calls in the same moment (set-tilt): rclpy's default keeps only
    # the last 10 requests of all clients together, so 25 controllers' calls at once lost some
    # (the bridge then waited lockstep_timeout_s for decisions that had been sent)
    'service': QosKind(reliable=True, transient_local=False, depth=1000),
}
