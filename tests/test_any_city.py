"""A user's SUMO scenario end to end: the camera ids come from the bridge's own loader before
any node starts, SUMO's outputs named in the user's .sumocfg go into the run folder (the user's
folder is never written), bad input stops the launcher with exit 2 before anything starts; and
per-camera nodes grouped in one process give the trace of one process per camera."""

import gzip
import hashlib
import json
from pathlib import Path
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from ttcx_core.metrics import trace_differences
from ttcx_core.names import ros_token
from ttcx_core.network import NetworkError

import yaml

from conftest import FLATBUSH, PATIENT

DETECTORS = """<additional>
    <e1Detector id="d1" lane="{lane}" pos="5" freq="60" file="out/e1_output.xml"/>
    <e1Detector id="d2" lane="{lane}" pos="9" freq="60" file="out/e1_output.xml"/>
    <edgeData id="ed" freq="60" file="edges.xml"/>
</additional>
"""


@pytest.fixture(scope='module')
def user_scenario(tmp_path_factory):
    """A 3x3 grid as a user would bring it: detectors in an additional file, tripinfo and a log
    named in the .sumocfg (relative to its folder), and, as OSM-made nets and public scenarios
    have them, a gzip-compressed net and route file and junction ids that are not ROS names
    (``j-A0``: a camera there is node ``controller_j_A0_<hash>``)."""
    from ttcx_sim_bridge.grid import make_grid
    from ttcx_sim_bridge.sumo_scenario import sumo_binary
    folder = tmp_path_factory.mktemp('city')
    cfg = make_grid(3, folder, period=2.0, end_s=900.0)
    plain = cfg.with_name('grid3.net.xml')
    subprocess.run([sumo_binary('netconvert'), '-s', str(plain), '--prefix.junction', 'j-',
                    '-o', str(folder / 'grid3.net.xml.gz')], check=True, capture_output=True)
    routes = cfg.with_name('grid3.rou.xml')
    (folder / 'grid3.rou.xml.gz').write_bytes(gzip.compress(routes.read_bytes()))
    lane = next(el.get('id') for el in ET.parse(plain).iter('lane')
                if not el.get('id').startswith(':'))  # a normal (not internal) lane
    plain.unlink()
    routes.unlink()
    (folder / 'det.add.xml.gz').write_bytes(gzip.compress(DETECTORS.format(lane=lane).encode()))
    text = cfg.read_text().replace('grid3.net.xml', 'grid3.net.xml.gz').replace(
        'grid3.rou.xml', 'grid3.rou.xml.gz').replace(
        '  </input>', '    <additional-files value="det.add.xml.gz"/>\n  </input>\n'
        '  <output>\n    <tripinfo-output value="tripinfo.xml"/>\n  </output>\n'
        '  <report>\n    <log value="sumo.log"/>\n  </report>')
    cfg.write_text(text)
    return cfg


def tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob('*')) if p.is_file()}


def test_outputs_named_by_a_sumocfg_are_sent_into_the_run_folder(user_scenario, tmp_path):
    from ttcx_sim_bridge.sumo_import import redirect_outputs
    opts, moved = redirect_outputs(user_scenario, tmp_path / 'out')
    assert opts[opts.index('--tripinfo-output') + 1] == str(tmp_path / 'out/tripinfo.xml')
    assert opts[opts.index('--log') + 1] == str(tmp_path / 'out/sumo.log')
    add = Path(opts[opts.index('--additional-files') + 1])
    assert add == tmp_path / 'out/inputs/det.add.xml'  # the user's gzip file, rewritten plain
    text = add.read_text()
    assert text.count(f'file="{tmp_path}/out/e1_output.xml"') == 2  # one file, as the user had
    assert f'file="{tmp_path}/out/edges.xml"' in text
    assert set(moved) == {str(user_scenario.parent / n) for n in
                          ('tripinfo.xml', 'sumo.log', 'out/e1_output.xml', 'edges.xml')}


def test_bad_scenarios_are_refused_with_the_reason(user_scenario, tmp_path):
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    assert len(network_from_sumocfg(user_scenario, auto_cameras=9).cameras) == 9
    with pytest.raises(NetworkError, match='auto_cameras 10: .* has only 9 junctions that can '
                                           r'hold a camera \(of 9 junctions\)'):
        network_from_sumocfg(user_scenario, auto_cameras=10)
    cut = user_scenario.with_name('cut.net.xml.gz')  # a download that stopped half-way
    data = user_scenario.with_name('grid3.net.xml.gz').read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    try:
        refused_variant(user_scenario, 'grid3.net.xml.gz', 'cut.net.xml.gz',
                        'cut.net.xml.gz: cannot read the SUMO network')
    finally:
        cut.unlink()
    refused_variant(user_scenario, 'det.add.xml.gz', 'nowhere.add.xml',
                    'additional-files .*nowhere.add.xml not found')
    from ttcx_sim_bridge.sumo_import import scenario_window_min, sumo_time_s
    assert scenario_window_min(user_scenario) == {'begin_min': 0.0, 'end_min': 15.0}
    assert sumo_time_s('13:58:20') == 50300.0 and sumo_time_s('1:00:00:00') == 86400.0
    backwards = user_scenario.with_name('backwards.sumocfg')
    backwards.write_text(user_scenario.read_text().replace('<begin value="0"/>',
                                                           '<begin value="1000"/>'))
    try:
        with pytest.raises(NetworkError, match='the end must come after the begin'):
            scenario_window_min(backwards)
    finally:
        backwards.unlink()


def refused_variant(cfg: Path, old: str, new: str, why: str):
    """A copy of the .sumocfg naming ``new`` instead of ``old`` is refused with ``why``."""
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    variant = cfg.with_name('variant.sumocfg')
    variant.write_text(cfg.read_text().replace(old, new))
    try:
        with pytest.raises(NetworkError, match=why):
            network_from_sumocfg(variant)
    finally:
        variant.unlink()


def one_road(folder: Path) -> Path:
    """A net with no junction that can hold a camera: one road between two dead ends."""
    from ttcx_sim_bridge.sumo_scenario import sumo_binary
    folder.mkdir()
    (folder / 'r.nod.xml').write_text('<nodes><node id="a" x="0" y="0"/>'
                                      '<node id="b" x="300" y="0"/></nodes>')
    (folder / 'r.edg.xml').write_text('<edges><edge id="ab" from="a" to="b" numLanes="1"/>'
                                      '<edge id="ba" from="b" to="a" numLanes="1"/></edges>')
    subprocess.run([sumo_binary('netconvert'), '-n', str(folder / 'r.nod.xml'), '-e',
                    str(folder / 'r.edg.xml'), '-o', str(folder / 'r.net.xml')], check=True,
                   capture_output=True)
    cfg = folder / 'road.sumocfg'
    cfg.write_text('<configuration><input><net-file value="r.net.xml"/></input>'
                   '</configuration>')
    return cfg


def dry_run(tmp_path, *extra, folder='run'):
    r = subprocess.run(FLATBUSH + ['--dry-run', '--log-dir', str(tmp_path / folder), *extra],
                       capture_output=True, text=True, timeout=120)
    return r.returncode, r.stdout + r.stderr


def test_the_launcher_learns_the_cameras_from_the_scenario_and_refuses_bad_input(
        user_scenario, tmp_path):
    from ttcx_sim_bridge.sumo_import import network_from_sumocfg
    ids = [c.camera_id for c in network_from_sumocfg(user_scenario, auto_cameras=3).cameras]
    assert all(c.startswith('j-') for c in ids)  # not ROS names: the nodes carry their tokens
    code, out = dry_run(tmp_path, '--arg', f'scenario={user_scenario}', '--arg', 'auto_cameras=3')
    assert code == 0, out
    assert sorted(w.split(':=')[1] for w in out.split() if w.startswith('__node:=controller_')) \
        == sorted(f'controller_{ros_token(c)}' for c in ids)
    assert "model='' (--arg model=... to choose)" in out  # no shipped forecaster for it
    assert 'its own time window: end_min=15 (--arg end_min=... to choose)' in out  # 0-900 s
    bridge = (tmp_path / 'run/params/sumo_bridge.yaml').read_text()
    assert 'output_dir: ' + str(tmp_path / 'run/sumo') in bridge
    params = yaml.safe_load(bridge)['sumo_bridge']['ros__parameters']
    assert (params['begin_min'], params['end_min']) == (0.0, 15.0)
    code, out = dry_run(tmp_path, '--arg', f'scenario={user_scenario}', '--arg', 'auto_cameras=3',
                        '--cameras', ids[1])  # --cameras narrows; the bridge waits for it only
    assert code == 0, out
    assert [w for w in out.split() if w.startswith('__node:=controller_')] == \
        [f'__node:=controller_{ros_token(ids[1])}']
    bridge = yaml.safe_load((tmp_path / 'run/params/sumo_bridge.yaml').read_text())
    assert bridge['sumo_bridge']['ros__parameters']['controllers'] == [ids[1]]
    code, out = dry_run(tmp_path, '--arg', f'scenario={user_scenario}', '--arg', 'auto_cameras=3',
                        '--arg', 'end_min=5.0')  # the user's window wins over the scenario's
    assert code == 0 and 'end_min=15' not in out, out
    bridge = yaml.safe_load((tmp_path / 'run/params/sumo_bridge.yaml').read_text())
    assert bridge['sumo_bridge']['ros__parameters']['end_min'] == 5.0
    bad = [(['--arg', 'auto_cameras=10'], 'has only 9 junctions that can hold a camera'),
           (['--arg', 'auto_cameras=0'], 'no cameras (a .sumocfg needs auto_cameras > 0'),
           (['--arg', 'auto_cameras=2', '--cameras', 'nope'],
            "--cameras: nope not among the scenario's cameras")]
    for extra, why in bad:
        code, out = dry_run(tmp_path, '--arg', f'scenario={user_scenario}', *extra, folder='bad')
        assert code == 2 and why in out, out
    missing = user_scenario.with_name('missing.sumocfg')
    missing.write_text(user_scenario.read_text().replace('grid3.rou.xml.gz', 'gone.rou.xml'))
    try:
        code, out = dry_run(tmp_path, '--arg', f'scenario={missing}', '--arg', 'auto_cameras=2',
                            folder='bad')
    finally:
        missing.unlink()
    assert code == 2 and 'route-files' in out and 'gone.rou.xml not found' in out, out
    code, out = dry_run(tmp_path, '--arg', f'scenario={one_road(tmp_path / "road")}',
                        '--arg', 'auto_cameras=1', folder='bad')
    assert code == 2 and 'no junction can hold a camera' in out, out
    assert not (tmp_path / 'bad').exists()  # nothing started, nothing written


def test_a_users_scenario_runs_through_the_whole_graph_and_its_folder_is_not_written(
        user_scenario, spawn, ros_env, tmp_path):
    before = tree(user_scenario.parent)
    run = tmp_path / 'run'
    proc, out = spawn(FLATBUSH + PATIENT + ['--arg', f'scenario={user_scenario}',
                                            '--arg', 'auto_cameras=3', '--arg', 'end_min=4.0',
                                            '--log-dir', str(run)], ros_env)
    assert proc.wait(timeout=300) == 0, out.text()
    text = out.text()
    assert 'lockstep timeouts 0' in text and 'done: 4 steps' in text, text
    assert tree(user_scenario.parent) == before  # not one file written, changed or added
    assert {'tripinfo.xml', 'sumo.log', 'e1_output.xml', 'edges.xml'} <= \
        {p.name for p in (run / 'sumo').iterdir()}
    assert '<interval' in (run / 'sumo/e1_output.xml').read_text()  # the detectors counted
    trace = dict(np.load(run / 'trace.npz'))
    assert len(trace['steps']) == 4
    assert len([k for k in trace if k.startswith('orientation_')]) == 3


def test_grouped_controllers_give_the_trace_of_one_process_per_camera(spawn, ros_env,
                                                                      tmp_path):
    """Two groups of 4 on the single-threaded executor and one group of 6 on the
    EventsExecutor (the default)."""
    common = PATIENT + ['--arg', 'begin_min=420.0', '--arg', 'end_min=432.0', '--arg', 'seed=3',
                        '--arg', 'warmup_steps=4']
    traces = {}
    for how, extra in (('separate', []),
                       ('grouped', ['--group', 'controller:4', '--group-executor', 'single']),
                       ('events', ['--group', 'controller'])):
        proc, out = spawn(FLATBUSH + common + extra + ['--log-dir', str(tmp_path / how)],
                          ros_env)
        assert proc.wait(timeout=300) == 0, out.text()
        text = out.text()
        assert 'lockstep timeouts 0' in text and 'peer_timeout_s' not in text, text
        traces[how] = dict(np.load(tmp_path / how / 'trace.npz'))
        assert len(traces[how]['steps']) == 12
    logs = {p.stem for p in (tmp_path / 'grouped/logs').iterdir()}
    assert {'controller_group_1', 'controller_group_2'} <= logs
    assert not any(n.startswith('controller_') and 'group' not in n for n in logs)
    assert trace_differences(traces['separate'], traces['grouped']) == []
    assert trace_differences(traces['separate'], traces['events']) == []
    assert 'executor: events' in (tmp_path / 'events/params/controller_group.members.yaml') \
        .read_text()
    orient = np.array([traces['grouped'][f'orientation_{c}'] for c in '123456'])
    assert len({tuple(col) for col in orient.T[4:]}) > 1  # PiCOL moved the cameras
    members = json.dumps(sorted((tmp_path / 'grouped/params').glob('*.members.yaml'),
                                key=str), default=str)
    assert 'controller_group_1.members.yaml' in members


def test_a_day_of_a_scenario_repeats_its_routes_under_the_daily_profile(tmp_path):
    from ttcx_sim_bridge.demand import HOURLY_PROFILE
    from ttcx_sim_bridge.scenario_days import day_routes, route_span
    routes = tmp_path / 'hour.rou.xml'
    routes.write_text('<routes>\n  <vType id="car"/>\n' + ''.join(
        f'  <vehicle id="v{i}" type="car" depart="{i * 1.8:.1f}"><route edges="a b"/>'
        f'<stop lane="a_0" until="{i * 1.8 + 60:.1f}"/></vehicle>\n' for i in range(2000))
        + '</routes>\n')
    span = route_span([routes])
    assert (span.begin_s, span.movers, span.span_s, span.covers_day) == (0.0, 2000, 3600.0, False)
    out = tmp_path / 'day.rou.xml'
    info = day_routes([routes], seed=4, out=out)
    assert info['copies'] == 24
    root = ET.parse(out).getroot()
    assert [el.tag for el in root][:1] == ['vType']  # definitions once, first
    vehicles = [el for el in root if el.tag == 'vehicle']
    departs = [float(v.get('depart')) for v in vehicles]
    assert departs == sorted(departs) and 0 <= departs[0] and departs[-1] < 86400
    assert len({v.get('id') for v in vehicles}) == len(vehicles) == info['day_movers']
    per_hour = np.bincount((np.array(departs) // 3600).astype(int), minlength=24)
    share = per_hour / 2000
    expected = np.minimum(1.0, np.array([np.mean(HOURLY_PROFILE[h:h + 1]) for h in range(24)]) *
                          info['day_factor'])
    assert np.all(np.abs(share - expected) < 0.12)  # thinned by the profile (interpolated)
    assert share[3] < 0.5 < share[8]  # night trough, morning peak
    first = next(v for v in vehicles if v.get('id').endswith('~5'))
    stop = first.find('stop')
    assert float(stop.get('until')) - float(first.get('depart')) == pytest.approx(60.0)
    assert day_routes([routes], seed=4, out=tmp_path / 'again.rou.xml') == info  # seeded
    assert (tmp_path / 'again.rou.xml').read_text() == out.read_text()


def test_a_users_scenario_keeps_its_own_routing_and_a_closure_still_diverts_it(
        user_scenario, tmp_path):
    """The twin sets no rerouting device and no teleport time of its own on a user's scenario
    (its routes are the user's; SUMO 1.28 crashed rerouting a public scenario's buses every
    minute); a closed link is still avoided by the vehicles already driving and by those that
    depart after it closed."""
    from ttcx_sim_bridge.sumo_import import load_scenario
    from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
    cfg = tmp_path / 'own.sumocfg'
    cfg.write_text(user_scenario.read_text().replace(
        '  <time>', '  <processing>\n    <time-to-teleport value="120"/>\n  </processing>\n'
        '  <time>').replace('value="grid3', f'value="{user_scenario.parent}/grid3').replace(
        'value="det.add.xml.gz"', f'value="{user_scenario.parent}/det.add.xml.gz"'))
    net, sumocfg, _ = load_scenario(str(cfg), auto_cameras=2)
    sim = SumoSim(net, SimConfig(sumocfg=sumocfg, begin_s=0.0, end_s=600.0,
                                 output_dir=str(tmp_path / 'out')))
    cmd = sim.command()
    assert not [o for o in cmd if o.startswith('--device.rerouting')]
    assert '--time-to-teleport' not in cmd and '--collision.action' in cmd
    sim.start()
    try:
        first = sim.advance()
        busiest = net.links[int(np.argmax(first.volumes))]
        sim.close_lanes(busiest.id)
        for _ in range(4):
            sim.advance()
        edge = busiest.sumo_edges[0]
        v = sim.sumo.vehicle
        through = [vid for vid in v.getIDList()
                   if edge in v.getRoute(vid)[v.getRouteIndex(vid) + 1:]]
        departed_after = sim.total_departed
    finally:
        sim.close()
    assert departed_after > 100  # vehicles kept departing on routes of their own
    assert through == [], through  # none of them still plans to use the closed link


def test_a_users_step_length_is_kept_and_one_that_does_not_divide_the_step_is_refused(
        user_scenario, tmp_path):
    from ttcx_sim_bridge.sumo_import import load_scenario, main
    from ttcx_sim_bridge.sumo_sim import SimConfig, SimError, SumoSim
    fine = tmp_path / 'half.sumocfg'
    fine.write_text(user_scenario.read_text().replace(
        '  <time>', '  <time>\n    <step-length value="0.5"/>').replace(
        'value="grid3', f'value="{user_scenario.parent}/grid3').replace(
        'value="det.add.xml.gz"', f'value="{user_scenario.parent}/det.add.xml.gz"'))
    net, sumocfg, _ = load_scenario(str(fine), auto_cameras=2)
    sim = SumoSim(net, SimConfig(sumocfg=sumocfg, begin_s=0.0, end_s=120.0,
                                 output_dir=str(tmp_path / 'out')))
    assert sim.config.sim_step_s == 0.5
    assert sim.command()[sim.command().index('--step-length') + 1] == '0.5'
    sim.start()
    try:
        m = sim.advance()
    finally:
        sim.close()
    assert m.entered.shape == (120, len(net.links)) and m.time_s == 60.0
    odd = tmp_path / 'odd.sumocfg'
    odd.write_text(fine.read_text().replace('value="0.5"', 'value="0.7"'))
    with pytest.raises(SimError, match='must be a whole number of SUMO steps'):
        SumoSim(net, SimConfig(sumocfg=str(odd), begin_s=0.0, end_s=120.0))
    assert main([str(odd), '--auto-cameras', '2']) == 2  # the launcher's question: refused
