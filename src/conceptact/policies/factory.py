"""Policy registry: method name → (config class, policy class), presets, and loading any checkpoint."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.policies.act import ACTConfig, ACTPolicy
from conceptact.policies.act.configuration_act import PRESETS
from conceptact.policies.common.concept_policy import ConceptPolicy
from conceptact.policies.common.pretrained import CheckpointError, read_config
from conceptact.policies.conceptact import ConceptACTPolicy
from conceptact.policies.conceptact_heads import ConceptACTHeadsPolicy
from conceptact.policies.lav_act import LAVACTPolicy

# The one list to extend with a new method: everything else (names, configs, which methods need concept
# annotations) is read off the classes.
_POLICY_CLASSES: tuple[type[ACTPolicy], ...] = (ACTPolicy, ConceptACTPolicy, ConceptACTHeadsPolicy, LAVACTPolicy)
POLICIES: dict[str, tuple[type[ACTConfig], type[ACTPolicy]]] = {
    cls.name: (cls.config_class, cls) for cls in _POLICY_CLASSES
}
CONCEPT_METHODS = tuple(name for name, (_, cls) in POLICIES.items() if issubclass(cls, ConceptPolicy))


def _entry(method: str) -> tuple[type[ACTConfig], type[ACTPolicy]]:
    if method not in POLICIES:
        raise ValueError(f"unknown method {method!r}; expected one of {sorted(POLICIES)}")
    return POLICIES[method]


def make_config(method: str, preset: str = "paper", **overrides: Any) -> ACTConfig:
    """Config for ``method`` from a preset plus field overrides (e.g. ``concept_schema=...``)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; expected one of {sorted(PRESETS)}")
    config_cls, _ = _entry(method)
    # A preset may set method-specific fields (e.g. ConceptACT's); other methods skip those. Overrides are
    # not filtered, so a misspelt field still fails.
    known = {f.name for f in dataclasses.fields(config_cls)}
    values = {**{k: v for k, v in PRESETS[preset].items() if k in known}, **overrides}
    if int(overrides.get("n_action_steps", 1)) != 1 and "temporal_ensemble_coeff" not in overrides:
        values["temporal_ensemble_coeff"] = None  # chunk execution asked for: the preset's ensembling yields
    if method not in CONCEPT_METHODS:
        values.pop("concept_schema", None)  # plain ACT ignores concepts rather than failing on them
    return config_cls(**values)


def make_policy(config: ACTConfig, stats: Mapping[str, Mapping] | None = None) -> ACTPolicy:
    for config_cls, policy_cls in POLICIES.values():
        if type(config) is config_cls:
            return policy_cls(config, stats)
    raise TypeError(f"no policy registered for config type {type(config).__name__}")


def load_policy(directory: str | Path, map_location: str = "cpu") -> ACTPolicy:
    """Load a checkpoint of any registered type (dispatching on config.json's ``type``), ours or one that
    ``lerobot-train`` wrote with the ``lerobot_policy_conceptact`` plugin.
    """
    from conceptact.policies.lerobot_checkpoint import is_lerobot_checkpoint, load_lerobot_checkpoint

    if is_lerobot_checkpoint(directory):
        return load_lerobot_checkpoint(directory, map_location=map_location)
    kind = read_config(directory)["type"]
    if kind not in POLICIES:
        raise CheckpointError(
            f"{Path(directory) / 'config.json'}: unknown policy type {kind!r}; expected one of {sorted(POLICIES)}"
        )
    return POLICIES[kind][1].from_pretrained(directory, map_location=map_location)


def count_parameters(policy: ACTPolicy) -> int:
    return sum(p.numel() for p in policy.parameters())


# Concept classes of the paper's parameter table (appendix, Table "ConceptACT" hyper-parameters).
PAPER_SCHEMAS: dict[str, ConceptSchema] = {
    "sorting": ConceptSchema(
        (
            ConceptClass("shape", ("cube", "rectangle", "cylinder")),
            ConceptClass("color", ("red", "green", "yellow", "blue")),
            ConceptClass("target", ("A", "B")),
        )
    ),
    "ordering": ConceptSchema(
        tuple(
            ConceptClass(f"object_{i}_{kind}", values)
            for i in range(3)
            for kind, values in (
                ("shape", ("cube", "rectangle", "cylinder")),
                ("color", ("red", "green", "yellow", "blue")),
            )
        )
        + (ConceptClass("ordering", ("123", "231", "312")),)
    ),
}
# The paper's appendix table, in parameters.
PAPER_PARAMETER_COUNTS = {
    "sorting": {"act": 51.6e6, "conceptact": 56.1e6, "conceptact-heads": 51.8e6, "lav-act": 151.8e6},
    "ordering": {"act": 51.6e6, "conceptact": 61.3e6, "conceptact-heads": 52.1e6, "lav-act": 151.8e6},
}
# What the counts include where they differ in kind: ours count a policy's own network; LAV-ACT's frozen
# text encoder is loaded beside it (all-MiniLM-L6-v2, 22.7 M) and the paper's figure includes its Voltron.
PARAMETER_NOTES = {
    "lav-act": "policy network only (ACT + FiLM); the frozen text encoder adds 22.7M (all-MiniLM-L6-v2) "
    "and is not trained; the paper's 151.8M includes its frozen Voltron (v-cond) encoder"
}


def parameter_table(preset: str = "paper", methods: tuple[str, ...] | None = None) -> dict[str, dict[str, int]]:
    """Parameter count of each method for each paper task (6-D state/action, two cameras)."""
    methods = methods or tuple(POLICIES)
    table: dict[str, dict[str, int]] = {}
    for task, schema in PAPER_SCHEMAS.items():
        table[task] = {}
        for method in methods:
            # Counting needs no weights: never attempt an ImageNet download for it.
            config = make_config(method, preset, concept_schema=schema, pretrained_backbone=False)
            table[task][method] = count_parameters(make_policy(config))
    return table
