"""DETR-style transformer layers used by ACT: positions are added to queries and keys, never to values.

Post-norm by default (``pre_norm=False``) as in the original ACT code. Shapes: B batch, S tokens,
T chunk steps, D model width, H heads. All tensors are batch-first.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from conceptact.policies.common.dropout import Dropout, dropout


def _with_pos(x: Tensor, pos: Tensor | None) -> Tensor:
    return x if pos is None else x + pos


class Attention(nn.Module):
    """Multi-head attention with ``nn.MultiheadAttention``'s parameters, names and initialisation (so
    checkpoints and LeRobot's weights load unchanged), computed batch-first without its layout copies and
    mask conversions: ``scaled_dot_product_attention`` where no dropout applies, else softmax attention with
    this project's fast CPU dropout on the weights (``common/dropout.py``).
    """

    def __init__(self, dim: int, n_heads: int, dropout: float):
        super().__init__()
        self.n_heads, self.dropout = n_heads, dropout
        self.in_proj_weight = nn.Parameter(torch.empty(3 * dim, dim))  # [W_q; W_k; W_v]
        self.in_proj_bias = nn.Parameter(torch.empty(3 * dim))
        self.out_proj = nn.Linear(dim, dim)
        nn.init.xavier_uniform_(self.in_proj_weight)  # after out_proj's init, in nn.MultiheadAttention's order
        nn.init.zeros_(self.in_proj_bias)
        nn.init.zeros_(self.out_proj.bias)

    def forward(self, query: Tensor, key: Tensor, value: Tensor, key_padding_mask: Tensor | None = None) -> Tensor:
        # query (B, T, D); key, value (B, S, D); key_padding_mask (B, S), True = ignore.
        B, T, D = query.shape
        w, b = self.in_proj_weight, self.in_proj_bias
        if query is key:  # self-attention with positions: one projection for both
            q, k = F.linear(query, w[: 2 * D], b[: 2 * D]).split(D, dim=-1)
        else:
            q, k = F.linear(query, w[:D], b[:D]), F.linear(key, w[D : 2 * D], b[D : 2 * D])
        v = F.linear(value, w[2 * D :], b[2 * D :])
        q, k, v = (t.unflatten(-1, (self.n_heads, -1)).transpose(1, 2) for t in (q, k, v))  # (B, H, ·, D/H)
        attend = None if key_padding_mask is None else ~key_padding_mask[:, None, None, :]  # (B, 1, 1, S)
        p = self.dropout if self.training else 0.0
        if p > 0.0 and q.device.type == "cpu":
            scores = (q * (1.0 / math.sqrt(q.shape[-1]))) @ k.transpose(-2, -1)  # (B, H, T, S)
            if attend is not None:
                scores = scores.masked_fill(~attend, float("-inf"))
            out = dropout(scores.softmax(dim=-1), p) @ v
        else:
            out = F.scaled_dot_product_attention(q, k, v, attn_mask=attend, dropout_p=p)
        return self.out_proj(out.transpose(1, 2).reshape(B, T, D))


class FeedForward(nn.Module):
    def __init__(self, dim: int, hidden: int, dropout: float, activation: str):
        super().__init__()
        acts = {"relu": nn.ReLU, "gelu": nn.GELU}
        if activation not in acts:
            raise ValueError(f"feedforward_activation={activation!r}: expected one of {sorted(acts)}")
        self.net = nn.Sequential(nn.Linear(dim, hidden), acts[activation](), Dropout(dropout), nn.Linear(hidden, dim))

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class EncoderLayer(nn.Module):
    """Self-attention + feed-forward, each wrapped in residual + LayerNorm."""

    def __init__(self, dim: int, n_heads: int, ff_dim: int, dropout: float, activation: str, pre_norm: bool):
        super().__init__()
        self.self_attn = Attention(dim, n_heads, dropout)
        self.ff = FeedForward(dim, ff_dim, dropout, activation)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.dropout1 = Dropout(dropout)
        self.dropout2 = Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(
        self, x: Tensor, pos: Tensor | None = None, key_padding_mask: Tensor | None = None, rows: int | None = None
    ) -> Tensor:
        # x, pos: (B, S, D); key_padding_mask: (B, S), True = ignore. ``rows``: compute only the first
        # ``rows`` tokens' outputs (B, rows, D), when only those are read (a VAE encoder's cls token): every
        # token is still attended to, the other rows skip the query projection, feed-forward and norms.
        h = self.norm1(x) if self.pre_norm else x
        k = _with_pos(h, pos)
        q = k if rows is None else k[:, :rows]
        x = x if rows is None else x[:, :rows]
        h = self.self_attn(q, k, h, key_padding_mask=key_padding_mask)
        x = x + self.dropout1(h)
        if not self.pre_norm:
            x = self.norm1(x)
        h = self.norm2(x) if self.pre_norm else x
        x = x + self.dropout2(self.ff(h))
        return x if self.pre_norm else self.norm2(x)


class DecoderLayer(nn.Module):
    """Self-attention over chunk queries, cross-attention to the encoder memory, feed-forward.

    ACT's decoder self-attention is not causal (the paper's "masked" wording notwithstanding): the original
    code and LeRobot attend over all T queries, which predict the chunk jointly.
    """

    def __init__(self, dim: int, n_heads: int, ff_dim: int, dropout: float, activation: str, pre_norm: bool):
        super().__init__()
        self.self_attn = Attention(dim, n_heads, dropout)
        self.cross_attn = Attention(dim, n_heads, dropout)
        self.ff = FeedForward(dim, ff_dim, dropout, activation)
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.dropout1, self.dropout2, self.dropout3 = Dropout(dropout), Dropout(dropout), Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(
        self, x: Tensor, memory: Tensor, query_pos: Tensor, memory_pos: Tensor | None, rows: int | None = None
    ) -> Tensor:
        # x, query_pos: (B, T, D); memory, memory_pos: (B, S, D). ``rows``: the first ``rows`` queries'
        # outputs only (B, rows, D); they still attend to all T queries.
        h = self.norm1(x) if self.pre_norm else x
        k = _with_pos(h, query_pos)
        q = k if rows is None else k[:, :rows]
        if rows is not None:
            x, query_pos = x[:, :rows], query_pos[:, :rows]
        x = x + self.dropout1(self.self_attn(q, k, h))
        if not self.pre_norm:
            x = self.norm1(x)
        h = self.norm2(x) if self.pre_norm else x
        h = self.cross_attn(_with_pos(h, query_pos), _with_pos(memory, memory_pos), memory)
        x = x + self.dropout2(h)
        if not self.pre_norm:
            x = self.norm2(x)
        h = self.norm3(x) if self.pre_norm else x
        x = x + self.dropout3(self.ff(h))
        return x if self.pre_norm else self.norm3(x)


class Encoder(nn.Module):
    """A stack of encoder layers; a final LayerNorm only in pre-norm mode (post-norm layers end normalised)."""

    def __init__(self, layers: list[nn.Module], dim: int, pre_norm: bool):
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.norm = nn.LayerNorm(dim) if pre_norm else nn.Identity()

    def forward(
        self, x: Tensor, pos: Tensor | None = None, key_padding_mask: Tensor | None = None, rows: int | None = None
    ) -> Tensor:
        """(B, S, D) → (B, S, D), or the first ``rows`` outputs (B, rows, D): earlier layers need every row."""
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x, pos=pos, key_padding_mask=key_padding_mask, rows=rows if i == last else None)
        return self.norm(x)


class Decoder(nn.Module):
    """A stack of decoder layers followed by LayerNorm (as in DETR / LeRobot ACT)."""

    def __init__(self, layers: list[DecoderLayer], dim: int):
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.norm = nn.LayerNorm(dim)

    def forward(
        self, x: Tensor, memory: Tensor, query_pos: Tensor, memory_pos: Tensor | None, rows: int | None = None
    ) -> Tensor:
        """(B, T, D) → (B, T, D), or the first ``rows`` queries' outputs (B, rows, D)."""
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x, memory, query_pos, memory_pos, rows=rows if i == last else None)
        return self.norm(x)
