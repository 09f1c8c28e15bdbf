"""ROS conventions shared by every TTC-X node: topic and service names, QoS, ``main()``.

This is the one module of the graph's common code that imports rclpy; cores never import it.
"""

import sys
import time
from typing import Callable

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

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


def topic_camera_image(camera_id: str) -> str:
    """sensor_msgs/Image: a (rendered or real) camera's frames."""
    return f'{NS}/camera_{camera_id}/image'


def topic_render_truth(camera_id: str) -> str:
    """ttcx_msgs/CameraObservation: the exact crossings of a rendered camera's view per step."""
    return f'{NS}/camera_{camera_id}/render_truth'


SRV_SET_TILT = f'{NS}/set_tilt'  # ttcx_msgs/SetTilt
SRV_PLAN_ROUTE = f'{NS}/plan_route'  # ttcx_msgs/PlanRoute
SRV_INJECT_INCIDENT = f'{NS}/inject_incident'  # ttcx_msgs/InjectIncident
SRV_GET_NETWORK = f'{NS}/get_network'  # ttcx_msgs/GetNetwork

# Things a late joiner needs (the network description): reliable + transient local.
QOS_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST)
# Per-step streams that feed the learning loop: reliable, deep enough for a burst of 100 cameras,
# and transient-local so that a subscriber matched a moment after a publish (DDS matching takes
# 0.05-1.2 s here) still gets that step: the lockstep protocol never waits on a lost message.
QOS_STEP = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# The observations as the bridge publishes them and the predictor and the monitor read them:
# deeper, so that a respawned predictor rebuilds its forecast history from the replay (1000 = 166
# steps of 6 cameras; STGP needs K x forecast_every = 60 steps) and a respawned monitor the
# camera orientations since its last checkpoint. Compatible with QOS_STEP readers.
QOS_OBSERVATIONS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL,
                              history=HistoryPolicy.KEEP_LAST)
# Rendered camera frames in lockstep: reliable, one control step of frames deep (60 s x 5 fps).
QOS_FRAMES = QoSProfile(depth=400, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def network_or_exit(node: Node, msg):
    """The network of a NetworkDescription; a bad one stops the node (exit 2) with the reason."""
    from .network_msgs import network_from_msg
    try:
        return network_from_msg(msg)
    except ValueError as e:
        node.get_logger().fatal(f'bad network description: {e}')
        raise SystemExit(2) from e


def wall_clock() -> Clock:
    """A steady clock for the timers of the graph's own machinery (lockstep polling, retries):
    they keep running under use_sim_time while /clock waits for them. One per node."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def _teardown_watchdog(grace_s: float):
    """Once the context is shut down (SIGINT/SIGTERM), the process has ``grace_s`` to finish;
    rclpy's teardown has been seen to hang now and then on these machines (both signals then
    ignored): print it and leave, so that a clean stop stays a clean stop."""
    import os
    import threading

    def watch():
        while rclpy.ok():
            time.sleep(0.1)
        time.sleep(grace_s)
        print(f'[{sys.argv[0].rsplit("/", 1)[-1]}] teardown still running {grace_s} s after '
              'shutdown: exiting', file=sys.stderr, flush=True)
        os._exit(0)

    threading.Thread(target=watch, daemon=True, name='teardown-watchdog').start()


def run(make_node: Callable[[], Node], args=None, threads: int = 1) -> int:
    """Jazzy-style main: init, spin until SIGINT/SIGTERM or external shutdown, clean up.

    Signals are handled here, not by rclpy: its handler thread was seen (twice, under load) to
    swallow SIGINT and SIGTERM so that a node never stopped. The executor spins in short slices
    so that Python's own handler runs within 0.1 s of a signal.
    A node that raises ``SystemExit`` from a callback ends the process with that code (e.g. a
    finished simulation); an exception during construction is printed and gives exit code 1.
    DDS-Security asked for where the DDS has none (``security.security_problem``): exit 2.
    """
    import signal
    import threading
    from .security import security_problem
    problem = security_problem()
    if problem:  # never fall back to an unsecured graph silently
        print(f'[{sys.argv[0].rsplit("/", 1)[-1]}] fatal: {problem}', file=sys.stderr, flush=True)
        return 2
    stop = threading.Event()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    _teardown_watchdog(8.0)  # the launcher waits 10 s after SIGINT
    code = 0
    node = None
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else \
            SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except Exception as e:  # noqa: BLE001 - report the cause once, exit non-zero
        name = node.get_name() if node is not None else getattr(make_node, '__name__', 'node')
        print(f'[{name}] fatal: {type(e).__name__}: {e}', file=sys.stderr, flush=True)
        code = 1
    finally:
        if node is not None:
            health = getattr(node, 'health', None)
            if health is not None and rclpy.ok():
                try:
                    health.final()  # the last /diagnostics counters reach their subscribers
                except Exception:  # noqa: BLE001 - shutting down: never block the exit on it
                    pass
            node.destroy_node()
        rclpy.try_shutdown()
    return code
