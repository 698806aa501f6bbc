"""The closed sets a config field may take, as ``Literal`` types: a type checker flags a typo where it is
typed, and ``check_choice`` flags it at run time with the field's name and the allowed values
(``check_fields`` does the same for the keys of a config file's table).

Tests hold each set equal to the registry it names (policies, presets, tasks, rules), so they cannot drift.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal, get_args

Method = Literal["act", "conceptact", "conceptact-heads", "lav-act"]
Preset = Literal["paper", "cpu"]
TaskName = Literal["sorting", "ordering"]
Rule = Literal["prose", "formula", "default"]  # sorting's two variants; ordering has one rule set, "default"
Split = Literal["train", "eval", "all"]


def check_choice(where: str, value: Any, choices: Any, optional: bool = False) -> None:
    """Raise ``ValueError`` naming ``where`` unless ``value`` is one of the ``Literal`` type ``choices``."""
    if optional and value is None:
        return
    allowed = get_args(choices)
    if value not in allowed:
        raise ValueError(f"{where}={value!r}: expected one of {list(allowed)}" + (" or None" if optional else ""))


def check_fields(where: str, data: Any, cls: type, what: str = "field") -> None:
    """Raise ``ValueError`` naming ``where`` and every key of ``data`` that is not a field of dataclass ``cls``."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{where}: unknown {what}(s) {unknown}; known: {sorted(known)}")
