"""The torch training Dataset: one sample per frame, with the action chunk and episode concepts.

For frame t of episode e a sample holds (T = chunk_size, S state, A action, K concept classes)::

    observation.state            float32 (S,)
    observation.images.<cam>     float32 (3, H, W) in [0, 1], resized once to image_size if given
    action                       float32 (T, A)    actions t … t+T−1, the last one repeated past the end
    action_is_pad                bool    (T,)      True where t+i is past the episode end
    concepts                     int64   (K,)      per-class value index, −1 unknown (only with a schema)
    episode_index                int64             the episode index within its dataset
    task                         str               the episode's task string (LAV-ACT's description)

Concepts follow the paper's episode-to-step mapping: every frame carries its episode's annotation.
Images come from each dataset's :class:`FrameCache`, so a random index never triggers a video seek;
the first touch of an episode decodes it sequentially once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch.utils.data import Dataset

from conceptact.concepts import ConceptSchema
from conceptact.constants import (
    ACTION,
    ACTION_IS_PAD,
    CONCEPTS,
    EPISODE_INDEX,
    OBS_STATE,
    TASK,
    UNKNOWN_CONCEPT,
)
from conceptact.data.reader import LeRobotDataset
from conceptact.data.stats import Stats, combined_stats


class EpisodeFrameDataset(Dataset):
    """Frames of the selected episodes of one or several datasets (same state/action/camera layout)."""

    def __init__(
        self,
        datasets: LeRobotDataset | Sequence[LeRobotDataset],
        chunk_size: int,
        episodes: Sequence[Sequence[int] | None] | Sequence[int] | None = None,
        image_size: tuple[int, int] | None = None,
        concept_schema: ConceptSchema | None = None,
        ignore_classes: Sequence[str] = (),
    ):
        # ignore_classes: annotated classes left out of the concept targets on purpose (a run supervising a
        # subset, TrainConfig.concept_classes); any other class the schema lacks is an error, not a silent drop.
        self.ignore_classes = tuple(ignore_classes)
        self.datasets = [datasets] if isinstance(datasets, LeRobotDataset) else list(datasets)
        if not self.datasets:
            raise ValueError("EpisodeFrameDataset needs at least one dataset")
        if int(chunk_size) < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size!r}")
        self.chunk_size = int(chunk_size)
        self.image_size = tuple(int(s) for s in image_size) if image_size is not None else None
        if episodes is not None and len(self.datasets) == 1 and all(isinstance(e, (int, np.integer)) for e in episodes):
            episodes = [list(episodes)]  # a flat list is accepted for a single dataset
        self.episodes = self._select(episodes)
        self._check_layout()
        self.camera_keys = list(self.datasets[0].camera_keys)
        self.concept_schema = concept_schema if concept_schema is not None else self._common_schema()
        self._concepts = [self._concept_table(ds) for ds in self.datasets]
        # flat index: (dataset, episode, frame) per sample, (N, 3) int64
        rows = [
            np.stack(
                [
                    np.full(int(ds.episode_lengths[e]), d),
                    np.full(int(ds.episode_lengths[e]), e),
                    np.arange(int(ds.episode_lengths[e])),
                ],
                axis=1,
            )
            for d, (ds, eps) in enumerate(zip(self.datasets, self.episodes, strict=True))
            for e in eps
        ]
        self._index = np.concatenate(rows).astype(np.int64) if rows else np.zeros((0, 3), np.int64)

    # --- construction helpers ---------------------------------------------------------------------
    def _select(self, episodes) -> list[list[int]]:
        if episodes is None:
            return [list(range(ds.num_episodes)) for ds in self.datasets]
        if len(episodes) != len(self.datasets):
            raise ValueError(
                f"episodes: expected one list (or None) per dataset ({len(self.datasets)}), got {len(episodes)}"
            )
        out = []
        for ds, eps in zip(self.datasets, episodes, strict=True):
            eps = list(range(ds.num_episodes)) if eps is None else [int(e) for e in eps]
            bad = [e for e in eps if not 0 <= e < ds.num_episodes]
            if bad:
                raise ValueError(f"episodes {bad} do not exist in {ds.root} (0..{ds.num_episodes - 1})")
            out.append(eps)
        return out

    def _check_layout(self) -> None:
        first = self.datasets[0]
        for ds in self.datasets:
            for key in (OBS_STATE, ACTION):
                if key not in ds.features:
                    raise ValueError(f"{ds.root}: has no {key!r} feature")
            for key in (OBS_STATE, ACTION):
                if ds.features[key]["shape"] != first.features[key]["shape"]:
                    raise ValueError(
                        f"{ds.root}: {key} shape {ds.features[key]['shape']} differs from "
                        f"{first.root}'s {first.features[key]['shape']}"
                    )
            if ds.camera_keys != first.camera_keys:
                raise ValueError(f"{ds.root}: cameras {ds.camera_keys} differ from {first.root}'s {first.camera_keys}")
            if self.image_size is None:
                shapes = {tuple(ds.features[k]["shape"][:2]) for k in ds.camera_keys}
                ref = {tuple(first.features[k]["shape"][:2]) for k in first.camera_keys}
                if shapes != ref:
                    raise ValueError(
                        f"{ds.root}: image sizes {shapes} differ from {first.root}'s {ref}; pass image_size=(H, W)"
                    )

    def _common_schema(self) -> ConceptSchema | None:
        schemas = [ds.concepts.schema for ds in self.datasets if ds.concepts is not None]
        if not schemas:
            return None
        if any(s != schemas[0] for s in schemas):
            raise ValueError("the datasets' concept schemas differ; pass concept_schema= explicitly")
        return schemas[0]

    def _concept_table(self, ds: LeRobotDataset) -> np.ndarray | None:
        """``(E, K)`` value indices of each episode of ``ds`` in ``self.concept_schema``, mapped by name."""
        schema = self.concept_schema
        if schema is None:
            return None
        table = np.full((ds.num_episodes, len(schema)), UNKNOWN_CONCEPT, dtype=np.int64)
        if ds.concepts is None:
            return table
        extra = [n for n in ds.concepts.schema.names if n not in schema.names and n not in self.ignore_classes]
        if extra:
            raise ValueError(f"{ds.root}: concept class(es) {extra} are not in the given schema {schema.names}")
        for ep in ds.concepts.episodes:
            try:
                values = {k: v for k, v in ds.concepts.get(ep).items() if k not in self.ignore_classes}
                table[ep] = schema.encode(values)
            except ValueError as err:
                raise ValueError(f"{ds.root}: episode {ep}: {err}") from None
        return table

    # --- Dataset API ------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, i: int) -> dict:
        d, ep, t = (int(v) for v in self._index[i])
        ds = self.datasets[d]
        start, length = int(ds.episode_starts[ep]), int(ds.episode_lengths[ep])
        steps = t + np.arange(self.chunk_size)  # (T,)
        is_pad = steps >= length
        rows = start + np.minimum(steps, length - 1)  # pad by repeating the last action, as LeRobot
        sample = {
            OBS_STATE: torch.from_numpy(np.asarray(ds.data[OBS_STATE][start + t], dtype=np.float32)),
            ACTION: torch.from_numpy(np.asarray(ds.data[ACTION][rows], dtype=np.float32)),
            ACTION_IS_PAD: torch.from_numpy(is_pad),
            EPISODE_INDEX: torch.tensor(ep, dtype=torch.int64),
            TASK: ds.episode_tasks[ep],
        }
        for key in self.camera_keys:
            frame = ds.frames(ep, key, self.image_size)[t]  # (H, W, 3) uint8
            sample[key] = torch.from_numpy(np.ascontiguousarray(frame)).permute(2, 0, 1).float().div_(255.0)
        if self._concepts[d] is not None:
            sample[CONCEPTS] = torch.from_numpy(self._concepts[d][ep].copy())
        return sample

    # --- helpers for trainers ---------------------------------------------------------------------
    def preload(self) -> None:
        """Decode every selected episode now (before forking workers, or to time decoding separately)."""
        for ds, eps in zip(self.datasets, self.episodes, strict=True):
            ds.preload(eps, self.image_size)

    def stats(self) -> Stats:
        """Normalisation statistics combined over all datasets (from their meta/stats.json)."""
        return combined_stats(self.datasets, [OBS_STATE, ACTION, *self.camera_keys])

    @property
    def state_dim(self) -> int:
        return int(self.datasets[0].features[OBS_STATE]["shape"][0])

    @property
    def action_dim(self) -> int:
        return int(self.datasets[0].features[ACTION]["shape"][0])
