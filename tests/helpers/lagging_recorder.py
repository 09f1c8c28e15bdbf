"""A recording node that lags behind what it was sent when the stop comes, for the test of
``ros_io.drain_inputs`` (run through ``ros_io.run``, as every node is):

    python lagging_recorder.py [drain|nodrain] [events|single]

It publishes N messages to itself (through DDS, not intra-process), waits until its own reader
has acknowledged them all, prints ``SENT N`` and then stays in that callback until it is asked
to stop (``ros_io.stopping()``: the test's SIGINT). Its ``destroy_node`` prints
``HANDLED k``: the messages whose callback ran. ``nodrain``: the class says
``DRAIN_AT_EXIT = False`` (what every node did before), for the test's control.
"""

import sys
import time

from rclpy.node import Node
from std_msgs.msg import Int32
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth

DRAIN = (sys.argv[1] if len(sys.argv) > 1 else 'drain') == 'drain'
EVENTS = (sys.argv[2] if len(sys.argv) > 2 else 'events') == 'events'
N = 50
TOPIC = '/ttcx_test/lagging'


class LaggingRecorder(Node):
    EVENTS_EXECUTOR = EVENTS
    DRAIN_AT_EXIT = DRAIN

    def __init__(self):
        super().__init__('lagging_recorder')
        self.health = NodeHealth(self)
        self.health.input('numbers')
        self.handled = 0
        self.sent = False
        self.pub = self.create_publisher(Int32, TOPIC, ros_io.QOS_STEP)
        self.create_subscription(Int32, TOPIC, self.on_number, ros_io.QOS_STEP)
        self.timer = self.create_timer(0.05, self.tick, clock=ros_io.wall_clock())

    def tick(self):
        if self.sent or self.pub.get_subscription_count() < 1:
            return  # not matched with its own reader yet
        self.sent = True
        self.timer.cancel()
        for k in range(N):
            self.pub.publish(Int32(data=k))
        from rclpy.duration import Duration
        assert self.pub.wait_for_all_acked(Duration(seconds=60)), 'not acknowledged'
        print(f'SENT {N}', flush=True)
        while not ros_io.stopping():  # lagging; Python's SIGINT handler still runs in here
            time.sleep(0.01)

    def on_number(self, msg: Int32):
        self.health.heard('numbers')
        self.handled += 1

    def destroy_node(self):
        print(f'HANDLED {self.handled}', flush=True)
        super().destroy_node()


if __name__ == '__main__':
    sys.exit(ros_io.run(LaggingRecorder, sys.argv[:1]))
