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

:class:`FoxgloveClient` is a small client of that protocol (standard library; the tests' and
scripts' stand-in for the app).
"""

import json
import math
import struct
import threading
import time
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


PROTOCOL = 'foxglove.sdk.v1'  # the subprotocol foxglove-sdk 0.30's server speaks
OLD_PROTOCOL = 'foxglove.websocket.v1'  # the ws-protocol spec's older name (refused by 0.30)


class FoxgloveClient:
    """A client of the Foxglove WebSocket protocol, as much as checking a server needs:
    ``serverInfo``, ``advertise``, ``subscribe`` and message data (opcode 1). With
    :meth:`start` a thread collects every message into :attr:`received` (topic, log time ns,
    JSON); otherwise :meth:`message` reads the next one of a topic."""

    def __init__(self, url: str, protocol: str = f'{PROTOCOL}, {OLD_PROTOCOL}',
                 timeout: float = 30.0):
        from .browser import WebSocketClient
        self.ws = WebSocketClient(url.rstrip('/') + '/', timeout=timeout, protocol=protocol)
        self.channels: Dict[str, Dict] = {}
        self.subs: Dict[int, str] = {}
        self.received: List[tuple] = []
        self.cond = threading.Condition()
        self.thread = None
        self.error = None

    def _handle(self, binary: bool, data: bytes):
        if not binary:
            msg = json.loads(data)
            if msg.get('op') == 'advertise':
                with self.cond:
                    self.channels.update({c['topic']: c for c in msg['channels']})
                    self.cond.notify_all()
            return msg
        if data[0] != 0x01:  # message data; others (time, ...) are not used here
            return None
        sub, log_time = struct.unpack_from('<IQ', data, 1)
        item = (self.subs.get(sub), log_time, json.loads(data[13:]))
        return item

    def next_json(self, op: str, timeout: float = 30.0) -> Dict:
        """The next text message with this ``op`` (before :meth:`start`)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            binary, data = self.ws.recv_message()
            msg = self._handle(binary, data)
            if not binary and msg.get('op') == op:
                return msg
        raise TimeoutError(f'no {op} within {timeout} s')

    def advertised(self, topics, timeout: float = 30.0) -> Dict[str, Dict]:
        end = time.monotonic() + timeout
        while not set(topics) <= set(self.channels):
            if time.monotonic() >= end:
                raise TimeoutError(f'advertised only {sorted(self.channels)}')
            if self.thread is None:
                self.next_json('advertise', end - time.monotonic())
            else:
                with self.cond:
                    self.cond.wait(0.2)
        return self.channels

    def subscribe(self, *topics: str):
        subs = []
        for topic in topics:
            sub = len(self.subs) + 1
            self.subs[sub] = topic
            subs.append({'id': sub, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def message(self, topic: str, timeout: float = 30.0):
        """The next message on a subscribed topic: (log time ns, JSON) (before :meth:`start`)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            binary, data = self.ws.recv_message()
            item = self._handle(binary, data)
            if binary and item and item[0] == topic:
                return item[1], item[2]
        raise TimeoutError(f'no message on {topic} within {timeout} s')

    def start(self):
        """Collect every message from now on in a thread (into :attr:`received`)."""
        def run():
            try:
                while True:
                    binary, data = self.ws.recv_message()
                    item = self._handle(binary, data)
                    if binary and item:
                        with self.cond:
                            self.received.append(item)
                            self.cond.notify_all()
            except Exception as e:  # noqa: BLE001 - closed: kept for the reader
                self.error = e
        self.ws.settimeout(None)
        self.thread = threading.Thread(target=run, daemon=True, name='foxglove-client')
        self.thread.start()
        return self

    def wait_for(self, pred, timeout: float = 60.0):
        """The first received (topic, log time, JSON) for which ``pred`` is true."""
        end = time.monotonic() + timeout
        with self.cond:
            while True:
                for item in self.received:
                    if pred(*item):
                        return item
                left = end - time.monotonic()
                if left <= 0 or (self.thread is not None and not self.thread.is_alive()):
                    raise TimeoutError(f'no such message within {timeout} s '
                                       f'({len(self.received)} received; {self.error})')
                self.cond.wait(min(left, 0.5))

    def close(self):
        self.ws.close()
