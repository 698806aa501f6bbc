"""LAV-ACT: ACT whose backbone features are FiLM-modulated by the embedding of the episode's description.

Diff against ``act/modeling_act.py``: the network overrides ``image_features`` (backbone → FiLM); the
policy turns each sample's description (the batch's or observation's ``task`` field, as LeRobot passes
it, or the one generic description) into an embedding and hands it to the network. Unlike the concept
methods, LAV-ACT needs its language input at deployment too.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import torch
from torch import Tensor

from conceptact.constants import OBS_STATE, TASK
from conceptact.policies.act.modeling_act import ACT, ACTOutput, ACTPolicy, _is_unbatched
from conceptact.policies.common.pretrained import CheckpointError, atomic_save_tensors, load_tensors
from conceptact.policies.lav_act.configuration_lav_act import LAVACTConfig
from conceptact.policies.lav_act.film import FiLM
from conceptact.policies.lav_act.text_encoder import DescriptionEmbeddings

DESCRIPTIONS_FILE = "descriptions.safetensors"  # the embeddings of every description seen in training


class LAVACTPolicy(ACTPolicy):
    config_class = LAVACTConfig
    name = "lav-act"

    def __init__(self, config: LAVACTConfig, stats: Mapping[str, Mapping] | None = None):
        super().__init__(config, stats)
        self.embeddings = DescriptionEmbeddings(config.text_encoder)

    def _build_model(self) -> LAVACT:
        return LAVACT(self.config)

    def descriptions(self, batch: Mapping[str, object]) -> list[str]:
        """One description per sample: the generic one, or the batch's ``task`` strings (specific mode)."""
        n = 1 if _is_unbatched(batch) else len(batch[OBS_STATE])
        if self.config.description_mode == "generic":
            return [self.config.generic_description] * n
        if TASK not in batch:
            raise KeyError(
                f"LAV-ACT (description_mode=specific) needs each episode's description in the {TASK!r} field "
                "of the batch or observation, as LeRobot passes it; keys present: " + str(sorted(batch))
            )
        task = batch[TASK]
        task = [task] if isinstance(task, str) else list(task)
        if len(task) != n:
            raise ValueError(f"{TASK!r} holds {len(task)} descriptions for a batch of {n}")
        return task

    def _condition(self, batch: Mapping[str, object]) -> Tensor:
        return self.embeddings(self.descriptions(batch)).to(self.device)  # (B, E)

    def forward(self, batch: Mapping[str, object]) -> tuple[Tensor, dict[str, float]]:
        loss, metrics, _ = self._act_loss(batch, condition=self._condition(batch))
        metrics["loss"] = float(loss.detach())
        return loss, metrics

    def _infer(self, observation: Mapping[str, object], steps: int | None = None, **model_kwargs) -> ACTOutput:
        return super()._infer(observation, steps, condition=self._condition(observation), **model_kwargs)

    # --- checkpoints: the embeddings travel with the weights ------------------------------------------------
    def save_pretrained(self, directory: str | Path) -> Path:
        directory = super().save_pretrained(directory)
        known = self.embeddings.known
        texts = sorted(known)
        table = torch.stack([known[t] for t in texts]) if texts else torch.zeros(0, self.config.embedding_dim)
        meta = {"descriptions": json.dumps(texts), "text_encoder": self.config.text_encoder}
        atomic_save_tensors({"embeddings": table}, directory / DESCRIPTIONS_FILE, metadata=meta)
        return directory

    @classmethod
    def from_pretrained(cls, directory: str | Path, map_location: str | torch.device = "cpu") -> LAVACTPolicy:
        policy = super().from_pretrained(directory, map_location)
        path = Path(directory) / DESCRIPTIONS_FILE
        table = load_tensors(path)["embeddings"]
        from safetensors import safe_open

        with safe_open(str(path), "pt") as f:
            texts = json.loads(f.metadata()["descriptions"])
        if len(texts) != len(table):
            raise CheckpointError(f"{path}: {len(texts)} descriptions for {len(table)} embeddings")
        policy.embeddings = DescriptionEmbeddings(policy.config.text_encoder, known=dict(zip(texts, table)))
        return policy


class LAVACT(ACT):
    """ACT with FiLM(γ(e), β(e)) on the backbone's feature map; every camera gets its sample's modulation."""

    def __init__(self, config: LAVACTConfig):
        super().__init__(config)
        self.film = FiLM(config.embedding_dim, self.backbone.out_channels, config.film_hidden_dim)

    def image_features(self, images: Tensor, condition: Tensor | None) -> Tensor:
        if condition is None:
            raise ValueError("LAV-ACT needs the description's embedding as its condition")
        features = self.backbone(images)  # (N·B, C, h, w), cameras stacked along the batch
        n_cams = images.shape[0] // condition.shape[0]
        return self.film(features, condition.repeat(n_cams, 1))
