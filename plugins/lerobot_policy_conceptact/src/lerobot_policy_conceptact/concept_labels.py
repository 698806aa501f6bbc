"""Concept targets for a LeRobot training batch, which carries ``episode_index`` and ``task`` but not ours.

Two sources, in order: the dataset's ``meta/concepts.json`` (``conceptact annotate`` / ``conceptact
collect``), looked up by episode; else each frame's task string parsed with a template (the paper's
authors wrote "Grasping Color: red Shape: cube Location: 3 Dropoff: A"). Neither → a clear error when the
policy is made, not a silent concept loss of zero.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor

from conceptact.concepts import ConceptSchema
from conceptact.constants import EPISODE_INDEX, TASK, UNKNOWN_CONCEPT
from conceptact.data.annotate import canonicalise_case, template_fields, template_regex
from conceptact.data.concepts_io import ConceptAnnotations, schema_from_values


class ConceptLabels:
    """``targets(batch)`` → (B, K) int64 value indices, −1 unknown, for the schema it was built with."""

    def __init__(self, schema: ConceptSchema, by_episode: Tensor | None = None, template: str | None = None):
        self.schema = schema
        self.by_episode = by_episode  # (episodes, K), from concepts.json
        self.template = template
        self._regex = template_regex(template) if template else None
        self._parsed: dict[str, list[int]] = {}

    @classmethod
    def from_dataset(cls, root: str | Path, num_episodes: int, tasks: list[str], template: str) -> ConceptLabels:
        root = Path(root)
        annotations = ConceptAnnotations.load(root, num_episodes)
        if annotations is not None:
            table = torch.tensor([annotations.encode(ep) for ep in range(num_episodes)], dtype=torch.long)
            return cls(annotations.schema, by_episode=table)
        names = template_fields(template)
        rx = template_regex(template)
        matched = [m.groupdict() for m in (rx.fullmatch(t.strip()) for t in tasks) if m is not None]
        if not matched:
            raise ValueError(
                f"{root}: no meta/concepts.json, and none of its {len(tasks)} task string(s) match the concept "
                f"template {template!r} (e.g. {tasks[:1]}). Annotate it (`conceptact annotate {root} --template ...`"
                " or --file) or set --policy.concept_template to the format of its task strings"
            )
        schema = schema_from_values([{k: v.strip() for k, v in m.items()} for m in matched], order=names)
        return cls(schema, template=template)

    def targets(self, batch: dict) -> Tensor:
        if self.by_episode is not None:
            if EPISODE_INDEX not in batch:
                raise KeyError(f"concept targets are looked up by {EPISODE_INDEX!r}; the batch has {sorted(batch)}")
            episodes = torch.as_tensor(batch[EPISODE_INDEX]).long().reshape(-1).cpu()
            if int(episodes.max()) >= len(self.by_episode):
                raise ValueError(
                    f"episode_index {int(episodes.max())} is beyond the {len(self.by_episode)} episodes of the "
                    "concept annotations the policy was made with"
                )
            return self.by_episode[episodes]
        if TASK not in batch:
            raise KeyError(f"concept targets are parsed from {TASK!r}; the batch has {sorted(batch)}")
        tasks = batch[TASK]
        tasks = [tasks] if isinstance(tasks, str) else list(tasks)
        return torch.tensor([self._parse(t) for t in tasks], dtype=torch.long)

    def _parse(self, task: str) -> list[int]:
        if task not in self._parsed:
            m = self._regex.fullmatch(task.strip())
            if m is None:
                self._parsed[task] = [UNKNOWN_CONCEPT] * len(self.schema)
            else:
                values = canonicalise_case({0: {k: v.strip() for k, v in m.groupdict().items()}}, self.schema)[0]
                self._parsed[task] = self.schema.encode({k: v for k, v in values.items() if k in self.schema.names})
        return self._parsed[task]
