"""Headless Chromium driven over its DevTools protocol (standard library only): what the
dashboard's browser tests, its benchmark and its screenshot use.

    python -m ttcx_dashboard.browser URL OUT.png [--wait "JS expression"] [--timeout 60]

:class:`Browser` starts ``chromium --headless`` on a free DevTools port (its own profile in a
temporary folder), speaks the protocol over a WebSocket (a small RFC 6455 client below), and
offers ``open``, ``evaluate``, ``wait_for`` and ``screenshot``. The browser is Debian's
``chromium`` package; :func:`chromium_path` finds it (``TTCX_CHROMIUM`` overrides).
"""

import argparse
import base64
import itertools
import json
import os
from pathlib import Path
import re
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from typing import Optional
import urllib.request


def chromium_path() -> Optional[str]:
    """The Chromium binary, or None."""
    env = os.environ.get('TTCX_CHROMIUM')
    if env:
        return env if os.access(env, os.X_OK) else None
    for name in ('chromium', 'chromium-browser'):
        found = shutil.which(name)
        if found:
            return found
    return None


class BrowserError(RuntimeError):
    pass


class _WebSocket:
    """A WebSocket client: text frames out (masked), frames in (fragmented ones joined; pings
    answered). ``protocol``: the subprotocol asked for (``Sec-WebSocket-Protocol``, e.g.
    ``foxglove.websocket.v1``); the server's choice is :attr:`protocol` after the handshake."""

    def __init__(self, url: str, timeout: float = 30.0, protocol: Optional[str] = None):
        m = re.match(r'ws://([^:/]+):(\d+)(/.*)', url)
        if not m:
            raise BrowserError(f'not a ws:// URL: {url}')
        host, port, path = m.group(1), int(m.group(2)), m.group(3)
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f'GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n'
                           f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                           + (f'Sec-WebSocket-Protocol: {protocol}\r\n' if protocol else '')
                           + 'Sec-WebSocket-Version: 13\r\n\r\n').encode())
        head = b''
        while b'\r\n\r\n' not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise BrowserError('DevTools closed the WebSocket handshake')
            head += chunk
        head, self.buf = head.split(b'\r\n\r\n', 1)
        if b' 101 ' not in head.split(b'\r\n', 1)[0]:
            raise BrowserError(f'DevTools refused the WebSocket: {head[:200]!r}')
        m = re.search(rb'(?im)^sec-websocket-protocol:\s*(\S+)', head)
        self.protocol = m.group(1).decode() if m else None
        self.lock = threading.Lock()

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(max(65536, n - len(self.buf)))
            if not chunk:
                raise BrowserError('DevTools closed the connection')
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def send(self, text: str):
        self._send_frame(0x1, text.encode())

    def _send_frame(self, op: int, data: bytes):
        n = len(data)
        head = bytes([0x80 | op])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack('>H', n)
        else:
            head += bytes([0x80 | 127]) + struct.pack('>Q', n)
        mask = os.urandom(4)
        masked = (int.from_bytes(data, 'big') ^ int.from_bytes(
            (mask * (n // 4 + 1))[:n], 'big')).to_bytes(n, 'big') if n else b''
        with self.lock:
            self.sock.sendall(head + mask + masked)

    def recv(self) -> str:
        return self.recv_message()[1].decode('utf-8', 'replace')

    def recv_message(self):
        """The next whole message: (binary?, payload bytes)."""
        parts, binary = [], False
        while True:
            b0, b1 = self._read(2)
            op, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                n = struct.unpack('>H', self._read(2))[0]
            elif n == 127:
                n = struct.unpack('>Q', self._read(8))[0]
            mask = self._read(4) if b1 & 0x80 else None
            payload = self._read(n)
            if mask:
                payload = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
            if op == 0x8:
                raise BrowserError('DevTools closed the WebSocket')
            if op == 0x9:  # ping: answer, keep reading
                self._send_frame(0xA, payload)
                continue
            if op in (0x0, 0x1, 0x2):
                if op:
                    binary = op == 0x2
                parts.append(payload)
                if b0 & 0x80:
                    return binary, b''.join(parts)

    def settimeout(self, t: Optional[float]):
        self.sock.settimeout(t)

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass


WebSocketClient = _WebSocket  # for other users (the Foxglove test): the same small client


class Browser:
    """A headless Chromium with one page (module docstring)."""

    def __init__(self, width: int = 1400, height: int = 900, binary: Optional[str] = None,
                 start_timeout: float = 60.0):
        exe = binary or chromium_path()
        if not exe:
            raise BrowserError('no Chromium found (Debian package chromium; TTCX_CHROMIUM)')
        self.profile = tempfile.mkdtemp(prefix='ttcx-chromium-')
        args = [exe, '--headless=new', '--disable-gpu', '--no-first-run', '--no-sandbox',
                '--no-default-browser-check', '--disable-extensions', '--disable-sync',
                '--disable-background-networking', '--disable-component-update',
                '--disable-dev-shm-usage', '--hide-scrollbars', '--mute-audio',
                '--remote-debugging-address=127.0.0.1', '--remote-debugging-port=0',
                f'--user-data-dir={self.profile}', f'--window-size={width},{height}',
                'about:blank']
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        self.log = []
        found = threading.Event()
        self.endpoint = None

        def read():
            for raw in iter(self.proc.stderr.readline, b''):
                line = raw.decode(errors='replace').rstrip()
                self.log.append(line)
                m = re.search(r'DevTools listening on (ws://\S+)', line)
                if m:
                    self.endpoint = m.group(1)
                    found.set()
            found.set()

        threading.Thread(target=read, daemon=True).start()
        if not found.wait(start_timeout) or not self.endpoint:
            self.close()
            raise BrowserError('Chromium did not start its DevTools endpoint:\n' +
                               '\n'.join(self.log[-20:]))
        port = int(re.match(r'ws://[^:]+:(\d+)/', self.endpoint).group(1))
        end = time.monotonic() + start_timeout
        page = None
        while page is None:
            with urllib.request.urlopen(f'http://127.0.0.1:{port}/json/list', timeout=10) as r:
                targets = json.load(r)
            page = next((t for t in targets if t.get('type') == 'page'), None)
            if page is None:
                if time.monotonic() > end:
                    raise BrowserError('Chromium has no page target')
                time.sleep(0.1)
        self.ws = _WebSocket(page['webSocketDebuggerUrl'])
        self.ids = itertools.count(1)
        self.call('Page.enable')
        self.call('Runtime.enable')

    def call(self, method: str, timeout: float = 60.0, **params):
        """One DevTools command; its result (BrowserError on a protocol error)."""
        mid = next(self.ids)
        self.ws.send(json.dumps({'id': mid, 'method': method, 'params': params}))
        self.ws.settimeout(timeout)
        end = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get('id') == mid:
                if 'error' in msg:
                    raise BrowserError(f'{method}: {msg["error"]}')
                return msg.get('result', {})
            if time.monotonic() > end:
                raise BrowserError(f'{method}: no answer in {timeout} s')

    def open(self, url: str, timeout: float = 60.0):
        self.call('Page.navigate', url=url, timeout=timeout)
        self.wait_for('document.readyState === "complete"', timeout)

    def evaluate(self, expression: str, await_promise: bool = False, timeout: float = 60.0):
        """The value of a JavaScript expression in the page (JSON-able values)."""
        r = self.call('Runtime.evaluate', timeout=timeout, expression=expression,
                      returnByValue=True, awaitPromise=await_promise)
        if 'exceptionDetails' in r:
            d = r['exceptionDetails']
            raise BrowserError(f'{expression[:80]}: '
                               f'{d.get("exception", {}).get("description", d.get("text"))}')
        return r['result'].get('value')

    def wait_for(self, expression: str, timeout: float = 60.0, interval: float = 0.02):
        """Poll until the expression is truthy; its value (AssertionError after ``timeout``)."""
        end = time.monotonic() + timeout
        while True:
            v = self.evaluate(expression)
            if v:
                return v
            if time.monotonic() > end:
                raise AssertionError(f'{expression!r} still {v!r} after {timeout} s')
            time.sleep(interval)

    def screenshot(self, path) -> Path:
        data = self.call('Page.captureScreenshot', format='png')['data']
        path = Path(path)
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self):
        ws = getattr(self, 'ws', None)
        if ws is not None:
            try:
                ws.send(json.dumps({'id': 0, 'method': 'Browser.close', 'params': {}}))
            except (OSError, BrowserError):
                pass
            ws.close()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(self.proc.pid, 9)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description='Screenshot a page with headless Chromium.')
    ap.add_argument('url')
    ap.add_argument('out', type=Path)
    ap.add_argument('--wait', default='true', help='JS expression to wait for before the shot')
    ap.add_argument('--timeout', type=float, default=60.0)
    ap.add_argument('--width', type=int, default=1400)
    ap.add_argument('--height', type=int, default=900)
    a = ap.parse_args(argv)
    try:
        with Browser(a.width, a.height) as b:
            b.open(a.url, a.timeout)
            b.wait_for(a.wait, a.timeout)
            print(b.screenshot(a.out))
    except (BrowserError, AssertionError, OSError) as e:
        print(f'browser: {e}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
