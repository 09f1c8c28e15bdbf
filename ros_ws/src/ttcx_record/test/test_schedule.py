"""Replay timing: original spacing scaled by the rate, a start offset, loops, latched prelude."""

import pytest
from ttcx_record.schedule import plan, ReplaySchedule, ReplaySpec

S = 1_000_000_000
STAMPS = [10 * S, 10 * S, 11 * S, 13 * S, 14 * S]
TOPICS = ['/net', '/a', '/a', '/b', '/a']


def test_original_timing_scaled_by_the_rate():
    assert plan(STAMPS, TOPICS, ReplaySpec()) == [(0.0, 0), (0.0, 1), (1.0, 2), (3.0, 3),
                                                  (4.0, 4)]
    assert [o for o, _ in plan(STAMPS, TOPICS, ReplaySpec(rate=2.0))] == [0, 0, 0.5, 1.5, 2.0]


def test_a_start_offset_skips_the_beginning_but_keeps_the_latest_latched_message():
    s = ReplaySchedule(STAMPS, TOPICS, ReplaySpec(start_offset_s=2.5), latched=['/net'])
    assert s.prelude == [0]
    assert [(o, i) for o, i, _ in s.events()] == [(0.5, 3), (1.5, 4)]
    assert s.bag_time_ns(0.5) == 13 * S


def test_a_loop_restarts_after_one_span():
    out = plan(STAMPS, TOPICS, ReplaySpec(loop=True), loops=2)
    assert [i for _, i in out] == [0, 1, 2, 3, 4] * 2
    assert [o for o, _ in out][5:] == [4.0, 4.0, 5.0, 7.0, 8.0]
    s = ReplaySchedule(STAMPS, TOPICS, ReplaySpec(loop=True))
    assert s.bag_time_ns(5.0) == 11 * S  # wrapped


@pytest.mark.parametrize('spec,match', [(ReplaySpec(rate=0.0), 'rate'),
                                        (ReplaySpec(rate=float('nan')), 'rate'),
                                        (ReplaySpec(start_offset_s=-1.0), 'start_offset'),
                                        (ReplaySpec(start_offset_s=9.0), 'past the end')])
def test_bad_settings_are_refused(spec, match):
    with pytest.raises(ValueError, match=match):
        ReplaySchedule(STAMPS, TOPICS, spec)


def test_an_empty_bag_plays_nothing():
    assert plan([], [], ReplaySpec(loop=True), loops=3) == []
