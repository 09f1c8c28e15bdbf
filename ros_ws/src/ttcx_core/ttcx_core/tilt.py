"""The set-tilt contract every pan-tilt camera (simulated or real) keeps: the result codes of
``ttcx_msgs/SetTilt``, the result of one request and the checks every PTC does first
(pure Python, no rclpy). ``ttcx_sim_bridge.cameras`` (the twin's PTCs) and ``ttcx_onvif``
(real cameras) both answer with it.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from .validate import is_distribution

# SetTilt.Response result codes
OK, UNKNOWN_CAMERA, UNKNOWN_ORIENTATION, TOO_SOON, CAMERA_DOWN, TIMEOUT, INVALID = range(7)


@dataclass(frozen=True)
class TiltResult:
    result: int
    message: str = ''
    slew_time_s: float = 0.0
    links: Tuple[str, ...] = ()

    @property
    def accepted(self) -> bool:
        return self.result == OK

    def fill(self, response):
        """Copy into a ``SetTilt.Response`` (any PTC: simulated or real); :return: it."""
        response.accepted = self.accepted
        response.result = self.result
        response.message = self.message
        response.slew_time_s = self.slew_time_s
        response.covered_link_ids = list(self.links)
        return response


def check_tilt_request(camera_id: str, orientation: int, num_orientations: int,
                       probabilities: Sequence[float]) -> Tuple[Optional[TiltResult], tuple]:
    """What every PTC (simulated or real) checks first in a SetTilt: the orientation is one of
    the camera's, the probabilities (if any) a distribution over them.

    :return: (the refusal, or None; the probabilities as a tuple of floats)"""
    n = num_orientations
    if not 0 <= orientation < n:
        return TiltResult(UNKNOWN_ORIENTATION, f'camera {camera_id} has orientations '
                                               f'0..{n - 1}, not {orientation}'), ()
    probs = tuple(float(p) for p in probabilities)
    if probs and not is_distribution(probs, n):
        return TiltResult(INVALID, f'probabilities must be {n} non-negative numbers '
                                   'summing to 1'), probs
    return None, probs
