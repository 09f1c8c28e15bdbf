"""Real pan-tilt cameras behind the set-tilt interface (pure Python, no rclpy, no ONVIF import).

Each orientation of a network camera maps to one preset of a real PTZ camera; a set-tilt is a
GotoPreset. This module holds what does not depend on ROS or on the wire:

- the cameras file (:func:`load_cameras_file`): per camera its address, user name, where the
  password is read from (an environment variable or a file; never the YAML itself), the media
  profile and one preset per orientation, plus the timeouts;
- the capability check (:func:`resolve_presets`): the profile must exist and carry a PTZ
  configuration, every configured preset must exist on the camera (by token, else by name);
- the move state machine (:class:`OnvifCamera`): every move has a timeout and is done only when
  the camera reports its pan-tilt IDLE; commands within the minimum dwell or during a move are
  rejected; a camera that stops answering for ``down_after_s`` is down (its links unobserved)
  and is probed again every ``retry_s`` until it answers, then sent back to its orientation.

The ONVIF client is injected (``make_client(config, password)`` returning an object with
``probe()``, ``goto_preset(token)`` and ``move_status()``, raising :class:`CameraError`), so the
core is unit-tested with a fake one; ``onvif_client.OnvifPtzClient`` is the real one.
"""

from collections import Counter
from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import threading
from typing import Callable, Dict, Mapping, Optional, Sequence, Tuple
from urllib.parse import urlsplit

import yaml

from ttcx_core.network import Camera, Network
from ttcx_core.tilt import CAMERA_DOWN, check_tilt_request, INVALID, OK, TIMEOUT, TiltResult, \
    TOO_SOON, UNKNOWN_ORIENTATION

RESULT_NAMES = {OK: 'ok', UNKNOWN_ORIENTATION: 'unknown_orientation', TOO_SOON: 'too_soon',
                CAMERA_DOWN: 'camera_down', TIMEOUT: 'timeout', INVALID: 'invalid'}


class ConfigError(ValueError):
    """The cameras file is invalid; the message names the offending key (never a password)."""


class CameraError(Exception):
    """A camera request failed. ``kind``: auth (credentials refused), timeout (no answer in
    time), unreachable (no connection), unsupported (no such service), fault (the camera
    refused the request; ``code`` is the ONVIF fault subcode, e.g. NoToken)."""

    def __init__(self, kind: str, text: str, code: str = ''):
        super().__init__(text)
        self.kind = kind
        self.code = code


# -- configuration ------------------------------------------------------------------------------
@dataclass(frozen=True)
class CameraConfig:
    camera_id: str
    host: str  # scheme and host, e.g. http://10.0.0.21
    port: int
    username: str
    profile: str  # media profile token the PTZ commands name
    presets: Tuple[str, ...]  # preset token (or name) per orientation index
    password_env: str = ''  # environment variable holding the password
    password_file: str = ''  # file holding the password (first line)
    move_timeout_s: float = 30.0  # a move not finished by then is an error [s]
    request_timeout_s: float = 2.0  # one SOAP request [s]
    min_dwell_s: float = 0.0  # shortest time between accepted moves, with the network's [s]

    @property
    def address(self) -> str:
        return f'{self.host}:{self.port}'

    def password(self) -> str:
        """The password from its environment variable or file (ConfigError when missing)."""
        if self.password_env:
            value = os.environ.get(self.password_env)
            if not value:
                raise ConfigError(f'camera {self.camera_id}: environment variable '
                                  f'{self.password_env} (password_env) is not set')
            return value
        try:
            text = Path(self.password_file).read_text().splitlines()
        except OSError as e:
            raise ConfigError(f'camera {self.camera_id}: password_file {self.password_file}: '
                              f'{e.strerror}') from None
        if not text or not text[0].strip():
            raise ConfigError(f'camera {self.camera_id}: password_file {self.password_file} '
                              'is empty')
        return text[0].strip()


CAMERA_KEYS = {'address', 'username', 'password_env', 'password_file', 'profile', 'presets',
               'move_timeout_s', 'request_timeout_s', 'min_dwell_s'}
SECRET_KEYS = {'password', 'passwd', 'secret'}


def _address(value, where: str) -> Tuple[str, int]:
    text = str(value).strip()
    if '://' not in text:
        text = 'http://' + text
    parts = urlsplit(text)
    if parts.scheme not in ('http', 'https') or not parts.hostname:
        raise ConfigError(f'{where}: expected host[:port] or http(s)://host[:port], '
                          f'got {value!r}')
    if parts.username or parts.password:
        raise ConfigError(f'{where}: credentials do not belong in the address (use username '
                          'and password_env or password_file)')
    try:
        port = parts.port or (443 if parts.scheme == 'https' else 80)
    except ValueError:
        raise ConfigError(f'{where}: bad port in {value!r}') from None
    return f'{parts.scheme}://{parts.hostname}', port


def _positive(item: Mapping, key: str, default: float, where: str) -> float:
    value = item.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < 0 or (value == 0 and key != 'min_dwell_s'):
        raise ConfigError(f'{where}.{key}: expected a positive number of seconds, got {value!r}')
    return float(value)


def camera_from_dict(camera_id: str, item, where: str) -> CameraConfig:
    if not isinstance(item, Mapping):
        raise ConfigError(f'{where}: expected a mapping of camera settings')
    secret = SECRET_KEYS & set(item)
    if secret:
        raise ConfigError(f'{where}: {sorted(secret)[0]!r} is not allowed here: passwords are '
                          'read from password_env or password_file, never from this file')
    unknown = set(item) - CAMERA_KEYS
    if unknown:
        raise ConfigError(f'{where}: unknown keys {sorted(unknown)} (known: '
                          f'{", ".join(sorted(CAMERA_KEYS))})')
    for key in ('address', 'username', 'profile', 'presets'):
        if item.get(key) in (None, ''):
            raise ConfigError(f'{where}.{key} is required')
    if bool(item.get('password_env')) == bool(item.get('password_file')):
        raise ConfigError(f'{where}: give exactly one of password_env and password_file')
    presets = item['presets']
    if isinstance(presets, Mapping):
        try:
            keys = sorted(int(k) for k in presets)
        except (TypeError, ValueError):
            raise ConfigError(f'{where}.presets: keys must be orientation indices') from None
        if keys != list(range(len(keys))):
            raise ConfigError(f'{where}.presets: orientation indices must be 0..{len(keys) - 1}'
                              f', got {keys}')
        presets = [presets[k] if k in presets else presets[str(k)] for k in keys]
    if not isinstance(presets, (list, tuple)) or not presets or \
            any(not isinstance(p, (str, int)) or isinstance(p, bool) or str(p) == ''
                for p in presets):
        raise ConfigError(f'{where}.presets: expected a list of preset tokens (or names), one '
                          'per orientation, or a mapping orientation index -> preset')
    host, port = _address(item['address'], f'{where}.address')
    return CameraConfig(
        camera_id=str(camera_id), host=host, port=port, username=str(item['username']),
        profile=str(item['profile']), presets=tuple(str(p) for p in presets),
        password_env=str(item.get('password_env') or ''),
        password_file=str(item.get('password_file') or ''),
        move_timeout_s=_positive(item, 'move_timeout_s', 30.0, where),
        request_timeout_s=_positive(item, 'request_timeout_s', 2.0, where),
        min_dwell_s=_positive(item, 'min_dwell_s', 0.0, where))


def cameras_from_dict(data, source: str = '<dict>') -> Dict[str, CameraConfig]:
    """Cameras of a cameras file's content: ``defaults:`` (any camera key) and ``cameras:``."""
    if not isinstance(data, Mapping) or not isinstance(data.get('cameras'), Mapping) or \
            not data['cameras']:
        raise ConfigError(f'{source}: expected a non-empty cameras: mapping')
    defaults = data.get('defaults') or {}
    if not isinstance(defaults, Mapping):
        raise ConfigError(f'{source}: defaults: expected a mapping')
    extra = set(data) - {'cameras', 'defaults'}
    if extra:
        raise ConfigError(f'{source}: unknown top-level keys {sorted(extra)}')
    out = {}
    for cid, item in data['cameras'].items():
        merged = dict(defaults, **item) if isinstance(item, Mapping) else item
        if isinstance(item, Mapping):  # a camera's own password source replaces the default
            for own, other in (('password_env', 'password_file'),
                               ('password_file', 'password_env')):
                if own in item and other not in item:
                    merged.pop(other, None)
        out[str(cid)] = camera_from_dict(str(cid), merged, f'{source}: cameras.{cid}')
    return out


def load_cameras_file(path: str) -> Dict[str, CameraConfig]:
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as e:
        raise ConfigError(f'cameras file {path}: {e.strerror}') from None
    except yaml.YAMLError as e:
        raise ConfigError(f'cameras file {path}: not YAML: {e}') from None
    return cameras_from_dict(data, path)


def check_against_network(cameras: Mapping[str, CameraConfig], net: Network) -> None:
    """Every configured camera is a network camera with one preset per orientation."""
    known = {c.camera_id: c for c in net.cameras}
    for cid, cfg in cameras.items():
        if cid not in known:
            raise ConfigError(f'camera {cid}: not a camera of network {net.name!r} (cameras: '
                              f'{", ".join(known)})')
        n = known[cid].num_orientations
        if len(cfg.presets) != n:
            raise ConfigError(f'camera {cid}: {len(cfg.presets)} presets for {n} orientations '
                              '(one preset per orientation)')


# -- capability check ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Capabilities:
    """What a camera said about itself when probed."""
    profiles: Mapping[str, bool]  # media profile token -> has a PTZ configuration
    presets: Mapping[str, str]  # preset token -> name, of the configured profile
    stream_uri: str = ''  # RTSP URI of the profile ('' when the camera did not say)


def resolve_presets(cfg: CameraConfig, caps: Capabilities) -> Tuple[str, ...]:
    """Preset tokens per orientation; ValueError naming what the camera lacks."""
    if cfg.profile not in caps.profiles:
        raise ValueError(f'profile {cfg.profile!r} is not on the camera (profiles: '
                         f'{", ".join(caps.profiles) or "none"})')
    if not caps.profiles[cfg.profile]:
        raise ValueError(f'profile {cfg.profile!r} has no PTZ configuration')
    by_name = {}
    for token, name in caps.presets.items():
        by_name.setdefault(name, []).append(token)
    tokens, missing = [], []
    for k, want in enumerate(cfg.presets):
        if want in caps.presets:
            tokens.append(want)
        elif len(by_name.get(want, ())) == 1:
            tokens.append(by_name[want][0])
        else:
            missing.append(f'{want!r} (orientation {k})')
    if missing:
        have = ', '.join(f'{t} ({n})' if n else t for t, n in caps.presets.items()) or 'none'
        raise ValueError(f'preset {", ".join(missing)} not on the camera; its presets: {have}')
    return tuple(tokens)


# -- the move state machine ---------------------------------------------------------------------
DOWN, READY, SLEWING, FAULT = 'down', 'ready', 'slewing', 'fault'


@dataclass(frozen=True)
class Timing:
    poll_s: float = 0.2  # status polling while a move runs [s]
    heartbeat_s: float = 1.0  # status polling while holding an orientation [s]
    down_after_s: float = 3.0  # no answer for this long: the camera is down [s]
    retry_s: float = 5.0  # a camera that stopped answering is probed again this often [s]
    refused_retry_s: float = 30.0  # one that refused the credentials or lacks a preset [s]


@dataclass(frozen=True)
class Snapshot:
    """What the node publishes about one camera."""
    camera_id: str
    state: str  # DOWN | READY | SLEWING | FAULT (FAULT and DOWN observe nothing)
    orientation: int
    num_orientations: int
    link_ids: Tuple[str, ...]  # covered links; () unless READY or SLEWING
    slew_remaining_s: float
    probabilities: Tuple[float, ...]
    reason: str  # why it is down or faulted ('' otherwise)
    answer_age_s: float  # since the camera last answered [s]; inf if never
    counters: Mapping[str, int]


@dataclass
class _Move:
    orientation: int
    token: str
    started_s: float


@dataclass
class OnvifCamera:
    """One real camera. Thread-safe: the node polls it on a timer and moves it from the
    set-tilt service. ``now`` (monotonic seconds) is passed in by the caller."""

    config: CameraConfig
    spec: Camera
    make_client: Callable
    timing: Timing = field(default_factory=Timing)
    log: Callable[[str, str], None] = lambda level, text: None
    initial_orientation: int = 0

    def __post_init__(self):
        self.lock = threading.RLock()
        self.client = None
        self.state = DOWN
        self.reason = 'not probed yet'
        self.orientation = min(max(self.initial_orientation, 0), self.spec.num_orientations - 1)
        self.tokens: Tuple[str, ...] = ()
        self.move: Optional[_Move] = None
        self.last_move_s = -math.inf
        self.last_answer_s = -math.inf
        self.next_poll_s = -math.inf
        self.probabilities: Tuple[float, ...] = ()
        self.caps: Optional[Capabilities] = None
        self.counters = Counter()
        self.min_dwell_s = max(self.spec.min_dwell_s, self.config.min_dwell_s)

    # public -------------------------------------------------------------------------------------
    def poll(self, now: float) -> None:
        """Advance: probe a down camera, follow a move, check a holding camera is alive."""
        with self.lock:
            if now < self.next_poll_s:
                return
            if self.state == DOWN:
                self._probe(now)
            elif self.state == SLEWING:
                self._follow(now)
            else:
                self._heartbeat(now)

    def set_tilt(self, orientation: int, now: float,
                 probabilities: Sequence[float] = ()) -> TiltResult:
        with self.lock:
            res = self._set_tilt(orientation, now, probabilities)
            self.counters['set_tilt_' + RESULT_NAMES[res.result]] += 1
            return res

    def snapshot(self, now: float) -> Snapshot:
        with self.lock:
            seen = self.state in (READY, SLEWING)
            links = self.spec.orientations[self.orientation].link_ids if seen else ()
            remaining = 0.0
            if self.state == SLEWING and self.move is not None:
                remaining = max(0.0, self.spec.slew_time_s - (now - self.move.started_s))
            return Snapshot(self.config.camera_id, self.state, self.orientation,
                            self.spec.num_orientations, tuple(links), remaining,
                            self.probabilities, self.reason if self.state in (DOWN, FAULT)
                            else '', now - self.last_answer_s, dict(self.counters))

    # internals ----------------------------------------------------------------------------------
    def _set_tilt(self, orientation: int, now: float, probabilities) -> TiltResult:
        cid = self.config.camera_id
        refused, probs = check_tilt_request(cid, orientation, self.spec.num_orientations,
                                            probabilities)
        if refused is not None:
            return refused
        if self.state == DOWN:
            return TiltResult(CAMERA_DOWN, f'camera {cid} is down: {self.reason}')
        links = self.spec.orientations[orientation].link_ids
        if self.state == READY and orientation == self.orientation:
            self.probabilities = probs or self.probabilities
            return TiltResult(OK, 'already there', 0.0, links)
        if self.state == SLEWING and orientation == self.orientation:
            self.probabilities = probs or self.probabilities
            return TiltResult(OK, 'already moving there', self.snapshot(now).slew_remaining_s,
                              links)
        if self.state == SLEWING:
            return TiltResult(TOO_SOON, f'camera {cid} is still moving to orientation '
                                        f'{self.orientation}')
        if now - self.last_move_s < self.min_dwell_s:
            return TiltResult(TOO_SOON, f'camera {cid} moved {now - self.last_move_s:.1f} s ago;'
                                        f' minimum dwell is {self.min_dwell_s} s')
        try:
            self._goto(orientation, now)
        except CameraError as e:
            if e.kind == 'fault':
                code = UNKNOWN_ORIENTATION if e.code in ('NoToken', 'NoPreset') else INVALID
                return TiltResult(code, f'camera {cid} refused GotoPreset '
                                        f'{self.tokens[orientation]!r}: {e}')
            self._failed(now, e)
            code = TIMEOUT if e.kind == 'timeout' else CAMERA_DOWN
            return TiltResult(code, f'camera {cid}: GotoPreset failed ({e.kind}): {e}')
        self.probabilities = probs
        return TiltResult(OK, '', self.spec.slew_time_s, links)

    def _goto(self, orientation: int, now: float):
        token = self.tokens[orientation]
        self.client.goto_preset(token)
        self._answered(now)
        self.move = _Move(orientation, token, now)
        self.orientation = orientation
        self.state = SLEWING
        self.last_move_s = now
        self.counters['moves'] += 1
        self.next_poll_s = now + self.timing.poll_s

    def _answered(self, now: float):
        self.last_answer_s = now

    def _failed(self, now: float, e: CameraError):
        """A request failed: an auth error takes the camera down at once, silence after
        ``down_after_s`` without an answer."""
        self.counters['failed_requests'] += 1
        if e.kind == 'auth' or now - self.last_answer_s >= self.timing.down_after_s:
            self._down(now, f'{e.kind}: {e}')

    def _down(self, now: float, reason: str):
        refused = reason.startswith(('auth:', 'refused:', 'config:', 'unsupported:'))
        retry = self.timing.refused_retry_s if refused else self.timing.retry_s
        if self.state != DOWN or reason != self.reason:
            self.log('error', f'camera {self.config.camera_id} ({self.config.address}) is down: '
                              f'{reason}; its links are unobserved; probing again every '
                              f'{retry} s')
        if self.state != DOWN:
            self.counters['down_events'] += 1
        self.state, self.reason, self.move = DOWN, reason, None
        self.client = None
        self.next_poll_s = now + retry

    def _probe(self, now: float):
        cid = self.config.camera_id
        try:
            client = self.make_client(self.config, self.config.password())
            caps = client.probe()
        except (CameraError, ConfigError) as e:
            kind = getattr(e, 'kind', 'config')
            self.counters['failed_probes'] += 1
            self._down(now, f'{kind}: {e}')
            return
        self._answered(now)
        try:
            tokens = resolve_presets(self.config, caps)
        except ValueError as e:
            self.counters['failed_probes'] += 1
            self._down(now, f'refused: {e}')
            return
        was = self.reason
        self.client, self.caps, self.tokens = client, caps, tokens
        presets = dict(enumerate(tokens))
        self.log('info', f'camera {cid} ({self.config.address}) answers: profile '
                         f'{self.config.profile!r}, presets {presets}'
                         f', stream {caps.stream_uri or "not reported"}'
                         + (f' (was down: {was})' if self.counters['down_events'] else ''))
        # where the head points is unknown after a (re)connect: send it to its orientation
        self.state, self.reason = FAULT, 'orientation unknown'
        try:
            self._goto(self.orientation, now)
        except CameraError as e:
            self._down(now, f'{e.kind}: GotoPreset {self.tokens[self.orientation]!r}: {e}')

    def _follow(self, now: float):
        cid, move = self.config.camera_id, self.move
        try:
            status = self.client.move_status()
        except CameraError as e:
            self._failed(now, e)
            if self.state == SLEWING:
                self._check_timeout(now)
            return
        self._answered(now)
        if status == 'IDLE':
            took = now - move.started_s
            self.state, self.move = READY, None
            self.counters['moves_done'] += 1
            self.log('info', f'camera {cid}: at orientation {move.orientation} (preset '
                             f'{move.token!r}) after {took:.2f} s')
            self.next_poll_s = now + self.timing.heartbeat_s
            return
        self._check_timeout(now)

    def _check_timeout(self, now: float):
        move = self.move
        if now - move.started_s > self.config.move_timeout_s:
            self.counters['move_timeouts'] += 1
            self.state = FAULT
            self.reason = (f'move to orientation {move.orientation} (preset {move.token!r}) not '
                           f'finished after {self.config.move_timeout_s} s')
            self.log('error', f'camera {self.config.camera_id}: {self.reason}; its links are '
                              'unobserved until the camera reports it stopped')
            self.next_poll_s = now + self.timing.poll_s
        else:
            self.next_poll_s = now + self.timing.poll_s

    def _heartbeat(self, now: float):
        try:
            status = self.client.move_status()
        except CameraError as e:
            self._failed(now, e)
            if self.state != DOWN:
                self.next_poll_s = now + self.timing.poll_s
            return
        self._answered(now)
        if self.state == FAULT and self.move is not None and status == 'IDLE':
            self.log('warn', f'camera {self.config.camera_id}: move to orientation '
                             f'{self.move.orientation} finished late, after '
                             f'{now - self.move.started_s:.1f} s')
            self.state, self.move, self.reason = READY, None, ''
            self.counters['late_moves'] += 1
        self.next_poll_s = now + (self.timing.poll_s if self.state == FAULT
                                  else self.timing.heartbeat_s)
