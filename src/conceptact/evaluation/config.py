"""``EvalConfig``: how a policy is evaluated in simulation, one dataclass for every caller.

``conceptact eval`` builds it from flags, ``TrainConfig.eval`` and ``DemoConfig.eval`` nest it, a sweep file's
``[eval]`` table fills it. Fields left at ``None`` take the caller's context: the task the policy's concepts
belong to, the training run's seed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from conceptact.choices import Rule, Split, TaskName, check_choice, check_fields


@dataclass
class EvalConfig:
    task: TaskName | None = None  # None: inferred from the concept classes (training, demo)
    split: Split = "eval"  # configurations cycled through; "eval" is the held-out split
    episodes: int | None = None  # in total, round-robin over the configurations; None: one per configuration
    seed: int | None = None  # episode i resets with seed + i; None: 0, or the run's seed during training
    rule: Rule | None = None  # sorting rule variant; None: the task's default
    configs: tuple[str, ...] | None = None  # only these configuration ids
    # Execution of the chunks for this evaluation only (None: the policy's own settings); at most one.
    n_action_steps: int | None = None
    temporal_ensemble: float | None = None  # ACT's coefficient m; queries the policy every step
    max_steps: int | None = None  # shorter episodes (tests, quick checks); None: the task's limit
    image_size: tuple[int, int] | None = None  # render size; None: the policy's, so nothing is resized
    video_dir: str | None = None  # one mp4 per episode here
    video_episodes: int | None = None  # only the first N episodes get a video
    # Episodes stepped in lockstep, one batched policy call per control step (evaluation/episode.py). 1: one
    # episode at a time, bit for bit as before; more agrees to float32 rounding, so in distribution only.
    batch: int = 1
    # Concept interventions {class: value | "uniform"}, {"all": "uniform"} (policies/common/interventions.py):
    # ConceptACT's concept attention is forced for every rollout; eval.json then says per episode whether the
    # outcome followed. None or {}: the policy as it is. Not for training runs' own evaluations.
    interventions: dict[str, str] | None = None

    def __post_init__(self) -> None:
        check_choice("EvalConfig.task", self.task, TaskName, optional=True)
        check_choice("EvalConfig.split", self.split, Split)
        check_choice("EvalConfig.rule", self.rule, Rule, optional=True)
        if not isinstance(self.batch, int) or self.batch < 1:
            raise ValueError(f"EvalConfig.batch={self.batch!r}: expected a whole number ≥ 1")
        for name in ("episodes", "max_steps", "n_action_steps"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 1):
                raise ValueError(f"EvalConfig.{name}={value!r}: expected a whole number ≥ 1 or None")
        if self.n_action_steps is not None and self.temporal_ensemble is not None:
            raise ValueError(
                "EvalConfig: choose either n_action_steps or temporal_ensemble, not both "
                "(temporal ensembling queries the policy every step)"
            )
        if self.video_episodes is not None and self.video_episodes < 0:
            raise ValueError(f"EvalConfig.video_episodes={self.video_episodes}: expected ≥ 0 or None")
        if self.configs is not None:
            self.configs = tuple(str(c) for c in self.configs)
        if self.image_size is not None:
            if len(self.image_size) != 2:
                raise ValueError(f"EvalConfig.image_size={self.image_size!r}: expected (height, width)")
            self.image_size = (int(self.image_size[0]), int(self.image_size[1]))
        if self.video_dir is not None:
            self.video_dir = str(self.video_dir)
        if self.interventions is not None:
            items = self.interventions
            strings = isinstance(items, dict) and all(
                isinstance(k, str) and isinstance(v, str) for k, v in items.items()
            )
            if not strings:
                raise ValueError(
                    f"EvalConfig.interventions={items!r}: expected {{class: value}} strings, e.g. {{'target': 'B'}}"
                )
            self.interventions = dict(items) or None

    def replace(self, **changes: Any) -> EvalConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "eval") -> EvalConfig:
        if isinstance(data, EvalConfig):
            return data
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a table of evaluation fields, got {type(data).__name__}")
        check_fields(where, data, cls, "evaluation field")
        return cls(**data)
