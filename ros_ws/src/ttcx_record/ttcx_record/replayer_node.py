"""Replayer node: publishes a recorded bag with its original timing (scaled by ``rate``, from
``start_offset_s``, optionally looping) and a ``/clock``, so that the predictor and the
controllers (``use_sim_time``) run on a recorded day as if live.

The messages go out as the recorded CDR bytes, with each topic's QoS (``ttcx_record.bag``); the
timing is ``ttcx_record.schedule``. ``/clock``: ``clock: auto`` replays the recorded ``/clock``
(the simulator's time) when the bag has it, else publishes the bag time at ``clock_hz``
(``bag_time``); ``none`` publishes no clock. Latched topics recorded before the start offset go
out first; with ``wait_for_subscribers`` playback starts when each of those topics has a
subscriber (e.g. a predictor that subscribes to observations once it has loaded its model).
"""

import sys
import threading
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth

from . import bag
from .recorder_node import message_class, rclpy_qos
from .schedule import ReplaySchedule, ReplaySpec


class Replayer(Node):

    def __init__(self):
        super().__init__('replayer')
        self.declare_parameter('bag', '', ParameterDescriptor(description='bag folder to play'))
        self.declare_parameter('rate', 1.0, ParameterDescriptor(
            description='bag seconds per wall second (2.0 = twice as fast)'))
        self.declare_parameter('start_offset_s', 0.0, ParameterDescriptor(
            description='start this far into the bag [s]'))
        self.declare_parameter('loop', False, ParameterDescriptor(description='play endlessly'))
        self.declare_parameter('topics', ['*'], ParameterDescriptor(
            description='topics to play; "*" = every topic in the bag'))
        self.declare_parameter('exclude_topics', [''], ParameterDescriptor(
            description='topics not to play'))
        self.declare_parameter('clock', 'auto', ParameterDescriptor(
            description='auto: the recorded /clock if the bag has one, else bag_time; '
                        'bag_time: /clock from the bag timestamps at clock_hz; none'))
        self.declare_parameter('clock_hz', 100.0, ParameterDescriptor(
            description='clock=bag_time: /clock messages per wall second [Hz]'))
        self.declare_parameter('wait_for_subscribers', [''], ParameterDescriptor(
            description='topics that need a subscriber before playback starts'))
        self.declare_parameter('wait_timeout_s', 30.0, ParameterDescriptor(
            description='give up waiting for subscribers and play anyway after this [s]'))
        self.declare_parameter('linger_s', 1.0, ParameterDescriptor(
            description='after the last message, keep publishers alive this long so reliable '
                        'readers get everything [s]'))
        self.declare_parameter('exit_when_done', True, ParameterDescriptor(
            description='exit 0 once the bag has played (not looping)'))
        p = {n: self.get_parameter(n).value for n in (
            'bag', 'rate', 'start_offset_s', 'loop', 'topics', 'exclude_topics', 'clock',
            'clock_hz', 'wait_for_subscribers', 'wait_timeout_s', 'linger_s', 'exit_when_done')}
        self.p = p
        if p['clock'] not in ('auto', 'bag_time', 'none') or p['clock_hz'] <= 0:
            self.get_logger().fatal('clock must be auto, bag_time or none, clock_hz > 0')
            raise SystemExit(2)
        try:
            reader = bag.BagReader(p['bag'])
            topics = [t for t in reader.info.topics
                      if ('*' in p['topics'] or t in p['topics'])
                      and t not in p['exclude_topics']]
            self.clock_mode = p['clock']
            if self.clock_mode == 'auto':
                self.clock_mode = 'recorded' if ros_io.TOPIC_CLOCK in topics else 'bag_time'
            if self.clock_mode != 'recorded' and ros_io.TOPIC_CLOCK in topics:
                topics.remove(ros_io.TOPIC_CLOCK)
            self.msgs = list(reader.messages(topics))
            qos = {}
            for t in topics:
                conns = reader.connections_of(t)
                qos[t] = bag.qos_kind_of(t, conns[0].ext.offered_qos_profiles if conns else ())
            self.schedule = ReplaySchedule(
                [m[1] for m in self.msgs], [m[0] for m in self.msgs],
                ReplaySpec(p['rate'], p['start_offset_s'], p['loop']),
                latched=[t for t in topics if qos[t] == 'latched'])
            reader.close()
        except (bag.BagError, ValueError) as e:
            self.get_logger().fatal(f'cannot replay: {e}')
            raise SystemExit(2) from e
        self.pubs = {}
        for t in topics:
            try:
                self.pubs[t] = self.create_publisher(message_class(reader.info.topics[t][0]), t,
                                                     rclpy_qos(qos[t]))
            except (ImportError, AttributeError, ValueError) as e:
                self.get_logger().error(f'not replaying {t}: {e}')
        self.pub_clock = None
        if self.clock_mode == 'bag_time':
            self.pub_clock = self.create_publisher(Clock, ros_io.TOPIC_CLOCK, 10)
            self.create_timer(1.0 / p['clock_hz'], self.on_clock, clock=ros_io.wall_clock())
        self.started = None  # monotonic time playback began
        self.done = False
        self.published = 0
        self.stop = threading.Event()
        self.create_timer(0.1, self.on_check, clock=ros_io.wall_clock())
        self.health = NodeHealth(self, extra=lambda: {
            'published': self.published, 'of': len(self.schedule.played),
            'playback': 'done' if self.done else ('playing' if self.started else 'waiting')})
        self.thread = threading.Thread(target=self.play, daemon=True, name='replay')
        self.get_logger().info(
            f'replaying {len(self.schedule.played)} of {len(self.msgs)} messages on '
            f'{len(self.pubs)} topic(s) from {p["bag"]} at rate {p["rate"]}'
            + (f' from {p["start_offset_s"]} s' if p['start_offset_s'] else '')
            + (', looping' if p['loop'] else '') + f'; clock {self.clock_mode}')
        self.thread.start()

    def publish(self, i: int):
        topic, _, raw, _ = self.msgs[i]
        pub = self.pubs.get(topic)
        if pub is not None:
            pub.publish(raw)
            self.published += 1

    def play(self):
        for i in self.schedule.prelude:
            self.publish(i)
        waits = [t for t in self.p['wait_for_subscribers'] if t]
        end = time.monotonic() + self.p['wait_timeout_s']
        while waits and not self.stop.is_set():
            missing = [t for t in waits
                       if t not in self.pubs or self.pubs[t].get_subscription_count() == 0]
            if not missing:
                break
            if time.monotonic() > end:
                self.get_logger().warn(f'no subscriber on {missing} after '
                                       f'{self.p["wait_timeout_s"]} s: playing anyway')
                break
            self.stop.wait(0.05)
        self.started = time.monotonic()
        for off, i, _ in self.schedule.events():
            delay = self.started + off - time.monotonic()
            if delay > 0 and self.stop.wait(delay):
                return
            if self.stop.is_set():
                return
            self.publish(i)
        wall = time.monotonic() - self.started
        self.get_logger().info(f'replay done: {self.published} messages in {wall:.2f} s')
        self.stop.wait(self.p['linger_s'])
        self.done = True

    def on_clock(self):
        if self.started is not None and not self.done:
            t = self.schedule.bag_time_ns(time.monotonic() - self.started)
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
            self.pub_clock.publish(msg)

    def on_check(self):
        if self.done and self.p['exit_when_done']:
            ros_io.finish(0)

    def destroy_node(self):
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        super().destroy_node()


def main(args=None):
    sys.exit(ros_io.run(Replayer, args))
