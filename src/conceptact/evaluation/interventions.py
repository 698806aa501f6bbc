"""Whether an intervened episode's outcome *followed* the intervention (``EvalConfig.interventions``).

- sorting, ``target=X``: the object ended in area X;
- sorting, an attribute (``color``, ``shape``, ``location``): the object ended where the task's rule sends an
  object with that attribute and its other attributes as they are (a location leaves the rule's answer as it
  was); with ``target`` also set, ``target`` is what the object should follow;
- ordering, ``ordering=231``: the stack, bottom first, is zones 2, 3, 1;
- anything else (``uniform`` ablations, ordering's per-zone object classes): None. An ablation has no
  direction to follow; what it does shows in the score under the task's own rule, recorded beside.
"""

from __future__ import annotations

from collections.abc import Mapping

from conceptact.policies.common.interventions import ALL, UNIFORM
from conceptact.sim.tasks import Configuration


def directed(interventions: Mapping[str, str] | None) -> dict[str, str]:
    """The interventions that set a value (ablations and ``all`` left out)."""
    return {k: v for k, v in (interventions or {}).items() if k != ALL and v != UNIFORM}


def followed(task: str, rule: str | None, config: Configuration, outcome: Mapping, interventions) -> bool | None:
    """See the module docstring; ``outcome`` is the task's account of the final state (``Task.outcome``)."""
    values = directed(interventions)
    if task == "sorting":
        from conceptact.sim.sorting import DEFAULT_RULE, target_area

        if "target" in values:
            expected = values["target"]
        elif values.keys() & {"shape", "color", "location"}:
            concepts = {**config.concepts, **values}
            expected = target_area(concepts["shape"], concepts["color"], rule or DEFAULT_RULE)
        else:
            return None
        return outcome.get("area") == expected
    if task == "ordering" and "ordering" in values:
        return list(outcome.get("stack", [])) == list(values["ordering"])
    return None
