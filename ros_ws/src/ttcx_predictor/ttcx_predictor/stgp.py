"""STGP: the Spatial-Temporal Graph Predictor of the TTC-X paper, in plain torch (no rclpy, no
torch_sparse / PyG).

An encoder-decoder transformer over K past steps of every link's state -> K future steps, whose
layers combine

- a graph convolution kernel on the **link** adjacency (link (i, j) feeds (j, k)) with a learned
  spatial weight matrix (paper Eq. "SA matrix")::

      S = softmax(H H^T / sqrt(d_model))                       # [links, links], per step
      GCN(H) = sigma(((D~^-1 A~) (.) S) H W),   A~ = A + I

- multi-head attention over time whose query and key projections are 2D convolutions (local
  temporal trend), the value a linear projection (paper Eq. "conv2d multi-head"); the decoder
  has masked self-attention and cross-attention to the encoder.

Inputs are fused partial observations, so the observed mask is an input feature too: the model
learns to impute. Tensor layout everywhere: ``[batch, steps, links, features]``.
"""

import math
from typing import Optional, Sequence

import torch
from torch import nn
import torch.nn.functional as F


def softmax_last(x: torch.Tensor) -> torch.Tensor:
    """Softmax over the last dimension, written out: on CPU torch's softmax over short rows
    (12 steps, 19 links) is ~4x slower than these vectorised element-wise ops."""
    e = (x - x.amax(dim=-1, keepdim=True)).exp()
    return e / e.sum(dim=-1, keepdim=True)


def normalized_adjacency(adjacency: Sequence[Sequence[float]]) -> torch.Tensor:
    """D~^-1 A~ with A~ = A + I (row-normalised, so a directed graph needs no symmetric D)."""
    a = torch.as_tensor(adjacency, dtype=torch.float32)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f'adjacency must be square, got {tuple(a.shape)}')
    a = a + torch.eye(a.shape[0])
    return a / a.sum(dim=1, keepdim=True)


class GraphConv(nn.Module):
    """Graph convolution with the learned spatial weight matrix S (one layer).

    :param d_model: feature size of H
    :param adjacency: [links, links] 0/1 link adjacency A (without self-loops): A[p][q] = 1 when
        p feeds q, so row p aggregates the links p feeds (downstream)
    :param directions: 1 = the paper's σ(((D̃⁻¹Ã) ⊙ S) H W); 2 = also the upstream graph Aᵀ
        with its own weights, σ(((D̃⁻¹Ã) ⊙ S) H W + ((D̃⁻¹Ãᵀ) ⊙ S) H W'): traffic arriving next
        comes from the links that feed p
    """

    def __init__(self, d_model: int, adjacency, directions: int = 1):
        super().__init__()
        if directions not in (1, 2):
            raise ValueError(f'directions must be 1 or 2, got {directions}')
        self.register_buffer('a_norm', normalized_adjacency(adjacency))
        self.weight = nn.Linear(d_model, d_model, bias=False)
        self.directions = directions
        if directions == 2:
            a_t = [list(r) for r in zip(*adjacency)]
            self.register_buffer('a_norm_up', normalized_adjacency(a_t))
            self.weight_up = nn.Linear(d_model, d_model, bias=False)
        self.d_model = d_model
        self.reset_parameters()

    def reset_parameters(self):
        nn.init.xavier_uniform_(self.weight.weight)
        if self.directions == 2:
            nn.init.xavier_uniform_(self.weight_up.weight)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        """:param h: [batch, steps, links, d_model] -> same shape (torch's fused softmax; the
        1/√d scale on H, [links, d] multiplications instead of [links, links])."""
        s = torch.softmax((h * (1.0 / math.sqrt(self.d_model))) @ h.transpose(-1, -2), dim=-1)
        out = (self.a_norm * s) @ self.weight(h)
        if self.directions == 2:
            out = out + (self.a_norm_up * s) @ self.weight_up(h)
        return F.gelu(out)


class LinkAttention(nn.Module):
    """Multi-head self-attention over the links of each step (the paper's "global attention"
    across road segments, for long-range spatial dependencies): every link attends to every
    link; Q, K, V linear. :param d_model, heads: as the temporal attention."""

    def __init__(self, d_model: int, heads: int):
        super().__init__()
        self.heads, self.d_k = heads, d_model // heads
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.out = nn.Linear(d_model, d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """:param x: [b, t, n, d] -> same."""
        b, t, n, d = x.shape
        q, k, v = self.qkv(x).reshape(b, t, n, 3, self.heads, self.d_k).permute(
            3, 0, 1, 4, 2, 5)  # each [b, t, heads, n, d_k]
        att = softmax_last((q @ k.transpose(-1, -2)) * (1.0 / math.sqrt(self.d_k))) @ v
        return self.out(att.permute(0, 1, 3, 2, 4).reshape(b, t, n, d))


class ConvAttention(nn.Module):
    """Multi-head attention over time with 2D-convolution Q and K projections.

    The convolutions run over (time, link) with a (kernel, 1) kernel, so each query/key sees a
    local window of ``kernel`` steps of its own link; attention is per link over time.
    Causal convolutions (left padding) keep the decoder's masked self-attention causal.

    :param d_model: model size; :param heads: h; :param kernel: temporal kernel length
    """

    def __init__(self, d_model: int, heads: int, kernel: int = 3):
        super().__init__()
        if d_model % heads:
            raise ValueError(f'd_model {d_model} must be divisible by heads {heads}')
        self.heads, self.d_k, self.kernel = heads, d_model // heads, kernel
        self.q_conv = nn.Conv2d(d_model, d_model, (kernel, 1))
        self.k_conv = nn.Conv2d(d_model, d_model, (kernel, 1))
        self.v_proj = nn.Linear(d_model, d_model)
        self.out = nn.Linear(d_model, d_model)

    def _conv(self, conv: nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
        """The causal (kernel, 1) convolution over time, as one matmul on stacked time shifts
        (the same weights as ``conv``; much faster than CPU conv2d on these small tensors).

        :param x: [b, t, n, d] -> [b, t, n, d]
        """
        k, t = self.kernel, x.shape[1]
        xp = F.pad(x, (0, 0, 0, 0, k - 1, 0))  # zeros before the first step
        stacked = torch.cat([xp[:, j:j + t] for j in range(k)], dim=-1)  # [b, t, n, k*d]
        return F.linear(stacked, self._stacked_weight(conv), conv.bias)

    def conv_last(self, conv: nn.Conv2d, window: torch.Tensor) -> torch.Tensor:
        """``_conv`` at the last position only. :param window: [b, kernel, n, d], the positions
        s - kernel + 1 .. s (zeros before the first step) -> [b, 1, n, d]"""
        return self.window_linear(window, self._stacked_weight(conv), conv.bias)

    def window_linear(self, window: torch.Tensor, weight: torch.Tensor,
                      bias: torch.Tensor) -> torch.Tensor:
        """[b, kernel, n, d] -> [b, 1, n, out]: the window's positions side by side times
        ``weight`` ([out, kernel * d], one or more ``_stacked_weight``s stacked)."""
        b, k, n, d = window.shape
        stacked = window.permute(0, 2, 1, 3).reshape(b, 1, n, k * d)
        return F.linear(stacked, weight, bias)

    @staticmethod
    def _stacked_weight(conv: nn.Conv2d) -> torch.Tensor:
        """``conv``'s (kernel, 1) weights as one [d, kernel * d] matrix for the stacked shifts."""
        return conv.weight[..., 0].permute(0, 2, 1).reshape(conv.out_channels, -1)

    def split_heads(self, x: torch.Tensor) -> torch.Tensor:
        """[b, t, n, d] -> [b, n, heads, t, d_k]"""
        b, t, n, _ = x.shape
        return x.reshape(b, t, n, self.heads, self.d_k).permute(0, 2, 3, 1, 4)

    def attend(self, qh: torch.Tensor, kh: torch.Tensor, vh: torch.Tensor,
               masked: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Attention on split heads (``split_heads``); ``masked`` [tq, tk] or [tk] bool: keys
        left out. -> [b, tq, n, d]. Plain attention: on these small CPU tensors it is several
        times faster than scaled_dot_product_attention; the scale on the queries, the mask
        added (-inf), the softmax's division after the values ([.., d_k] instead of [.., tk])."""
        scores = (qh * (1.0 / math.sqrt(self.d_k))) @ kh.transpose(-1, -2)
        if masked is not None:
            scores = scores + torch.zeros(masked.shape, dtype=scores.dtype,
                                          device=scores.device).masked_fill(masked,
                                                                            float('-inf'))
        e = (scores - scores.amax(dim=-1, keepdim=True)).exp()
        att = (e @ vh) / e.sum(dim=-1, keepdim=True)  # [b, n, heads, tq, d_k]
        b, n, _, tq, _ = att.shape
        return self.out(att.permute(0, 3, 1, 2, 4).reshape(b, tq, n, self.heads * self.d_k))

    def forward(self, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor,
                causal: bool = False) -> torch.Tensor:
        """:param q: [b, tq, n, d]; :param k, v: [b, tk, n, d]; :return: [b, tq, n, d]"""
        tq, tk = q.shape[1], k.shape[1]
        qh = self.split_heads(self._conv(self.q_conv, q)).contiguous()
        kh = self.split_heads(self._conv(self.k_conv, k)).contiguous()
        vh = self.split_heads(self.v_proj(v)).contiguous()
        future = torch.ones(tq, tk, dtype=torch.bool, device=q.device).triu(1) if causal \
            else None
        return self.attend(qh, kh, vh, future)


class Dropout(nn.Module):
    """Inverted dropout, as ``nn.Dropout``: in training each element is zeroed with probability
    p and the rest scaled by 1 / (1 - p); in eval the identity. The mask comes from
    ``torch.rand`` (elements with a uniform draw below p are dropped) instead of
    ``bernoulli_``, which on this CPU takes 1.8x as long per element (docs/testing.md); the
    same distribution, another random stream."""

    def __init__(self, p: float):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f'dropout probability must be in [0, 1), got {p}')
        self.p = float(p)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        return torch.where(torch.rand_like(x) >= self.p, x * (1.0 / (1.0 - self.p)), 0.0)


def feed_forward(d_model: int) -> nn.Sequential:
    """The position-wise feed-forward block of a transformer layer (width 2 d_model)."""
    return nn.Sequential(nn.Linear(d_model, 2 * d_model), nn.GELU(),
                         nn.Linear(2 * d_model, d_model))


class EncoderLayer(nn.Module):
    def __init__(self, d_model, heads, adjacency, kernel, dropout, directions=1,
                 spatial_attention=False):
        super().__init__()
        self.att = ConvAttention(d_model, heads, kernel)
        self.gcn = GraphConv(d_model, adjacency, directions)
        self.link_att = LinkAttention(d_model, heads) if spatial_attention else None
        self.ff = feed_forward(d_model)
        self.norms = nn.ModuleList(nn.LayerNorm(d_model) for _ in range(3))
        self.link_norm = nn.LayerNorm(d_model) if spatial_attention else None
        self.drop = Dropout(dropout)

    def forward(self, x):
        """:param x: [b, t, n, d] -> same."""
        x = self.norms[0](x + self.drop(self.att(x, x, x)))
        x = self.norms[1](x + self.drop(self.gcn(x)))
        if self.link_att is not None:
            x = self.link_norm(x + self.drop(self.link_att(x)))
        return self.norms[2](x + self.drop(self.ff(x)))


class DecoderLayer(nn.Module):
    def __init__(self, d_model, heads, adjacency, kernel, dropout, directions=1,
                 spatial_attention=False):
        super().__init__()
        self.self_att = ConvAttention(d_model, heads, kernel)
        self.cross_att = ConvAttention(d_model, heads, kernel)
        self.gcn = GraphConv(d_model, adjacency, directions)
        self.link_att = LinkAttention(d_model, heads) if spatial_attention else None
        self.ff = feed_forward(d_model)
        self.norms = nn.ModuleList(nn.LayerNorm(d_model) for _ in range(4))
        self.link_norm = nn.LayerNorm(d_model) if spatial_attention else None
        self.drop = Dropout(dropout)

    def forward(self, y, memory):
        """:param y: [b, ty, n, d] decoder input; :param memory: [b, tx, n, d] -> [b, ty, n, d]"""
        y = self.norms[0](y + self.drop(self.self_att(y, y, y, causal=True)))
        y = self.norms[1](y + self.drop(self.cross_att(y, memory, memory)))
        y = self.norms[2](y + self.drop(self.gcn(y)))
        if self.link_att is not None:
            y = self.link_norm(y + self.drop(self.link_att(y)))
        return self.norms[3](y + self.drop(self.ff(y)))

    def step(self, y: torch.Tensor, mem_k: torch.Tensor, mem_v: torch.Tensor,
             k_cache: torch.Tensor, v_cache: torch.Tensor, win_self: torch.Tensor,
             win_cross: torch.Tensor, pos: torch.Tensor, future: torch.Tensor) -> torch.Tensor:
        """``forward`` at one new position s, given what the earlier positions left (inference,
        no dropout): the self-attention's keys and values of positions < s and the last
        kernel - 1 inputs of the two attentions' query/key convolutions. The four caches are
        updated in place (nothing is copied but the new position).

        :param y: [b, 1, n, d] the layer's input at s; :param mem_k, mem_v: the cross-attention's
            keys and values of the encoder memory, split ([b, n, heads, tk, d_k])
        :param k_cache, v_cache: [b, n, heads, K, d_k] keys/values by position (s and later
            not yet written); :param win_self, win_cross: [b, kernel - 1, n, d] the
            self-attention's input and the cross-attention's query input before s (zeros before
            the first step, as the causal convolutions pad)
        :param pos: [1] long, s; :param future: [K] bool, positions after s
        :return: the layer's output [b, 1, n, d]
        """
        sa, ca = self.self_att, self.cross_att
        win = torch.cat([win_self, y], 1)
        d = sa.v_proj.out_features
        qk = sa.window_linear(win, torch.cat([sa._stacked_weight(sa.q_conv),
                                              sa._stacked_weight(sa.k_conv)]),
                              torch.cat([sa.q_conv.bias, sa.k_conv.bias]))
        k_cache.index_copy_(3, pos, sa.split_heads(qk[..., d:]))
        v_cache.index_copy_(3, pos, sa.split_heads(sa.v_proj(y)))
        win_self.copy_(win[:, 1:])
        y = self.norms[0](y + sa.attend(sa.split_heads(qk[..., :d]), k_cache, v_cache, future))
        win_c = torch.cat([win_cross, y], 1)
        win_cross.copy_(win_c[:, 1:])
        y = self.norms[1](y + ca.attend(ca.split_heads(ca.conv_last(ca.q_conv, win_c)),
                                        mem_k, mem_v))
        y = self.norms[2](y + self.gcn(y))
        if self.link_att is not None:
            y = self.link_norm(y + self.link_att(y))
        return self.norms[3](y + self.ff(y))


class STGP(nn.Module):
    """Spatial-Temporal Graph Predictor (TTC-X paper, Sec. "Spatial-Temporal Graph Predictor").

    :param adjacency: [links, links] link adjacency A (0/1, no self-loops)
    :param horizon: K, steps in and out (paper: 12 five-minute steps)
    :param d_model: model size (paper: 64); :param heads: attention heads (paper: 8)
    :param layers: encoder and decoder layers; :param kernel: temporal conv kernel of Q/K
    :param in_features: features per link and step: the normalised value and the observed mask
    :param directions: graph convolution over the downstream graph only (1, the paper's A) or
        both directions (2); :param spatial_attention: add multi-head attention over links
    :param speed_head: a second output head, link speeds (normalised), read from the same
        decoder state; the inputs then carry 4 features per link and step: volume, its mask,
        speed, its mask (a speed is known where a camera saw vehicles). ``forward`` and
        ``predict`` return [b, K, n, 2] (volume, speed) instead of [b, K, n]
    """

    CONFIG_KEYS = ('horizon', 'd_model', 'heads', 'layers', 'kernel', 'dropout', 'in_features',
                   'time_features', 'directions', 'spatial_attention', 'speed_head')

    def __init__(self, adjacency, horizon: int = 12, d_model: int = 64, heads: int = 8,
                 layers: int = 2, kernel: int = 3, dropout: float = 0.1, in_features: int = 2,
                 time_features: int = 2, directions: int = 1, spatial_attention: bool = False,
                 speed_head: bool = False):
        super().__init__()
        if speed_head and in_features != 4:
            raise ValueError(f'speed_head needs in_features 4 (volume, mask, speed, mask), got '
                             f'{in_features}')
        self.horizon = horizon
        self.n_links = len(adjacency)
        self.config = dict(horizon=horizon, d_model=d_model, heads=heads, layers=layers,
                           kernel=kernel, dropout=dropout, in_features=in_features,
                           time_features=time_features, directions=directions,
                           spatial_attention=bool(spatial_attention))
        if speed_head:  # only then in the configuration: older checkpoints are unchanged
            self.config['speed_head'] = True
        self.embed_x = nn.Linear(in_features + time_features, d_model)
        self.embed_y = nn.Linear(1 + time_features, d_model)
        self.link_embedding = nn.Parameter(torch.zeros(self.n_links, d_model))
        self.step_embedding = nn.Parameter(torch.zeros(2 * horizon, d_model))
        extra = (directions, spatial_attention)
        self.encoder = nn.ModuleList(EncoderLayer(d_model, heads, adjacency, kernel, dropout,
                                                  *extra) for _ in range(layers))
        self.decoder = nn.ModuleList(DecoderLayer(d_model, heads, adjacency, kernel, dropout,
                                                  *extra) for _ in range(layers))
        self.head = nn.Linear(d_model, 1)
        self.speed_head = nn.Linear(d_model, 1) if speed_head else None
        # ('encode', batch) and ('decode', batch, length) -> traced, frozen modules (inference)
        self._fast = {}
        self.reset_parameters()

    def enable_fast_inference(self, batch: int = 1):
        """Trace and freeze ``predict()``'s two parts, the encoder with the cross-attention's
        keys and values, and one decoder step (``decode_step``; static shapes, so one trace
        serves every step). TorchScript removes the Python overhead that dominates at batch 1.
        Inference only: call after the weights are final; the traced copies are not part of
        the state dict. (torch 2.13 marks TorchScript deprecated in favour of torch.compile,
        which needs a compiler toolchain at run time; the deprecation warnings are silenced.)"""
        import warnings
        self.eval()
        n, k = self.n_links, self.horizon
        x = torch.zeros(batch, k, n, self.config['in_features'])
        xt = torch.zeros(batch, k, 2)
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter('ignore')
            enc = _Encoder(self).eval()
            self._fast[('encode', batch)] = torch.jit.freeze(torch.jit.trace(enc, (x, xt)))
            mem_k, mem_v = enc(x, xt)
            example = (mem_k, mem_v) + self.empty_decoder_state(batch) + (
                torch.zeros(batch, 1, n, 1), torch.zeros(batch, 1, 2)) + self.position(0)
            self._fast[('step', batch)] = torch.jit.freeze(
                torch.jit.trace(_DecoderStep(self).eval(), example, check_trace=False))
        return self

    def fast_keys(self, batch: int = 1):
        """The keys of ``_fast`` that ``enable_fast_inference(batch)`` fills, in order."""
        return [('encode', batch), ('step', batch)]

    def reset_parameters(self):
        nn.init.normal_(self.link_embedding, std=0.02)
        nn.init.normal_(self.step_embedding, std=0.02)

    def forward(self, x: torch.Tensor, x_time: torch.Tensor, y_in: torch.Tensor,
                y_time: torch.Tensor) -> torch.Tensor:
        """Teacher-forced pass (training).

        :param x: [b, K, n, 2] past steps: normalised value (0 where unobserved) and mask
        :param x_time: [b, K, 2] time of day of each past step (sin, cos)
        :param y_in: [b, K, n, 1] decoder input: the last past value, then targets shifted by 1
        :param y_time: [b, K, 2] time of day of each future step
        :return: [b, K, n] normalised forecast; with the speed head [b, K, n, 2] (volume, speed)
        """
        return self.decode(self.encode(x, x_time), y_in, y_time)

    def encode(self, x: torch.Tensor, x_time: torch.Tensor) -> torch.Tensor:
        """The encoder: past steps -> memory [b, K, n, d_model] (``forward``'s arguments)."""
        k, n = x.shape[1], x.shape[2]
        xt = x_time[:, :, None, :].expand(-1, -1, n, -1)
        h = self.embed_x(torch.cat([x, xt], -1)) + self.link_embedding + \
            self.step_embedding[:k, None, :]
        for layer in self.encoder:
            h = layer(h)
        return h

    def decode(self, memory: torch.Tensor, y_in: torch.Tensor,
               y_time: torch.Tensor) -> torch.Tensor:
        """The decoder on the encoder's memory (``forward``'s y arguments and return value)."""
        k, n = memory.shape[1], memory.shape[2]
        yt = y_time[:, :, None, :].expand(-1, -1, n, -1)
        g = self.embed_y(torch.cat([y_in, yt], -1)) + self.link_embedding + \
            self.step_embedding[k:k + y_in.shape[1], None, :]
        for layer in self.decoder:
            g = layer(g, memory)
        if self.speed_head is not None:
            return torch.cat([self.head(g), self.speed_head(g)], -1)
        return self.head(g).squeeze(-1)

    def encode_for_decoding(self, x: torch.Tensor, x_time: torch.Tensor):
        """The encoder, then every decoder layer's cross-attention keys and values of its memory
        (they do not change while decoding). -> (keys, values), [layers, b, n, heads, K, d_k]"""
        memory = self.encode(x, x_time)
        ks, vs = [], []
        for layer in self.decoder:
            ca = layer.cross_att
            ks.append(ca.split_heads(ca._conv(ca.k_conv, memory)))
            vs.append(ca.split_heads(ca.v_proj(memory)))
        return torch.stack(ks), torch.stack(vs)

    def empty_decoder_state(self, batch: int):
        """The decoder's state before the first step: (keys, values, self windows, cross
        windows), stacked over layers (see ``DecoderLayer.step``)."""
        c, n = self.config, self.n_links
        heads, d = c['heads'], c['d_model']
        kv = torch.zeros(len(self.decoder), batch, n, heads, self.horizon, d // heads)
        win = torch.zeros(len(self.decoder), batch, c['kernel'] - 1, n, d)
        return kv, kv.clone(), win, win.clone()

    def position(self, s: int):
        """``decode_step``'s position arguments for step s: s as a [1] long tensor and a [K]
        mask of the later positions."""
        return torch.tensor([s]), torch.arange(self.horizon) > s

    def decode_step(self, mem_k, mem_v, k_cache, v_cache, win_self, win_cross,
                    y_new: torch.Tensor, yt_new: torch.Tensor, pos: torch.Tensor,
                    future: torch.Tensor) -> torch.Tensor:
        """The decoder's output at one new position s (``position(s)``) alone: the same as
        ``decode``'s at s on the inputs up to s (the decoder is causal), from the state the
        earlier steps left (``empty_decoder_state``), which it updates in place.
        :param y_new: [b, 1, n, 1] decoder input at s; :param yt_new: [b, 1, 2] its time of
        day. -> [b, 1, n], or [b, 1, n, 2] with the speed head"""
        n = y_new.shape[2]
        yt = yt_new[:, :, None, :].expand(-1, -1, n, -1)
        emb = self.step_embedding[self.horizon:2 * self.horizon].index_select(0, pos)
        g = self.embed_y(torch.cat([y_new, yt], -1)) + self.link_embedding + emb
        for i, layer in enumerate(self.decoder):
            g = layer.step(g, mem_k[i], mem_v[i], k_cache[i], v_cache[i], win_self[i],
                           win_cross[i], pos, future)
        if self.speed_head is not None:
            return torch.cat([self.head(g), self.speed_head(g)], -1)
        return self.head(g).squeeze(-1)

    @torch.no_grad()
    def predict(self, x: torch.Tensor, x_time: torch.Tensor, y_time: torch.Tensor,
                steps: Optional[int] = None) -> torch.Tensor:
        """Auto-regressive inference: each forecast step feeds the next.

        :param x: [b, K, n, 2]; :param x_time: [b, K, 2]; :param y_time: [b, K, 2]
        :return: [b, steps, n] normalised forecast ([b, steps, n, 2] with the speed head; only
            the volume is fed back to the decoder)
        """
        steps = steps or self.horizon
        b = x.shape[0]
        y = x[:, -1:, :, :1]  # the latest (fused) value starts the decoder
        # the encoder's memory does not depend on the decoder input: computed once; each step
        # then computes only its new position (the decoder is causal), from the earlier ones'
        mem_k, mem_v = self._fast.get(('encode', b), self.encode_for_decoding)(x, x_time)
        state = self.empty_decoder_state(b)
        step = self._fast.get(('step', b), self.decode_step)
        outs = []
        for s in range(steps):
            out = step(mem_k, mem_v, *state, y, y_time[:, s:s + 1], *self.position(s))
            outs.append(out)
            y = (out[..., :1] if self.speed_head is not None else out[..., None])
        return torch.cat(outs, dim=1)


class _Encoder(nn.Module):
    """``STGP.encode_for_decoding`` as a module, for tracing."""

    def __init__(self, model: STGP):
        super().__init__()
        self.m = model

    def forward(self, x, x_time):
        return self.m.encode_for_decoding(x, x_time)


class _DecoderStep(nn.Module):
    """``STGP.decode_step`` as a module, for tracing."""

    def __init__(self, model: STGP):
        super().__init__()
        self.m = model

    def forward(self, *args):
        return self.m.decode_step(*args)
