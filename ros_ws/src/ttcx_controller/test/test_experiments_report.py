"""The experiments' graph-against-in-process comparison, the link report's two averagings and
the route report's legs before and after a closure is seen, on hand-made traces (no episode
runs)."""

import json

import numpy as np

from ttcx_controller.episode import EpisodeSpec, incidents_arg
from ttcx_controller.experiments.report import report_link, report_route
from ttcx_controller.experiments.routes import route_metrics
from ttcx_controller.experiments.run import compare_traces, comparison_text, graph_comparisons
from ttcx_core.network import load_network


def _trace(steps=10, links=3):
    return {'steps': np.arange(steps), 'start_s': np.float64(0.0), 'step_s': np.float64(60.0),
            'fused': np.ones((steps, links)), 'orientation_1': np.zeros(steps, dtype=int),
            'link_ids': np.array([f'l{j}' for j in range(links)])}


def test_equal_traces_compare_equal_and_say_so():
    c = compare_traces(_trace(), _trace())
    assert c == {'equal': True, 'steps': 10, 'differs': [], 'first_step': None,
                 'first_array': None}
    assert comparison_text(c) == 'trace equal: yes, 10 steps'


def test_the_first_differing_step_and_array_are_found():
    a, b = _trace(), _trace()
    b['fused'][7, 2] += 1e-3  # a float difference beyond 1e-9
    b['orientation_1'][4] = 2
    b['fused'][6, 0] = np.nan
    c = compare_traces(a, b)
    assert not c['equal'] and c['steps'] == 10
    assert c['differs'] == ['fused', 'orientation_1']
    assert (c['first_step'], c['first_array']) == (4, 'orientation_1')
    assert comparison_text(c).startswith('trace equal: no, 10 steps, first differing step 4 '
                                         '(orientation_1)')
    b = _trace()
    b['fused'] = b['fused'][:9]  # a shorter run: a shape, not a step
    b['extra'] = np.zeros(1)
    c = compare_traces(a, b)
    assert c['first_step'] is None and c['differs'] == ['extra', 'fused (shape (10, 3) vs '
                                                        '(9, 3))']


def test_graph_comparisons_list_every_graph_run(tmp_path):
    f = tmp_path / 'runs' / 'seed003' / 'picol_3'
    f.mkdir(parents=True)
    (f / 'compare.json').write_text(json.dumps(compare_traces(_trace(), _trace())))
    assert graph_comparisons(tmp_path, [3, 4], ['picol_0', 'picol_3']) == [
        '- seed 3, picol_3: trace equal: yes, 10 steps']


def test_the_link_report_gives_both_averagings(tmp_path):
    """picol_3 better than predictor-only after the warm-up on every link, worse on link 0
    over the whole day (the warm-up steps count in the paper's averaging)."""
    net = load_network('flatbush')
    links = list(net.link_ids)
    n, warm = 12, 4
    truth = np.full((n, len(links)), 300.0)

    def trace(err_warm, err_after):
        fused = truth.copy()
        fused[:warm] += err_warm
        fused[warm:] += err_after
        return {'steps': np.arange(n), 'start_s': np.float64(0.0), 'step_s': np.float64(60.0),
                'link_ids': np.array(links), 'truth': truth, 'predicted': fused.copy(),
                'fused': fused, 'orientation_1': np.zeros(n, dtype=int)}

    picol3 = trace(np.where(np.arange(len(links)) == 0, 100.0, 0.0), 10.0)
    baseline = trace(0.0, 20.0)
    results = {0: {'picol_3': picol3, 'predictor_only': baseline},
               1: {'picol_3': picol3, 'predictor_only': baseline}}
    text = report_link(net, results, tmp_path, EpisodeSpec(warmup_steps=warm, end_min=12.0))
    assert '## Reconstruction, after the warm-up (ours)' in text
    assert "## Reconstruction, whole run, warm-up included (the paper's)" in text
    assert (f'PiCOL-3 reconstruction MAE below predictor-only, after the warm-up (ours): on '
            f'{len(links)} of {len(links)} links.') in text
    # link 0 over the whole day: (4 * 100 + 8 * 10) / 12 = 40 > (8 * 20) / 12 = 13.3
    assert (f"whole run, warm-up included (the paper's): on {len(links) - 1} of {len(links)} "
            f'links (not on {links[0]}).') in text
    assert f'| {links[0]} | 40.0 ± 0.0 | **13.3 ± 0.0** |' in text
    rows = (tmp_path / 'results.csv').read_text().splitlines()
    assert rows[0] == 'task,averaging,link,variant,mae,mae_std'
    assert f'reconstruction_mae,whole_day,{links[0]},picol_3,40.0,0.0' in rows
    assert (tmp_path / 'coverage_node1.png').is_file()


def _closed_at(step: int, scenario: str, link: str, steps: int = 14):
    """Free-flow travel times of ``scenario`` for ``steps`` minutes, ``link`` closed (inf) from
    ``step``: (net, link ids, the link's index, free-flow times, [steps, links] times)."""
    net = load_network(scenario)
    links = list(net.link_ids)
    free = np.array([lk.length_m / lk.speed_limit for lk in net.links])
    truth_tt = np.tile(free, (steps, 1))
    truth_tt[step:, links.index(link)] = np.inf
    return net, links, links.index(link), free, truth_tt


def test_the_route_report_tells_the_legs_planned_before_the_closure_was_seen(tmp_path):
    """2-1 (on the fastest 12 -> 8 route) closes at minute 5; picol's state shows it from step
    7 (a camera looks at it then), picol_0's at once, predictor-only's never. Legs planned on
    steps 5 and 6 go through the closed link: wrong, but no planner on that state could know."""
    net, links, j, free, truth_tt = _closed_at(5, 'flatbush', '2-1')
    n, closed = len(truth_tt), 5

    def trace(seen_from):
        fused_tt = truth_tt.copy()
        observed = np.zeros((n, len(links)), dtype=bool)
        if seen_from is None:
            fused_tt[:, j] = free[j]
        else:
            fused_tt[closed:seen_from, j] = free[j]
            observed[seen_from:, j] = True
        return {'steps': np.arange(n), 'start_s': np.float64(0.0), 'step_s': np.float64(60.0),
                'link_ids': np.array(links), 'truth_tt': truth_tt, 'fused_tt': fused_tt,
                'observed': observed}

    traces = {'picol': trace(7), 'picol_0': trace(closed), 'predictor_only': trace(None)}
    base = EpisodeSpec(end_min=n, incidents=incidents_arg(['2-1@5+60']), origin='12',
                       destination='8')
    departures = [3.0, 4.0, 5.0, 6.0]
    m = route_metrics(net, traces, base, departures)
    assert m['picol']['visible_lag'] == 2 and m['picol_0']['visible_lag'] == 0
    assert m['truth']['visible_lag'] == 0 and m['predictor_only']['visible_lag'] is None
    assert m['picol']['wrong_before_visible'] > 0 and m['picol']['wrong_after_visible'] == 0
    assert m['picol']['correct_after'] < 1.0 and m['picol']['correct_after_visible'] == 1.0
    assert m['picol_0']['correct_after'] == 1.0 and m['truth']['correct_after'] == 1.0
    # re-planned in the step the closure is seen (it was on the route before)
    assert m['picol']['replan_lag'] == 0
    text = report_route(net, {0: traces}, tmp_path, base, departures)
    assert '| picol | ' in text and '| picol_0 | 100.0 ± 0.0 % | 100.0 ± 0.0 % | 0.0 ± 0.0 ' \
        '(max 0) |' in text
    assert '| predictor_only | ' in text and '| n/a | never |' in text
    assert f"picol {m['picol']['wrong_before_visible']} / 0" in text
    assert (tmp_path / 'route.png').is_file()


def test_a_leg_with_no_route_on_the_true_state_is_not_counted_as_wrong():
    """flatbush_paper_route, 3-1 closed at minute 5: a vehicle sent down 4-3 on the state of
    minute 4 reaches node 3, whose only way out is 3-1, once minute 5's state is known. The truth
    has no route from there (it waits); picol's state shows the closed link as a long finite
    travel time, as a camera's fused state does, so it still names 3-1-8. Neither is a route to
    get right: such legs are counted apart, not as wrong."""
    net, links, j, free, truth_tt = _closed_at(5, 'flatbush_paper_route', '3-1')
    n, closed = len(truth_tt), 5
    fused_tt = truth_tt.copy()
    fused_tt[closed:, j] = net.links[j].length_m / 0.5  # a stopped queue, not infinite
    observed = np.zeros((n, len(links)), dtype=bool)
    observed[:, j] = True

    def trace(tt):
        return {'steps': np.arange(n), 'start_s': np.float64(0.0), 'step_s': np.float64(60.0),
                'link_ids': np.array(links), 'truth_tt': truth_tt, 'fused_tt': tt,
                'observed': observed}

    traces = {'picol': trace(fused_tt), 'predictor_only': trace(fused_tt)}
    base = EpisodeSpec(scenario='flatbush_paper_route', end_min=n,
                       incidents=incidents_arg(['3-1@5+60']), origin='12', destination='8')
    m = route_metrics(net, traces, base, [5.2])
    trip = m['truth']['trips'][0]
    assert [leg.node for leg in trip.legs][:4] == ['12', '6', '4', '3'], trip.table()
    assert m['truth']['no_route_legs'] >= 1 and m['picol']['no_route_legs'] >= 1
    assert m['picol']['wrong_after_visible'] == 0 and m['picol']['correct_after'] == 1.0
