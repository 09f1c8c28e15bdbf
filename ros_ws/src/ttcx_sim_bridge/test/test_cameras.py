"""Simulated cameras (slew, dwell, ideal detector) and closure schedules, without SUMO."""

import dataclasses

import numpy as np
import pytest

from ttcx_core.network import load_network
from ttcx_core.tilt import INVALID, OK, TOO_SOON, UNKNOWN_CAMERA, UNKNOWN_ORIENTATION
from ttcx_sim_bridge.cameras import Closure, closures_from_yaml, ClosureSchedule, SimCameras


@pytest.fixture
def net():
    return load_network('flatbush')


def test_set_tilt_validates_and_slews(net):
    cams = SimCameras(net)
    assert cams.set_tilt('9', 0, 0.0).result == UNKNOWN_CAMERA
    assert cams.set_tilt('1', 4, 0.0).result == UNKNOWN_ORIENTATION
    assert cams.set_tilt('1', -1, 0.0).result == UNKNOWN_ORIENTATION
    assert cams.set_tilt('1', 1, 0.0, [0.5, 0.5]).result == INVALID
    r = cams.set_tilt('1', 1, 100.0, [0.1, 0.6, 0.2, 0.1])
    assert r.accepted and r.slew_time_s == 3.0 and set(r.links) == {'1-70', '71-1'}
    assert cams.cams['1'].slewing(102.0) and not cams.cams['1'].slewing(103.0)
    again = cams.set_tilt('1', 1, 101.0)
    assert again.accepted and again.slew_time_s == 0.0  # already there: no move


def test_min_dwell_rejects_fast_moves(net):
    cam = dataclasses.replace(net.cameras[0], min_dwell_s=30.0)
    net2 = dataclasses.replace(net, cameras=(cam,) + net.cameras[1:])
    cams = SimCameras(net2)
    assert cams.set_tilt('1', 1, 0.0).result == OK
    r = cams.set_tilt('1', 2, 10.0)
    assert r.result == TOO_SOON and 'minimum dwell is 30.0 s' in r.message
    assert cams.cams['1'].orientation == 1  # nothing changed
    assert cams.set_tilt('1', 2, 31.0).result == OK


def test_ideal_detector_counts_only_covered_links_and_unslewed_seconds(net):
    cams = SimCameras(net)
    idx = net.link_index()
    entered = np.zeros((60, len(net.links)))
    entered[:, idx['1-2']] = 1  # one vehicle per second enters 1-2
    entered[:, idx['4-6']] = 5  # not covered by camera 1
    speeds = np.full(len(net.links), 9.0)
    o = cams.observe('1', 0.0, 1.0, entered, speeds)
    assert not o.slewing and o.interval_s == 60.0 and set(o.link_ids) == {'1-2', '2-1'}
    assert dict(zip(o.link_ids, o.counts)) == {'1-2': 60, '2-1': 0}
    assert dict(zip(o.link_ids, o.volumes))['1-2'] == 3600.0
    cams.set_tilt('1', 0, 0.0)  # already there
    cams.set_tilt('1', 1, 0.0)
    cams.set_tilt('1', 0, 3.0)  # back: slewing until 6 s
    o = cams.observe('1', 0.0, 1.0, entered, speeds)
    assert o.interval_s == 54.0 and dict(zip(o.link_ids, o.counts))['1-2'] == 54
    assert dict(zip(o.link_ids, o.volumes))['1-2'] == pytest.approx(3600.0)
    cams.set_tilt('1', 1, 100.0)
    cams.cams['1'].slew_until_s = 1000.0  # a slew longer than the step
    o = cams.observe('1', 60.0, 1.0, entered, speeds)
    assert o.slewing and o.link_ids == () and o.interval_s == 0.0


def test_closure_schedule_starts_and_lifts_in_time(net):
    s = ClosureSchedule(net)
    c = s.add(Closure(start_s=600.0, link_id='2-1', duration_s=3600.0))
    assert c.incident_id == 'incident-1'
    assert s.due(599.0) == ([], [])
    assert s.due(600.0) == ([c], [])
    assert s.due(4199.0) == ([], [])
    assert s.due(4200.0) == ([], [c])


@pytest.mark.parametrize('closure, msg', [
    (Closure(start_s=0.0, link_id='9-9'), "unknown link '9-9'"),
    (Closure(start_s=0.0, link_id='2-10', lanes=(1,)), 'lanes 0..0'),
    (Closure(start_s=-5.0, link_id='2-1'), 'start_s'),
    (Closure(start_s=0.0, link_id='2-1', duration_s=0.0), 'duration_s'),
])
def test_bad_closures_are_rejected_and_change_nothing(net, closure, msg):
    s = ClosureSchedule(net)
    with pytest.raises(ValueError, match=msg):
        s.add(closure)
    assert s.pending == []


def test_closures_from_yaml_name_the_key():
    got = closures_from_yaml([{'link': '2-1', 'start_min': 300, 'duration_min': 120}])
    assert got[0].start_s == 18000.0 and got[0].duration_s == 7200.0 and got[0].lanes == ()
    with pytest.raises(ValueError, match=r'incidents\[0\].duration_min: missing'):
        closures_from_yaml([{'link': '2-1', 'start_min': 300}])
    with pytest.raises(ValueError, match=r"incidents\[0\]: unknown keys \['when'\]"):
        closures_from_yaml([{'link': '2-1', 'start_min': 1, 'duration_min': 1, 'when': 3}])


def test_camera_list_takes_lists_comma_strings_and_all():
    from ttcx_sim_bridge.cameras import camera_list
    known = ['1', '2', '3']
    assert camera_list('', known) == [] and camera_list([''], known) == []
    assert camera_list('3, 1', known) == ['3', '1'] and camera_list(['2'], known) == ['2']
    assert camera_list('all', known) == known and camera_list('1,1', known) == ['1']
    with pytest.raises(ValueError, match=r"unknown camera ids \['7'\]"):
        camera_list('1,7', known)
