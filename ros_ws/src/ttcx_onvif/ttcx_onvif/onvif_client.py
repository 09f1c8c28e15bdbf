"""The ONVIF PTZ client of the real-camera adapter: onvif-zeep (zeep 4) behind the three calls
the core needs, with every request bounded by the camera's ``request_timeout_s`` and every
failure turned into a :class:`~ttcx_onvif.onvif_camera.CameraError` whose text names no
credential. No rclpy.

Probe: device ``GetCapabilities`` (which services, where), media ``GetProfiles`` (the profile
and its PTZ configuration) and ``GetStreamUri`` (RTSP, for the detector), PTZ ``GetPresets``.
Moves: PTZ ``GotoPreset``; completion: PTZ ``GetStatus`` (MoveStatus.PanTilt IDLE/MOVING).
Authentication: WS-Security UsernameToken with PasswordDigest (onvif-zeep's default).
"""

from .onvif_camera import Capabilities, CameraConfig, CameraError


def _error(e: Exception, what: str, timeout_s: float) -> CameraError:
    """A CameraError for an exception out of onvif-zeep / zeep / requests."""
    import requests
    from zeep.exceptions import Fault, TransportError
    cause = e.__context__ if type(e).__name__ == 'ONVIFError' and e.__context__ else e
    if isinstance(cause, requests.exceptions.Timeout):
        return CameraError('timeout', f'{what}: no answer within {timeout_s} s')
    if isinstance(cause, requests.exceptions.ConnectionError):
        return CameraError('unreachable', f'{what}: connection failed')
    if isinstance(cause, Fault):
        codes = [getattr(q, 'localname', str(q)) for q in (cause.subcodes or [])]
        text = f'{what}: SOAP fault {"/".join(codes) or cause.code}: {cause.message}'
        if 'NotAuthorized' in codes or 'not authorized' in str(cause.message).lower():
            return CameraError('auth', f'{what}: the camera refused the credentials '
                                       '(NotAuthorized)')
        return CameraError('fault', text, codes[-1] if codes else '')
    if isinstance(cause, TransportError):
        if cause.status_code in (401, 403):
            return CameraError('auth', f'{what}: the camera refused the credentials '
                                       f'(HTTP {cause.status_code})')
        return CameraError('fault', f'{what}: HTTP {cause.status_code}')
    text = str(cause)
    if 'support service' in text:
        return CameraError('unsupported', f'{what}: {text}')
    return CameraError('fault', f'{what}: {type(cause).__name__}')


class OnvifPtzClient:
    """One camera's ONVIF connection. Construction connects (GetCapabilities)."""

    def __init__(self, config: CameraConfig, password: str):
        from onvif import ONVIFCamera, ONVIFError
        from zeep.transports import Transport

        class _Camera(ONVIFCamera):
            def create_events_service(self, from_template=True):
                # onvif-zeep would open a PullPoint subscription on every connect; not used
                raise ONVIFError('events are not used')

        self.config = config
        t = config.request_timeout_s
        try:
            self.camera = _Camera(config.host, config.port, config.username, password,
                                  no_cache=True, transport=Transport(timeout=t,
                                                                     operation_timeout=t))
        except Exception as e:  # noqa: BLE001 - onvif-zeep wraps everything in ONVIFError
            raise _error(e, 'GetCapabilities', t) from None
        self.media = self.ptz = None

    def _call(self, service, op: str, params: dict):
        try:
            return getattr(service, op)(params)
        except Exception as e:  # noqa: BLE001
            raise _error(e, op, self.config.request_timeout_s) from None

    def probe(self) -> Capabilities:
        cfg, t = self.config, self.config.request_timeout_s
        for name in ('media', 'ptz'):
            try:
                setattr(self, name, getattr(self.camera, f'create_{name}_service')())
            except Exception as e:  # noqa: BLE001
                raise _error(e, f'{name} service', t) from None
        profiles = {p.token: getattr(p, 'PTZConfiguration', None) is not None
                    for p in self._call(self.media, 'GetProfiles', {}) or []}
        stream = ''
        if cfg.profile in profiles:
            try:
                uri = self._call(self.media, 'GetStreamUri', {
                    'StreamSetup': {'Stream': 'RTP-Unicast', 'Transport': {'Protocol': 'RTSP'}},
                    'ProfileToken': cfg.profile})
                stream = str(getattr(uri, 'Uri', '') or '')
            except CameraError as e:
                if e.kind != 'fault':
                    raise
            presets = {p.token: str(getattr(p, 'Name', '') or '')
                       for p in self._call(self.ptz, 'GetPresets',
                                           {'ProfileToken': cfg.profile}) or []}
        else:
            presets = {}
        return Capabilities(profiles=profiles, presets=presets, stream_uri=stream)

    def goto_preset(self, token: str) -> None:
        self._call(self.ptz, 'GotoPreset', {'ProfileToken': self.config.profile,
                                            'PresetToken': token})

    def move_status(self) -> str:
        """IDLE, MOVING or UNKNOWN: the pan-tilt MoveStatus of the profile's PTZ node."""
        status = self._call(self.ptz, 'GetStatus', {'ProfileToken': self.config.profile})
        move = getattr(status, 'MoveStatus', None)
        pan_tilt = getattr(move, 'PanTilt', None) if move is not None else None
        return str(pan_tilt) if pan_tilt else 'UNKNOWN'


def make_client(config: CameraConfig, password: str) -> OnvifPtzClient:
    return OnvifPtzClient(config, password)
