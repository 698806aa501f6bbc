"""Task 1 (sorting, paper appendix A): pick one object and put it into area A or B by a shape–colour rule.

The paper's equation and its prose disagree (SPEC §3); both are implemented:

- ``prose`` (default, the rule the paper's text states): A iff red ∨ (rectangle ∧ colour ≠ yellow), "red
  coloration regardless of shape, or rectangular shape with any non-yellow color";
- ``formula`` (the paper's equation): A iff (cube ∧ colour ∈ {red, green}) ∨ (cylinder ∧ blue).

10 shape–colour pairs × 5 locations = 50 configurations (the paper says 42 without naming the missing
ones); red cubes and yellow rectangles at every location (10) are held out for evaluation, as in the paper,
which says the split "ensures evaluation includes objects that test both branches of the sorting rule".

Only ``prose`` makes that hold-out a question the training data can answer. Under it the held-out red cube
tests branch 1 (every red training object goes to A, while cubes otherwise go to B) and the yellow
rectangle tests the exception of branch 2 (every other rectangle goes to A, every yellow object to B): each
conflicts with one cue and is answered by the rule's principle as the training data shows it. Under
``formula`` every red training object (rectangle, cylinder) goes to B and a cube goes to A only when green,
so nothing in the training data says that a red cube belongs in A: a learner that generalises from what it
saw carries it to B, and the held-out test measures the data, not the learner.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Literal

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.sim.layout import COLORS, OBJECT_TYPES, SHAPES, SORTING_LAYOUT
from conceptact.sim.tasks import Configuration, ObjectState, Task

Rule = Literal["formula", "prose"]
RULES: tuple[Rule, ...] = ("prose", "formula")
DEFAULT_RULE: Rule = "prose"
# What a sorting artefact saved without a rule (before the rule was recorded) was made under: the default then.
LEGACY_RULE: Rule = "formula"
HELD_OUT: frozenset[tuple[str, str]] = frozenset({("cube", "red"), ("rectangle", "yellow")})
LOCATIONS = tuple(s.name for s in SORTING_LAYOUT.pickups)
AREAS = tuple(s.name for s in SORTING_LAYOUT.areas)

GENERIC_DESCRIPTION = "Pick up the object and place it in the correct area"
# A demonstration takes about 135–170 steps (≈ 5 s at 30 Hz); a policy gets 10 s.
MAX_EPISODE_STEPS = 300

# Scores (paper appendix A): 0 failed grasp, 1 grasped but not placed, 2 placed in the wrong area, 3 correct.
FAILED_GRASP, GRASPED, WRONG_AREA, CORRECT_AREA = 0, 1, 2, 3

CONCEPT_SCHEMA = ConceptSchema(
    (
        ConceptClass("shape", SHAPES),
        ConceptClass("color", COLORS),
        ConceptClass("location", LOCATIONS),
        ConceptClass("target", AREAS),
    )
)


def target_area(shape: str, color: str, rule: Rule = DEFAULT_RULE) -> str:
    """The area an object belongs in under ``rule``."""
    if rule == "formula":
        in_a = (shape == "cube" and color in ("red", "green")) or (shape == "cylinder" and color == "blue")
    elif rule == "prose":
        in_a = color == "red" or (shape == "rectangle" and color != "yellow")
    else:
        raise ValueError(f"unknown sorting rule {rule!r}; expected one of {list(RULES)}")
    return "A" if in_a else "B"


def consistent_rules(episodes: Iterable[Mapping[str, str]]) -> list[Rule]:
    """The rules under which every episode's ``target`` is right for its shape and colour (episodes lacking one
    of the three say nothing): how a dataset that does not record its rule still tells which it follows.
    """
    known = [e for e in episodes if all(e.get(k) is not None for k in ("shape", "color", "target"))]
    if not known:
        return list(RULES)
    return [r for r in RULES if all(target_area(e["shape"], e["color"], r) == e["target"] for e in known)]


def describe(shape: str, color: str, location: str, area: str) -> str:
    """What a person would write for the episode: the object, where it lies, where it goes (LAV-ACT's input)."""
    return f"Pick up the {color} {shape} at location {location} and place it in area {area}"


def configurations(rule: Rule = DEFAULT_RULE) -> tuple[Configuration, ...]:
    configs = []
    for shape, color in OBJECT_TYPES:
        area = target_area(shape, color, rule)
        for location in LOCATIONS:
            configs.append(
                Configuration(
                    id=f"{shape}-{color}-{location}",
                    split="eval" if (shape, color) in HELD_OUT else "train",
                    objects=({"shape": shape, "color": color, "location": location},),
                    target=area,
                    concepts={"shape": shape, "color": color, "location": location, "target": area},
                    description=describe(shape, color, location, area),
                )
            )
    return tuple(configs)


class SortingTask(Task):
    def score(self, config: Configuration, objects: list[ObjectState]) -> int:
        """0–3 from the object's state now; 'placed' means resting in an area and released."""
        (obj,) = objects
        if not obj.grasped:
            return FAILED_GRASP
        area = self.placed_area(obj)
        if area is None:
            return GRASPED
        return CORRECT_AREA if area == config.target else WRONG_AREA

    def placed_area(self, obj: ObjectState) -> str | None:
        """The area the object rests in, released on the table; None when it rests in none."""
        if obj.resting and not obj.touching_gripper and obj.bottom_z < 0.01:
            for area in self.layout.areas:
                if area.contains(obj.pos[0], obj.pos[1]):
                    return area.name
        return None

    def object_type(self, config: Configuration) -> str:
        (obj,) = config.objects
        return f"{obj['color']} {obj['shape']}"

    def outcome(self, config: Configuration, objects: list[ObjectState]) -> dict:
        """Where the object ended: an area name, or None (never grasped, still held, or outside both)."""
        (obj,) = objects
        return {"area": self.placed_area(obj) if obj.grasped else None}


def make_task(rule: str | None = None) -> SortingTask:
    rule = rule or DEFAULT_RULE
    if rule not in RULES:
        raise ValueError(f"unknown sorting rule {rule!r}; expected one of {list(RULES)}")
    return SortingTask(
        name="sorting",
        rule=rule,
        concept_schema=CONCEPT_SCHEMA,
        generic_description=GENERIC_DESCRIPTION,
        max_score=CORRECT_AREA,
        max_episode_steps=MAX_EPISODE_STEPS,
        layout=SORTING_LAYOUT,
        configurations=configurations(rule),
    )
