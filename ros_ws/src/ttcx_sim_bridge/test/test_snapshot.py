"""The bridge's snapshot bookkeeping (pure): atomic folders with a marker, the last two kept, the
identity checked, the tilt journal, and who resumes."""

from ttcx_sim_bridge.cameras import Closure, ClosureSchedule, SimCameras
from ttcx_sim_bridge.snapshot import (Journal, MARKER, resume_decision, SnapshotStore,
                                      SUMO_FILE)
from ttcx_core.network import load_network

ID = {'run_id': 'r1', 'seed': 0}


def write(store, step, identity=ID):
    return store.write(step, identity, {'step': step},
                       lambda path: path.write_text(f'<snapshot step="{step}"/>'))


def test_only_the_last_two_complete_snapshots_are_kept(tmp_path):
    store = SnapshotStore(tmp_path)
    for step in (5, 10, 15):
        write(store, step)
    assert [s for s, _ in store.complete()] == [10, 15]
    folder, state, why = store.latest(ID)
    assert why == '' and state == {'step': 15} and (folder / SUMO_FILE).is_file()


def test_a_snapshot_without_its_marker_is_never_loaded(tmp_path):
    store = SnapshotStore(tmp_path)
    write(store, 5)
    torn = write(store, 10)
    (torn / MARKER).unlink()  # as if killed before the marker was written
    (tmp_path / '.step-000015.tmp').mkdir()  # and one killed mid-write
    folder, state, _ = store.latest(ID)
    assert state == {'step': 5} and folder.name == 'step-000005'


def test_a_snapshot_of_another_launch_is_refused_with_the_reason(tmp_path):
    store = SnapshotStore(tmp_path)
    write(store, 5, {'run_id': 'old', 'seed': 0})
    folder, state, why = store.latest(ID)
    assert folder is None and state is None and 'run_id' in why


def test_only_a_respawn_of_the_same_launch_with_snapshots_on_resumes():
    assert resume_decision(1, 'r1', 10) == ''
    assert 'first start' in resume_decision(0, 'r1', 10)
    assert 'TTCX_RUN_ID' in resume_decision(2, '', 10)
    assert 'off' in resume_decision(1, 'r1', 0)


def test_the_journal_keeps_this_runs_first_line_per_step_and_skips_a_torn_one(tmp_path):
    j = Journal(tmp_path, 'r1')
    j.append(0, [])
    j.append(1, [{'camera': '1', 'orientation': 2, 'probabilities': [0.5, 0.5]}])
    Journal(tmp_path, 'other').append(2, [])
    with open(j.path, 'a') as f:
        f.write('{"run_id": "r1", "st')  # killed mid-write
    assert j.read() == {0: [], 1: [{'camera': '1', 'orientation': 2,
                                    'probabilities': [0.5, 0.5]}]}
    j.reset()
    assert j.read() == {}


def test_cameras_and_closures_come_back_from_their_state_exactly():
    net = load_network('flatbush')
    cams = SimCameras(net)
    cid = next(iter(cams.cams))
    cams.set_tilt(cid, 1, 100.0, [])
    sched = ClosureSchedule(net)
    sched.add(Closure(start_s=50.0, link_id=net.links[0].id, duration_s=600.0))
    sched.due(60.0)
    cams2, sched2 = SimCameras(net), ClosureSchedule(net)
    cams2.load_state_dict(cams.state_dict())
    sched2.load_state_dict(sched.state_dict())
    assert cams2.state_dict() == cams.state_dict()
    assert sched2.state_dict() == sched.state_dict() and sched2.active[0].end_s == 650.0
