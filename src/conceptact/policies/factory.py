"""Loading any checkpoint (ours or LeRobot's), parameter counts and the paper's parameter table; the registry
itself is ``registry.py`` (re-exported here).
"""

from __future__ import annotations

from pathlib import Path

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.policies.act import ACTPolicy
from conceptact.policies.common.pretrained import CheckpointError, read_config
from conceptact.policies.lerobot_checkpoint import is_lerobot_checkpoint, load_lerobot_checkpoint
from conceptact.policies.registry import CONCEPT_METHODS, POLICIES, config_class, make_config, make_policy

__all__ = [
    "CONCEPT_METHODS",
    "POLICIES",
    "config_class",
    "count_parameters",
    "load_policy",
    "make_config",
    "make_policy",
    "parameter_table",
]


def load_policy(directory: str | Path, map_location: str = "cpu") -> ACTPolicy:
    """Load a checkpoint of any registered type (dispatching on config.json's ``type``), ours or one that
    ``lerobot-train`` wrote with the ``lerobot_policy_conceptact`` plugin.
    """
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
