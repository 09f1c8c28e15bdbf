"""A node's ``/diagnostics`` publisher over the pure :class:`~ttcx_core.health.Health` counters
(module docstring of ``ttcx_core.health``: levels and keys)."""

from collections import Counter
from typing import Callable, Dict, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration

from . import ros_io
from ..health import Health, respawn_count
from ..names import TOPIC_DIAGNOSTICS


class NodeHealth:
    """A node's ``/diagnostics`` publisher over a :class:`Health` (create once in ``__init__``).

    :param extra: called at each publication; its key-values are added to the status
    :param period_s: publication period [s]; None: no timer, the node calls ``publish`` itself
        (with its own statuses in the same array)
    """

    def __init__(self, node, period_s: Optional[float] = 1.0, warn_window_s: float = 10.0,
                 extra: Optional[Callable[[], Dict[str, object]]] = None,
                 hardware_id: str = ''):
        self.node = node
        self.core = Health(warn_window_s, respawn_count())
        self.extra = extra
        self.hardware_id = hardware_id or node.get_name()
        self.pub = node.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)
        self.timer = None
        if period_s is not None:
            self.timer = node.create_timer(period_s, self.tick, clock=ros_io.wall_clock())
        if self.core.respawns:
            node.get_logger().warn(f'respawned {self.core.respawns} time(s) by the launcher')

    # the node's calls
    def input(self, name: str, stale_after_s: Optional[float] = None):
        self.core.input(name, stale_after_s)

    def heard(self, name: str):
        self.core.heard(name)

    def reject(self, cause: str, detail: str = '') -> None:
        """Count a rejection; the first of each cause is logged with ``detail``."""
        if self.core.reject(cause):
            self.node.get_logger().warn(f'rejected {cause}{detail} (further ones of this cause '
                                        'are only counted, see /diagnostics)')

    def set_error(self, reason: str):
        self.core.set_error(reason)

    @property
    def heard_total(self) -> int:
        return self.core.heard_total

    @property
    def rejected(self) -> Counter:
        return self.core.rejected

    def status(self, name: str = ''):
        level, message = self.core.level()
        values = self.core.values()
        if self.extra is not None:
            values.update({str(k): str(v) for k, v in self.extra().items()})
        return DiagnosticStatus(level=bytes([level]), name=name or f'ttcx {self.node.get_name()}',
                                message=message, hardware_id=self.hardware_id,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def final(self, wait_s: float = 1.0):
        """At shutdown: the last counters, delivered before the process goes (a run's
        evaluator or a fuzzer reads them after the run)."""
        self.publish()
        self.pub.wait_for_all_acked(Duration(seconds=wait_s))

    def publish(self, more=()):
        arr = DiagnosticArray(status=[self.status()] + list(more))
        arr.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(arr)

    def tick(self):
        """The period's publication: alone in its process, the node's own array; nodes that
        share an executor (a node group) publish one array with all their statuses, through
        the first of them (:class:`HealthBus`)."""
        executor = self.node.executor
        if executor is None or len(executor.get_nodes()) < 2:
            self.publish()
            return
        HealthBus.of(executor).tick(self)


class HealthBus:
    """One ``/diagnostics`` publication per period for all the nodes of one executor (the
    ROS convention of one DiagnosticArray holding many statuses): 100 controllers in a group
    published 100 arrays a second (the group's step time did not measurably change, see
    docs/testing.md; the readers get 2 messages instead of 100). Members join at their first
    tick; the owner's timer then publishes for all, the others' timers stop. Arrays hold at
    most ``CHUNK`` statuses (readers cap what they take of one array)."""

    CHUNK = 50

    def __init__(self, executor):
        self.executor = executor
        self.members = []
        self.owner = None

    @classmethod
    def of(cls, executor) -> 'HealthBus':
        return ros_io.shared(executor, 'health_bus') or \
            ros_io.shared(executor, 'health_bus', cls(executor))

    def tick(self, health: NodeHealth):
        nodes = self.executor.get_nodes()
        self.members = [m for m in self.members if m.node in nodes]
        if health not in self.members:
            self.members.append(health)
        if self.owner is None or self.owner not in self.members:
            self.owner = health
        if health is not self.owner:
            health.timer.cancel()  # the owner publishes this node's status from now on
            return
        statuses = [m.status() for m in self.members]
        stamp = health.node.get_clock().now().to_msg()
        for i in range(0, len(statuses), self.CHUNK):
            arr = DiagnosticArray(status=statuses[i:i + self.CHUNK])
            arr.header.stamp = stamp
            health.pub.publish(arr)
