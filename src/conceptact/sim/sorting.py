"""Task 1 (sorting, paper appendix A): pick one object and put it into area A or B by a shape–colour rule.

The paper's equation and its prose disagree (SPEC §3); both are implemented:

- ``formula`` (default, the equation): A iff (cube ∧ colour ∈ {red, green}) ∨ (cylinder ∧ blue);
- ``prose`` (the sentence after it): A iff red ∨ (rectangle ∧ colour ≠ yellow).

10 shape–colour pairs × 5 locations = 50 configurations (the paper says 42 without naming the missing
ones); red cubes and yellow rectangles at every location (10) are held out for evaluation, as in the paper.
"""

from __future__ import annotations

from typing import Literal

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.sim.layout import COLORS, OBJECT_TYPES, SHAPES, SORTING_LAYOUT
from conceptact.sim.tasks import Configuration, ObjectState, Task

Rule = Literal["formula", "prose"]
RULES: tuple[Rule, ...] = ("formula", "prose")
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


def target_area(shape: str, color: str, rule: Rule = "formula") -> str:
    """The area an object belongs in under ``rule``."""
    if rule == "formula":
        in_a = (shape == "cube" and color in ("red", "green")) or (shape == "cylinder" and color == "blue")
    elif rule == "prose":
        in_a = color == "red" or (shape == "rectangle" and color != "yellow")
    else:
        raise ValueError(f"unknown sorting rule {rule!r}; expected one of {list(RULES)}")
    return "A" if in_a else "B"


def describe(shape: str, color: str, location: str, area: str) -> str:
    """What a person would write for the episode: the object, where it lies, where it goes (LAV-ACT's input)."""
    return f"Pick up the {color} {shape} at location {location} and place it in area {area}"


def configurations(rule: Rule = "formula") -> tuple[Configuration, ...]:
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
        if obj.resting and not obj.touching_gripper and obj.bottom_z < 0.01:
            for area in self.layout.areas:
                if area.contains(obj.pos[0], obj.pos[1]):
                    return CORRECT_AREA if area.name == config.target else WRONG_AREA
        return GRASPED


def make_task(rule: str | None = None) -> SortingTask:
    rule = rule or "formula"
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
