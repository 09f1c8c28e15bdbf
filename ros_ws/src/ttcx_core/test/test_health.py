"""Health counters and levels (no rclpy), and the boundary checks of ttcx_core.validate,
with Hypothesis: a LinkState with any one defect is refused, a good one is not."""

from hypothesis import given, settings, strategies as st
from ttcx_msgs.msg import CameraAction, CameraObservation, LinkState
from ttcx_core import validate
from ttcx_core.health import ERROR, Health, OK, respawn_count, WARN
from ttcx_core.network import load_network

NET = load_network('flatbush')
INDEX = NET.link_index()


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_levels_follow_rejections_stale_inputs_and_errors():
    clock = Clock()
    h = Health(warn_window_s=5.0, respawns=2, clock=clock)
    h.input('fused_state', stale_after_s=3.0)
    h.input('network')
    assert h.level()[0] == OK
    assert h.reject('fused state: bad') and not h.reject('fused state: bad')
    assert h.reject('other')
    assert h.level() == (WARN, 'input rejected in the last 5 s')
    clock.t += 6.0  # the rejections are old now, and fused_state was never heard
    assert h.level() == (WARN, 'no message for a while on fused_state')
    h.heard('fused_state')
    assert h.level()[0] == OK
    v = h.values()
    assert v['respawn_count'] == '2' and v['rejected_total'] == '3'
    assert v['rejected: fused state: bad'] == '2' and v['network last_age_s'] == 'never'
    assert v['fused_state messages'] == '1' and v['fused_state last_age_s'] == '0.00'
    h.set_error('simulation failed')
    assert h.level() == (ERROR, 'simulation failed')


def test_respawn_count_comes_from_the_launcher_environment():
    assert respawn_count({}) == 0
    assert respawn_count({'TTCX_RESPAWN_COUNT': '3'}) == 3
    assert respawn_count({'TTCX_RESPAWN_COUNT': 'x'}) == 0


def good_state(n_volume=300.0):
    n = len(NET.links)
    return LinkState(step=4, interval_s=60.0, link_ids=list(NET.link_ids), volumes=[n_volume] * n,
                     speeds=[10.0] * n, travel_times=[20.0] * n,
                     statuses=[LinkState.STATUS_PREDICTED] * n)


DEFECTS = ['length', 'unknown', 'missing', 'nan', 'negative', 'inf_tt', 'status', 'flag',
           'step', 'stamp', 'interval']


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(DEFECTS), st.integers(0, len(NET.links) - 1),
       st.floats(0.0, 5000.0))
def test_any_defect_of_a_link_state_is_refused(defect, i, volume):
    msg = good_state(volume)
    assert validate.link_state_cause(msg, INDEX, ground_truth=False) == ''
    if defect == 'length':
        msg.speeds = msg.speeds[:-1]
    elif defect == 'unknown':
        msg.link_ids[i] = 'x-y'
    elif defect == 'missing':
        for f in ('link_ids', 'volumes', 'speeds', 'travel_times', 'statuses'):
            setattr(msg, f, list(getattr(msg, f))[:-1])
    elif defect == 'nan':
        msg.volumes[i] = float('nan')
    elif defect == 'negative':
        msg.volumes[i] = -volume - 1.0
    elif defect == 'inf_tt':
        msg.travel_times[i] = float('inf')
    elif defect == 'status':
        msg.statuses[i] = 9
    elif defect == 'flag':
        msg.ground_truth = True
    elif defect == 'step':
        msg.step = validate.MAX_STEP + 1
    elif defect == 'stamp':
        msg.header.stamp.nanosec = 1_000_000_000
    else:
        msg.interval_s = float('nan')
    assert validate.link_state_cause(msg, INDEX, ground_truth=False) != ''


def test_unknown_status_links_may_be_nan_and_the_truth_may_be_closed():
    msg = good_state()
    msg.statuses[0], msg.volumes[0] = LinkState.STATUS_UNKNOWN, float('nan')
    assert validate.link_state_cause(msg, INDEX, ground_truth=False) == ''
    msg.ground_truth, msg.travel_times[1] = True, float('inf')
    assert validate.link_state_cause(msg, INDEX, ground_truth=True) == ''


def test_observations_and_actions_are_checked_against_the_cameras():
    cam = NET.cameras[0]
    ids = list(cam.orientations[0].link_ids)
    m = len(ids)
    obs = CameraObservation(camera_id=cam.camera_id, step=1, interval_s=60.0, orientation=0,
                            link_ids=ids, volumes=[600.0] * m, speeds=[float('nan')] * m,
                            counts=[10] * m)
    assert validate.observation_cause(obs, NET) == ''
    obs.volumes = [float('nan')] * m
    assert validate.observation_cause(obs, NET) == 'non-finite or negative volume'
    obs.volumes, obs.speeds = [600.0] * m, [float('inf')] * m
    assert validate.observation_cause(obs, NET) == 'invalid speed'
    obs.speeds = [10.0] * (m + 1)
    assert validate.observation_cause(obs, NET) == 'array length mismatch'
    obs.speeds = [10.0] * m
    obs.orientation = cam.num_orientations
    assert validate.observation_cause(obs, NET) == 'orientation out of range'
    obs.orientation, obs.camera_id = 0, 'nope'
    assert validate.observation_cause(obs, NET) == 'unknown camera'
    other = [lk for lk in NET.link_ids if lk not in ids][0]
    obs.camera_id, obs.link_ids = cam.camera_id, [other] + ids[1:]
    assert validate.observation_cause(obs, NET) == 'link not covered by the orientation'
    obs.orientation, obs.link_ids = -1, [other] + ids[1:]  # a fixed sensor: any link, checked
    assert validate.observation_cause(obs, NET) == ''
    obs.volumes = [-1.0] * m
    assert validate.observation_cause(obs, NET) == 'non-finite or negative volume'
    obs.volumes = [600.0] * m
    act = CameraAction(camera_id=cam.camera_id, step=2, orientation=0, covered_link_ids=ids,
                       probabilities=[1.0] + [0.0] * (cam.num_orientations - 1))
    assert validate.action_cause(act, NET) == ''
    act.probabilities = [float('nan')] * cam.num_orientations
    assert validate.action_cause(act, NET) == 'probabilities not a distribution'
