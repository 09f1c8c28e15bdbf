"""Route planner node: serves ``/ttcx/plan_route`` (origin, destination -> node path + ETA) on the
latest fused travel times, and in trip mode (``trip_origin``/``trip_destination`` set) drives one
vehicle from ``trip_start_min`` on, re-planning at every node it reaches and publishing each
recommendation on ``/ttcx/route`` (the paper's 12 -> 8 trip).

In a simulation the vehicle moves with the ground-truth travel times (``/ttcx/ground_truth``);
without a ground truth (a deployment) it moves with the estimates. A fused state with unknown
links, wrong lengths or negative / NaN travel times is refused with a logged reason and a
counter; the planner keeps the last good state.

The node only converts messages; planning is ``ttcx_controller.routing``.
"""

from collections import Counter
import sys

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from ttcx_msgs.msg import LinkState, NetworkDescription, RouteRecommendation
from ttcx_msgs.srv import PlanRoute
from ttcx_core import validate
from ttcx_core.ros import ros_io
from ttcx_core.ros.health import NodeHealth
from ttcx_core.ros.network_msgs import in_network_order

from .routing import RoutePlanner, Trip


def travel_times(msg: LinkState, index, allow_inf: bool = False) -> np.ndarray:
    """[links] in network order; raises ValueError naming what is wrong (+inf, a closed link, is
    allowed in the ground truth only)."""
    why = validate.step_cause(msg.step) or validate.stamp_cause(msg.header.stamp)
    if why:
        raise ValueError(why)
    tt, = in_network_order(msg.link_ids, index, msg.travel_times)
    if np.any(np.isnan(tt)) or np.any(tt < 0) or (not allow_inf and np.any(np.isinf(tt))):
        raise ValueError('NaN, infinite or negative travel time')
    why = validate.link_state_cause(msg, index, ground_truth=allow_inf)
    if why:
        raise ValueError(why)
    return tt


class RoutePlannerNode(Node):
    EVENTS_EXECUTOR = True  # a service, subscriptions and wall-clock timers only

    def __init__(self):
        super().__init__('route_planner')
        d = self.declare_parameter
        d('trip_origin', '', ParameterDescriptor(description='trip mode: origin node ("" = off)'))
        d('trip_destination', '', ParameterDescriptor(description='trip mode: destination node'))
        d('trip_start_min', 290.0, ParameterDescriptor(
            description='trip mode: minute of day the vehicle leaves the origin'))
        self.net = None
        self.tt = None
        self.step = -1
        self.refused = Counter()
        self.truth = {}  # step -> ground-truth travel times (trip mode in simulation)
        self.fused = {}  # step -> (end of step [s], estimated travel times)
        self.trip = None
        self.health = NodeHealth(self, extra=lambda: {'step': self.step})
        for name in ('network', 'fused_state', 'ground_truth', 'plan_route'):
            self.health.input(name)
        self.create_subscription(NetworkDescription, ros_io.TOPIC_NETWORK, self.on_network,
                                 ros_io.QOS_LATCHED)

    def on_network(self, msg: NetworkDescription):
        self.health.heard('network')
        if self.net is not None:
            return
        self.net = ros_io.network_or_exit(self, msg)
        self.index = self.net.link_index()
        self.planner = RoutePlanner(self.net)
        o, dst = (self.get_parameter('trip_origin').value,
                  self.get_parameter('trip_destination').value)
        if o or dst:
            try:
                self.trip = Trip(self.planner, o, dst,
                                 60.0 * self.get_parameter('trip_start_min').value,
                                 self.net.step_s)
            except ValueError as e:
                self.get_logger().fatal(f'trip: {e}')
                raise SystemExit(2) from e
        self.pub = self.create_publisher(RouteRecommendation, ros_io.TOPIC_ROUTE, ros_io.QOS_STEP)
        self.create_subscription(LinkState, ros_io.TOPIC_FUSED_STATE, self.on_fused,
                                 ros_io.QOS_STEP)
        if self.trip is not None:
            self.create_subscription(LinkState, ros_io.TOPIC_GROUND_TRUTH, self.on_truth,
                                     ros_io.QOS_STEP)
        self.create_service(PlanRoute, ros_io.SRV_PLAN_ROUTE, self.on_plan)
        self.get_logger().info(
            f'route planner on {self.net.name!r}: {len(self.net.nodes)} nodes'
            + (f'; trip {o} -> {dst} from minute {self.get_parameter("trip_start_min").value}'
               if self.trip else ''))

    def _refuse(self, cause: str, detail: str = ''):
        """``cause``: a fixed phrase (the counter's key), ``detail``: this message's specifics."""
        self.refused[cause] += 1
        if self.health.core.reject(cause):
            self.get_logger().warn(f'refused a link state: {cause}{detail} (further ones '
                                   'counted)')

    @staticmethod
    def _cause(e: ValueError) -> str:
        text = str(e)
        return 'unknown links' if text.startswith('unknown links') else text

    def on_truth(self, msg: LinkState):
        self.health.heard('ground_truth')
        try:
            self.truth[msg.step] = travel_times(msg, self.index, allow_inf=True)
        except ValueError as e:
            self._refuse(f'ground truth: {self._cause(e)}', f' ({e})')
            return
        self.advance_trip()

    def on_fused(self, msg: LinkState):
        self.health.heard('fused_state')
        try:
            tt = travel_times(msg, self.index)
        except ValueError as e:
            self._refuse(f'fused state: {self._cause(e)}', f' ({e})')
            return
        if msg.step < self.step:
            return
        self.step, self.tt = msg.step, tt
        end_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.trip is not None:
            self.fused[msg.step] = (end_s, tt)
            self.advance_trip()

    def advance_trip(self):
        """Step the trip with every state whose fused estimate (and truth, if any) is here."""
        for step in sorted(self.fused):
            if self.trip.done:
                break
            if step not in self.truth and self.count_publishers(ros_io.TOPIC_GROUND_TRUTH):
                return  # the truth for this step is still on its way
            end_s, est = self.fused.pop(step)
            for leg in self.trip.on_state(step, end_s, est, self.truth.pop(step, None)):
                self.publish(leg.route, step)
                self.get_logger().info(
                    f'trip at node {leg.node} (minute {leg.at_s / 60:.1f}): route '
                    f'{leg.route.text()}, ETA {leg.route.eta_s:.1f} s'
                    + (' (waits: first link impassable)' if leg.waited else ''))
            if self.trip.done:
                self.get_logger().info(f'trip arrived at node {self.trip.destination} at '
                                       f'minute {self.trip.arrived_s / 60:.2f}')

    def publish(self, route, step: int):
        msg = RouteRecommendation(step=step, origin=route.origin,
                                  destination=route.destination, reachable=route.reachable,
                                  node_ids=list(route.node_ids), link_ids=list(route.link_ids),
                                  link_travel_times=list(route.link_travel_times),
                                  eta_s=route.eta_s)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)

    def on_plan(self, request, response):
        self.health.heard('plan_route')
        why = self.planner.check(request.origin, request.destination)
        if why or self.tt is None:
            response.success = False
            response.message = why or 'no fused link state has arrived yet'
            if why:
                cause = 'plan_route: unknown node' if 'unknown' in why else 'plan_route: invalid'
                self.health.reject(cause, f': {why}')
            return response
        route = self.planner.plan(request.origin, request.destination, self.tt)
        response.success = True
        response.route = RouteRecommendation(
            step=self.step, origin=route.origin, destination=route.destination,
            reachable=route.reachable, node_ids=list(route.node_ids),
            link_ids=list(route.link_ids), link_travel_times=list(route.link_travel_times),
            eta_s=route.eta_s)
        response.route.header.stamp = self.get_clock().now().to_msg()
        return response


def main(args=None):
    sys.exit(ros_io.run(RoutePlannerNode, args))
