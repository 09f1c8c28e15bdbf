"""Recorder node: writes the chosen topics into a rosbag2 bag in MCAP storage (``ttcx_record.bag``)
as they arrive, with each topic's QoS (transient local where the graph latches, so a step
published a moment before the recorder matched is still recorded).

Topics: ``['*']`` (default) records every topic of the graph (``bag.TOPICS``); any other name is
recorded once a publisher shows its type. A type missing from the typestore is logged once and
counted, never recorded. On SIGINT/SIGTERM the bag is closed (summary + metadata.yaml); after a
SIGKILL ``python -m ttcx_record.cli reindex BAG`` recovers all but the last chunk.
"""

import importlib
import sys
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth

from . import bag

# the recorder's queue for a volatile topic, deep enough for a burst (the graph's own streams are
# transient local, depth 200: what the writer's history holds reaches a late reader)
RECORD_DEPTH = 1000


def rclpy_qos(kind: str, best_effort: bool = False, depth: int = 0) -> QoSProfile:
    """The rclpy profile of a QoS kind (``ttcx_record.bag``); ``depth`` > 0 deepens a volatile
    one (a transient-local reader gets what the writer's history holds either way)."""
    if kind == 'latched':
        return ros_io.QOS_LATCHED
    if kind == 'step':
        return ros_io.QOS_STEP
    return QoSProfile(depth=depth or 100, durability=DurabilityPolicy.VOLATILE,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                      else ReliabilityPolicy.RELIABLE)


def message_class(msgtype: str):
    pkg, _, name = bag.normalize_type(msgtype).split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def default_output() -> str:
    return time.strftime('bags/ttcx-%Y%m%d-%H%M%S')


class Recorder(Node):
    DRAIN_AT_EXIT = True  # what it was sent before the stop is in the bag (ros_io.drain_inputs)

    def __init__(self):
        super().__init__('recorder')
        self.declare_parameter('output', '', ParameterDescriptor(
            description='bag folder to create (must not exist); "" = bags/ttcx-<time>'))
        self.declare_parameter('topics', ['*'], ParameterDescriptor(
            description='topics to record; "*" = every TTC-X topic (ttcx_record.bag.TOPICS)'))
        self.declare_parameter('chunk_size_bytes', bag.DEFAULT_CHUNK_SIZE, ParameterDescriptor(
            description='bytes per MCAP chunk: at most one chunk is lost if the recorder is '
                        'killed [B]'))
        self.declare_parameter('flush_every_s', 5.0, ParameterDescriptor(
            description='also close a non-empty chunk after this many wall seconds (0 = only '
                        'by size) [s]'))
        chunk = int(self.get_parameter('chunk_size_bytes').value)
        flush_s = float(self.get_parameter('flush_every_s').value)
        if chunk < 1 or flush_s < 0:
            self.get_logger().fatal('chunk_size_bytes must be >= 1 and flush_every_s >= 0')
            raise SystemExit(2)
        out = self.get_parameter('output').value or default_output()
        try:
            self.store = bag.make_typestore()
            self.writer = bag.BagWriter(out, self.store, chunk_size=chunk)
        except bag.BagError as e:
            self.get_logger().fatal(str(e))
            raise SystemExit(2) from e
        self.t0 = time.monotonic()
        self.skipped = {}  # topic -> cause (types not in the typestore)
        self.errors = 0
        # raw bytes are recorded as they came (garbage included: a bag keeps what was on the
        # wire); /diagnostics counts them per topic and the failed writes
        self.health = NodeHealth(self, extra=lambda: {
            'messages_written': sum(self.writer.counts.values()), 'write_errors': self.errors,
            'waiting_for': ','.join(sorted(self.waiting)), 'not_recorded': len(self.skipped)})
        wanted = [t for t in self.get_parameter('topics').value if t]
        self.waiting = set()
        for topic in (bag.TOPICS if '*' in wanted else []):
            self.subscribe(topic, bag.TOPICS[topic][0], bag.TOPICS[topic][1])
        for topic in wanted:
            if topic == '*' or topic in self.writer.connections:
                continue
            if topic in bag.TOPICS:
                self.subscribe(topic, *bag.TOPICS[topic])
            else:
                self.waiting.add(topic)
        if self.waiting:
            self.create_timer(0.5, self.discover, clock=ros_io.wall_clock())
        if flush_s > 0:
            self.create_timer(flush_s, self.writer.flush, clock=ros_io.wall_clock())
        self.get_logger().info(
            f'recording {len(self.writer.connections)} topic(s) into {out} (MCAP, chunks of '
            f'{chunk} B)' + (f'; waiting for publishers of {sorted(self.waiting)}'
                             if self.waiting else ''))

    def subscribe(self, topic: str, msgtype: str, kind: str, best_effort: bool = False):
        try:
            self.writer.add_topic(topic, msgtype, kind)
            cls = message_class(msgtype)
        except (bag.BagError, ImportError, AttributeError, ValueError) as e:
            self.skipped[topic] = str(e)
            self.get_logger().error(f'not recording {topic}: {e}')
            return
        self.create_subscription(cls, topic, lambda raw, t=topic: self.on_message(t, raw),
                                 rclpy_qos(kind, best_effort, RECORD_DEPTH), raw=True)

    def discover(self):
        names = dict(self.get_topic_names_and_types())
        for topic in sorted(self.waiting):
            types = names.get(topic)
            if not types:
                continue
            self.waiting.discard(topic)
            pubs = self.get_publishers_info_by_topic(topic)
            latched = any(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for p in pubs)
            best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                              for p in pubs)
            self.subscribe(topic, types[0], 'step' if latched else 'default', best_effort)
            if topic in self.writer.connections:
                self.get_logger().info(f'recording {topic} ({types[0]})')

    def on_message(self, topic: str, raw: bytes):
        self.health.heard(topic)
        try:
            self.writer.write(topic, self.get_clock().now().nanoseconds, raw)
        except Exception as e:  # noqa: BLE001 - a failed write is logged once and counted
            if not self.errors:
                self.get_logger().error(f'write failed on {topic}: {type(e).__name__}: {e} '
                                        '(further failures are only counted)')
            self.errors += 1
            self.health.core.reject('write failed')

    def destroy_node(self):
        if not self.writer.closed:
            self.writer.close()
            n = sum(self.writer.counts.values())
            wall = time.monotonic() - self.t0
            # printed: the node is shutting down (no /rosout any more)
            print(f'[recorder] wrote {n} messages into {self.writer.path} '
                  f'({", ".join(f"{t}: {c}" for t, c in sorted(self.writer.counts.items()))})'
                  f'; {n / max(wall, 1e-9):.0f} msg/s over {wall:.1f} s'
                  + (f'; write errors {self.errors}' if self.errors else '')
                  + (f'; not recorded: {sorted(self.skipped)}' if self.skipped else ''),
                  flush=True)
        super().destroy_node()


def main(args=None):
    sys.exit(ros_io.run(Recorder, args))
