"""ConceptACT (class-aware Concept Transformer as the final encoder layer): ACT's config plus the concepts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from conceptact.policies.act.configuration_act import ACTConfig
from conceptact.policies.common.concept_config import ConceptConfigMixin

ConceptLossKind = Literal["paper", "nll"]


@dataclass
class ConceptACTConfig(ConceptConfigMixin, ACTConfig):
    """Paper §3.2 and its Table "ConceptACT"; other fields as ACT."""

    type: ClassVar[str] = "conceptact"

    # Ordered concept classes with named values (e.g. shape/color/target for Task 1). Fixes layer shapes.
    concept_schema: Any = None
    concept_weight: float = 0.2  # λ_concept (after the ramp below, when one is set)
    # λ schedule (ConceptConfigMixin.concept_weight_at): λ starts at `concept_weight_start` and moves linearly
    # to `concept_weight` between training steps `concept_weight_ramp` = (first, last). None: λ constant.
    concept_weight_start: float | None = None
    concept_weight_ramp: tuple[int, int] | None = None
    # `paper`: cross-entropy of softmax(ĉ), ĉ the mean-pooled attention, as the paper's formula writes it.
    # `nll`: −Σ q log ĉ, since the pooled attention already is a distribution (softmax of it is very flat:
    # its entries lie in [0, 1], so the `paper` loss can never approach 0).
    concept_loss: ConceptLossKind = "paper"
    label_smoothing: float = 0.1  # ε
    # Initial W of Y = W [X; o^(1); …; o^(K)]. `xavier`: like the other encoder matrices (the paper says
    # nothing). `identity`: W = [I 0 … 0], so the layer starts as the plain encoder layer and the decoder
    # first sees what ACT's would; the concept outputs enter as W's other blocks learn (docs/learning.md).
    # `residual`: X's block the identity as in `identity`, the concept blocks Xavier as in `xavier`, so the
    # branch reaches the decoder from the first step without passing the trunk through a random map.
    concept_proj_init: Literal["xavier", "identity", "residual"] = "xavier"
    # Learning rate of the concept attention itself (value embeddings E_j and their Q/K/V/O maps; not the
    # shared trunk, not W_proj). None: `lr`. AdamW's steps do not scale with λ, so this, not λ, sets how fast
    # the concept layer fits its targets (a lever of issue 21: docs/learning.md).
    lr_concept: float | None = None
    # Levers of the concept signal (issue 49; docs/learning.md "Concept signal"). Their defaults are the
    # layer as it was. `concept_embedding_init`: E_j Xavier-uniform on (C_j, D), which starts the keys tiny
    # and nearly equal, or `normal` with std `concept_embedding_std` (1.0; the authors' fork uses about
    # 1/√D, truncated).
    concept_embedding_init: Literal["xavier", "normal"] = "xavier"
    concept_embedding_std: float = 1.0
    # Add the encoder's position embedding to the concept queries, Q = (X + pos) W_Q, so a token's vote can
    # depend on where it is (a zone's colour is a question about one place). False: Q = X W_Q.
    concept_query_position: bool = False
    # Which tokens' attention is mean-pooled into the concept prediction ĉ_j: `all`, the `scene` camera's
    # feature-map tokens (the wrist camera cannot see most zones), or the `first` (latent) token alone.
    concept_pool: Literal["all", "scene", "first"] = "all"
    # Where the concept pathway sits in the last encoder layer. `after`: a standard layer, then per-class
    # attention whose outputs join each token through W_proj (paper §3.2, as described). `beside`: the authors'
    # public fork, the pathway beside the layer's self-attention and each class's pooled features broadcast
    # to every token (modeling_conceptact.BesideConceptEncoderLayer; the fork also sets
    # `concept_query_position`). There `concept_proj_init="identity"` starts the concept half of W at zero.
    concept_arrangement: Literal["after", "beside"] = "after"

    def __post_init__(self) -> None:
        super().__post_init__()  # the Literal fields above included (choices.check_literal_fields)
        self._validate_concepts()
        name = type(self).__name__
        if self.lr_concept is not None and not self.lr_concept > 0:
            raise ValueError(f"{name}.lr_concept={self.lr_concept}: expected a rate > 0, or None")
        if not self.concept_embedding_std > 0:
            raise ValueError(f"{name}.concept_embedding_std={self.concept_embedding_std}: expected a std > 0")
        if self.concept_pool == "scene" and "scene" not in self.cameras:
            raise ValueError(f"{name}.concept_pool='scene': no camera named 'scene' among {list(self.cameras)}")
