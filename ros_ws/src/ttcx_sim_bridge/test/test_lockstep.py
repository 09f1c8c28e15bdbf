"""The bridge's stepping loop (ttcx_sim_bridge.lockstep), without ROS: waits, timeouts, pacing,
the final wait and holds, all on a wall clock the test drives."""

import pytest

from ttcx_sim_bridge.lockstep import FINISH, IDLE, Lockstep, LockstepConfig, STEP


def run_steps(loop, now, steps, cams=('1', '2')):
    """Take ``steps`` steps with every decision in: :return: the wall time after them."""
    for _ in range(steps):
        assert loop.poll(now).action == STEP
        loop.stepped(now, finished=False)
        for c in cams:
            loop.decide(c)
    return now


def test_startup_waits_for_the_peers_then_steps():
    loop = Lockstep(LockstepConfig(startup_timeout_s=10.0), ['1'], now=0.0)
    assert loop.poll(1.0, peers_ready=False).action == IDLE
    assert loop.poll(2.0, peers_ready=True).action == STEP


def test_startup_timeout_starts_anyway_with_a_warning():
    loop = Lockstep(LockstepConfig(startup_timeout_s=10.0), ['1'], now=0.0)
    tick = loop.poll(10.5, peers_ready=False)
    assert tick.action == STEP and 'startup_timeout_s' in tick.warning


def test_a_step_waits_for_every_expected_decision():
    loop = Lockstep(LockstepConfig(timeout_s=5.0), ['1', '2'], now=0.0)
    assert loop.poll(0.0).action == STEP
    loop.stepped(0.0, finished=False)
    assert loop.poll(0.1).action == IDLE
    assert loop.decide('1') is False
    assert loop.poll(0.2).action == IDLE
    assert loop.decide('2') is True  # the last one completes the step
    assert loop.decide('2') is False  # a repeat does not complete it twice
    assert loop.poll(0.3).action == STEP and loop.timeouts == 0


def test_a_missing_decision_times_out_once_and_is_counted():
    loop = Lockstep(LockstepConfig(timeout_s=5.0), ['1', '2'], now=0.0)
    loop.poll(0.0)
    loop.stepped(0.0, finished=False)
    loop.decide('1')
    assert loop.poll(4.9).action == IDLE
    tick = loop.poll(5.0)
    assert tick.action == STEP and "['2']" in tick.warning and loop.timeouts == 1


def test_min_step_paces_the_run_without_counting_a_timeout():
    loop = Lockstep(LockstepConfig(min_step_s=2.0), ['1'], now=0.0)
    assert loop.poll(1.0).action == STEP
    loop.stepped(1.5, finished=False)
    loop.decide('1')
    assert loop.poll(2.9).action == IDLE  # 2 s from when the step began (1.0)
    assert loop.poll(3.0).action == STEP and loop.timeouts == 0


def test_after_the_last_step_it_waits_for_the_decisions_then_finishes():
    loop = Lockstep(LockstepConfig(timeout_s=5.0), ['1'], now=0.0)
    loop.poll(0.0)
    loop.stepped(0.0, finished=True)
    assert loop.poll(1.0).action == IDLE
    loop.decide('1')
    assert loop.poll(1.1).action == FINISH
    assert loop.poll(1.2).action == IDLE  # told once


def test_the_final_wait_ends_at_the_timeout_without_counting_a_lockstep_timeout():
    loop = Lockstep(LockstepConfig(timeout_s=5.0), ['1'], now=0.0)
    loop.poll(0.0)
    loop.stepped(0.0, finished=True)
    assert loop.poll(5.0).action == IDLE
    assert loop.poll(5.01).action == FINISH and loop.timeouts == 0


def test_a_hold_stops_before_its_step_and_holds_never_close_again():
    loop = Lockstep(LockstepConfig(hold=True), ['1'], now=0.0)
    assert loop.poll(0.0).action == IDLE  # no step 0 before a hold lets it
    loop.hold_before(2)
    now = run_steps(loop, 1.0, 2, cams=['1'])
    assert loop.next_step == 2
    assert loop.poll(100.0).action == IDLE  # held: never a timeout
    assert loop.timeouts == 0 and loop.state == 'held'
    loop.hold_before(1)  # late, lower: ignored
    assert loop.poll(now).action == IDLE
    loop.hold_before(3)
    assert loop.poll(now).action == STEP


def test_a_hold_keeps_a_finished_run_alive_until_it_passes_the_last_step():
    loop = Lockstep(LockstepConfig(hold=True), ['1'], now=0.0)
    loop.hold_before(2)
    run_steps(loop, 0.0, 1, cams=['1'])
    assert loop.poll(0.0).action == STEP
    loop.stepped(0.0, finished=True)  # step 1 was the last: next_step 2
    loop.decide('1')
    assert loop.poll(1.0).action == IDLE
    loop.hold_before(3)
    assert loop.poll(1.1).action == FINISH


def test_without_hold_the_hold_input_is_ignored():
    loop = Lockstep(LockstepConfig(hold=False), ['1'], now=0.0)
    loop.hold_before(0)
    assert loop.poll(0.0).action == STEP


def test_free_run_steps_every_poll_and_finishes_after_the_last():
    loop = Lockstep(LockstepConfig(lockstep=False), ['1'], now=0.0)
    for t in range(3):
        assert loop.poll(float(t)).action == STEP
        loop.stepped(float(t), finished=t == 2)
    assert loop.poll(3.0).action == FINISH


@pytest.mark.parametrize('field', ['timeout_s', 'min_step_s', 'startup_timeout_s'])
@pytest.mark.parametrize('value', [-1.0, float('nan'), float('inf')])
def test_bad_times_are_refused_with_their_name(field, value):
    with pytest.raises(ValueError, match=field):
        LockstepConfig(**{field: value})
