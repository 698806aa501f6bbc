"""Task 2 (ordering, paper appendix B): stack three objects in one area in the order the rules dictate.

The paper's constraints are written below as declarative rules over a bottom-to-top sequence. An object
*set* is a configuration when exactly one ordering of it satisfies every rule, so the order can be inferred
from what is on the table. Enumerating the 120 three-object sets of the ten object types gives **24** such
sets (41 have at least one valid order); the paper reports 26 without listing them, so the difference
cannot be traced. We hold out the 6 sets in ``HELD_OUT`` for evaluation (the paper: 6 of 26).

Each set is laid out on zones 1–3 in one of three rotations, the episode's ``ordering`` concept: ``"231"``
means the bottom object lies on zone 2, the middle one on zone 3 and the top one on zone 1, i.e. the zones
in the order they are picked. Concepts ``object_i_shape`` / ``object_i_color`` describe the object lying on
zone i+1 (what a camera sees), so the stack order follows from the objects and the ordering together.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import combinations, permutations

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.sim.layout import COLORS, OBJECT_TYPES, ORDERING_LAYOUT, SHAPES
from conceptact.sim.tasks import Configuration, ObjectState, Task

ObjectType = tuple[str, str]  # (shape, color)
Stack = tuple[ObjectType, ObjectType, ObjectType]  # bottom to top

COLOR_RANK = {"red": 0, "green": 0, "yellow": 1, "blue": 2}  # {red, green} ≺ yellow ≺ blue


def _count(stack: Stack, shape: str) -> int:
    return sum(s == shape for s, _ in stack)


# Each rule: (name, predicate over a bottom-to-top stack). Positions are 0-based here, 1-based in the paper.
RULES: tuple[tuple[str, Callable[[Stack], bool]], ...] = (
    ("1 <= #rectangle <= 2", lambda st: 1 <= _count(st, "rectangle") <= 2),
    ("#cube <= 2", lambda st: _count(st, "cube") <= 2),
    ("#cylinder <= 1", lambda st: _count(st, "cylinder") <= 1),
    ("cylinder only at position 3", lambda st: all(s != "cylinder" for s, _ in st[:2])),
    ("rectangle only at positions 1-2", lambda st: st[2][0] != "rectangle"),
    (
        "colour rank non-decreasing upwards",
        lambda st: all(COLOR_RANK[a[1]] <= COLOR_RANK[b[1]] for a, b in zip(st, st[1:], strict=False)),
    ),
    ("identical colours adjacent", lambda st: not (st[0][1] == st[2][1] != st[1][1])),
)


def is_valid(stack: Sequence[ObjectType]) -> bool:
    return all(rule(tuple(stack)) for _, rule in RULES)


def enumerate_stacks() -> list[Stack]:
    """Every object set with a unique valid order, as that order, sorted for stable ids."""
    unique = []
    for combo in combinations(OBJECT_TYPES, 3):
        valid = [p for p in permutations(combo) if is_valid(p)]
        if len(valid) == 1:
            unique.append(valid[0])
    return sorted(unique)


# Held-out object sets (bottom to top). Chosen by hand to span the stack patterns cube/rect/cylinder,
# rect/cube/cylinder, rect/rect/cube and rect/rect/cylinder, while every object type still appears in
# training at the same stack position.
HELD_OUT: frozenset[Stack] = frozenset(
    {
        (("cube", "red"), ("rectangle", "yellow"), ("cylinder", "blue")),
        (("cube", "green"), ("rectangle", "blue"), ("cylinder", "blue")),
        (("rectangle", "green"), ("cube", "yellow"), ("cylinder", "blue")),
        (("rectangle", "green"), ("rectangle", "yellow"), ("cube", "yellow")),
        (("rectangle", "green"), ("rectangle", "red"), ("cylinder", "red")),
        (("rectangle", "red"), ("rectangle", "blue"), ("cylinder", "blue")),
    }
)
ORDERINGS = ("123", "231", "312")
ZONES = tuple(s.name for s in ORDERING_LAYOUT.pickups)
AREA = ORDERING_LAYOUT.areas[0].name

GENERIC_DESCRIPTION = "Stack the three objects in the collection area in the correct order"
# A demonstration takes about 420–500 steps (three pick-and-places); a policy gets 25 s.
MAX_EPISODE_STEPS = 750
POINTS_PER_POSITION = 2

CONCEPT_SCHEMA = ConceptSchema(
    (
        *(ConceptClass(f"object_{i}_shape", SHAPES) for i in range(3)),
        *(ConceptClass(f"object_{i}_color", COLORS) for i in range(3)),
        ConceptClass("ordering", ORDERINGS),
    )
)


def describe(stack: Stack) -> str:
    names = [f"the {c} {s}" for s, c in stack]
    return f"Stack {names[0]}, then {names[1]}, then {names[2]} in the collection area"


def configurations() -> tuple[Configuration, ...]:
    configs = []
    for index, stack in enumerate(enumerate_stacks()):
        for ordering in ORDERINGS:
            by_zone = {ordering[k]: stack[k] for k in range(3)}  # zone name -> object
            objects = tuple({"shape": by_zone[z][0], "color": by_zone[z][1], "zone": z} for z in ZONES)
            concepts = {f"object_{i}_{key}": o[key] for i, o in enumerate(objects) for key in ("shape", "color")}
            concepts["ordering"] = ordering
            configs.append(
                Configuration(
                    id=f"s{index:02d}-{ordering}",
                    split="eval" if stack in HELD_OUT else "train",
                    objects=objects,
                    target=ordering,
                    concepts=concepts,
                    description=describe(stack),
                )
            )
    return tuple(configs)


def stack_levels(objects: list[ObjectState], area_contains: Callable[[float, float], bool]) -> list[int]:
    """Indices of the objects forming the stack in the area, bottom first: each level rests (released)
    on the table or on the level below it. Stops at the first missing level.
    """
    placed = [
        i for i, o in enumerate(objects) if o.resting and not o.touching_gripper and area_contains(o.pos[0], o.pos[1])
    ]
    levels: list[int] = []
    support_top = 0.0
    below = None
    while True:
        nxt = [
            i
            for i in placed
            if i not in levels
            and abs(objects[i].bottom_z - support_top) < 0.012
            and (below is None or _overlaps(objects[i], objects[below]))
        ]
        if not nxt:
            return levels
        below = min(nxt, key=lambda i: objects[i].bottom_z)
        levels.append(below)
        support_top = objects[below].top_z


def _overlaps(upper: ObjectState, lower: ObjectState, reach: float = 0.035) -> bool:
    return abs(upper.pos[0] - lower.pos[0]) < reach and abs(upper.pos[1] - lower.pos[1]) < reach


POSITIONS = ("bottom", "middle", "top")


class OrderingTask(Task):
    def object_type(self, config: Configuration) -> str:
        """The object set (its three rotations share it)."""
        return config.id.split("-")[0]

    def outcome(self, config: Configuration, objects: list[ObjectState]) -> dict:
        """Why an episode scored what it did. Per stack position, for the object that belongs there: was it
        ``picked`` (ever grasped), is it ``in_area`` (resting there, released), and is it ``at_position``
        (what the score counts). ``stack``: the zones of the objects forming the stack, bottom first;
        ``first_pick``: the zone of the first object grasped (None: none), right when it is the bottom's.
        """
        area = self.layout.areas[0]
        zone_of = [o["zone"] for o in config.objects]
        levels = stack_levels(objects, area.contains)
        positions = {}
        for k, name in enumerate(POSITIONS):
            i = zone_of.index(config.target[k])  # the object that belongs at position k
            o = objects[i]
            positions[name] = {
                "zone": zone_of[i],
                "picked": o.grasped,
                "in_area": o.resting and not o.touching_gripper and area.contains(o.pos[0], o.pos[1]),
                "at_position": k < len(levels) and levels[k] == i,
            }
        first = [i for i, o in enumerate(objects) if o.grasp_rank == 0]
        return {
            "positions": positions,
            "stack": [zone_of[i] for i in levels],
            "first_pick": zone_of[first[0]] if first else None,
            "first_pick_correct": bool(first) and zone_of[first[0]] == config.target[0],
        }

    def score(self, config: Configuration, objects: list[ObjectState]) -> int:
        """2 points per stack position holding the right object; ``objects`` follow ``config.objects``."""
        area = self.layout.areas[0]
        zone_of = [o["zone"] for o in config.objects]
        levels = stack_levels(objects, area.contains)
        return POINTS_PER_POSITION * sum(zone_of[i] == config.target[k] for k, i in enumerate(levels[:3]))


def make_task(rule: str | None = None) -> OrderingTask:
    # One rule set; the sorting variants' names are accepted (and ignored) so callers can pass one
    # ``rule`` setting to either task.
    if rule not in (None, "default", "formula", "prose"):
        raise ValueError(f"task 'ordering' has a single rule set ('default'); got rule={rule!r}")
    return OrderingTask(
        name="ordering",
        rule="default",
        concept_schema=CONCEPT_SCHEMA,
        generic_description=GENERIC_DESCRIPTION,
        max_score=3 * POINTS_PER_POSITION,
        max_episode_steps=MAX_EPISODE_STEPS,
        layout=ORDERING_LAYOUT,
        configurations=configurations(),
    )
