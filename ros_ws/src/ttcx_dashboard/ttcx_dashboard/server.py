"""The dashboard's HTTP server (standard library only, no rclpy):

- ``GET /``: the page (``web/index.html``, ``web/app.js``, ``web/style.css``: plain
  JavaScript and SVG, nothing fetched from outside);
- ``GET /api/state``: what the page shows, as JSON (:meth:`DashboardState.snapshot`);
  ``GET /api/network``: the drawing of the network alone;
- ``GET /api/events``: server-sent events: ``network`` (the drawing, at connect and when it
  changes) and ``state`` (the snapshot without the drawing): at once when a new fused state
  came, else at most one every ``push_period_s``; a ``ping`` every 15 s keeps an idle
  connection open (and the page's watchdog reopens a connection that went silent); the browser's
  EventSource reconnects by itself (``retry: 1000``) and the page also reopens a closed one;
- ``POST /api/tilt`` ``{"camera_id": "1", "orientation": 2}`` and ``POST /api/incident``
  ``{"link_id": "1-2", "duration_s": 600, "lanes": [0], "start_s": 25200}``: operator
  actions, only when a token file is configured and the request carries
  ``Authorization: Bearer <the file's content>`` (the file is read at every request, so a
  changed or removed file takes effect at once). They go to the graph's services
  (``/ttcx/set_tilt``, ``/ttcx/inject_incident``) through an :class:`Actions`, so every check
  of those services applies.

Bad requests change nothing: unknown path 404; method 405; no token file 403; missing token
401; wrong token 403; body not JSON / not an object / unknown, missing or mistyped fields 400;
no Content-Length 411; body over 4 KiB 413; a content type other than JSON 415; the service
missing or not answering 503; refused by the service 409 (with its message).
"""

import hmac
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
import json
import math
from pathlib import Path
import socket
import threading
import time
from typing import Callable, Dict, Optional

WEB = Path(__file__).resolve().parent / 'web'
FILES = {'/': ('index.html', 'text/html; charset=utf-8'),
         '/index.html': ('index.html', 'text/html; charset=utf-8'),
         '/app.js': ('app.js', 'text/javascript; charset=utf-8'),
         '/style.css': ('style.css', 'text/css; charset=utf-8')}
MAX_BODY = 4096
KEEPALIVE_S = 15.0


class ActionUnavailable(Exception):
    """The service behind an action is missing or did not answer in time."""


class Actions:
    """What the operator's requests call (the node implements it with service clients).
    Each returns a JSON-able dict with at least ``accepted`` (bool) and ``message``."""

    def set_tilt(self, camera_id: str, orientation: int) -> Dict:
        raise ActionUnavailable('no set-tilt service here')

    def inject_incident(self, link_id: str, lanes, start_s: Optional[float],
                        duration_s: float) -> Dict:
        raise ActionUnavailable('no inject-incident service here')


class BadRequest(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def _fields(body: Dict, required: Dict[str, type], optional: Dict[str, type]) -> Dict:
    """Check a request object's keys and types (bool is not a number here)."""
    if not isinstance(body, dict):
        raise BadRequest(400, 'the body must be a JSON object')
    unknown = sorted(set(body) - set(required) - set(optional))
    if unknown:
        raise BadRequest(400, f'unknown field(s): {", ".join(unknown)}')
    missing = sorted(set(required) - set(body))
    if missing:
        raise BadRequest(400, f'missing field(s): {", ".join(missing)}')
    out = {}
    for name, kind in {**required, **optional}.items():
        if name not in body:
            continue
        v = body[name]
        ok = isinstance(v, kind) and not isinstance(v, bool)
        if kind is float:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok:
            raise BadRequest(400, f'field {name}: expected {kind.__name__}, got '
                                  f'{type(v).__name__}')
        out[name] = v
    return out


# the longest id a request may name: SUMO's joined junctions of a real city are long (the
# public TAVF-Hamburg net has junction ids of 148 characters; a link id holds two of them)
MAX_ID = 512


def tilt_request(body) -> Dict:
    f = _fields(body, {'camera_id': str, 'orientation': int}, {})
    if not 0 < len(f['camera_id']) <= MAX_ID:
        raise BadRequest(400, f'field camera_id: 1 to {MAX_ID} characters')
    if not -2 ** 31 <= f['orientation'] < 2 ** 31:
        raise BadRequest(400, 'field orientation: out of the int32 range')
    return f


def incident_request(body) -> Dict:
    f = _fields(body, {'link_id': str, 'duration_s': float},
                {'lanes': list, 'start_s': float})
    if not 0 < len(f['link_id']) <= MAX_ID:
        raise BadRequest(400, f'field link_id: 1 to {MAX_ID} characters')
    lanes = f.get('lanes', [])
    if len(lanes) > 64 or not all(isinstance(x, int) and not isinstance(x, bool)
                                  and 0 <= x < 2 ** 31 for x in lanes):
        raise BadRequest(400, 'field lanes: a list of lane indices (integers >= 0)')
    f['lanes'] = lanes
    f['duration_s'] = float(f['duration_s'])
    f['start_s'] = float(f['start_s']) if 'start_s' in f else None
    return f


class DashboardServer:
    """The server over a :class:`~ttcx_dashboard.state.DashboardState`.

    :param port: 0 = any free port; a taken port falls back to a free one when
        ``fallback`` (the actual address is :attr:`url`; :attr:`fell_back` says so)
    :param token_file: '' = read-only (every action refused)
    :param log: called with a line for each refused action and each server error
    """

    def __init__(self, state, host: str = '127.0.0.1', port: int = 8765,
                 token_file: str = '', actions: Optional[Actions] = None,
                 push_period_s: float = 0.2, fallback: bool = True,
                 log: Callable[[str], None] = lambda line: None):
        self.state = state
        self.token_file = str(token_file or '')
        self.actions = actions or Actions()
        self.push_period_s = float(push_period_s)
        self.log = log
        self.stopping = threading.Event()
        self.refused = 0  # requests answered with an error status
        self.fell_back = False
        handler = _make_handler(self)
        try:
            self.httpd = _Server((host, int(port)), handler)
        except OSError:
            if not fallback or int(port) == 0:
                raise
            self.httpd = _Server((host, 0), handler)
            self.fell_back = True
        self.host, self.port = self.httpd.server_address[:2]
        self.thread = None

    def snapshot(self, with_network: bool = True) -> Dict:
        """The state's snapshot, and whether operator actions are configured."""
        out = self.state.snapshot(with_network)
        out['operator_actions'] = bool(self.token_file)
        return out

    @property
    def url(self) -> str:
        host = f'[{self.host}]' if ':' in self.host else self.host
        return f'http://{host}:{self.port}/'

    def start(self):
        self.thread = threading.Thread(target=self.httpd.serve_forever,
                                       kwargs={'poll_interval': 0.2}, daemon=True,
                                       name='dashboard-http')
        self.thread.start()
        return self

    def stop(self):
        self.stopping.set()
        with self.state.lock:
            self.state.lock.notify_all()
        self.httpd.shutdown()
        self.httpd.server_close()
        if self.thread is not None:
            self.thread.join(timeout=5)

    # -- the operator's token ----------------------------------------------------------------
    def check_token(self, header: Optional[str]):
        """Raise BadRequest unless ``header`` is 'Bearer <token>' with the file's token."""
        if not self.token_file:
            raise BadRequest(403, 'read-only dashboard: operator actions need a token file '
                                  '(parameter token_file)')
        try:
            token = Path(self.token_file).read_text(encoding='utf-8').strip()
        except (OSError, UnicodeDecodeError) as e:
            raise BadRequest(403, f'token file unreadable ({type(e).__name__}): actions '
                                  'refused') from None
        if len(token) < 8:
            raise BadRequest(403, 'token file holds no token of at least 8 characters: '
                                  'actions refused')
        if not header:
            raise BadRequest(401, 'missing Authorization: Bearer <token>')
        scheme, _, given = header.partition(' ')
        if scheme.lower() != 'bearer' or not hmac.compare_digest(
                given.strip().encode('utf-8', 'replace'), token.encode('utf-8')):
            raise BadRequest(403, 'bad token')


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def server_bind(self):
        if ':' in self.server_address[0]:
            self.address_family = socket.AF_INET6
            self.socket = socket.socket(self.address_family, self.socket_type)
        super().server_bind()


def _make_handler(srv: DashboardServer):

    class Handler(BaseHTTPRequestHandler):
        server_version = 'ttcx-dashboard/0.1'
        error_content_type = 'application/json'

        def log_message(self, fmt, *args):  # the node logs what matters, not every GET
            pass

        # -- replies -----------------------------------------------------------------------
        def _send(self, status: int, body: bytes, ctype: str, extra: Dict = None):
            self.send_response(status)
            self.send_header('Content-Type', ctype)
            self.send_header('Content-Length', str(len(body)))
            self.send_header('Cache-Control', 'no-store')
            self.send_header('X-Content-Type-Options', 'nosniff')
            for k, v in (extra or {}).items():
                self.send_header(k, v)
            self.end_headers()
            if self.command != 'HEAD':
                self.wfile.write(body)

        def _json(self, status: int, obj, extra: Dict = None):
            self._send(status, json.dumps(obj, allow_nan=False).encode(), 'application/json',
                       extra)

        def _error(self, status: int, message: str, extra: Dict = None):
            srv.refused += 1
            if self.command == 'POST':
                srv.log(f'refused {self.command} {self.path.split("?")[0][:80]}: {status} '
                        f'{message}')
            self._json(status, {'error': message, 'status': status}, extra)

        # -- GET ---------------------------------------------------------------------------
        def do_GET(self):
            path = self.path.split('?', 1)[0]
            try:
                if path in FILES:
                    name, ctype = FILES[path]
                    self._send(200, (WEB / name).read_bytes(), ctype)
                elif path == '/api/state':
                    self._json(200, srv.snapshot())
                elif path == '/api/network':
                    net = srv.state.network()
                    if net is None:
                        self._error(503, 'no network yet: waiting for /ttcx/network')
                    else:
                        self._json(200, net)
                elif path == '/api/events':
                    self._events()
                elif path.startswith('/api/tilt') or path.startswith('/api/incident'):
                    self._error(405, 'use POST', {'Allow': 'POST'})
                else:
                    self._error(404, 'no such page')
            except (BrokenPipeError, ConnectionResetError):
                pass

        do_HEAD = do_GET

        def _events(self):
            self.send_response(200)
            self.send_header('Content-Type', 'text/event-stream')
            self.send_header('Cache-Control', 'no-store')
            self.send_header('X-Accel-Buffering', 'no')
            self.end_headers()
            state = srv.state
            try:  # small events at once: no Nagle wait for the previous one's ACK
                self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            except OSError:
                pass
            self.wfile.write(b'retry: 1000\n\n')
            net_version = -1
            version = -1
            fused_step = None
            last_push = 0.0
            last_write = time.monotonic()
            while not srv.stopping.is_set():
                now = time.monotonic()
                if state.version != version:
                    # a new fused state goes out at once; the rest (camera states, actions,
                    # diagnostics: ~25 messages a step) at most every push_period_s, so that
                    # noise never holds a fused state back by up to a period
                    wait = last_push + srv.push_period_s - now
                    while wait > 0 and state.fused_step() == fused_step and \
                            not srv.stopping.is_set():
                        state.wait_fused(fused_step, min(wait, 0.5))
                        wait = last_push + srv.push_period_s - time.monotonic()
                    if state.network_version != net_version:
                        net_version = state.network_version
                        net = state.network()
                        if net is not None:
                            self._event('network', net)
                    snap = srv.snapshot(with_network=False)
                    version, fused_step = snap['version'], snap['fused_step']
                    self._event('state', snap)
                    last_push = last_write = time.monotonic()
                elif now - last_write >= KEEPALIVE_S:
                    self._event('ping', {'version': version})  # the page's watchdog hears it
                    last_write = now
                else:
                    state.wait_change(version, 1.0)

        def _event(self, name: str, obj):
            data = json.dumps(obj, allow_nan=False, separators=(',', ':'))
            self.wfile.write(f'event: {name}\ndata: {data}\n\n'.encode())
            self.wfile.flush()

        # -- POST: the operator's actions --------------------------------------------------
        def do_POST(self):
            path = self.path.split('?', 1)[0]
            try:
                if path not in ('/api/tilt', '/api/incident'):
                    raise BadRequest(404, 'no such action')
                srv.check_token(self.headers.get('Authorization'))
                body = self._body()
                if path == '/api/tilt':
                    req = tilt_request(body)
                    result = srv.actions.set_tilt(req['camera_id'], req['orientation'])
                else:
                    req = incident_request(body)
                    result = srv.actions.inject_incident(req['link_id'], req['lanes'],
                                                         req['start_s'], req['duration_s'])
                if result.get('accepted'):
                    srv.log(f'operator {path[5:]}: {json.dumps(req)} accepted')
                    self._json(200, result)
                else:
                    srv.refused += 1
                    srv.log(f'operator {path[5:]}: {json.dumps(req)} refused by the service: '
                            f'{result.get("message", "")}')
                    self._json(409, dict(result, status=409))
            except BadRequest as e:
                self._error(e.status, str(e))
            except ActionUnavailable as e:
                self._error(503, str(e))
            except (BrokenPipeError, ConnectionResetError):
                pass

        def _body(self):
            ctype = (self.headers.get('Content-Type') or '').split(';')[0].strip().lower()
            if ctype != 'application/json':
                raise BadRequest(415, 'Content-Type must be application/json')
            length = self.headers.get('Content-Length')
            if length is None:
                raise BadRequest(411, 'Content-Length required')
            try:
                n = int(length)
            except ValueError:
                raise BadRequest(400, 'Content-Length is not a number') from None
            if n < 0 or n > MAX_BODY:
                raise BadRequest(413, f'body over {MAX_BODY} bytes')
            raw = self.rfile.read(n)
            try:
                return json.loads(raw.decode('utf-8'))
            except (UnicodeDecodeError, ValueError, RecursionError):
                raise BadRequest(400, 'the body is not JSON') from None

        def _refuse_method(self):
            self._error(405, 'method not allowed', {'Allow': 'GET, HEAD, POST'})

        do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _refuse_method

    return Handler


def reply_of(status: int, body: bytes) -> Dict:
    """A reply body as a dict (helper for clients and tests)."""
    try:
        return json.loads(body.decode())
    except ValueError:
        return {'status': status, 'raw': body[:200].decode(errors='replace')}
