"""The engineer's commands on real video files: ``ttcx_detector.count`` (the node's pipeline on
a file, its outputs, the error against a hand count) and ``ttcx_detector.calibrate`` (points
-> homography, lines where the user says, the check image, the presets YAML the node reads);
the real-footage fixes of the pipeline (joined / split / dropped blobs, virtual loops); every
bad input refused with exit 2, naming the file and key, nothing written."""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from ttcx_core.geometry import Band, perspective_view
from ttcx_detector import calibrate, count, tune
from ttcx_detector.calibration import homography_from_points
from ttcx_detector.pipeline import (CountingCore, LoopZones, preset_from_dict,
                                    presets_from_yaml, refine_boxes)
from ttcx_sim_bridge.render import Renderer, SyntheticRoad

W, H, FPS = 640, 360, 10.0
BANDS = [{'link': '2-1', 'y0_m': 0.0, 'lanes': 2, 'direction': -1},
         {'link': '1-2', 'y0_m': 7.0, 'lanes': 2, 'direction': 1}]


def _view():
    return perspective_view(W, H, 60.0, [Band(b['link'], b['y0_m'], b['lanes'], b['direction'])
                                         for b in BANDS])


@pytest.fixture(scope='module')
def clip(tmp_path_factory):
    """A rendered 60 s clip written as a real MJPG video file, its presets and its truth."""
    d = tmp_path_factory.mktemp('clip')
    view = _view()
    road = SyntheticRoad(view, {'2-1': 500, '1-2': 900}, seed=7)
    r = Renderer(view)
    path = d / 'clip.avi'
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), FPS, (W, H))
    assert w.isOpened()
    truth_rows, before = [], dict(road.crossed)
    for k in range(int(60 * FPS)):
        frame = r.draw(road.step(1 / FPS))
        w.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame)
        for lid, n in road.crossed.items():
            truth_rows += [(lid, k, 'car')] * (n - before[lid])
        before = dict(road.crossed)
    w.release()
    presets = d / 'presets.yaml'
    presets.write_text(yaml.safe_dump({'presets': {0: {'width': W, 'height': H, 'length_m': 60.0,
                                                       'tilt': 0.25, 'bands': BANDS}}}))
    truth = d / 'truth.csv'
    truth.write_text('link,frame,class\n' + ''.join(f'{a},{b},{c}\n' for a, b, c in truth_rows))
    return path, presets, truth, dict(road.crossed)


def _rows(p):
    with open(p) as f:
        return list(csv.DictReader(f))


def test_count_writes_counts_crossings_sheet_and_errors_against_the_truth(clip, tmp_path):
    video, presets, truth, crossed = clip
    assert sum(crossed.values()) > 15
    out = tmp_path / 'out'
    assert count.main([str(video), '--presets', str(presets), '--out', str(out), '--truth',
                       str(truth), '--interval-s', '20', '--quiet', '--video']) == 0
    rows = _rows(out / 'counts.csv')
    assert {r['link'] for r in rows} == {'2-1', '1-2'}
    assert sorted({int(r['interval']) for r in rows}) == [0, 1, 2]
    errs = {r['link']: r for r in _rows(out / 'errors.csv')}
    for lid, n in crossed.items():
        total = sum(int(r['count']) for r in rows if r['link'] == lid)
        assert int(errs[lid]['hand_count']) == n and int(errs[lid]['our_count']) == total
        assert abs(total - n) <= max(1, 0.1 * n), (lid, total, n)
        assert int(errs[lid]['matched']) >= n - max(1, 0.1 * n)
        speeds = [float(r['speed_m_s']) for r in rows if r['link'] == lid and r['speed_m_s']]
        assert speeds and all(6.0 < s < 15.0 for s in speeds)  # SyntheticRoad: 8-13 m/s
    assert len(_rows(out / 'crossings.csv')) == sum(int(r['count']) for r in rows)
    sheet = cv2.imread(str(out / 'sheet.png'))
    assert sheet is not None and sheet.shape[1] == 1278
    timeline = cv2.imread(str(out / 'timeline.png'))  # every crossing against the hand count
    assert timeline is not None and timeline.shape[1] > 600
    # the pairing it colours by (and errors.csv's matched): one to one, nearest, within tol
    assert count.pairing([10, 50, 52, 200], [11, 51, 90], 3) == [(10, 11), (50, 51)]
    assert count.match([5, 6], [5], 1) == 1
    # two crossings in one frame (ours or by hand) are two, paired or not
    assert count.unpaired([5, 5, 40], [5, 90, 90], 2) == ([5], [5, 40], [90, 90])
    count.timeline_png(tmp_path / 'twice.png', {'a': [5, 90, 90]}, [('ours', {'a': [5, 5]})],
                       10.0, 100, 2)
    assert cv2.imread(str(tmp_path / 'twice.png')) is not None
    cap = cv2.VideoCapture(str(out / 'annotated.mp4'))
    assert cap.isOpened() and cap.get(cv2.CAP_PROP_FRAME_COUNT) >= 590


def test_counting_by_virtual_loops_agrees_with_line_crossings(clip, tmp_path):
    video, presets, truth, crossed = clip
    d = yaml.safe_load(presets.read_text())
    d['presets'][0]['mode'] = 'loop'
    p = tmp_path / 'loops.yaml'
    p.write_text(yaml.safe_dump(d))
    s = count.count_video(video, p, tmp_path / 'out', truth, quiet=True)
    assert s['mode'] == 'loop'
    for lid, n in crossed.items():
        assert abs(s['counted'][lid] - n) <= max(2, 0.15 * n), (s['counted'], crossed)


def test_loop_zone_counts_each_occupation_once_with_hysteresis():
    view = preset_from_dict({'width': W, 'height': H, 'length_m': 60, 'tilt': 0.0,
                             'mode': 'loop', 'bands': [BANDS[1]]})
    loops = LoopZones(view, 3.0)
    assert len(loops.zones) == 2  # one per lane
    _, _, mask, _, _ = loops.zones[0]
    on = np.where(mask, 255, 0).astype(np.uint8)
    half = on.copy()
    half[:, : W // 2 + 2] = 0  # about a quarter: between off and on, changes nothing
    seq = [on, on, on, half, on, np.zeros_like(on), np.zeros_like(on), on, on]
    fired = [len(loops.update(f)) for f in seq]
    assert fired == [0, 1, 0, 0, 0, 0, 0, 0, 1]


def test_refine_boxes_joins_pieces_splits_side_by_side_blobs_and_drops_specks():
    view = _view()
    inv = np.linalg.inv(view.homography)

    def ground(px):
        return cv2.perspectiveTransform(np.asarray(px, np.float64).reshape(-1, 1, 2),
                                        inv).reshape(-1, 2)
    x0, x1 = view.to_px([[30.0, 3.0], [34.5, 3.0]])[:, 0]  # a bus's pieces, one above the other
    y = view.to_px([[32.0, 3.0]])[0, 1]
    pieces = np.array([[x0, y - 30, x1, y - 12], [x0 + 2, y - 10, x1 - 2, y]])
    assert len(refine_boxes(pieces, ground, {'join_gap_m': 1.0})) == 1
    assert len(refine_boxes(pieces, ground, {})) == 2
    # a camera looking along the road (the road runs up the image): a blob whose bottom edge
    # spans 7 m across the road is two cars side by side, merged
    h, _ = homography_from_points(np.array([[100, 350], [540, 350], [280, 100], [360, 100.0]]),
                                  np.array([[0, 0], [0, 10], [40, 0], [40, 10.0]]))
    hinv = np.linalg.inv(h)

    def ground2(px):
        return cv2.perspectiveTransform(np.asarray(px, np.float64).reshape(-1, 1, 2),
                                        hinv).reshape(-1, 2)
    a, b = cv2.perspectiveTransform(np.array([[[5.0, 1.5]], [[5.0, 8.5]]]), h).reshape(-1, 2)
    wide = np.array([[a[0], a[1] - 40, b[0], a[1]]])
    two = refine_boxes(wide, ground2, {'split_width_m': 5.0})
    assert len(two) == 2 and two[0][2] == pytest.approx(two[1][0])
    assert len(refine_boxes(wide, ground2, {'split_width_m': 8.0})) == 1
    c = view.to_px([[32.0, 3.0]])[0]
    speck = np.array([[c[0], c[1] - 3, c[0] + 3, c[1]]])
    assert len(refine_boxes(speck, ground, {'min_width_m': 1.0})) == 0


def test_band_margin_gives_a_track_just_past_the_outer_bands_to_the_nearest_one():
    d = {'width': 640, 'height': 360, 'length_m': 60.0, 'tilt': 0.25,
         'bands': [{'link': 'a', 'y0_m': 0.0, 'lanes': 2, 'direction': -1},
                   {'link': 'b', 'y0_m': 7.0, 'lanes': 2, 'direction': 1}]}
    plain = CountingCore(preset_from_dict(d))
    wide = CountingCore(preset_from_dict(dict(d, tuning={'band_margin_m': 1.0})))
    for core in (plain, wide):  # inside the bands: as without a margin
        assert core._band(3.0).link_id == 'a' and core._band(7.5).link_id == 'b'
    assert plain._band(-0.5) is None and plain._band(14.5) is None
    assert wide._band(-0.5).link_id == 'a' and wide._band(14.5).link_id == 'b'
    assert wide._band(-1.5) is None and wide._band(15.5) is None  # past the margin


def _points_file(tmp_path, view, name='points.yaml', **over):
    gm = np.array([[5.0, 0.0], [50.0, 0.0], [50.0, 14.0], [5.0, 14.0], [25.0, 7.0]])
    px = view.to_px(gm)
    spec = {'points': [{'px': p.tolist(), 'm': m.tolist()} for p, m in zip(px, gm)],
            'length_m': 60.0,
            'bands': [dict(b, line_x_m=x) for b, x in zip(BANDS, (20.0, 40.0))]}
    spec.update(over)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec))
    return p


def test_calibrate_recovers_the_homography_puts_lines_where_asked_and_draws_them(tmp_path):
    view = _view()
    frame = Renderer(view).draw([])
    img = tmp_path / 'frame.png'
    cv2.imwrite(str(img), frame)
    out, png = tmp_path / 'presets.yaml', tmp_path / 'check.png'
    assert calibrate.main([str(img), str(_points_file(tmp_path, view)), '--out', str(out),
                           '--png', str(png), '--orientation', '2']) == 0
    v = presets_from_yaml(out)[2]  # what the detector node reads
    probe = np.array([[10.0, 1.0], [45.0, 12.0], [30.0, 5.0]])
    assert np.allclose(v.to_px(probe), view.to_px(probe), atol=0.05)
    assert v.line_x_m == (20.0, 40.0) and v.mode == 'line'
    check = cv2.imread(str(png))
    base = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame
    assert check.shape == (H, W, 3) and np.any(check != base)  # the grid, bands, lines drawn
    # a second orientation keeps the first; the lane-width + dash-spacing form
    a0, b0, a1, b1 = view.to_px([[10.0, 3.5], [10.0, 7.0], [22.0, 3.5], [22.0, 7.0]])
    lane = tmp_path / 'lane.yaml'
    lane.write_text(yaml.safe_dump({'lane_box': {'px': [a0.tolist(), b0.tolist(), a1.tolist(),
                                                        b1.tolist()],
                                                 'lane_width_m': 3.5, 'dash_spacing_m': 12.0},
                                    'length_m': 30.0,
                                    'bands': [{'link': '1-2', 'y0_m': 0, 'lanes': 1,
                                               'line_x_m': 6.0}]}))
    assert calibrate.main([str(img), str(lane), '--out', str(out)]) == 0
    both = presets_from_yaml(out)
    assert set(both) == {0, 2}
    # ground (6, 0) of the lane box is (16, 3.5) of the view
    assert np.allclose(both[0].to_px([[6.0, 0.0]]), view.to_px([[16.0, 3.5]]), atol=0.05)


def _refused(capsys, argv, *words):
    rc = {'cal': calibrate, 'tune': tune}.get(argv[0], count).main(argv[1:])
    err = capsys.readouterr().err
    assert rc == 2, err
    for w in words:
        assert w in err, err
    return err


def test_calibrate_refuses_bad_points_and_lines_and_writes_nothing(tmp_path, capsys):
    view = _view()
    img = tmp_path / 'frame.png'
    cv2.imwrite(str(img), Renderer(view).draw([]))
    out = tmp_path / 'presets.yaml'
    line = [{'px': [100 + 10 * i, 200 + 5 * i], 'm': [i, 0.5 * i]} for i in range(5)]
    p = tmp_path / 'collinear.yaml'
    p.write_text(yaml.safe_dump({'points': line, 'length_m': 60, 'bands': BANDS}))
    _refused(capsys, ['cal', str(img), str(p), '--out', str(out)], str(p), 'collinear')
    three = _points_file(tmp_path, view, 'three.yaml')
    d = yaml.safe_load(three.read_text())
    d['points'] = d['points'][:3]
    three.write_text(yaml.safe_dump(d))
    _refused(capsys, ['cal', str(img), str(three), '--out', str(out)], 'at least 4')
    far = _points_file(tmp_path, view, 'far.yaml',
                       bands=[dict(BANDS[0], line_x_m=500.0), dict(BANDS[1], line_x_m=9.0)])
    _refused(capsys, ['cal', str(img), str(far), '--out', str(out)], str(far),
             'bands[0]', 'outside', 'line_x_m')
    off = _points_file(tmp_path, view, 'off.yaml')
    d = yaml.safe_load(off.read_text())
    d['points'][1]['px'] = [900.0, 50.0]
    off.write_text(yaml.safe_dump(d))
    _refused(capsys, ['cal', str(img), str(off), '--out', str(out)], 'points[1].px', 'outside')
    nob = _points_file(tmp_path, view, 'nobands.yaml')
    d = yaml.safe_load(nob.read_text())
    del d['bands']
    nob.write_text(yaml.safe_dump(d))
    _refused(capsys, ['cal', str(img), str(nob), '--out', str(out)], 'bands')
    _refused(capsys, ['cal', str(tmp_path / 'none.png'), str(nob), '--out', str(out)],
             'none.png')
    assert not out.exists() and not [f for f in tmp_path.iterdir() if f.name.startswith('.')]


def test_count_refuses_bad_input_with_exit_2_and_writes_nothing(clip, tmp_path, capsys):
    video, presets, truth, _ = clip
    out = tmp_path / 'out'
    base = ['--presets', str(presets), '--out', str(out), '--quiet']
    junk = tmp_path / 'junk.mp4'
    junk.write_bytes(np.random.default_rng(0).bytes(20000))
    _refused(capsys, ['count', str(junk)] + base, str(junk), 'not a video')
    _refused(capsys, ['count', str(tmp_path / 'missing.mp4')] + base, 'missing.mp4')
    cut = tmp_path / 'cut.avi'  # an AVI cut in half: its header announces every frame
    data = video.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    _refused(capsys, ['count', str(cut)] + base, str(cut), 'truncated')
    small = tmp_path / 'small.avi'
    w = cv2.VideoWriter(str(small), cv2.VideoWriter_fourcc(*'MJPG'), FPS, (320, 180))
    for _ in range(5):
        w.write(np.zeros((180, 320, 3), np.uint8))
    w.release()
    _refused(capsys, ['count', str(small)] + base, '320x180', str(presets), 'width/height')
    _refused(capsys, ['count', str(video), '--backend', 'resnet'] + base, '--backend',
             'resnet')
    _refused(capsys, ['count', str(video), '--backend', 'yolo'] + base, 'weights')
    _refused(capsys, ['count', str(video), '--backend', 'yolo', '--weights',
                      str(tmp_path / 'w.onnx')] + base, 'w.onnx')
    bad_truth = tmp_path / 'truth.csv'
    bad_truth.write_text('link,frame,class\n9-9,3,car\n')
    _refused(capsys, ['count', str(video), '--truth', str(bad_truth)] + base, str(bad_truth),
             "'9-9'")
    bad_presets = tmp_path / 'p.yaml'
    bad_presets.write_text(yaml.safe_dump({'presets': {0: {'width': W, 'height': H,
                                                           'length_m': 60, 'bands': BANDS,
                                                           'mode': 'radar'}}}))
    _refused(capsys, ['count', str(video), '--presets', str(bad_presets), '--out', str(out)],
             str(bad_presets), 'mode')
    tune = tmp_path / 't.yaml'
    tune.write_text(yaml.safe_dump({'presets': {0: {'width': W, 'height': H, 'length_m': 60,
                                                    'bands': BANDS,
                                                    'tuning': {'shadowz': True}}}}))
    _refused(capsys, ['count', str(video), '--presets', str(tune), '--out', str(out)],
             'tuning.shadowz')
    _refused(capsys, ['count', str(video), '--set', 'shadowz=1'] + base, '--set', 'shadowz')
    _refused(capsys, ['count', str(video), '--set', 'shadows=maybe'] + base, '--set',
             "'maybe' is not a bool")
    _refused(capsys, ['count', str(video), '--set', 'min_area=big'] + base, 'min_area')
    assert not out.exists()
    assert not [f for f in tmp_path.iterdir() if f.name.startswith('.out')]


def _presets_with(tmp_path, name, **extra):
    p = tmp_path / name
    p.write_text(yaml.safe_dump({'presets': {0: {'width': W, 'height': H, 'length_m': 60.0,
                                                 'tilt': 0.25, 'bands': BANDS, **extra}}}))
    return p


def test_tune_mends_a_bad_setting_from_a_hand_count_and_the_node_counts_what_it_said(
        clip, tmp_path):
    """A preset whose tuning drops every car (blobs under 8 m across are "people"): the search,
    given the hand count of the first half, finds a width limit that counts them again, writes
    a presets file the node's pipeline reads, and what ``count`` then counts over the stretch
    is what the search said (its replayed boxes are the pipeline's); with ``--folds 2`` the
    other half is counted with settings chosen without it."""
    video, _, truth, crossed = clip
    bad = _presets_with(tmp_path, 'bad.yaml', tuning={'min_width_m': 8.0})
    out = tmp_path / 'tuned'
    assert tune.main([str(video), '--presets', str(bad), '--truth', str(truth), '--out',
                      str(out), '--keys', 'min_width_m', '--sweeps', '1', '--folds', '2',
                      '--quiet']) == 0
    s = json.loads((out / 'summary.json').read_text())
    assert s['start'] == {'min_width_m': 8.0} and s['tuning'].get('min_width_m', 0.0) < 2.0
    assert s['cost'] < s['cost_start'] - 5
    for lid, n in crossed.items():
        assert s['fit_counts_start'][lid]['ours'] <= n // 3, s['fit_counts_start']
        assert abs(s['fit_counts'][lid]['ours'] - n) <= max(1, 0.1 * n), s['fit_counts']
    cv = {r['link']: r for r in _rows(out / 'cv.csv')}
    assert set(cv) == set(crossed)
    for lid, n in crossed.items():
        assert int(cv[lid]['hand_count']) == n
        assert abs(int(cv[lid]['our_count']) - n) <= max(1, 0.15 * n), cv
        assert int(cv[lid]['start_count']) <= n // 3
    assert len(_rows(out / 'search.csv')) == s['settings_tried'] >= 5
    assert {lid: len(f) for lid, f in s['cv']['crossings'].items()} == \
        {lid: int(r['our_count']) for lid, r in cv.items()}
    assert cv2.imread(str(out / 'timeline.png')) is not None
    assert presets_from_yaml(out / 'presets.yaml')[0].tuning == s['tuning']
    again = tmp_path / 'again'
    assert count.main([str(video), '--presets', str(out / 'presets.yaml'), '--out', str(again),
                       '--truth', str(truth), '--quiet']) == 0
    errs = {r['link']: int(r['our_count']) for r in _rows(again / 'errors.csv')}
    assert errs == {lid: r['ours'] for lid, r in s['fit_counts'].items()}
    # count --set tries a setting without writing it: the bad one again, from the good file
    tried = tmp_path / 'tried'
    assert count.main([str(video), '--presets', str(out / 'presets.yaml'), '--out', str(tried),
                       '--truth', str(truth), '--quiet', '--set', 'min_width_m=8']) == 0
    assert json.loads((tried / 'summary.json').read_text())['tuning']['min_width_m'] == 8.0
    for r in _rows(tried / 'errors.csv'):
        assert int(r['our_count']) == s['fit_counts_start'][r['link']]['ours']
    wrong = cv2.imread(str(tried / 'mistakes.png'))  # the frames of the cars it missed
    th = int(round((H // 2) * 426 / (W // 2)))  # one tile's height on the 3-wide sheet
    assert wrong is not None and wrong.shape[1] == 1278 and wrong.shape[0] == 4 * th  # 12
    assert count.main([str(video), '--presets', str(out / 'presets.yaml'), '--out',
                       str(tmp_path / 'none'), '--truth', str(truth), '--quiet', '--set',
                       'min_width_m=8', '--mistakes', '0']) == 0
    assert not (tmp_path / 'none' / 'mistakes.png').exists()
    assert presets_from_yaml(out / 'presets.yaml')[0].tuning == s['tuning']


def test_a_value_for_each_scene_is_chosen_without_that_scenes_hand_count():
    # each scene gets what the others favour, not its own best (a's is 2, b's is 1)
    errors = {1: {('a', 'x'): 30.0, ('b', 'x'): 0.0, ('c', 'x'): 20.0, ('c', 'y'): 20.0},
              2: {('a', 'x'): 10.0, ('b', 'x'): 50.0, ('c', 'x'): 0.0, ('c', 'y'): 10.0}}
    assert tune.leave_one_scene_out([1, 2], errors) == {'a': 1, 'b': 2, 'c': 1}
    # ties go to the earlier value; a scene alone gets the first
    assert tune.leave_one_scene_out([2, 1], {2: {('a', 'x'): 5.0}, 1: {('a', 'x'): 0.0}}) == \
        {'a': 2}


def test_tune_refuses_bad_input_with_exit_2_and_writes_nothing(clip, tmp_path, capsys):
    video, presets, truth, _ = clip
    out = tmp_path / 'out'
    base = ['--truth', str(truth), '--out', str(out), '--quiet', '--keys', 'min_width_m']
    loops = _presets_with(tmp_path, 'loops.yaml', mode='loop')
    _refused(capsys, ['tune', str(video), '--presets', str(loops)] + base, str(loops), 'loop')
    _refused(capsys, ['tune', str(video), '--presets', str(presets), '--fit-s', '50:90'] + base,
             '--fit-s', 'outside')
    _refused(capsys, ['tune', str(video), '--presets', str(presets)] + base + ['--keys', 'colour'],
             '--keys', 'colour')
    _refused(capsys, ['tune', str(video), '--presets', str(presets)] + base + ['--folds', '3'],
             '--folds 3')
    _refused(capsys, ['tune', str(video), '--presets', str(presets)] + base + ['--sweeps', '0'],
             '--sweeps 0')
    bad_truth = tmp_path / 'truth.csv'
    bad_truth.write_text('link,frame,class\n9-9,3,car\n')
    _refused(capsys, ['tune', str(video), '--presets', str(presets), '--truth', str(bad_truth),
                      '--out', str(out)], str(bad_truth), "'9-9'")
    _refused(capsys, ['tune', str(tmp_path / 'missing.avi'), '--presets', str(presets)] + base,
             'missing.avi')
    assert not out.exists()
    assert not [f for f in tmp_path.iterdir() if f.name.startswith('.out')]


def test_a_real_clip_folder_is_consistent():
    """Every benchmark folder has its presets, truth and source note, and its presets and
    truth load (the clips themselves are not in the repository: see its SOURCE.md)."""
    root = Path(__file__).resolve().parents[4] / 'benchmarks' / 'real_video'
    folders = [d for d in root.iterdir() if d.is_dir() and (d / 'presets.yaml').exists()]
    assert len(folders) >= 3
    for d in folders:
        presets = presets_from_yaml(d / 'presets.yaml')
        links = [b.link_id for b in presets[0].bands]
        truth = count.read_truth(d / 'truth.csv', links)
        assert sum(len(v) for v in truth.values()) > 0
        assert (d / 'SOURCE.md').read_text().count('sha256') >= 1
