"""Frames and camera states put back in stamp order (ttcx_detector.ordering), whichever topic
delivered first."""

from ttcx_detector.ordering import FRAME, STATE, StampOrder


def test_frames_wait_for_a_later_state_and_states_apply_before_later_frames():
    o = StampOrder()
    assert o.frame(0.0, 'f0') == [] and o.frame(0.5, 'f1') == []  # no state yet
    assert o.state(1.0, 'end of step 0') == [(FRAME, 'f0'), (FRAME, 'f1')]
    assert o.state(1.0, 'slew') == []  # applies at its stamp: before the next frame
    assert o.frame(1.0, 'f2') == [] and o.pending() == 1
    assert o.state(2.0, 'end of step 1') == [(STATE, 'end of step 0'), (STATE, 'slew'),
                                             (FRAME, 'f2')]


def test_the_order_is_the_same_whichever_topic_arrives_first():
    frames = [(0.0, 'a'), (0.5, 'b'), (1.0, 'c'), (1.5, 'd'), (2.0, 'e')]
    states = [(1.0, 'S1'), (2.0, 'S2'), (3.0, 'S3')]

    def applied(sequence):
        o, out = StampOrder(), []
        for kind, (t, item) in sequence:
            out += o.frame(t, item) if kind == FRAME else o.state(t, item)
        return out

    # frames all first; states all first; interleaved the way the twin publishes
    runs = [[(FRAME, f) for f in frames] + [(STATE, s) for s in states],
            [(STATE, s) for s in states] + [(FRAME, f) for f in frames],
            [(FRAME, frames[0]), (FRAME, frames[1]), (STATE, states[0]), (FRAME, frames[2]),
             (FRAME, frames[3]), (STATE, states[1]), (FRAME, frames[4]), (STATE, states[2])]]
    results = [applied(r) for r in runs]
    assert results[0] == results[1] == results[2] == [
        (FRAME, 'a'), (FRAME, 'b'), (STATE, 'S1'), (FRAME, 'c'), (FRAME, 'd'), (STATE, 'S2'),
        (FRAME, 'e')]
