"""The policy registry: method name → (config class, policy class), and making a config or policy from a name.

Its own module, so that loaders of other formats (``lerobot_checkpoint.py``) use it while ``factory.py``
dispatches to them, with no import running back.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from conceptact.choices import check_overrides
from conceptact.policies.act import ACTConfig, ACTPolicy
from conceptact.policies.act.configuration_act import PRESETS
from conceptact.policies.common.concept_policy import ConceptPolicy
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


def config_class(method: str) -> type[ACTConfig]:
    """The policy config dataclass of ``method`` (ValueError naming the methods for an unknown one)."""
    return _entry(method)[0]


def make_config(method: str, preset: str = "paper", **overrides: Any) -> ACTConfig:
    """Config for ``method`` from a preset plus field overrides (e.g. ``concept_schema=...``); an unknown field
    or a value of the wrong type fails in one line naming it (``choices.check_overrides``).
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; expected one of {sorted(PRESETS)}")
    config_cls, _ = _entry(method)
    ignored = {"concept_schema"} if method not in CONCEPT_METHODS else set()  # plain ACT ignores concepts
    check_overrides("policy", {k: v for k, v in overrides.items() if k not in ignored}, config_cls, "policy field")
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
