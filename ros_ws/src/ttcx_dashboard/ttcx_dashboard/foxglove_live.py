"""The optional Foxglove live connection: the graph's main topics as read-only JSON channels of a
Foxglove WebSocket server (``foxglove-sdk``), so the Foxglove app can open the graph (no rclpy).

The dashboard node (``foxglove_port`` >= 0) feeds :class:`FoxgloveLive` with the same checked,
plain values it gives :class:`~ttcx_dashboard.state.DashboardState`; each call becomes one
message on one channel (JSON encoding, a JSON schema per channel, ``title`` = schema name):

====================== ===================== =================================================
channel (topic)        schema                one message
====================== ===================== =================================================
``/ttcx/network``      ``ttcx.Network``      the drawing of the network (nodes with x, y,
                                             links, cameras and their orientations); sent again
                                             to every new subscriber (the app joins late)
``/ttcx/fused_state``  ``ttcx.FusedState``   a fused state: step, warm-up, per link its
                                             volume, travel time and status
``/ttcx/camera_states`` ``ttcx.CameraState`` one camera's report (READY / SLEWING / DOWN,
                                             orientation, covered links, probabilities)
``/ttcx/route``        ``ttcx.Route``        the route recommendation with its ETA
``/ttcx/closures``     ``ttcx.Closures``     the closures known now, sent when they change
====================== ===================== =================================================

Read-only: the server advertises no capability (no client publishing, services, parameters),
so a Foxglove client can only subscribe. A message is built only while a client subscribes to
its channel (``Channel.has_sinks``), so an idle connection costs next to nothing.
"""

import json
import math
from typing import Dict, List, Optional, Sequence

from .state import CAMERA_STATES, STATUS_NAMES

NUM = {'type': ['number', 'null']}  # NaN / infinity are sent as null (strict JSON)
STR = {'type': 'string'}
INT = {'type': 'integer'}
STRS = {'type': 'array', 'items': STR}


def _obj(title: Optional[str], props: Dict, required=None) -> Dict:
    out = {'type': 'object', 'properties': props,
           'required': list(props) if required is None else required}
    if title:
        out['title'] = title
    return out


SCHEMAS = {
    '/ttcx/network': _obj('ttcx.Network', {
        'name': STR, 'step_s': {'type': 'number'}, 'coordinates': STR,
        'nodes': {'type': 'array', 'items': _obj(None, {
            'id': STR, 'kind': STR, 'x': {'type': 'number'}, 'y': {'type': 'number'}})},
        'links': {'type': 'array', 'items': _obj(None, {
            'id': STR, 'from': STR, 'to': STR, 'length_m': NUM, 'lanes': INT,
            'speed_limit': NUM})},
        'cameras': {'type': 'array', 'items': _obj(None, {
            'id': STR, 'node': STR, 'orientations': {'type': 'array', 'items': _obj(None, {
                'index': INT, 'name': STR, 'links': STRS})}})},
    }),
    '/ttcx/fused_state': _obj('ttcx.FusedState', {
        'step': INT, 'warmup': {'type': 'boolean'}, 'sim_s': NUM,
        'links': {'type': 'array', 'items': _obj(None, {
            'id': STR, 'volume': NUM, 'travel_time_s': NUM,
            'status': {'type': 'string', 'enum': list(STATUS_NAMES)}})},
    }),
    '/ttcx/camera_states': _obj('ttcx.CameraState', {
        'camera_id': STR, 'state': {'type': 'string', 'enum': list(CAMERA_STATES)},
        'orientation': INT, 'orientation_name': STR, 'links': STRS,
        'probabilities': {'type': 'array', 'items': NUM}, 'slew_remaining_s': NUM,
        'sim_s': NUM,
    }),
    '/ttcx/route': _obj('ttcx.Route', {
        'step': INT, 'origin': STR, 'destination': STR, 'reachable': {'type': 'boolean'},
        'nodes': STRS, 'links': STRS, 'eta_s': NUM, 'sim_s': NUM,
    }),
    '/ttcx/closures': _obj('ttcx.Closures', {
        'sim_s': NUM,
        'closures': {'type': 'array', 'items': _obj(None, {
            'incident_id': STR, 'link_id': STR, 'start_s': NUM, 'end_s': NUM, 'source': STR,
            'active': {'type': 'boolean'}})},
    }),
}


class FoxgloveUnavailable(RuntimeError):
    """``foxglove-sdk`` is not installed (or does not load)."""


def _num(v, digits: int = 3):
    v = float(v)
    return round(v, digits) if math.isfinite(v) else None


class FoxgloveLive:
    """A Foxglove WebSocket server with the channels of :data:`SCHEMAS` (module docstring).

    :param host: address to listen on (the dashboard's ``host``: localhost unless told otherwise)
    :param port: TCP port; 0 = any free one; a taken port falls back to a free one when
        ``fallback`` (then :attr:`fell_back` is True)
    :param name: the server's name the app shows
    """

    def __init__(self, host: str = '127.0.0.1', port: int = 0, name: str = 'TTC-X',
                 fallback: bool = False):
        try:
            import foxglove
        except ImportError as e:  # the optional dependency (requirements/stack.txt)
            raise FoxgloveUnavailable(f'foxglove-sdk is not installed ({e})') from e
        self._fg = foxglove
        self.context = foxglove.Context()  # our own: nothing else logs to this server
        self.channels = {topic: foxglove.Channel(topic, schema=schema, context=self.context)
                         for topic, schema in SCHEMAS.items()}
        self._latched: Dict[str, Dict] = {}  # network, closures: sent again to a subscriber
        self._closures_key = None
        self.sent = {topic: 0 for topic in SCHEMAS}
        self.fell_back = False
        outer = self

        class Listener:  # foxglove.websocket.ServerListener
            def on_subscribe(self, client, channel):
                msg = outer._latched.get(channel.topic)
                if msg is not None:
                    outer._log(channel.topic, msg, force=True)

        kw = dict(name=name, host=host, capabilities=[], server_listener=Listener(),
                  context=self.context)
        try:
            self.server = foxglove.start_server(port=int(port), **kw)
        except Exception as e:  # noqa: BLE001 - the SDK raises its own error for a taken port
            if not fallback or int(port) == 0:
                raise OSError(f'Foxglove server on {host}:{port}: {e}') from e
            self.server = foxglove.start_server(port=0, **kw)
            self.fell_back = True
        self.host = host
        self.port = int(self.server.port)
        self.url = f'ws://{host}:{self.port}'

    def _log(self, topic: str, msg: Dict, force: bool = False):
        ch = self.channels[topic]
        if force or ch.has_sinks():
            ch.log(msg)
            self.sent[topic] += 1

    def _wanted(self, topic: str) -> bool:
        return self.channels[topic].has_sinks()

    # -- inputs (plain, checked values; arrays in network link order) -----------------------
    def network(self, drawing: Dict):
        """The drawing of the network (``state.network_json``)."""
        msg = {k: drawing[k] for k in SCHEMAS['/ttcx/network']['properties']}
        self._latched['/ttcx/network'] = msg
        self._log('/ttcx/network', msg)

    def fused(self, step: int, link_ids: Sequence[str], volumes: Sequence[float],
              travel_times: Sequence[float], statuses: Sequence[int], warmup: bool,
              sim_s: Optional[float] = None):
        if not self._wanted('/ttcx/fused_state'):
            return
        self._log('/ttcx/fused_state', {
            'step': int(step), 'warmup': bool(warmup), 'sim_s': sim_s,
            'links': [{'id': lk, 'volume': _num(v, 1), 'travel_time_s': _num(t, 1),
                       'status': STATUS_NAMES[int(s)]}
                      for lk, v, t, s in zip(link_ids, volumes, travel_times, statuses)]})

    def camera_state(self, camera_id: str, state: int, orientation: int, orientation_name: str,
                     links: Sequence[str], probabilities: Sequence[float],
                     slew_remaining_s: float, sim_s: Optional[float] = None):
        if not self._wanted('/ttcx/camera_states'):
            return
        self._log('/ttcx/camera_states', {
            'camera_id': camera_id, 'state': CAMERA_STATES[int(state)],
            'orientation': int(orientation), 'orientation_name': orientation_name,
            'links': list(links), 'probabilities': [_num(p) for p in probabilities],
            'slew_remaining_s': _num(slew_remaining_s, 1), 'sim_s': sim_s})

    def route(self, step: int, origin: str, destination: str, reachable: bool,
              node_ids: Sequence[str], link_ids: Sequence[str], eta_s: float,
              sim_s: Optional[float] = None):
        self._log('/ttcx/route', {
            'step': int(step), 'origin': origin, 'destination': destination,
            'reachable': bool(reachable), 'nodes': list(node_ids), 'links': list(link_ids),
            'eta_s': _num(eta_s, 1), 'sim_s': sim_s})

    def closures(self, closures: List[Dict], sim_s: Optional[float] = None):
        """The closures known now (``snapshot()['closures']``); sent when they changed, and
        to each new subscriber."""
        keys = SCHEMAS['/ttcx/closures']['properties']['closures']['items']['properties']
        items = [{k: c.get(k) for k in keys} for c in closures]
        key = json.dumps(items, sort_keys=True)
        if key == self._closures_key:
            return
        self._closures_key = key
        msg = {'sim_s': sim_s, 'closures': items}
        self._latched['/ttcx/closures'] = msg
        self._log('/ttcx/closures', msg)

    def stop(self):
        self.server.stop()
