"""The vision path against rendered truth: MOG2 + ByteTrack + line counting per link direction,
speeds from the preset's homography, slewing, and bad calibrations."""

import numpy as np
import pytest

from ttcx_core.geometry import Band, perspective_view
from ttcx_detector.pipeline import (CalibrationError, check_homography, count_clip,
                                    CountingCore, parse_tuning, preset_from_dict)
from ttcx_sim_bridge.render import Renderer, RenderOptions, SyntheticRoad


@pytest.fixture(scope='module')
def view():
    return perspective_view(640, 360, 60.0, [Band('2-1', 0.0, 2, -1), Band('1-2', 7.0, 2, 1)])


def test_counts_and_speeds_per_link_direction_match_the_truth(view):
    counted, truth, speed, true_speed = count_clip(view, {'2-1': 400, '1-2': 700}, 90.0, seed=3)
    assert truth['2-1'] > 3 and truth['1-2'] > 8
    assert counted == truth
    for lid in truth:
        assert speed[lid] == pytest.approx(true_speed[lid], rel=0.05)


def test_dense_noisy_dusk_traffic_is_counted_within_ten_per_cent(view):
    opts = RenderOptions(noise_sd=6.0, gain=0.7, seed=4)
    counted, truth, _, _ = count_clip(view, {'2-1': 1500, '1-2': 1500}, 90.0, seed=4,
                                      render_options=opts)
    for lid in truth:
        assert abs(counted[lid] - truth[lid]) <= max(2, 0.1 * truth[lid]), (counted, truth)


def test_nothing_is_counted_while_the_camera_slews_and_a_preset_change_relearns(view):
    core = CountingCore(view)
    road = SyntheticRoad(view, {'2-1': 1800, '1-2': 1800}, seed=5)
    r = Renderer(view)
    for k in range(300):
        core.process(r.draw(road.step(0.1)), k * 0.1, 0.1, slewing=True)
    out = core.close_interval()
    assert all(x.count == 0 and x.volume == 0.0 for x in out)
    assert core.detector.frames == 0  # the background is re-learnt once the camera stops
    other = perspective_view(640, 360, 40.0, [Band('3-1', 0.0, 1, 1)])
    core.set_preset(other)
    assert [x.link_id for x in core.close_interval()] == ['3-1']


def test_bad_calibrations_and_presets_are_refused_with_the_reason():
    with pytest.raises(CalibrationError, match='not invertible'):
        check_homography(np.ones((3, 3)))
    with pytest.raises(CalibrationError, match='finite 3x3'):
        check_homography([[1, 0], [0, 1]])
    with pytest.raises(ValueError, match="preset: bad or missing key .*'bands'"):
        preset_from_dict({'width': 640, 'height': 360, 'length_m': 50})
    with pytest.raises(ValueError, match='direction'):
        preset_from_dict({'width': 640, 'height': 360, 'length_m': 50,
                          'bands': [{'link': '1-2', 'y0_m': 0, 'direction': 2}]})
    v = preset_from_dict({'width': 640, 'height': 360, 'length_m': 50,
                          'bands': [{'link': '1-2', 'y0_m': 0, 'lanes': 2}]})
    assert v.bands[0].lanes == 2
    # a tuning value that would silently turn its rule off (negative, NaN) is refused by name
    for key, bad in (('stopped_s', -1), ('var_threshold', float('nan')),
                     ('join_gap_m', float('inf'))):
        with pytest.raises(ValueError, match=f'preset: tuning.{key}: .*finite number >= 0'):
            preset_from_dict({'width': 640, 'height': 360, 'length_m': 50,
                              'tuning': {key: bad}, 'bands': [{'link': '1-2', 'y0_m': 0}]})
    with pytest.raises(ValueError, match='tuning.split_born_m: -4.5'):
        parse_tuning('split_born_m=-4.5')
    assert parse_tuning('anchor_lift=-0.5') == {'anchor_lift': -0.5}  # a lift either way


class _Unsure:
    """mog2's boxes with the scores of a trained detector that is unsure of them (0.4)."""

    def __init__(self):
        from ttcx_detector.backends import Mog2Detector
        self.inner = Mog2Detector()

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def detect(self, frame):
        boxes, scores = self.inner.detect(frame)
        return boxes, scores * 0.4


def test_vehicles_a_trained_detector_scores_low_are_tracked_and_counted(view):
    """Scores as a COCO YOLO gives small cars (0.3-0.6) start tracks (pipeline.TRACK_NEW_SCORE,
    Ultralytics' ByteTrack settings); the trackers package's own 0.7 started none."""
    road = SyntheticRoad(view, {'2-1': 400, '1-2': 700}, seed=3)
    renderer = Renderer(view, RenderOptions(seed=3))
    core = CountingCore(view, detector=_Unsure(), frame_rate=10.0)
    for k in range(900):
        core.process(renderer.draw(road.step(0.1)), k * 0.1, 0.1)
    counted = {r.link_id: r.count for r in core.close_interval()}
    assert road.crossed['2-1'] > 3 and road.crossed['1-2'] > 8
    assert counted == dict(road.crossed)


class _Boxes:
    """Vehicles as exact boxes (no rendering): one enters band 0 every ``every_s`` seconds at
    ``speed`` m/s; ``t`` is the time the next ``detect`` shows."""

    def __init__(self, view, every_s=2.0, speed=10.0):
        self.view, self.every, self.speed = view, every_s, speed
        self.t = 0.0

    def reset(self):
        pass

    def detect(self, frame):
        b, L = self.view.bands[0], self.view.length_m
        out = []
        for k in range(int(self.t // self.every) + 1):
            x = (self.t - k * self.every) * self.speed  # front of vehicle k, ground metres
            if b.direction < 0:
                x = L - x
            if 0.0 < x < L and 0.0 < x - 4.5 * b.direction < L:
                ys = (b.y0_m + 0.5, b.y0_m + b.lane_w_m - 0.5)
                px = self.view.to_px([[x, ys[0]], [x, ys[1]], [x - 4.5 * b.direction, ys[0]],
                                      [x - 4.5 * b.direction, ys[1]]])
                out.append([*px.min(axis=0), *px.max(axis=0)])
        return np.asarray(out, np.float64).reshape(-1, 4), np.ones(len(out))


def test_a_camera_that_counts_for_hours_keeps_only_the_tracks_it_still_sees(view):
    """The core forgets tracks ByteTrack has dropped and keeps only the latest crossings, so a
    node counting for days does not grow; nothing counted is lost by it."""
    from ttcx_detector.pipeline import EVENTS_KEPT, FORGET_S
    det = _Boxes(view, every_s=2.0, speed=10.0)
    core = CountingCore(view, detector=det, frame_rate=5.0)
    frame = np.zeros((view.height, view.width), np.uint8)
    sizes, counted = [], 0
    for k in range(3000):  # 10 minutes at 5 frames/s
        det.t = k * 0.2
        core.process(frame, det.t, 0.2)
        if k % 500 == 499:
            sizes.append((len(core.tracks), len(core.born), sum(map(len, core.counted.values()))))
            counted += sum(r.count for r in core.close_interval())
    # one vehicle every 2 s, 6 s across the 60 m view: a handful of tracks at a time, and
    # every one counted once as it passed the middle (the last ones may not have reached it)
    assert 290 <= counted <= 300
    assert all(max(n) <= 4 * (FORGET_S + 6) / 2.0 for n in sizes), sizes
    assert len(core.events) == min(counted, EVENTS_KEPT)


def test_a_tracks_speed_holds_against_duplicated_frames_and_a_jumping_box():
    """As on a real clip re-encoded at twice its frame rate (every other frame repeated) where
    one box jumps to another vehicle for a frame: the robust slope keeps 28 m/s, where the
    previous estimate (first and last of the last five samples) is far off."""
    from ttcx_detector.pipeline import MAX_SPEED_M_S, track_speed
    k = np.arange(30)
    t = k / 30.0
    x = 40.0 - 28.0 * (k // 2) * 2 / 30.0  # the content moves every other frame
    assert x[0] == x[1] and x[2] == x[3]  # repeated frames
    x[-1] -= 15.0  # the box jumps to another vehicle as it crosses
    path = list(zip(t, x))
    assert track_speed(path) == pytest.approx(28.0, rel=0.05)
    (t0, x0), (t1, x1) = path[-5], path[-1]
    assert abs(x1 - x0) / (t1 - t0) > 3 * 28.0  # the previous estimate
    assert np.isnan(track_speed(path[:2]))  # too few samples
    fast = [(j / 10.0, (MAX_SPEED_M_S + 10.0) * j / 10.0) for j in range(10)]
    assert np.isnan(track_speed(fast))  # faster than any vehicle: a tracking error


class _Queue:
    """Two cars 1 m apart (a queue seen along the road) at 5 m/s on band 0: one blob until
    ``split_at`` m (the front car's front), two boxes after it; ``t`` as in ``_Boxes``."""

    def __init__(self, view, split_at):
        self.view, self.split_at, self.t = view, split_at, 0.0

    def reset(self):
        pass

    def _box(self, x0, x1):
        b = self.view.bands[0]
        ys = (b.y0_m + 0.5, b.y0_m + b.lane_w_m - 0.5)
        px = self.view.to_px([[x, y] for x in (x0, x1) for y in ys])
        return [*px.min(axis=0), *px.max(axis=0)]

    def detect(self, frame):
        front = 5.0 + 5.0 * self.t
        if front > self.view.length_m - 1:
            out = []
        elif front < self.split_at:
            out = [self._box(front - 10.0, front)]
        else:
            out = [self._box(front - 4.5, front), self._box(front - 10.0, front - 5.5)]
        return np.asarray(out, np.float64).reshape(-1, 4), np.ones(len(out))


def _count_queue(split_at, tuning):
    from ttcx_detector.pipeline import Preset
    v = perspective_view(640, 360, 60.0, [Band('a', 0.0, 1, 1)])
    view = Preset(v.width, v.height, v.length_m, v.bands, v.homography, (30.0,), 'line', tuning)
    det = _Queue(view, split_at)
    core = CountingCore(view, detector=det, frame_rate=10.0)
    frame = np.zeros((view.height, view.width), np.uint8)
    for k in range(150):
        det.t = k * 0.1
        core.process(frame, det.t, 0.1)
    return core.close_interval()[0].count


def test_two_cars_that_cross_as_one_blob_and_part_past_the_line_count_twice_when_asked():
    """Tuning split_born_m (intersection_far's queue): the car behind, first seen out of the
    counted blob 1.5-2 m past the line, counts too; off by default, and not when it is first
    seen farther past the line than the preset allows."""
    # the blob parts when the rear car (front - 10 .. front - 5.5) is past the line at 30 m
    assert _count_queue(41.5, {}) == 1
    assert _count_queue(41.5, {'split_born_m': 4.5}) == 2
    assert _count_queue(41.5, {'split_born_m': 1.0}) == 1
    assert _count_queue(52.0, {'split_born_m': 4.5}) == 1  # parted 12-16 m past the line


def test_stopped_s_sets_the_backgrounds_memory_per_orientation_at_the_frame_rate(view):
    """Tuning stopped_s (a queue at a red light): how long a stopped vehicle stays foreground
    becomes MOG2's memory in frames; an orientation without the key has OpenCV's rate back."""
    import dataclasses
    core = CountingCore(preset_from_dict({
        'width': 640, 'height': 360, 'length_m': 60.0, 'tuning': {'stopped_s': 10},
        'bands': [{'link': '2-1', 'y0_m': 0.0, 'lanes': 2, 'direction': -1}]}),
        frame_rate=25.0)
    assert core.detector.memory_frames == 2373  # 10 s x 25 frames/s / ln(1 / 0.9)
    assert core.detector.rate == pytest.approx(1 / 2373)
    core.set_preset(dataclasses.replace(core.view, tuning={}))
    assert core.detector.memory_frames == 0 and core.detector.rate == -1
