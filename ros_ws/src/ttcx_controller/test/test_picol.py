"""PiCOL core: the update is the paper's formula, the losses see the other cameras, the policy
survives long runs, persists and resumes exactly; the oracle and regret are what they claim."""

import json

import numpy as np
import pytest

from ttcx_controller import persist
from ttcx_controller.baselines import camera_rng, make_policy, PolicyConfig
from ttcx_controller.picol import (Feedback, LinkLoss, LookAhead, make_loss, NetworkLoss,
                                   od_subgraph, PiCOL)
from ttcx_core.metrics import JointActions, regret, uncovered_share
from ttcx_core.network import coverage, load_network, orientation_masks


@pytest.fixture(scope='module')
def net():
    return load_network('flatbush')


def fb(net, volumes, others=(), step=0, tt=None):
    idx = net.link_index()
    mask = np.zeros(len(net.links), dtype=bool)
    for lid in others:
        mask[idx[lid]] = True
    v = np.zeros(len(net.links))
    for lid, x in volumes.items():
        v[idx[lid]] = x
    return Feedback(step, v, np.ones(len(net.links)) if tt is None else tt, mask)


def test_one_update_is_the_papers_correlated_exponential_weight_with_exploration(net):
    masks = orientation_masks(net, '1')  # 1-2/2-1 | 1-70/71-1 | 1-8 | 3-1
    pol = PiCOL(masks, NetworkLoss(), camera_rng(0, '1'), gamma=1.0, epsilon=0.3,
                warmup_steps=1)
    f = fb(net, {'1-2': 100, '2-1': 100, '1-8': 200, '3-1': 600})
    pol.decide(1, f)
    s = f.volumes
    loss = np.array([(s * ~m).sum() / s.sum() for m in masks])
    w = 0.25 * np.exp(-loss)
    expected = 0.7 * w / w.sum() + 0.3 / 4
    assert np.allclose(pol.probabilities, expected)
    assert pol.probabilities.argmax() == 3  # east to 3-1 carries the most


def test_the_loss_is_correlated_with_what_the_other_cameras_cover(net):
    masks = orientation_masks(net, '1')
    f_alone = fb(net, {'1-2': 300, '2-1': 300, '1-8': 100})
    f_covered = fb(net, {'1-2': 300, '2-1': 300, '1-8': 100}, others=['1-2', '2-1'])
    alone = uncovered_share(masks | f_alone.others, NetworkLoss().weights(f_alone))
    shared = uncovered_share(masks | f_covered.others, NetworkLoss().weights(f_covered))
    assert alone.argmin() == 0  # nobody watches 1-2/2-1: camera 1 should
    assert shared.argmin() == 2  # camera 2 already does: camera 1 takes 1-8
    assert coverage(net, {'2': 0, '1': 2}, exclude='1').sum() == 2


def test_warm_up_draws_uniformly_with_the_cameras_own_generator(net):
    masks = orientation_masks(net, '2')
    pol = make_policy('picol', PolicyConfig(4, warmup_steps=30), camera_rng(5, '2'), masks,
                      NetworkLoss())
    uni = make_policy('uniform', PolicyConfig(4), camera_rng(5, '2'))
    f = fb(net, {'1-2': 50})
    assert [pol.decide(t, f)[0] for t in range(30)] == [uni.decide(t)[0] for t in range(30)]
    assert pol.updates == 0


def test_a_long_run_neither_underflows_nor_loses_normalisation(net):
    masks = orientation_masks(net, '1')
    pol = PiCOL(masks, NetworkLoss(), camera_rng(1, '1'), gamma=1.0, epsilon=0.0,
                warmup_steps=1)
    f = fb(net, {'1-70': 1000, '71-1': 1000, '1-8': 1})
    for t in range(1, 5000):
        k, p = pol.decide(t, f)
    assert np.isfinite(pol.log_pi).sum() >= 1 and abs(p.sum() - 1) < 1e-12
    assert k == 1 and p[1] == pytest.approx(1.0)
    assert np.all(np.isfinite(pol.log_pi))  # log domain: no -inf even after 5000 steps


def test_forgetting_lets_a_policy_recover_when_traffic_moves(net):
    masks = orientation_masks(net, '1')
    east, south = fb(net, {'3-1': 900, '1-8': 10}), fb(net, {'3-1': 10, '1-8': 900})

    def after_switch(forget):
        pol = PiCOL(masks, NetworkLoss(), camera_rng(1, '1'), warmup_steps=1, forget=forget)
        for t in range(1, 400):
            pol.decide(t, east)
        for t in range(400, 430):
            pol.decide(t, south)
        return pol.probabilities[2]
    assert after_switch(0.0) < 1e-6  # the faithful policy is still stuck on the east
    assert after_switch(0.05) > 0.9


def test_link_loss_weighs_relative_change(net):
    loss = LinkLoss(floor=60.0)
    assert loss.weights(fb(net, {'2-1': 600})).sum() == 0  # no previous state yet
    w = loss.weights(fb(net, {'2-1': 0, '1-2': 600}))
    i = net.link_index()
    assert w[i['2-1']] == pytest.approx(1.0) and w[i['1-2']] == pytest.approx(10.0)


def test_route_loss_covers_the_origin_destination_subgraph(net):
    od = od_subgraph(net, '12', '8')
    links = {lk.id for lk, m in zip(net.links, od) if m}
    assert {'12-6', '6-4', '4-2', '2-1', '1-8', '4-3', '3-1'} <= links
    assert not links & {'1-70', '71-1', '9-2', '10-2', '2-10', '6-12', '1-2', '2-4'}
    with pytest.raises(ValueError, match='unknown node'):
        make_loss('route', net, '12', '99')


def test_joint_actions_oracle_and_regret(net):
    joint = JointActions(net)
    assert joint.size == 4 * 4 * 3 * 3 * 3 * 3
    rng = np.random.default_rng(0)
    w = rng.random((50, len(net.links))) * 100
    best = [joint.best(x) for x in w]
    covers = [coverage(net, b) for b in best]
    r = regret(joint, w, covers)
    assert r['regret'] <= 1e-9  # the per-step oracle beats any fixed joint action
    fixed = joint.masks[7]
    r_fixed = regret(joint, w, [fixed] * 50)
    assert r_fixed['regret'] >= 0
    assert r_fixed['normalized'] == pytest.approx(
        r_fixed['regret'] / np.sqrt(2 * 50 * joint.size * np.log(joint.size)))


def test_a_saved_policy_resumes_exactly(net, tmp_path):
    masks = orientation_masks(net, '3')
    meta = {'camera_id': '3', 'fingerprint': net.fingerprint(), 'policy': 'picol',
            'task': 'link', 'run_id': 'r1'}
    feeds = [fb(net, {'3-1': 100 + 37 * (t % 7), '4-3': 50 * (t % 3)}, step=t)
             for t in range(80)]

    def fresh():
        return PiCOL(masks, LinkLoss(), camera_rng(9, '3'), epsilon=0.3, warmup_steps=10)
    whole = fresh()
    ref = [whole.decide(t + 1, feeds[t])[0] for t in range(80)]
    first = fresh()
    got = [first.decide(t + 1, feeds[t])[0] for t in range(40)]
    assert persist.last_decision(tmp_path / 'p.json', meta) is None  # no file yet
    persist.save(tmp_path / 'p.json', meta, 41, first, {'orientation': got[-1],
                                                        'probabilities': [0.5, 0.5]})
    second = fresh()
    assert persist.load(tmp_path / 'p.json', meta, second) == (41, '')
    # what a controller killed before its command went out sends again for step 40
    assert persist.last_decision(tmp_path / 'p.json', meta)['orientation'] == got[-1]
    got += [second.decide(t + 1, feeds[t])[0] for t in range(40, 80)]
    assert got == ref
    # a policy folder that does not exist yet (the run folder's policies/) is made on the
    # first write
    deep = tmp_path / 'run' / 'policies' / 'policy_3.json'
    persist.save(deep, meta, 81, second)
    assert persist.load(deep, meta, fresh()) == (81, '')


def camera_1_policy(net, tmp_path):
    """A PiCOL of camera 1, its policy-file identity and a path for its file."""
    meta = {'camera_id': '1', 'fingerprint': 'abc', 'policy': 'picol', 'task': 'network',
            'run_id': ''}
    return PiCOL(orientation_masks(net, '1'), NetworkLoss(), camera_rng(0, '1')), meta, \
        tmp_path / 'p.json'


def test_bad_policy_files_are_refused_with_the_reason(net, tmp_path):
    pol, meta, p = camera_1_policy(net, tmp_path)
    assert persist.load(p, meta, pol) == (None, 'no policy file yet')
    p.write_text('{"format": "ttcx-policy/1", "step": 3')
    assert 'unreadable' in persist.load(p, meta, pol)[1]
    persist.save(p, meta, 5, pol)  # an odd step: the second slot; the first is still garbage
    assert persist.load(p, meta, pol) == (5, '')
    assert 'different camera_id' in persist.load(p, dict(meta, camera_id='2'), pol)[1]
    assert 'different run_id' in persist.load(p, dict(meta, run_id='x'), pol)[1]
    odd = persist.slots(p)[1]
    data = persist.read_record(odd)
    data['state']['log_pi'] = [0.0, 0.0]
    persist.write_record(odd, data)
    assert 'log_pi must be 4' in persist.load(p, meta, pol)[1]


def test_a_policy_write_cut_short_falls_back_to_the_other_slot(net, tmp_path):
    pol, meta, p = camera_1_policy(net, tmp_path)
    persist.save(p, meta, 7, pol, {'orientation': 1, 'probabilities': [0.5, 0.5]})
    persist.save(p, meta, 8, pol, {'orientation': 2, 'probabilities': [0.5, 0.5]})
    assert persist.load(p, meta, pol) == (8, '')
    assert persist.last_decision(p, meta)['orientation'] == 2
    even = persist.slots(p)[0]
    whole = even.read_bytes()
    even.write_bytes(whole[:len(whole) // 2])  # killed half-way through the write of step 8
    assert persist.load(p, meta, pol) == (7, '')
    assert persist.last_decision(p, meta)['orientation'] == 1
    # the same length overwritten only in part: a mix of two records parses, the checksum not
    torn = whole.replace(b'"orientation": 2', b'"orientation": 3')
    cut = torn.index(b'"orientation": 3') + 16  # the new bytes up to here, the old ones after
    even.write_bytes(torn[:cut] + whole[cut:])
    assert json.loads((torn[:cut] + whole[cut:]).partition(b'\n')[2])['last']['orientation'] == 3
    assert persist.load(p, meta, pol) == (7, '')
    for slot in persist.slots(p):
        slot.write_bytes(b'{}')
    assert 'unreadable' in persist.load(p, meta, pol)[1]


def seen(net, volumes, observed, step=0):
    """Feedback with an observation mask (the links in ``observed`` measured this step)."""
    f = fb(net, volumes, step=step)
    idx = net.link_index()
    mask = np.zeros(len(net.links), dtype=bool)
    for lid in observed:
        mask[idx[lid]] = True
    return Feedback(f.step, f.volumes, f.travel_times, f.others, observed=mask)


def test_lookahead_scores_the_expected_next_state_not_one_noisy_count(net):
    masks = orientation_masks(net, '1')  # 1-2/2-1 | 1-70/71-1 | 1-8 | 3-1
    pol = LookAhead(masks, NetworkLoss(), camera_rng(0, '1'), warmup_steps=1, smooth=0.25)
    i = net.link_index()
    pol.decide(1, seen(net, {'1-8': 400, '3-1': 400}, ['1-8', '3-1']))
    # one noisy minute on 1-8 (a burst of 1,200 veh/h) moves its expected volume a quarter
    pol.decide(2, seen(net, {'1-8': 1200, '3-1': 400}, ['1-8', '3-1']))
    assert pol.est[i['1-8']] == pytest.approx(600.0) and pol.est[i['3-1']] == 400.0
    # the update used the expected state: PiCOL on the same feedback sees the burst in full,
    # so the orientation watching 1-8 (index 2) leaves less uncovered there
    ref = PiCOL(masks, NetworkLoss(), camera_rng(0, '1'), warmup_steps=1)
    ref.decide(1, seen(net, {'1-8': 400, '3-1': 400}, ['1-8', '3-1']))
    ref.decide(2, seen(net, {'1-8': 1200, '3-1': 400}, ['1-8', '3-1']))
    assert pol.last_losses[2] == pytest.approx(0.4) and ref.last_losses[2] == pytest.approx(0.25)
    # a link not observed takes the forecast it was fused with
    pol.decide(3, seen(net, {'1-8': 1200, '3-1': 250}, ['1-8']))
    assert pol.est[i['3-1']] == 250.0 and pol.age[i['3-1']] == 1 and pol.age[i['1-8']] == 0


def test_lookahead_bonus_sends_a_camera_to_the_link_it_has_not_seen_for_longest(net):
    masks = orientation_masks(net, '1')
    f_seen = seen(net, {'1-8': 300, '3-1': 300}, ['1-8'])  # 3-1 only forecast, never seen

    def after(bonus):
        pol = LookAhead(masks, NetworkLoss(), camera_rng(0, '1'), gamma=20.0, warmup_steps=1,
                        bonus=bonus)
        for t in range(1, 30):
            pol.decide(t, f_seen)
        return pol.probabilities
    p0, p1 = after(0.0), after(1.0)
    assert p0[2] == pytest.approx(p0[3])  # same expected volume: no preference
    assert p1[3] > 0.99  # the stale link is worth looking at
    with pytest.raises(ValueError):
        LookAhead(masks, NetworkLoss(), camera_rng(0, '1'), bonus=-1.0)


def test_a_saved_lookahead_policy_resumes_exactly_and_bad_state_is_refused(net, tmp_path):
    masks = orientation_masks(net, '3')
    meta = {'camera_id': '3', 'fingerprint': net.fingerprint(), 'policy': 'lookahead',
            'task': 'network', 'run_id': 'r1'}
    feeds = [seen(net, {'3-1': 100 + 37 * (t % 7), '4-3': 50 * (t % 3)},
                  ['3-1'] if t % 3 else ['4-3'], step=t) for t in range(60)]

    def fresh():
        return make_policy('lookahead', PolicyConfig(len(masks), warmup_steps=5, bonus=0.5,
                                                     gamma=5.0), camera_rng(9, '3'), masks,
                           NetworkLoss())
    whole = fresh()
    ref = [whole.decide(t + 1, feeds[t])[0] for t in range(60)]
    first = fresh()
    got = [first.decide(t + 1, feeds[t])[0] for t in range(30)]
    persist.save(tmp_path / 'p.json', meta, 31, first)
    second = fresh()
    assert persist.load(tmp_path / 'p.json', meta, second) == (31, '')
    got += [second.decide(t + 1, feeds[t])[0] for t in range(30, 60)]
    assert got == ref
    odd = persist.slots(tmp_path / 'p.json')[1]  # step 31's slot
    data = persist.read_record(odd)
    data['state']['age'] = None
    persist.write_record(odd, data)
    assert 'both be given' in persist.load(tmp_path / 'p.json', meta, fresh())[1]


def test_the_smoothed_oracle_knows_the_expected_traffic_but_not_each_minute(net):
    from ttcx_core.metrics import network_metrics
    rng = np.random.default_rng(3)
    rate = rng.random(len(net.links)) * 600 + 60  # veh/h, steady
    steps = 60

    def trace(truth):
        n = len(net.links)
        out = {'truth': truth, 'observed': np.zeros((steps, n), dtype=bool),
               'fused': truth.copy(), 'steps': np.arange(steps), 'step_s': 60.0,
               'start_s': 0.0}
        out.update({f'orientation_{c.camera_id}': np.zeros(steps, dtype=int)
                    for c in net.cameras})
        return out
    steady = network_metrics(net, trace(np.tile(rate, (steps, 1))), 0)
    assert steady['oracle_smooth'] == pytest.approx(steady['oracle_bound'])  # no noise: equal
    assert steady['moves_per_hour'] == 0 and steady['settled_hours'] == 1.0  # never moved
    noisy = network_metrics(net, trace(rng.poisson(rate / 60, (steps, len(rate))) * 60.0), 0)
    assert noisy['oracle_smooth'] < noisy['oracle_bound']  # minute noise only the oracle sees
