"""DETR-style transformer layers used by ACT: positions are added to queries and keys, never to values.

Post-norm by default (``pre_norm=False``) as in the original ACT code. Shapes: B batch, S tokens,
T chunk steps, D model width. All tensors are batch-first.
"""

from __future__ import annotations

from torch import Tensor, nn


def _with_pos(x: Tensor, pos: Tensor | None) -> Tensor:
    return x if pos is None else x + pos


class FeedForward(nn.Module):
    def __init__(self, dim: int, hidden: int, dropout: float, activation: str):
        super().__init__()
        acts = {"relu": nn.ReLU, "gelu": nn.GELU}
        if activation not in acts:
            raise ValueError(f"feedforward_activation={activation!r}: expected one of {sorted(acts)}")
        self.net = nn.Sequential(
            nn.Linear(dim, hidden), acts[activation](), nn.Dropout(dropout), nn.Linear(hidden, dim)
        )

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class EncoderLayer(nn.Module):
    """Self-attention + feed-forward, each wrapped in residual + LayerNorm."""

    def __init__(self, dim: int, n_heads: int, ff_dim: int, dropout: float, activation: str, pre_norm: bool):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.ff = FeedForward(dim, ff_dim, dropout, activation)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.dropout1 = nn.Dropout(dropout)
        self.dropout2 = nn.Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(self, x: Tensor, pos: Tensor | None = None, key_padding_mask: Tensor | None = None) -> Tensor:
        # x, pos: (B, S, D); key_padding_mask: (B, S), True = ignore.
        h = self.norm1(x) if self.pre_norm else x
        q = k = _with_pos(h, pos)
        h = self.self_attn(q, k, h, key_padding_mask=key_padding_mask, need_weights=False)[0]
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
        self.self_attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.ff = FeedForward(dim, ff_dim, dropout, activation)
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.dropout1, self.dropout2, self.dropout3 = nn.Dropout(dropout), nn.Dropout(dropout), nn.Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(self, x: Tensor, memory: Tensor, query_pos: Tensor, memory_pos: Tensor | None) -> Tensor:
        # x, query_pos: (B, T, D); memory, memory_pos: (B, S, D).
        h = self.norm1(x) if self.pre_norm else x
        q = k = _with_pos(h, query_pos)
        x = x + self.dropout1(self.self_attn(q, k, h, need_weights=False)[0])
        if not self.pre_norm:
            x = self.norm1(x)
        h = self.norm2(x) if self.pre_norm else x
        h = self.cross_attn(_with_pos(h, query_pos), _with_pos(memory, memory_pos), memory, need_weights=False)[0]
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

    def forward(self, x: Tensor, pos: Tensor | None = None, key_padding_mask: Tensor | None = None) -> Tensor:
        for layer in self.layers:
            x = layer(x, pos=pos, key_padding_mask=key_padding_mask)
        return self.norm(x)


class Decoder(nn.Module):
    """A stack of decoder layers followed by LayerNorm (as in DETR / LeRobot ACT)."""

    def __init__(self, layers: list[DecoderLayer], dim: int):
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.norm = nn.LayerNorm(dim)

    def forward(self, x: Tensor, memory: Tensor, query_pos: Tensor, memory_pos: Tensor | None) -> Tensor:
        for layer in self.layers:
            x = layer(x, memory, query_pos, memory_pos)
        return self.norm(x)
