"""Concept interventions (Koh et al., 2020): set what a concept layer attends to and watch the actions.

An intervention names a concept class and either one of its values (the attention α^(j) becomes that value's
one-hot at every token and every query) or ``uniform`` (every value weighted alike: the class then carries no
information). ``all=uniform`` ablates every class. Only ConceptACT-Transformer builds its output from the
concept values (o = Σ α·V), so only it can be intervened on; Heads and LAV-ACT have no concept pathway into
the actions, and asking them is an error rather than a silent no-op.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from conceptact.concepts import ConceptSchema

UNIFORM = "uniform"
ALL = "all"


class InterventionError(ValueError):
    """An intervention that names no class of the schema, no value of its class, or a policy that cannot
    take one.
    """


def parse_interventions(items: list[str] | None) -> dict[str, str]:
    """``["target=B", "color=red"]`` (the CLI's ``--intervene``) → ``{"target": "B", "color": "red"}``."""
    out: dict[str, str] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise InterventionError(f"--intervene {item!r}: expected CLASS=VALUE (e.g. target=B, color=uniform)")
        name = name.strip()
        if name in out:
            raise InterventionError(f"--intervene {item!r}: class {name!r} is already set to {out[name]!r}")
        out[name] = value.strip()
    return out


def check_interventions(schema: ConceptSchema | None, interventions: Mapping[str, str], method: str) -> None:
    """Raise ``InterventionError`` naming the class, the value and what is allowed, or the method."""
    if not interventions:
        return
    if schema is None or method != "conceptact":
        raise InterventionError(
            f"method {method!r} has no concept pathway into its actions (its concepts, if any, are read out by "
            "heads beside the action decoder): interventions need a ConceptACT-Transformer policy (conceptact)"
        )
    for name, value in interventions.items():
        if name == ALL:
            if value != UNIFORM:
                raise InterventionError(f"intervention all={value!r}: 'all' takes only 'uniform'")
            continue
        if name not in schema.names:
            raise InterventionError(f"intervention {name}={value}: no concept class {name!r}; classes: {schema.names}")
        values = list(schema.classes[schema.names.index(name)].values)
        if value != UNIFORM and value not in values:
            raise InterventionError(
                f"intervention {name}={value}: {value!r} is not a value of {name!r}; values: {values} or 'uniform'"
            )


def forced_attention(schema: ConceptSchema, interventions: Mapping[str, str]) -> list[torch.Tensor | None]:
    """Per class (schema order), the attention row every token gets, or None where the class is left alone."""
    everything = interventions.get(ALL) == UNIFORM
    rows: list[torch.Tensor | None] = []
    for cls in schema.classes:
        value = UNIFORM if everything else interventions.get(cls.name)
        if value is None:
            rows.append(None)
        elif value == UNIFORM:
            rows.append(torch.full((len(cls.values),), 1.0 / len(cls.values)))
        else:
            row = torch.zeros(len(cls.values))
            row[list(cls.values).index(value)] = 1.0
            rows.append(row)
    return rows
