"""ROS conventions shared by every TTC-X node: topic and service names (re-exported from
``ttcx_core.names``), QoS profiles built from its kinds, ``run()`` (the main wrapper).

Part of ``ttcx_core.ros``, the only place of the base that imports rclpy; cores never import it.
"""

import os
import sys
import threading
import time
from typing import Callable, List, Optional

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ..names import *  # noqa: F401,F403  (the names, for nodes: ros_io.TOPIC_NETWORK ...)
from ..names import ENV_EXECUTOR, ENV_EXIT_NOTE, ENV_TEARDOWN_GRACE_S, QOS_KINDS, QosKind


def qos_profile(kind: QosKind) -> QoSProfile:
    """The rclpy profile of a QoS kind (``ttcx_core.names.QOS_KINDS``)."""
    return QoSProfile(depth=kind.depth,
                      reliability=ReliabilityPolicy.RELIABLE if kind.reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if kind.transient_local
                      else DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST)


QOS_LATCHED = qos_profile(QOS_KINDS['latched'])  # the network description
QOS_STEP = qos_profile(QOS_KINDS['step'])  # per-step streams
QOS_OBSERVATIONS = qos_profile(QOS_KINDS['observations'])  # compatible with QOS_STEP readers
QOS_FRAMES = qos_profile(QOS_KINDS['frames'])  # rendered camera frames
QOS_SERVICE = qos_profile(QOS_KINDS['service'])  # set-tilt & co: servers and their clients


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


_DEFAULT_TEARDOWN_GRACE_S = 8.0  # outside the launcher (its default --sigint-timeout is 10 s)
# what rclpy's own teardown (nodes' handles, the DDS participant) and the interpreter's exit
# may take once the nodes' own work is done: it takes milliseconds, but 2 of 60 stopped graphs
# (11 processes each) had a process stuck there for good, in rcl_node_fini ->
# rmw_fastrtps destroy_participant -> DomainParticipant::set_listener, waiting on a discovery
# callback blocked on a participant-listener mutex (a dashboard, a controller; stacks by gdb)
RCL_TEARDOWN_S = 5.0
_deadline = [None]  # monotonic time at which the armed teardown watchdog fires
_deadline_lock = threading.Lock()


def teardown_grace_s() -> float:
    """How long a node may take from the request to stop to its exit (``TTCX_TEARDOWN_GRACE_S``;
    the launcher sets it just below its ``--sigint-timeout``)."""
    try:
        return max(1.0, float(os.environ.get(ENV_TEARDOWN_GRACE_S, _DEFAULT_TEARDOWN_GRACE_S)))
    except ValueError:
        return _DEFAULT_TEARDOWN_GRACE_S


def arm_teardown_watchdog(grace_s: float):
    """From now on the process has ``grace_s`` to exit, enforced by the kernel: an interval timer
    whose SIGALRM (default action) ends the process, and, min(grace_s / 2, 5) s before,
    faulthandler's C thread prints every thread's Python stack to stderr. Neither needs the
    GIL, so a teardown or a spin stuck in rclpy's C++ (seen now and then on these machines: see
    RCL_TEARDOWN_S) still ends, and the stacks say where. Armed twice, the
    earlier deadline stands; it stays armed until the process exits (interpreter teardown
    included). The launcher reads the SIGALRM exit as the watchdog's."""
    import faulthandler
    import signal
    with _deadline_lock:
        now = time.monotonic()
        if _deadline[0] is not None and _deadline[0] <= now + grace_s:
            return
        _deadline[0] = now + grace_s
        # the stacks a while before the end: faulthandler's thread must get a CPU in between
        faulthandler.dump_traceback_later(grace_s - min(grace_s / 2, 5.0), exit=False,
                                          file=sys.stderr)
        signal.setitimer(signal.ITIMER_REAL, grace_s)


def _note_exit_code(code: int):
    """Where the launcher asks for it (``TTCX_EXIT_NOTE``), the exit code this process means,
    should its teardown watchdog end it (written only when not 0, the launcher's default)."""
    path = os.environ.get(ENV_EXIT_NOTE)
    if path and code:
        try:
            with open(path, 'w') as f:
                f.write(f'{code}\n')
        except OSError:
            pass


def _watch_stop_signals(stop, grace_s: float):
    """SIGINT/SIGTERM set ``stop`` (Python's handler, which runs in the main thread between
    bytecodes: never while the executor is stuck in C++) and, through the wakeup fd that the C
    level writes at once, arm the teardown watchdog from a thread of its own."""
    import signal
    r, w = os.pipe()
    os.set_blocking(w, False)
    signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    signal.signal(signal.SIGALRM, signal.SIG_DFL)

    def watch():
        while True:
            byte = os.read(r, 1)
            if byte and byte[0] in (signal.SIGINT, signal.SIGTERM):
                stop.set()
                arm_teardown_watchdog(grace_s)
                return

    threading.Thread(target=watch, daemon=True, name='stop-signal-watch').start()


_SHARED = {}  # (id(executor), key) -> (executor, value): what the nodes of one process share


def shared(executor, key: str, value=None):
    """The object stored under ``key`` for ``executor`` (None: none yet), or, given ``value``,
    store it. Kept here rather than on the executor: rclpy's EventsExecutor takes no
    attributes. The executor is held, so its id is not reused while the entry lives."""
    if value is not None:
        _SHARED[(id(executor), key)] = (executor, value)
        return value
    hit = _SHARED.get((id(executor), key))
    return hit[1] if hit is not None and hit[0] is executor else None


def events_allowed(makers) -> bool:
    """The EventsExecutor for a process of these node classes: every one allows it
    (``EVENTS_EXECUTOR = True``: no timer that must follow simulated time, no guard condition,
    which that executor does not support) and ``TTCX_EXECUTOR`` is not ``single``."""
    return os.environ.get(ENV_EXECUTOR, 'events') != 'single' and bool(makers) and \
        all(getattr(m, 'EVENTS_EXECUTOR', False) for m in makers)


_spinning_events = False
_stop = threading.Event()  # the running process's: set by SIGINT/SIGTERM (run_nodes)


_exit_code: Optional[int] = None  # set by finish(): the code run_nodes returns


def finish(code: int = 0):
    """End this process with ``code`` from inside a callback (a finished simulation, a replay
    done): the spin loop stops after this callback and the nodes are torn down as after a
    signal; the first call wins. Raising ``SystemExit`` from a callback ends it too, but
    rclpy's EventsExecutor first logs it as ``[FATAL] Exception in 'timers' callback`` with a
    traceback, which a user reads as a crash at the end of every good run."""
    global _exit_code
    if _exit_code is None:
        _exit_code = int(code)
    _stop.set()


def stopping() -> bool:
    """Whether this process was asked to stop (SIGINT/SIGTERM): a long callback can end early."""
    return _stop.is_set()


def events_executor_running() -> bool:
    """Whether this process's nodes spin on the EventsExecutor (its timers keep the wall
    clock's schedule, even on simulated time): a node with a timer on ``/clock`` refuses it."""
    return _spinning_events


def refuse_sim_time_timer(node: Node):
    """For a node about to make a timer that must follow ``/clock``: on the EventsExecutor
    (which keeps the wall clock's schedule) under ``use_sim_time`` it would fire at the wrong
    times, so the node stops with exit 2 and says how to run it instead."""
    if events_executor_running() and node.get_parameter('use_sim_time').value:
        node.get_logger().fatal(
            'trigger=timer on simulated time needs the single-threaded executor (the '
            f'EventsExecutor runs timers on the wall clock): launch with --executor single or '
            f'set {ENV_EXECUTOR}=single')
        raise SystemExit(2)


def run(make_node: Callable[[], Node], args=None, threads: int = 1,
        events_executor: Optional[bool] = None) -> int:
    """Jazzy-style main: init, spin until SIGINT/SIGTERM or external shutdown, clean up.

    Signals are handled here, not by rclpy: its handler thread was seen (twice, under load) to
    swallow SIGINT and SIGTERM so that a node never stopped. The executor spins in short slices
    so that Python's own handler runs within 0.1 s of a signal. From the first SIGINT/SIGTERM
    the process has :func:`teardown_grace_s` to exit (:func:`arm_teardown_watchdog`), and from
    the end of its nodes' ``destroy_node`` (their own last work) at most ``RCL_TEARDOWN_S``.
    A node that calls :func:`finish` (or raises ``SystemExit``) from a callback ends the process
    with that code (e.g. a finished simulation); an exception during construction is printed
    and gives exit code 1.
    DDS-Security asked for where the DDS has none (``security.security_problem``): exit 2.
    ``events_executor``: rclpy's (experimental) EventsExecutor instead, for a node that hears
    many small messages and must stay cheap: it rebuilds no wait set per message. ``None`` (the
    default): :func:`events_allowed` for the node's class.
    """
    return run_nodes([make_node], args, threads, events_executor)


def run_nodes(makers: List[Callable[[], Node]], args=None, threads: int = 1,
              events_executor: Optional[bool] = None) -> int:
    """:func:`run` for several nodes in one process with one executor (a node group: the
    component-container idea); they are made in order and spun together, and the first
    ``SystemExit`` of any of them ends the process with its code. The executor is made before
    the nodes (made the other way round, the dashboard's EventsExecutor was seen to hang at
    shutdown now and then)."""
    from ..security import security_problem
    problem = security_problem()
    if problem:  # never fall back to an unsecured graph silently
        print(f'[{sys.argv[0].rsplit("/", 1)[-1]}] fatal: {problem}', file=sys.stderr, flush=True)
        return 2
    global _spinning_events, _stop, _exit_code
    if events_executor is None:
        events_executor = threads == 1 and events_allowed(makers)
    _spinning_events = events_executor
    stop = _stop = threading.Event()
    _exit_code = None
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    grace_s = teardown_grace_s()
    _watch_stop_signals(stop, grace_s)
    code = 0
    nodes: List[Node] = []
    maker = makers[0] if makers else None
    try:
        if events_executor:
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else \
                SingleThreadedExecutor()
        for maker in makers:
            nodes.append(maker())
            executor.add_node(nodes[-1])
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        drained = drain_inputs(executor, nodes, min(grace_s / 2, DRAIN_S))
        if drained:  # how far behind it was: the fault drill's logs show it
            nodes[0].get_logger().info(f'handled {drained} messages that had arrived before '
                                       'the stop')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except Exception as e:  # noqa: BLE001 - report the cause once, exit non-zero
        name = nodes[-1].get_name() if nodes and len(nodes) == len(makers) else \
            getattr(maker, '__name__', 'node')
        print(f'[{name}] fatal: {type(e).__name__}: {e}', file=sys.stderr, flush=True)
        code = 1
    finally:
        if code == 0 and _exit_code is not None:  # a node called finish()
            code = _exit_code
        _note_exit_code(code)
        _final_health(nodes)
        for node in nodes:
            node.destroy_node()  # a node's own last work: bounded only once a signal came
        # rclpy's teardown and the interpreter's exit: bounded, and short (Fast DDS 2.14 was
        # seen to deadlock destroying the participant while its peers left: see RCL_TEARDOWN_S)
        arm_teardown_watchdog(min(grace_s, RCL_TEARDOWN_S))
        rclpy.try_shutdown()
    return code


DRAIN_S = 3.0  # the most a recording node spends at shutdown on what it was already sent


def drain_inputs(executor, nodes: List[Node], budget_s: float, quiet_spins: int = 3) -> int:
    """Before a recording node is destroyed (class attribute ``DRAIN_AT_EXIT = True``: the
    monitor, the recorder), handle what its readers already hold: a node that lagged behind the
    graph (a busy machine) would otherwise write its trace or bag without the last steps, which
    the publisher saw acknowledged. Spins until ``quiet_spins`` slices in a row hear nothing new
    on any input of those nodes (their ``health.heard_total``), for at most ``budget_s``.
    :return: messages handled during the drain."""
    drained = [n for n in nodes if getattr(n, 'DRAIN_AT_EXIT', False)
               and getattr(n, 'health', None) is not None]
    if not drained or not rclpy.ok():
        return 0
    heard = lambda: sum(n.health.heard_total for n in drained)  # noqa: E731
    start = before = heard()
    quiet, end = 0, time.monotonic() + budget_s
    while quiet < quiet_spins and time.monotonic() < end and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
        now = heard()
        quiet = quiet + 1 if now == before else 0
        before = now
    return before - start


def _final_health(nodes: List[Node], wait_s: float = 1.0):
    """The last /diagnostics counters of every node reach their subscribers: all published
    first, then one shared wait of at most ``wait_s`` for the acknowledgements (a group of 100
    nodes waiting 1 s each would outlast the launcher's shutdown grace)."""
    from rclpy.duration import Duration
    healths = [h for h in (getattr(n, 'health', None) for n in nodes) if h is not None]
    if not healths or not rclpy.ok():
        return
    try:
        for h in healths:
            h.publish()
        end = time.monotonic() + wait_s
        for h in healths:
            h.pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
    except Exception:  # noqa: BLE001 - shutting down: never block the exit on it
        pass
