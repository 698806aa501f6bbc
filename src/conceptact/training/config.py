"""The training run's config: one dataclass, saved next to the outputs (STYLE §3).

Policy fields are not duplicated here: ``policy`` holds dotted overrides (``--policy.chunk_size=50``) applied
on top of the method's preset, and the resolved policy config is saved beside this one.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from conceptact.choices import Method, Preset, check_choice, check_fields, check_overrides
from conceptact.evaluation.config import EvalConfig
from conceptact.run_layout import CONFIG_FILE

LR_SCHEDULES = ("constant", "cosine")
PRECISIONS = ("auto", "fp32", "bf16")
# Training defaults per preset, for the fields left at None (the policy side of a preset is in
# policies/act/configuration_act.py). `paper`: ACT's constant rate; `cpu`: see docs/learning.md.
TRAIN_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"lr_schedule": "constant", "warmup_steps": 0, "ema_decay": 0.0},
    "cpu": {"lr_schedule": "cosine", "warmup_steps": 100, "ema_decay": 0.0},
}


@dataclass
class TrainConfig:
    datasets: list[str] = field(default_factory=list)  # LeRobot v3.0 dataset directories
    method: Method = "conceptact"
    preset: Preset = "cpu"  # policies/act/configuration_act.py
    steps: int = 1000
    batch_size: int = 8  # global batch (split across processes under torchrun); paper: 8
    seed: int = 0
    data_fraction: float = 1.0  # seeded episode subset (sample-efficiency study)
    holdout: float = 0.2  # episodes held out for validation loss (paper's learning-efficiency figure)
    out: str = "runs/run"
    policy: dict[str, Any] = field(default_factory=dict)  # dotted overrides of the policy config
    # Concept methods: supervise only these of the data's annotated classes (None: all of them), e.g. to
    # leave out a class the data correlates with another (docs/learning.md: shape read through colour).
    concept_classes: list[str] | None = None

    grad_clip_norm: float = 10.0
    # Exponential moving average of the weights (training/ema.py): checkpoints, evaluations and validation use
    # the average, the optimiser steps the raw weights. 0: off; None: the preset's (runs saved before it existed
    # load as off, whatever the preset now says).
    ema_decay: float | None = None
    # Concept methods: every N steps log `concept_signal`, ‖∇ λ·L_concept‖ / ‖∇ L_action‖ over the shared trunk
    # (ConceptPolicy.concept_signal), measured on that step's batch with the RNG put back, so training is
    # unchanged. One measurement costs about a step and a half: 250 keeps it under 1 %. 0: off.
    concept_signal_every: int = 250
    # Every N steps and at the last, log where the policy looks (`reach/…`, evaluation/reach.py): how far its
    # chunk moves when the images, or the joint state, of 10 of the first dataset's episodes are swapped
    # between them, with the weights evaluations use and the RNG put back. A draw whose first-frame images
    # share stays below 0.7 reaches from the arm's state and misses (docs/learning.md, "Every draw"). About
    # 1 % of training at 500. 0: off.
    reach_every: int = 500
    # None takes the preset's value (TRAIN_PRESETS); the saved config records the resolved one.
    warmup_steps: int | None = None  # linear learning-rate warm-up over this many steps
    lr_schedule: str | None = None  # after warm-up: constant, or cosine decay to 0 at `steps`
    # fp32 | bf16 autocast for the forward pass; auto → bf16 on CUDA, fp32 on CPU (docs/learning.md).
    precision: str = "auto"
    num_workers: int = 0  # DataLoader workers; 0 suits 2-core machines (frames are decoded once into a cache)
    device: str = "auto"  # auto → cuda when present (bf16 autocast), else cpu

    log_every: int = 50
    val_every: int = 250
    val_batches: int = 8  # validation loss over at most this many batches of the hold-out
    save_every: int = 1000
    keep_checkpoints: int = 0  # keep only the newest N checkpoints (0: all); sweeps keep 1 (≈ 80 MB each at cpu)
    eval_every: int = 0  # periodic rollouts in simulation every N steps and at the last (0 = off)
    # What each periodic evaluation runs (paper: 10 held-out episodes); task None: inferred from the concept
    # classes; seed None: the run's seed. Each evaluation's episodes land in RUN_DIR/evals/step_N.json.
    eval: EvalConfig = field(default_factory=lambda: EvalConfig(episodes=10))
    progress: bool = True

    def __post_init__(self) -> None:
        self.datasets = [str(d) for d in self.datasets]
        check_choice("TrainConfig.method", self.method, Method)
        check_choice("TrainConfig.preset", self.preset, Preset)
        self.eval = EvalConfig.from_dict(self.eval, where="TrainConfig.eval")
        if self.eval.interventions:
            raise ValueError(
                f"TrainConfig.eval.interventions={self.eval.interventions}: a run's own evaluations measure the "
                "policy as trained; intervene afterwards with conceptact eval --intervene"
            )
        for name, value in TRAIN_PRESETS[self.preset].items():
            if getattr(self, name) is None:
                setattr(self, name, value)
        if self.concept_classes is not None:
            names = self.concept_classes
            if not names or not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
                raise ValueError(f"TrainConfig.concept_classes={names!r}: expected distinct class names, or None")
            self.concept_classes = list(names)
        if self.steps < 1:
            raise ValueError(f"TrainConfig.steps={self.steps}: must be ≥ 1")
        if self.batch_size < 1:
            raise ValueError(f"TrainConfig.batch_size={self.batch_size}: must be ≥ 1")
        if not 0.0 < self.data_fraction <= 1.0:
            raise ValueError(f"TrainConfig.data_fraction={self.data_fraction}: expected 0 < F ≤ 1")
        if not 0.0 <= self.holdout < 1.0:
            raise ValueError(f"TrainConfig.holdout={self.holdout}: expected 0 ≤ holdout < 1")
        for name in ("log_every", "val_every", "save_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"TrainConfig.{name}={getattr(self, name)}: must be ≥ 1")
        if not isinstance(self.concept_signal_every, int) or self.concept_signal_every < 0:
            raise ValueError(f"TrainConfig.concept_signal_every={self.concept_signal_every!r}: expected N ≥ 0 (0: off)")
        if not isinstance(self.reach_every, int) or self.reach_every < 0:
            raise ValueError(f"TrainConfig.reach_every={self.reach_every!r}: expected N ≥ 0 (0: off)")
        if self.keep_checkpoints < 0:
            raise ValueError(f"TrainConfig.keep_checkpoints={self.keep_checkpoints}: must be ≥ 0 (0 keeps all)")
        if self.eval_every < 0:
            raise ValueError(f"TrainConfig.eval_every={self.eval_every}: must be ≥ 0")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"TrainConfig.lr_schedule={self.lr_schedule!r}: expected one of {list(LR_SCHEDULES)}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"TrainConfig.precision={self.precision!r}: expected one of {list(PRECISIONS)}")
        if not (isinstance(self.ema_decay, (int, float)) and 0.0 <= self.ema_decay < 1.0):
            raise ValueError(f"TrainConfig.ema_decay={self.ema_decay!r}: expected 0 ≤ decay < 1 (0: no average)")
        if self.warmup_steps < 0:
            raise ValueError(f"TrainConfig.warmup_steps={self.warmup_steps}: must be ≥ 0")
        if self.device not in ("auto", "cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"TrainConfig.device={self.device!r}: expected auto, cpu, cuda or cuda:N")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "config") -> TrainConfig:
        data = _nest_legacy_eval_fields(data)
        check_fields(where, data, cls, "training field")
        return cls(**data)


# Run configs saved before EvalConfig existed kept these flat; they load into `eval` unchanged in meaning.
_LEGACY_EVAL_FIELDS = {"eval_episodes": "episodes", "eval_task": "task", "eval_max_steps": "max_steps"}


def _nest_legacy_eval_fields(data: dict[str, Any]) -> dict[str, Any]:
    flat = {new: data[old] for old, new in _LEGACY_EVAL_FIELDS.items() if old in data}
    if not flat:
        return data
    rest = {k: v for k, v in data.items() if k not in _LEGACY_EVAL_FIELDS}
    nested = rest.get("eval") or {}
    nested = nested.to_dict() if isinstance(nested, EvalConfig) else dict(nested)
    return {**rest, "eval": {**nested, **flat}}


def parse_value(text: str) -> Any:
    """CLI override value: JSON when it parses (numbers, true/false, null, lists), else the raw string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        lowered = text.lower()
        if lowered in ("true", "false"):
            return lowered == "true"
        if lowered in ("none", "null"):
            return None
        return text


def apply_overrides(config: TrainConfig, overrides: list[str]) -> TrainConfig:
    """``--policy.chunk_size=50`` / ``--eval.episodes=5`` / ``--train.batch_size=16`` / ``--batch_size=16``."""
    values = config.to_dict()
    for item in overrides:
        if not item.startswith("--") or "=" not in item:
            raise ValueError(f"override {item!r}: expected --policy.FIELD=VALUE, --eval.FIELD=VALUE or --FIELD=VALUE")
        key, raw = item[2:].split("=", 1)
        value = parse_value(raw)
        if key.startswith("policy."):
            values["policy"] = {**values["policy"], key[len("policy.") :]: value}
            continue
        if key.startswith("eval."):
            values["eval"] = {**values["eval"], key[len("eval.") :]: value}  # EvalConfig names an unknown one
            continue
        key = key.removeprefix("train.")
        if key in ("policy", "eval"):
            raise ValueError(f"override {item!r}: set its fields one by one, --{key}.FIELD=VALUE")
        check_overrides("--train", {key: value}, TrainConfig, "training field")
        values[key] = value
    from conceptact.policies.factory import config_class

    check_overrides("--policy", values["policy"], config_class(values["method"]), "policy field")
    check_overrides("--eval", values["eval"], EvalConfig, "evaluation field")
    return TrainConfig.from_dict(values, where="overrides")


def load_run_config(path: str | Path) -> tuple[TrainConfig, dict[str, Any] | None]:
    """A saved run config (``RUN_DIR/config.json`` or a file): the training config and the resolved policy."""
    path = Path(path)
    if path.is_dir():
        path = path / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no run config there")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from err
    if not isinstance(data, dict) or "train" not in data:
        raise ValueError(f"{path}: expected {{'train': {{...}}, 'policy': {{...}}}}")
    train = {"ema_decay": 0.0, **data["train"]} if isinstance(data["train"], dict) else data["train"]
    return TrainConfig.from_dict(train, where=str(path)), data.get("policy")  # no ema_decay: saved before it existed
