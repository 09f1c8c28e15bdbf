"""The controllers of one process share one camera-actions and one fused-state subscription
(ControllerBus): each message is checked once per network and handed to every member; a
controller alone, or one whose executor lost the bus's owner, gets a bus of its own; the
members' actions go out after the callbacks already waiting. Plain objects stand in for
rclpy's."""

from types import SimpleNamespace

from ttcx_controller import controller_node
from ttcx_controller.controller_node import ControllerBus
from ttcx_core.ros import ros_io


class Executor:
    def __init__(self):
        self.nodes = []

    def get_nodes(self):
        return list(self.nodes)


class WakeTimer:
    """A one-shot wake-up: made cancelled, ``reset`` arms it, ``fire`` runs it if armed."""

    def __init__(self, callback):
        self.callback, self.canceled, self.resets = callback, False, 0

    def cancel(self):
        self.canceled = True

    def is_canceled(self):
        return self.canceled

    def reset(self):
        self.canceled = False
        self.resets += 1

    def fire(self):
        if not self.canceled:
            self.callback()


class Destroyed:
    def __getattr__(self, name):
        raise RuntimeError('cannot use Destroyable because destruction was requested')


class Publisher:
    def __init__(self, sent):
        self.sent = sent

    def publish(self, msg):
        self.sent.append(msg)


class Member:
    def __init__(self, executor, fingerprint='net-a'):
        self.executor = executor
        if executor is not None:
            executor.nodes.append(self)
        self.subscriptions = 0
        self.meta = {'fingerprint': fingerprint}
        self.net = fingerprint
        self.index = fingerprint  # what check_state reads of the member
        self.heard = []

    def create_subscription(self, *args):
        self.subscriptions += 1
        return SimpleNamespace(topic=args[1])

    def create_timer(self, period, callback, clock=None):
        self.timer = WakeTimer(callback)
        return self.timer

    def on_action(self, msg, why):
        self.heard.append((msg.step, why))


def test_members_of_one_executor_share_one_subscription_and_one_check(monkeypatch):
    checks = []

    def action_cause(msg, net):
        checks.append(net)
        return 'orientation out of range' if msg.step < 0 else ''
    monkeypatch.setattr(controller_node.validate, 'action_cause', action_cause)
    ex = Executor()
    members = [Member(ex) for _ in range(5)] + [Member(ex, 'net-b')]
    buses = {id(ControllerBus.join(m)) for m in members}
    assert len(buses) == 1 and sum(m.subscriptions for m in members) == 1
    bus = ros_io.shared(ex, 'action_bus')
    bus.on_action(SimpleNamespace(step=3))
    bus.on_action(SimpleNamespace(step=-1))
    assert checks == ['net-a', 'net-b', 'net-a', 'net-b']  # once per network and message
    for m in members:
        assert m.heard == [(3, ''), (-1, 'orientation out of range')]


def test_a_controller_alone_or_after_its_bus_owner_left_gets_its_own_bus():
    alone = Member(None)
    ControllerBus.join(alone)
    assert alone.subscriptions == 1
    ex = Executor()
    first, second = Member(ex), Member(ex)
    bus = ControllerBus.join(first)
    assert ControllerBus.join(second) is bus and second.subscriptions == 0
    ex.nodes.remove(first)  # the owner's node is gone from the executor
    third = Member(ex)
    assert ControllerBus.join(third) is not bus and third.subscriptions == 1


def test_nodes_of_one_executor_publish_one_diagnostics_array(monkeypatch):
    from ttcx_core.ros import health as health_mod

    class Timer:
        canceled = False

        def cancel(self):
            self.canceled = True

    class Pub:
        def __init__(self):
            self.sent = []

        def publish(self, arr):
            self.sent.append([s.name for s in arr.status])

    class Clock:
        def now(self):
            return SimpleNamespace(to_msg=lambda: health_mod.DiagnosticArray().header.stamp)

    def fake(name, executor):
        h = health_mod.NodeHealth.__new__(health_mod.NodeHealth)
        h.node = SimpleNamespace(executor=executor, get_clock=Clock)
        h.timer, h.pub = Timer(), Pub()
        h.status = lambda: health_mod.DiagnosticStatus(name=name)
        if executor is not None:
            executor.nodes.append(h.node)
        return h

    monkeypatch.setattr(health_mod.HealthBus, 'CHUNK', 2)
    ex = Executor()
    hs = [fake(f'ttcx c{i}', ex) for i in range(3)]
    for h in hs:  # the first tick of each: the first becomes the owner, the others join
        h.tick()
    assert [h.timer.canceled for h in hs] == [False, True, True]
    assert hs[0].pub.sent == [['ttcx c0']] and not hs[1].pub.sent
    hs[0].tick()  # the owner's next period: every member, in arrays of CHUNK statuses
    assert hs[0].pub.sent[1:] == [['ttcx c0', 'ttcx c1'], ['ttcx c2']]
    alone = fake('ttcx alone', None)
    alone.publish = lambda: alone.pub.sent.append(['own'])
    alone.tick()
    assert alone.pub.sent == [['own']] and not alone.timer.canceled


def test_a_cancelled_timer_reset_later_fires_under_the_events_executor():
    """A node group spins on rclpy's EventsExecutor; the controllers' flush timer is cancelled
    while nothing is pending and reset when a command or a wait for peers is: it must fire."""
    import threading

    import rclpy
    from rclpy.experimental import EventsExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('timer_reset_probe', context=context)
        fired = threading.Event()
        timer = node.create_timer(0.02, fired.set, clock=ros_io.wall_clock())
        timer.cancel()
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        node.create_timer(0.2, lambda: timer.is_canceled() and timer.reset(),
                          clock=ros_io.wall_clock())
        deadline = 600  # spin slices of 0.1 s: an event, not a rate (a busy machine is slow)
        while not fired.is_set() and deadline:
            executor.spin_once(timeout_sec=0.1)
            deadline -= 1
        assert fired.is_set()
        timer.cancel()
    finally:
        rclpy.shutdown(context=context)


def test_the_bus_publishes_its_members_actions_after_the_waiting_callbacks_in_order():
    ex = Executor()
    first, second = Member(ex), Member(ex)
    bus = ControllerBus.join(first)
    assert ControllerBus.join(second) is bus
    sent = []
    bus.post(Publisher(sent), 'action of camera 1')
    bus.post(Publisher(sent), 'action of camera 2')
    assert sent == [] and first.timer.resets == 1  # one wake-up for both, nothing sent yet
    first.timer.fire()
    assert sent == ['action of camera 1', 'action of camera 2'] and first.timer.canceled
    first.timer.fire()  # cancelled: fires no more
    bus.post(Publisher(sent), 'action of camera 2, step 2')
    bus.wake = Destroyed()  # at the stop the owner's wake-up may be destroyed already
    bus.publish_posted()  # destroy_node: what is left goes out, nothing twice
    bus.publish_posted()
    assert sent == ['action of camera 1', 'action of camera 2', 'action of camera 2, step 2']


def test_members_share_one_fused_state_subscription_and_one_check_per_network(monkeypatch):
    checks = []

    def check_state(msg, index):
        checks.append(index)
        return 'wrong array lengths' if msg.step < 0 else ''
    monkeypatch.setattr(controller_node, 'check_state', check_state)
    ex = Executor()
    members = [Member(ex) for _ in range(3)] + [Member(ex, 'net-b')]
    bus = ControllerBus.join(members[0])
    heard = {id(m): [] for m in members}
    for m in members:
        assert ControllerBus.join(m) is bus
        bus.follow_fused(m, lambda msg, why, m=m: heard[id(m)].append((msg.step, why)))
    assert members[0].subscriptions == 2 and sum(m.subscriptions for m in members) == 2
    bus.on_fused(SimpleNamespace(step=7))
    bus.on_fused(SimpleNamespace(step=-1))
    assert checks == ['net-a', 'net-b', 'net-a', 'net-b']  # once per network and message
    for m in members:
        assert heard[id(m)] == [(7, ''), (-1, 'wrong array lengths')]
