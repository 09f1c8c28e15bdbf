"""STGP building blocks: shapes, the paper's graph convolution, causality of the decoder."""

import math

import pytest
import torch

from ttcx_predictor.stgp import ConvAttention, GraphConv, normalized_adjacency, STGP

B, K, N, D = 2, 12, 4, 8
A = [[0, 1, 0, 0], [0, 0, 1, 1], [1, 0, 0, 0], [0, 0, 0, 0]]  # a tiny directed link graph


def test_normalized_adjacency_adds_self_loops_and_normalises_rows():
    a = normalized_adjacency(A)
    assert torch.allclose(a.sum(1), torch.ones(N))
    assert a[3, 3] == 1.0 and a[1, 1] == pytest.approx(1 / 3)
    with pytest.raises(ValueError, match='square'):
        normalized_adjacency([[0, 1]])


def test_graph_conv_is_sigma_of_adjacency_times_learned_s_times_h_w():
    torch.manual_seed(0)
    g = GraphConv(D, A)
    h = torch.randn(B, K, N, D)
    s = torch.softmax(h @ h.transpose(-1, -2) / math.sqrt(D), dim=-1)
    expected = torch.nn.functional.gelu((normalized_adjacency(A) * s) @ h @ g.weight.weight.T)
    assert torch.allclose(g(h), expected, atol=1e-6)
    # the propagation only follows the link graph: link 3 feeds nothing, so its row of
    # (D^-1 A~) (.) S has its self-loop alone
    assert ((normalized_adjacency(A) * s)[..., 3, :3] == 0).all()


def test_causal_conv_attention_never_looks_ahead():
    torch.manual_seed(0)
    att = ConvAttention(D, heads=2, kernel=3)
    x = torch.randn(B, K, N, D)
    y = x.clone()
    y[:, 7:] += 3.0
    out_x = att(x, x, x, causal=True)
    out_y = att(y, y, y, causal=True)
    assert torch.allclose(out_x[:, :7], out_y[:, :7], atol=1e-6)
    assert not torch.allclose(out_x[:, 7:], out_y[:, 7:])
    with pytest.raises(ValueError, match='divisible'):
        ConvAttention(6, heads=4)


def test_stgp_shapes_and_autoregressive_predict_matches_teacher_forcing_on_its_own_output():
    torch.manual_seed(0)
    m = STGP(A, horizon=K, d_model=D, heads=2, layers=1).eval()
    x = torch.randn(B, K, N, 2)
    xt, yt = torch.randn(B, K, 2), torch.randn(B, K, 2)
    y_in = torch.randn(B, K, N, 1)
    assert m(x, xt, y_in, yt).shape == (B, K, N)
    pred = m.predict(x, xt, yt)
    assert pred.shape == (B, K, N)
    # feeding the prediction back as the decoder input reproduces it (causal decoder)
    again = m(x, xt, torch.cat([x[:, -1:, :, :1], pred[:, :-1, :, None]], 1), yt)
    assert torch.allclose(pred, again, atol=1e-5)


def test_predict_encodes_once_and_gives_the_whole_forward_pass_per_step(monkeypatch):
    """The encoder's memory does not depend on the decoder input, so predict() runs it once."""
    torch.manual_seed(0)
    m = STGP(A, horizon=K, d_model=D, heads=2, layers=2).eval()
    x = torch.randn(B, K, N, 2)
    xt, yt = torch.randn(B, K, 2), torch.randn(B, K, 2)
    calls = []
    encode = m.encode
    monkeypatch.setattr(m, 'encode', lambda *a: calls.append(1) or encode(*a))
    eager = m.predict(x, xt, yt)
    assert len(calls) == 1
    # the same as running the whole teacher-forced forward pass for every step
    y_in, last = x[:, -1:, :, :1], x[:, -1:, :, :1]
    for s in range(K):
        full = m(x, xt, y_in, yt[:, :s + 1])
        y_in = torch.cat([last, full[..., None]], 1)
    assert torch.allclose(eager, full, atol=1e-5)


def test_the_observed_mask_is_an_input():
    torch.manual_seed(0)
    m = STGP(A, horizon=K, d_model=D, heads=2, layers=1).eval()
    x = torch.randn(B, K, N, 2)
    xt, yt = torch.randn(B, K, 2), torch.randn(B, K, 2)
    y_in = torch.randn(B, K, N, 1)
    x2 = x.clone()
    x2[..., 1] = 1 - x2[..., 1]
    assert not torch.allclose(m(x, xt, y_in, yt), m(x2, xt, y_in, yt))


def test_the_fast_paths_equal_the_textbook_operations():
    """The stacked-shift matmul is the causal Conv2d, the written-out softmax is softmax."""
    from ttcx_predictor.stgp import softmax_last
    torch.manual_seed(0)
    att = ConvAttention(D, heads=2, kernel=3)
    x = torch.randn(B, K, N, D)
    ref = att.q_conv(torch.nn.functional.pad(x.permute(0, 3, 1, 2), (0, 0, 2, 0)))
    assert torch.allclose(att._conv(att.q_conv, x), ref.permute(0, 2, 3, 1), atol=1e-5)
    s = torch.randn(3, 7, 12)
    s[..., 5:] = float('-inf')
    assert torch.allclose(softmax_last(s), torch.softmax(s, dim=-1), atol=1e-6)
    # the last position of the convolution from a window (the decoder step's path)
    window = torch.nn.functional.pad(x, (0, 0, 0, 0, 2, 0))[:, K - 1:K + 2]
    assert torch.allclose(att.conv_last(att.q_conv, window), ref.permute(0, 2, 3, 1)[:, -1:],
                          atol=1e-5)
    # the mask: a masked key changes nothing; the same key unmasked does
    y = x.clone()
    y[:, -1] += 3.0
    assert torch.allclose(att(x, x, x, causal=True)[:, :-1], att(y, y, y, causal=True)[:, :-1],
                          atol=1e-5)
    assert not torch.allclose(att(x, x, x)[:, :-1], att(y, y, y)[:, :-1], atol=1e-3)


def test_fast_inference_gives_the_same_forecast():
    torch.manual_seed(0)
    m = STGP(A, horizon=K, d_model=D, heads=2, layers=1).eval()
    x = torch.randn(1, K, N, 2)
    xt, yt = torch.randn(1, K, 2), torch.randn(1, K, 2)
    slow = m.predict(x, xt, yt)
    m.enable_fast_inference(batch=1)
    assert set(m._fast) == set(m.fast_keys(1)) and len(m._fast) == 2  # encoder, one step
    assert not any(k.startswith('_fast') for k in m.state_dict())
    assert torch.allclose(m.predict(x, xt, yt), slow, atol=1e-5)
    # the decoder step updates its state in place: nothing carries over between forecasts
    other = m.predict(torch.randn(1, K, N, 2), xt, yt)
    assert not torch.allclose(other, slow, atol=1e-3)
    assert torch.allclose(m.predict(x, xt, yt), slow, atol=1e-5)


def _median_faults(code: str, mode: str) -> float:
    """Run ``code`` in a fresh interpreter; it prints the page faults of each measured round,
    one per line. The median round: one round in which the heap grew once more (the machine
    busy, another allocation in between) does not decide the test."""
    import statistics
    import subprocess
    import sys
    out = subprocess.run([sys.executable, '-c', code, mode], check=True, capture_output=True,
                         text=True).stdout
    return statistics.median(float(v) for v in out.split())


def test_keeping_freed_memory_spares_the_page_faults_of_a_large_graph():
    """At 360 links each forward pass allocates intermediates of 6 MB ([12, 360, 360]);
    a block that glibc maps afresh faults in, page by page, on first touch. With
    ``keep_freed_memory`` the heap serves them again. Counted, not timed: page faults per
    forward pass, in fresh interpreters. The control maps every block of 1 MiB or more afresh
    (a fixed mmap threshold): glibc's default threshold moves with what the process freed
    before, so the default's count is not a fixed number (~15,900 a pass in most runs, once
    304 in a fresh-clone CI run) and is not what is compared."""
    code = """
import ctypes, ctypes.util, resource, sys, torch
from ttcx_predictor.forecaster import keep_freed_memory
from ttcx_predictor.stgp import STGP
if sys.argv[1] == 'keep':
    assert keep_freed_memory()
else:  # M_MMAP_THRESHOLD fixed at 1 MiB: every large block a new mapping
    assert ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6').mallopt(-3, 1 << 20)
torch.set_num_threads(1)
n = 360
adj = [[int(q == (p + 1) % n or q == (p * 7) % n) for q in range(n)] for p in range(n)]
m = STGP(adj).eval()
x, t, y = torch.randn(1, 12, n, 2), torch.randn(1, 12, 2), torch.randn(1, 12, n, 1)
with torch.no_grad():
    for _ in range(3):
        m(x, t, y, t)
    for _ in range(7):
        r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        m(x, t, y, t)
        print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
"""
    faults = {mode: _median_faults(code, mode) for mode in ('fresh', 'keep')}
    assert faults['fresh'] > 10 * max(faults['keep'], 100), faults


def test_training_blocks_larger_than_any_mmap_threshold_come_from_the_heap():
    """A training step's largest intermediates (66 MB at 207 links, batch 32) are above the
    largest mmap threshold glibc allows (32 MiB), so by default each is a new mapping that
    faults in page by page; ``keep_freed_memory(every_block=True)`` serves every block from
    the heap and keeps what is freed. Counted, not timed, in fresh interpreters: page faults
    while 48 MB blocks are allocated, written and freed, once the heap has grown to hold them."""
    code = """
import resource, sys, torch
from ttcx_predictor.forecaster import keep_freed_memory
if sys.argv[1] == 'every':
    assert keep_freed_memory(every_block=True)
def work():
    a = torch.ones(12 << 20)  # 48 MB
    b = a * 2.0
    return float(b[-1] + a[0])
for _ in range(8):  # the heap grows over the first rounds (measured here: steady from the fifth)
    work()
for _ in range(9):
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    work()
    print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
"""
    faults = {mode: _median_faults(code, mode) for mode in ('default', 'every')}
    # two 48 MB blocks are ~24,600 pages a round when mapped afresh. The median round: a fresh-
    # clone CI run once grew the heap by one more 48 MB block in a late round (12,288 faults
    # once in five, a mean of 2,458), which says nothing about the rounds after it.
    assert faults['default'] > 10_000 and faults['every'] < 1_000, faults


def test_both_directions_let_a_link_hear_the_links_that_feed_it():
    """A[p][q] = 1: p feeds q. Link 3 feeds nothing, so downstream-only it hears only itself;
    with both directions it also hears link 1, which feeds it."""
    torch.manual_seed(0)
    h = torch.randn(1, 1, N, D)
    for directions, hears_1 in ((1, False), (2, True)):
        g = GraphConv(D, A, directions=directions)
        h2 = h.clone()
        h2[..., 1, :] += 5.0
        changed = not torch.allclose(g(h)[..., 3, :], g(h2)[..., 3, :])
        # S = softmax over every link also changes with link 1, but only as a row scale of
        # link 3's own term; check the propagation itself through the (A (.) S) support
        support = ((g.a_norm_up if directions == 2 else g.a_norm) > 0)[3, 1].item()
        assert support == hears_1 and (changed or not hears_1)
    with pytest.raises(ValueError, match='directions'):
        GraphConv(D, A, directions=3)


def test_spatial_attention_mixes_every_link_and_the_options_round_trip_the_config():
    from ttcx_predictor.stgp import LinkAttention
    torch.manual_seed(0)
    att = LinkAttention(D, heads=2)
    x = torch.randn(B, K, N, D)
    y = x.clone()
    y[:, :, 0] += 3.0  # link 0: not adjacent to link 3 at all
    assert not torch.allclose(att(x)[:, :, 3], att(y)[:, :, 3])
    assert torch.allclose(att(x)[:, :5], att(torch.cat([x[:, :5], y[:, 5:]], 1))[:, :5])
    m = STGP(A, horizon=K, d_model=D, heads=2, layers=1, directions=2,
             spatial_attention=True).eval()
    assert m.config['directions'] == 2 and m.config['spatial_attention'] is True
    again = STGP(A, **m.config)
    again.load_state_dict(m.state_dict())
    x = torch.randn(1, K, N, 2)
    xt, yt = torch.randn(1, K, 2), torch.randn(1, K, 2)
    assert torch.allclose(again.eval().predict(x, xt, yt), m.predict(x, xt, yt))


def test_dropout_zeroes_p_of_the_elements_scales_the_rest_and_is_off_in_eval():
    from ttcx_predictor.stgp import Dropout
    torch.manual_seed(0)
    drop = Dropout(0.1)
    x = torch.full((200_000,), 2.0, requires_grad=True)
    y = drop(x)
    kept = y != 0
    assert abs(1 - kept.float().mean().item() - 0.1) < 0.005
    assert torch.allclose(y[kept], torch.tensor(2.0 / 0.9))
    y.sum().backward()  # the gradient flows through the kept elements only, scaled alike
    assert torch.equal(x.grad != 0, kept) and torch.allclose(x.grad[kept], torch.tensor(1 / 0.9))
    assert torch.equal(drop.eval()(x), x) and torch.equal(Dropout(0.0).train()(x), x)
    with pytest.raises(ValueError, match='dropout probability'):
        Dropout(1.0)
