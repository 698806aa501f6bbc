"""ConceptACT-Transformer: ACT whose final encoder layer is a class-aware concept transformer (paper §3.2).

Everything else is ACT; diff this file against ``act/modeling_act.py`` to see the method.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from conceptact.policies.act.modeling_act import ACT, ACTOutput
from conceptact.policies.common.concept_policy import ConceptPolicy
from conceptact.policies.common.dropout import Dropout
from conceptact.policies.common.interventions import check_interventions, forced_attention
from conceptact.policies.common.transformer import Attention, Encoder, EncoderLayer, FeedForward
from conceptact.policies.conceptact.configuration_conceptact import ConceptACTConfig


class ConceptACTPolicy(ConceptPolicy):
    """ACT + λ·concept loss on the concept layer's mean-pooled attention. Concepts are used in training only."""

    config_class = ConceptACTConfig
    name = "conceptact"

    def _build_model(self) -> ConceptACT:
        return ConceptACT(self.config)

    def _concept_outputs(self, out: ACTOutput) -> tuple[list[Tensor], str]:
        # The pooled attention rows sum to 1. `paper` treats them as logits (softmax on top), as the authors'
        # code does; `nll` uses them as the distribution. Either way they are what predict_concepts shows.
        return out.concepts["probs"], "logits" if self.config.concept_loss == "paper" else "probs"

    def _probabilities(self, out: ACTOutput) -> dict[str, Tensor]:
        return dict(zip(self.config.schema.names, out.concepts["probs"]))

    def intervene(self, interventions: Mapping[str, str] | None) -> None:
        """Replace the named classes' attention α^(j) by the given value's one-hot (or the uniform row) at every
        token of every query until cleared with {} (what ``EvalConfig.interventions`` does around its rollouts).
        The pooled attention, and so ``predict_concepts`` and the first-query read-out, shows the forced rows.
        """
        interventions = dict(interventions or {})
        check_interventions(self.config.schema, interventions, self.name)
        rows = forced_attention(self.config.schema, interventions)
        for cls, row in zip(self.model.concept_layer.classes, rows):
            cls.forced = None if row is None else row.to(self.device)
        self.interventions = interventions

    def get_optim_params(self) -> list[dict]:
        """ACT's groups; with ``lr_concept`` set, the concept attention in a third group at that rate."""
        groups = super().get_optim_params()
        if self.config.lr_concept is None:
            return groups
        params = [p for p in self.model.concept_layer.classes.parameters() if p.requires_grad]
        concept = {id(p) for p in params}
        main = next(g for g in groups if g["name"] == "main")
        main["params"] = [p for p in main["params"] if id(p) not in concept]
        return [*groups, {"params": params, "lr": self.config.lr_concept, "name": "concept"}]


class ConceptACT(ACT):
    """ACT with ``n_encoder_layers − 1`` standard layers followed by a ``ConceptEncoderLayer`` (with
    ``concept_arrangement="beside"``, a ``BesideConceptEncoderLayer`` in its place).

    ::

        X (B, S, D) ─▶ standard layers ─▶ concept layer ─┬▶ Y (B, S, D) ─▶ ACT decoder
                                                          └▶ α^(j) (B, S, C_j) ─▶ mean over S ─▶ ĉ_j (B, C_j)
    """

    def _build_encoder(self) -> nn.Module:
        c = self.config
        if c.concept_arrangement == "beside":
            self.concept_layer = BesideConceptEncoderLayer(
                c.dim_model,
                c.n_heads,
                c.dim_feedforward,
                c.dropout,
                c.feedforward_activation,
                c.pre_norm,
                c.schema.sizes,
                query_position=c.concept_query_position,
            )
        else:
            self.concept_layer = ConceptEncoderLayer(
                self._layer(), c.dim_model, c.schema.sizes, query_position=c.concept_query_position
            )
        # Pre-norm stacks end with a LayerNorm; the concept layer is the stack's last layer, so that norm
        # belongs after it (on the memory the decoder reads), not between the standard layers and it.
        self.memory_norm = nn.LayerNorm(c.dim_model) if c.pre_norm else nn.Identity()
        return Encoder([self._layer() for _ in range(c.n_encoder_layers - 1)], c.dim_model, pre_norm=False)

    def _transformer_modules(self) -> list[nn.Module]:
        return [*super()._transformer_modules(), self.concept_layer]  # the concept layer is the last encoder layer

    def _reset_transformer_parameters(self) -> None:
        super()._reset_transformer_parameters()
        if self.config.concept_embedding_init == "normal":
            for cls in self.concept_layer.classes:
                nn.init.normal_(cls.embeddings, std=self.config.concept_embedding_std)
        if self.config.concept_proj_init in ("identity", "residual"):
            proj, D = self.concept_layer.proj, self.config.dim_model
            with torch.no_grad():
                if self.config.concept_proj_init == "identity":
                    # after: (D, (K+1)·D), Y = X at the start; beside: (D, 2·D), the concept half closed.
                    proj.weight.zero_()
                # residual: the concept blocks keep the Xavier draw above; X (beside: A) passes unchanged.
                proj.weight[:, :D].copy_(torch.eye(D))
                proj.bias.zero_()

    def encode(self, tokens: Tensor, pos: Tensor, want_concepts: bool) -> tuple[Tensor, dict[str, list[Tensor]]]:
        x = self.encoder(tokens, pos=pos)
        pooled = self._pooled_tokens(x.shape[1])
        y, attention = self.concept_layer(x, pos, pooled)  # (B, S, D), K × (B, S, C_j)
        # Pooling is what the concept loss supervises; it costs nothing next to the layer itself.
        return self.memory_norm(y), {"probs": [a[:, pooled].mean(dim=1) for a in attention]}

    def _pooled_tokens(self, n_tokens: int) -> slice:
        """The tokens whose attention ``concept_pool`` averages: [latent, state, camera 0's h·w, camera 1's…]."""
        pool = self.config.concept_pool
        if pool == "all":
            return slice(None)
        if pool == "first":
            return slice(0, 1)
        cameras = list(self.config.cameras)
        per_camera = (n_tokens - 2) // len(cameras)
        start = 2 + cameras.index("scene") * per_camera
        return slice(start, start + per_camera)


class ConceptEncoderLayer(nn.Module):
    """A standard encoder layer, then per-class concept attention whose outputs join each token.

    For class j with learnable value embeddings E_j (C_j, D): Q = X W_Q, K = E_j W_K, V = E_j W_V,
    α^(j) = softmax(Q Kᵀ / √D) (B, S, C_j), o^(j) = W_O (α^(j) V) (B, S, D). Then
    Y = W_proj [X; o^(1); …; o^(K)] + b (B, S, D): the residual X lets the decoder ignore the concepts.

    Computed in the order that costs least, the same numbers up to float rounding: every row of α^(j) sums to
    1, so W_O (α V) + b_O = α (V W_Oᵀ + b_O), and W_proj's block for o^(j) applies to the C_j values too. The
    D × D maps then act on a few value rows instead of on all S tokens (``ClassConceptAttention``).
    """

    def __init__(self, base: EncoderLayer, dim: int, class_sizes: list[int], query_position: bool = False):
        super().__init__()
        self.base = base
        self.classes = nn.ModuleList(ClassConceptAttention(dim, n) for n in class_sizes)
        self.proj = nn.Linear(dim * (len(class_sizes) + 1), dim)
        self.query_position = query_position  # the concept queries see the tokens' positions

    def forward(self, x: Tensor, pos: Tensor | None = None, pooled: slice = slice(None)) -> tuple[Tensor, list[Tensor]]:
        # ``pooled``: the tokens the concept prediction averages (ConceptACT._pooled_tokens); unused here.
        x = self.base(x, pos=pos)  # (B, S, D)
        queries = x + pos if self.query_position and pos is not None else x
        D = x.shape[-1]
        blocks = self.proj.weight.split(D, dim=1)  # (D, D) each: for X, o^(1), …, o^(K)
        y = F.linear(x, blocks[0], self.proj.bias)  # (B, S, D)
        attention = []
        for cls, block in zip(self.classes, blocks[1:]):
            a = cls.attention(x, queries)  # (B, S, C_j)
            y = y + a @ (cls.values() @ block.T)  # W_proj's block applied to the C_j output values
            attention.append(a)
        return y, attention


class BesideConceptEncoderLayer(nn.Module):
    """The authors' arrangement (``concept_arrangement="beside"``, from their public LeRobot fork): one encoder
    layer whose concept pathway runs beside its self-attention instead of after it.

    With H the layer's input (normed first when pre-norm) and Q = H + pos: A = SelfAttn(Q, Q, H); per class
    o^(j) = W_O (α^(j) V) as in ``ConceptEncoderLayer``, α^(j) queried from H (from Q with
    ``query_position``, as the fork does); its pooled p_j = mean of o^(j)
    over the pooled tokens (B, D), so the features are what the supervised ĉ_j reads. c = ReLU(LN(W_c [p_1;
    …; p_K])) is broadcast to every token, then X + act(W_proj [A; c]) and the feed-forward, each with
    residual and LayerNorm as in ``EncoderLayer``. Every token sees the same concept summary.
    """

    def __init__(
        self,
        dim: int,
        n_heads: int,
        ff_dim: int,
        dropout: float,
        activation: str,
        pre_norm: bool,
        class_sizes: list[int],
        query_position: bool = False,
    ):
        super().__init__()
        self.query_position = query_position  # the concept queries see the positions (self-attention always does)
        self.self_attn = Attention(dim, n_heads, dropout)
        self.classes = nn.ModuleList(ClassConceptAttention(dim, n) for n in class_sizes)
        self.combine = nn.Sequential(nn.Linear(dim * len(class_sizes), dim), nn.LayerNorm(dim), nn.ReLU())
        self.proj = nn.Linear(2 * dim, dim)
        self.activation = nn.GELU() if activation == "gelu" else nn.ReLU()
        self.ff = FeedForward(dim, ff_dim, dropout, activation)
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.dropout1, self.dropout2 = Dropout(dropout), Dropout(dropout)
        self.pre_norm = pre_norm

    def forward(self, x: Tensor, pos: Tensor | None = None, pooled: slice = slice(None)) -> tuple[Tensor, list[Tensor]]:
        h = self.norm1(x) if self.pre_norm else x  # (B, S, D)
        q = h if pos is None else h + pos
        attended = self.self_attn(q, q, h)  # (B, S, D)
        features, attention = [], []
        for cls in self.classes:
            a = cls.attention(h, q if self.query_position else h)  # (B, S, C_j)
            features.append(a[:, pooled].mean(dim=1) @ cls.values())  # (B, D): the pooled o^(j), pooled first
            attention.append(a)
        summary = self.combine(torch.cat(features, dim=-1))[:, None].expand_as(attended)  # (B, S, D)
        x = x + self.dropout1(self.activation(self.proj(torch.cat([attended, summary], dim=-1))))
        if not self.pre_norm:
            x = self.norm1(x)
        h = self.norm2(x) if self.pre_norm else x
        x = x + self.dropout2(self.ff(h))
        return (x if self.pre_norm else self.norm2(x)), attention


class ClassConceptAttention(nn.Module):
    """Single-head attention from tokens to one class's C_j concept embeddings, in two parts the concept layers
    combine: ``attention`` (α, per token) and ``values`` (the C_j output values); o^(j) = α @ values.
    """

    def __init__(self, dim: int, num_values: int):
        super().__init__()
        self.embeddings = nn.Parameter(torch.empty(num_values, dim))  # E_j (C_j, D)
        nn.init.xavier_uniform_(self.embeddings)
        self.q = nn.Linear(dim, dim)
        self.k = nn.Linear(dim, dim)
        self.v = nn.Linear(dim, dim)
        self.out = nn.Linear(dim, dim)
        self.scale = 1.0 / math.sqrt(dim)
        # An intervention (C,): the attention every token gets instead of its own (None: its own). Not a
        # parameter or buffer, so checkpoints never carry one.
        self.forced: Tensor | None = None

    def values(self) -> Tensor:
        """W_O V + b_O (C, D): the output map applied to the C values, since α's rows sum to 1."""
        return self.out(self.v(self.embeddings))

    def attention(self, x: Tensor, queries: Tensor | None = None) -> Tensor:
        """α = softmax(Q Kᵀ / √D) (B, S, C), or the forced rows. Q Kᵀ = (X W_Qᵀ + b_Q) Kᵀ is computed as
        X (K W_Q)ᵀ + b_Q Kᵀ: a (D → C) map per token instead of a (D → D) one.
        """
        if self.forced is not None:
            return self.forced.to(x).expand(*x.shape[:-1], -1)  # on x's device and dtype
        k = self.k(self.embeddings)  # (C, D)
        scores = F.linear(x if queries is None else queries, k @ self.q.weight, k @ self.q.bias)  # (B, S, C)
        return torch.softmax(scores * self.scale, dim=-1)
