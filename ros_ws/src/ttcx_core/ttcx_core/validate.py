"""Boundary checks of the graph's per-step messages against the network (no rclpy).

Each function takes a message (any object with the message's fields) and returns '' when it is
usable, else a short fixed cause (no ids from the message, so that counters by cause stay
bounded). What is refused:

- a step beyond ``MAX_STEP`` (ten million control steps: 19 years of minutes), a stamp whose
  nanoseconds are not below 1e9;
- per-link arrays of different lengths, duplicate, unknown or missing links (a LinkState covers
  every link of the network), more than ``MAX_LINKS`` entries;
- non-finite or negative volumes where a value is claimed, negative or infinite speeds, negative
  or NaN travel times (+inf, a closed link, only in the ground truth), unknown statuses;
- unknown cameras, orientations a camera does not have, links an orientation does not cover.
"""

import math

import numpy as np

MAX_STEP = 10_000_000
MAX_LINKS = 100_000
STATUS_UNKNOWN = 3  # LinkState.STATUS_UNKNOWN


def stamp_cause(stamp) -> str:
    if not 0 <= stamp.nanosec < 1_000_000_000:
        return 'invalid stamp'
    return ''


def step_cause(step) -> str:
    return 'step out of range' if not 0 <= step <= MAX_STEP else ''


def link_state_cause(msg, index, ground_truth: bool) -> str:
    """A LinkState (``index``: link id -> network position)."""
    why = step_cause(msg.step) or stamp_cause(msg.header.stamp)
    if why:
        return why
    if bool(msg.ground_truth) != ground_truth:
        return 'ground_truth flag wrong for the topic'
    n = len(msg.link_ids)
    if n > MAX_LINKS or any(len(c) != n for c in (msg.volumes, msg.speeds, msg.travel_times,
                                                  msg.statuses)):
        return 'array length mismatch'
    if n != len(index) or len(set(msg.link_ids)) != n or any(lid not in index
                                                            for lid in msg.link_ids):
        return 'unknown, duplicate or missing links'
    st = np.asarray(msg.statuses, dtype=np.int64)
    if np.any(st > STATUS_UNKNOWN):
        return 'unknown status'
    v = np.asarray(msg.volumes, dtype=np.float64)
    claimed = st != STATUS_UNKNOWN
    if np.any(~np.isfinite(v[claimed])) or np.any(v[claimed] < 0):
        return 'non-finite or negative volume'
    s = np.asarray(msg.speeds, dtype=np.float64)
    if np.any(np.isinf(s)) or np.any(s[np.isfinite(s)] < 0):
        return 'invalid speed'
    tt = np.asarray(msg.travel_times, dtype=np.float64)
    if np.any(tt[~np.isnan(tt)] < 0) or (not ground_truth and np.any(np.isinf(tt))):
        return 'invalid travel time'
    if not math.isfinite(msg.interval_s) or msg.interval_s <= 0:
        return 'invalid interval'
    return ''


def in_order(msg_link_ids, index, values) -> np.ndarray:
    """A checked per-link array in network order."""
    out = np.empty(len(index))
    out[[index[lid] for lid in msg_link_ids]] = values
    return out


def camera_cause(net, camera_id: str, orientation: int, allow_fixed: bool = False) -> str:
    """An (existing camera, orientation it has) pair; -1 is a fixed sensor's orientation."""
    try:
        cam = net.camera(camera_id)
    except KeyError:
        return 'unknown camera'
    if allow_fixed and orientation == -1:
        return ''
    if not 0 <= orientation < cam.num_orientations:
        return 'orientation out of range'
    return ''


def action_cause(msg, net) -> str:
    """A CameraAction: known camera and orientation, the orientation's links, probabilities."""
    why = step_cause(msg.step) or stamp_cause(msg.header.stamp) or \
        camera_cause(net, msg.camera_id, msg.orientation)
    if why:
        return why
    cam = net.camera(msg.camera_id)
    if list(msg.covered_link_ids) != list(cam.orientations[msg.orientation].link_ids):
        return 'covered links differ from the orientation'
    if len(msg.probabilities) and not is_distribution(msg.probabilities, cam.num_orientations):
        return 'probabilities not a distribution'
    return ''


def is_distribution(probabilities, n: int) -> bool:
    """``n`` finite non-negative numbers summing to 1 (to 1e-6): a policy's probabilities over
    a camera's orientations (a CameraAction's, a SetTilt request's)."""
    # plain Python: a handful of numbers per message, where numpy's per-call cost dominates
    try:
        return len(probabilities) == n and all(math.isfinite(x) and x >= 0
                                               for x in probabilities) \
            and abs(math.fsum(probabilities) - 1.0) <= 1e-6
    except TypeError:  # not a flat sequence of numbers
        return False


def observation_cause(msg, net) -> str:
    """A CameraObservation: header, camera, orientation, covered links, then its values
    (:func:`observation_values_cause`)."""
    why = step_cause(msg.step) or stamp_cause(msg.header.stamp)
    if why:
        return why
    if not math.isfinite(msg.interval_s) or msg.interval_s < 0:
        return 'invalid interval'
    if len(msg.link_ids) > MAX_LINKS:
        return 'array length mismatch'
    try:
        cam = net.camera(msg.camera_id)
    except KeyError:
        return 'unknown camera'
    if msg.orientation != -1:  # -1: a fixed sensor reports under its own id: any link
        if not 0 <= msg.orientation < cam.num_orientations:
            return 'orientation out of range'
        covered = set(cam.orientations[msg.orientation].link_ids)
        if any(lid not in covered for lid in msg.link_ids):
            return 'link not covered by the orientation'
    return observation_values_cause(msg.link_ids, msg.volumes, msg.speeds, msg.counts)


def observation_values_cause(link_ids, volumes, speeds, counts, index=None) -> str:
    """The arrays of an observation (a CameraObservation's, or a simulated camera's in an
    in-process run): parallel, no link twice, links known (when ``index``, link id -> network
    position, is given), volumes finite and >= 0, speeds NaN (none seen) or finite and >= 0.
    The one observation check: the nodes and the in-process episodes both use it."""
    n = len(link_ids)
    if not len(volumes) == len(speeds) == len(counts) == n:
        return 'array length mismatch'
    if len(set(link_ids)) != n:
        return 'duplicate link id'
    if index is not None and any(lid not in index for lid in link_ids):
        return 'unknown link id'
    # plain Python: an observation holds a few links, where numpy's per-call cost dominates
    if not all(math.isfinite(x) and x >= 0 for x in volumes):
        return 'non-finite or negative volume'
    if any(math.isinf(x) or x < 0 for x in speeds):  # NaN (no vehicle seen) passes
        return 'invalid speed'
    return ''
