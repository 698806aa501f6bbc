"""Task definitions shared by both benchmarks: configurations, splits, concept schemas, and the registry.

A *configuration* is one fully specified episode setup (which objects lie where, what the right outcome
is); the env places it with small random jitter, so many episodes share a configuration. The physical
scoring of an episode lives with each task (``sorting.py``, ``ordering.py``) and reads ``ObjectState``s the
env measures from the physics.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from conceptact.concepts import ConceptSchema
from conceptact.sim.layout import Layout

Split = Literal["train", "eval"]
SPLITS: tuple[Split, ...] = ("train", "eval")


@dataclass(frozen=True)
class Configuration:
    """One episode setup. ``objects`` are dicts with ``shape``, ``color`` and ``location`` (sorting) or
    ``zone`` (ordering); ``target`` is the right area (sorting) or the stack order of zones (ordering).
    """

    id: str
    split: Split
    objects: tuple[Mapping[str, str], ...]
    target: str
    concepts: Mapping[str, str]
    description: str

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "split": self.split,
            "objects": [dict(o) for o in self.objects],
            "target": self.target,
            "concepts": dict(self.concepts),
            "description": self.description,
        }


@dataclass(frozen=True)
class ObjectState:
    """What scoring needs to know about one object at one instant, measured by the env from the physics."""

    shape: str
    color: str
    pos: tuple[float, float, float]
    bottom_z: float  # height of the object's lowest point above the table
    top_z: float
    resting: bool  # slow enough to count as placed
    touching_gripper: bool
    grasped: bool  # has been lifted clear of the table while held by the fingers, at any time so far
    grasp_rank: int | None = None  # 0 for the first object grasped in the episode, 1 the next…; None: never


@dataclass(frozen=True)
class Task:
    """A benchmark task. Subclasses add ``score``; everything else is data."""

    name: str
    rule: str
    concept_schema: ConceptSchema
    generic_description: str
    max_score: int
    max_episode_steps: int
    layout: Layout
    configurations: tuple[Configuration, ...]
    _by_id: dict[str, Configuration] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_id = {c.id: c for c in self.configurations}
        if len(by_id) != len(self.configurations):
            raise ValueError(f"task {self.name!r}: duplicate configuration ids")
        object.__setattr__(self, "_by_id", by_id)

    def configurations_for(self, split: Split | None) -> list[Configuration]:
        """The configurations of one split (``None``: all of them)."""
        if split is None:
            return list(self.configurations)
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {list(SPLITS)}")
        return [c for c in self.configurations if c.split == split]

    def spread_configurations(self, split: Split | None, n: int) -> list[Configuration]:
        """``n`` configurations of ``split`` spread over its list (every other one first, then the rest), so a
        short evaluation on training configurations still covers every object type and location.
        """
        chosen = self.configurations_for(split)
        return (chosen[::2] + chosen[1::2])[:n]

    def configuration(self, config_id: str) -> Configuration:
        try:
            return self._by_id[config_id]
        except KeyError:
            raise KeyError(
                f"task {self.name!r} has no configuration {config_id!r}; see `conceptact tasks show {self.name}`"
            ) from None

    def score(self, config: Configuration, objects: list[ObjectState]) -> int:
        raise NotImplementedError

    def object_type(self, config: Configuration) -> str:
        """The group a configuration's episodes are tabled under (per-object results); default: its id."""
        return config.id

    def outcome(self, config: Configuration, objects: list[ObjectState]) -> dict:
        """What the final state says beyond the score (why an episode failed); empty unless a task adds it."""
        return {}


_TASK_MODULES = {"sorting": "conceptact.sim.sorting", "ordering": "conceptact.sim.ordering"}


def task_names() -> list[str]:
    return list(_TASK_MODULES)


def get_task(name: str, rule: str | None = None) -> Task:
    """Build a task by name. ``rule`` picks the sorting rule variant (``prose`` default, ``formula``)."""
    if name not in _TASK_MODULES:
        raise ValueError(f"unknown task {name!r}; expected one of {task_names()}")
    return importlib.import_module(_TASK_MODULES[name]).make_task(rule)
