"""Concept schemas: the ordered classes an episode is annotated with, and their named values.

A schema is part of a policy's config (it fixes the concept layer's shapes) and of a dataset's
``meta/concepts.json``; both sides encode an episode's concepts as one value index per class, with
``UNKNOWN_CONCEPT`` (-1) for a class the episode lacks, which is masked out of the loss (paper §3.1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from conceptact.constants import UNKNOWN_CONCEPT


@dataclass(frozen=True)
class ConceptClass:
    """One concept class T_j, e.g. ``color`` with values ``("red", "green", "yellow", "blue")``."""

    name: str
    values: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", tuple(str(v) for v in self.values))
        if not self.name or not isinstance(self.name, str):
            raise ValueError(f"concept class name must be a non-empty string, got {self.name!r}")
        if len(self.values) < 2:
            raise ValueError(f"concept class {self.name!r} needs at least 2 values, got {list(self.values)}")
        if len(set(self.values)) != len(self.values):
            raise ValueError(f"concept class {self.name!r} has duplicate values: {list(self.values)}")

    def index(self, value: str | int) -> int:
        """Value name (or its number as a string / int) → index; clear error otherwise."""
        if isinstance(value, bool):
            raise ValueError(f"concept {self.name!r}: {value!r} is not a value")
        if isinstance(value, int):
            if 0 <= value < len(self.values):
                return value
            raise ValueError(f"concept {self.name!r}: index {value} out of range 0..{len(self.values) - 1}")
        text = str(value)
        if text in self.values:
            return self.values.index(text)
        raise ValueError(f"concept {self.name!r}: unknown value {text!r}; expected one of {list(self.values)}")


@dataclass(frozen=True)
class ConceptSchema:
    """Ordered concept classes; the order fixes the column of each class in ``(B, K)`` target tensors."""

    classes: tuple[ConceptClass, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "classes", tuple(self.classes))
        names = [c.name for c in self.classes]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"concept schema has duplicate class names: {dupes}")

    # --- construction / serialisation -------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Sequence[str]] | Sequence[Mapping]) -> ConceptSchema:
        """Accepts ``{"color": [...], ...}`` (ordered) or ``[{"name": ..., "values": [...]}, ...]``."""
        if isinstance(data, Mapping):
            return cls(tuple(ConceptClass(k, tuple(v)) for k, v in data.items()))
        classes = []
        for i, item in enumerate(data):
            if not isinstance(item, Mapping) or "name" not in item or "values" not in item:
                raise ValueError(f"concept schema entry {i}: expected {{'name': ..., 'values': [...]}}, got {item!r}")
            classes.append(ConceptClass(item["name"], tuple(item["values"])))
        return cls(tuple(classes))

    def to_list(self) -> list[dict]:
        return [{"name": c.name, "values": list(c.values)} for c in self.classes]

    # --- queries ----------------------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return [c.name for c in self.classes]

    @property
    def sizes(self) -> list[int]:
        return [len(c.values) for c in self.classes]

    def __len__(self) -> int:
        return len(self.classes)

    def __getitem__(self, name: str) -> ConceptClass:
        for c in self.classes:
            if c.name == name:
                return c
        raise KeyError(f"unknown concept class {name!r}; schema has {self.names}")

    # --- encoding ---------------------------------------------------------------------------------
    def encode(self, values: Mapping[str, str | int | None]) -> list[int]:
        """Episode values ``{class: value}`` → per-class indices, ``-1`` where a class is missing."""
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise ValueError(f"unknown concept class(es) {unknown}; schema has {self.names}")
        out = []
        for c in self.classes:
            v = values.get(c.name)
            out.append(UNKNOWN_CONCEPT if v is None else c.index(v))
        return out

    def decode(self, indices: Sequence[int]) -> dict[str, str | None]:
        if len(indices) != len(self.classes):
            raise ValueError(f"expected {len(self.classes)} concept indices, got {len(indices)}")
        out: dict[str, str | None] = {}
        for c, i in zip(self.classes, indices):
            i = int(i)
            if i == UNKNOWN_CONCEPT:
                out[c.name] = None
            elif 0 <= i < len(c.values):
                out[c.name] = c.values[i]
            else:
                raise ValueError(f"concept {c.name!r}: index {i} out of range 0..{len(c.values) - 1}")
        return out
