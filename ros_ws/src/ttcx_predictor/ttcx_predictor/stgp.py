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
        """:param h: [batch, steps, links, d_model] -> same shape.

        S = softmax(H Hᵀ/√d) is applied as exp(scores − max) with the row sum divided out after
        the propagation ([links, d] instead of [links, links] divisions; the same numbers)."""
        scores = h @ h.transpose(-1, -2) * (1.0 / math.sqrt(self.d_model))
        e = (scores - scores.amax(dim=-1, keepdim=True)).exp()
        inv = 1.0 / e.sum(dim=-1, keepdim=True)
        out = (self.a_norm * e) @ self.weight(h)
        if self.directions == 2:
            out = out + (self.a_norm_up * e) @ self.weight_up(h)
        return F.gelu(out * inv)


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
        w = conv.weight[..., 0].permute(0, 2, 1).reshape(conv.out_channels, -1)  # [d, k*d]
        return F.linear(stacked, w, conv.bias)

    def forward(self, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor,
                causal: bool = False) -> torch.Tensor:
        """:param q: [b, tq, n, d]; :param k, v: [b, tk, n, d]; :return: [b, tq, n, d]"""
        b, tq, n, d = q.shape
        tk = k.shape[1]

        def split(x, t):  # [b, t, n, d] -> [b, n, heads, t, d_k]
            return x.reshape(b, t, n, self.heads, self.d_k).permute(0, 2, 3, 1, 4)

        qh = split(self._conv(self.q_conv, q), tq).contiguous()
        kh = split(self._conv(self.k_conv, k), tk).contiguous()
        vh = split(self.v_proj(v), tk).contiguous()
        # plain attention: on these small CPU tensors it is several times faster than
        # scaled_dot_product_attention's masked path
        scores = (qh @ kh.transpose(-1, -2)) * (1.0 / math.sqrt(self.d_k))
        if causal:
            future = torch.ones(tq, tk, dtype=torch.bool, device=q.device).triu(1)
            scores = scores.masked_fill(future, float('-inf'))
        att = softmax_last(scores) @ vh
        return self.out(att.permute(0, 3, 1, 2, 4).reshape(b, tq, n, d))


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
        self.drop = nn.Dropout(dropout)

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
        self.drop = nn.Dropout(dropout)

    def forward(self, y, memory):
        """:param y: [b, ty, n, d] decoder input; :param memory: [b, tx, n, d] -> [b, ty, n, d]"""
        y = self.norms[0](y + self.drop(self.self_att(y, y, y, causal=True)))
        y = self.norms[1](y + self.drop(self.cross_att(y, memory, memory)))
        y = self.norms[2](y + self.drop(self.gcn(y)))
        if self.link_att is not None:
            y = self.link_norm(y + self.drop(self.link_att(y)))
        return self.norms[3](y + self.drop(self.ff(y)))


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
        """Trace and freeze the encoder once and the decoder for every length ``predict()`` uses
        (TorchScript removes the Python overhead that dominates at batch 1). Inference only:
        call after the weights are final; the traced copies are not part of the state dict.
        (torch 2.13 marks TorchScript deprecated in favour of torch.compile, which needs a
        compiler toolchain at run time; the deprecation warnings are silenced here.)"""
        import warnings
        self.eval()
        n, k = self.n_links, self.horizon
        x = torch.zeros(batch, k, n, self.config['in_features'])
        xt = torch.zeros(batch, k, 2)
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter('ignore')
            enc = _Encoder(self).eval()
            self._fast[('encode', batch)] = torch.jit.freeze(torch.jit.trace(enc, (x, xt)))
            memory = enc(x, xt)
            dec = _Decoder(self).eval()
            for length in range(1, k + 1):
                example = (memory, torch.zeros(batch, length, n, 1), torch.zeros(batch, length, 2))
                self._fast[('decode', batch, length)] = torch.jit.freeze(
                    torch.jit.trace(dec, example))
        return self

    def fast_keys(self, batch: int = 1):
        """The keys of ``_fast`` that ``enable_fast_inference(batch)`` fills, in order."""
        return [('encode', batch)] + [('decode', batch, n) for n in range(1, self.horizon + 1)]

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
        last = x[:, -1:, :, :1]  # the latest (fused) value starts the decoder
        y_in = last
        out = None
        # the encoder's memory does not depend on the decoder input: computed once
        memory = self._fast.get(('encode', b), self.encode)(x, x_time)
        for s in range(steps):
            dec = self._fast.get(('decode', b, s + 1), self.decode)
            out = dec(memory, y_in, y_time[:, :s + 1])
            vol = out[..., 0] if self.speed_head is not None else out
            y_in = torch.cat([last, vol[..., None]], dim=1)[:, :s + 2]
        return out


class _Encoder(nn.Module):
    """``STGP.encode`` as a module, for tracing."""

    def __init__(self, model: STGP):
        super().__init__()
        self.m = model

    def forward(self, x, x_time):
        return self.m.encode(x, x_time)


class _Decoder(nn.Module):
    """``STGP.decode`` as a module, for tracing."""

    def __init__(self, model: STGP):
        super().__init__()
        self.m = model

    def forward(self, memory, y_in, y_time):
        return self.m.decode(memory, y_in, y_time)
