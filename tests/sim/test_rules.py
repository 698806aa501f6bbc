"""Task rules, enumeration and splits, checked against hand-written tables and an independent brute force."""

from itertools import permutations, product

import pytest

from conceptact.sim import get_task
from conceptact.sim.ordering import HELD_OUT, enumerate_stacks
from conceptact.sim.sorting import consistent_rules, target_area

# (shape, color) -> area, written out by hand from SPEC §3 / the paper's equation and prose.
FORMULA = {
    ("cube", "red"): "A",
    ("cube", "green"): "A",
    ("cube", "yellow"): "B",
    ("rectangle", "red"): "B",
    ("rectangle", "blue"): "B",
    ("rectangle", "green"): "B",
    ("rectangle", "yellow"): "B",
    ("cylinder", "red"): "B",
    ("cylinder", "blue"): "A",
    ("cylinder", "green"): "B",
}
PROSE = {
    ("cube", "red"): "A",
    ("cube", "green"): "B",
    ("cube", "yellow"): "B",
    ("rectangle", "red"): "A",
    ("rectangle", "blue"): "A",
    ("rectangle", "green"): "A",
    ("rectangle", "yellow"): "B",
    ("cylinder", "red"): "A",
    ("cylinder", "blue"): "B",
    ("cylinder", "green"): "B",
}


@pytest.mark.parametrize("rule,table", [("formula", FORMULA), ("prose", PROSE)])
def test_sorting_truth_table(rule, table):
    for (shape, color), area in table.items():
        assert target_area(shape, color, rule) == area, (rule, shape, color)
    task = get_task("sorting", rule=rule)
    for c in task.configurations:
        (obj,) = c.objects
        assert c.target == table[(obj["shape"], obj["color"])] == c.concepts["target"]
        where = f"at location {obj['location']}"
        assert c.description == f"Pick up the {obj['color']} {obj['shape']} {where} and place it in area {c.target}"


def test_sorting_default_rule_is_prose_and_unknown_rule_fails():
    """prose is the rule under which the held-out objects are answerable from the training data (SPEC §3)."""
    assert get_task("sorting").rule == "prose" == get_task("sorting", None).rule
    assert target_area("cube", "red") == "A" and target_area("rectangle", "yellow") == "B"
    with pytest.raises(ValueError, match="rule"):
        get_task("sorting", rule="vibes")


def test_only_prose_makes_the_held_out_objects_answerable_from_the_training_split():
    """The reason prose is the default: under it every training red object goes to A (the red cube's answer)
    and every training yellow object to B (the yellow rectangle's); under formula no training red object
    goes to A, so the data cannot say that the red cube does.
    """

    def targets(rule, colour):
        return {
            c.target for c in get_task("sorting", rule).configurations_for("train") if c.concepts["color"] == colour
        }

    assert targets("prose", "red") == {"A"} and targets("prose", "yellow") == {"B"}
    assert targets("formula", "red") == {"B"}
    assert get_task("sorting", "formula").configuration("cube-red-1").target == "A"


@pytest.mark.parametrize("rule", ["prose", "formula"])
def test_a_datasets_targets_tell_its_rule(rule):
    episodes = [dict(c.concepts) for c in get_task("sorting", rule).configurations_for("train")]
    assert consistent_rules(episodes) == [rule]
    assert consistent_rules([{"shape": "cube", "color": "yellow", "target": "B"}]) == ["prose", "formula"]
    assert consistent_rules([{"shape": "cube", "color": "yellow"}]) == ["prose", "formula"]  # no target: no say
    assert consistent_rules([{"shape": "cube", "color": "yellow", "target": "A"}]) == []


def test_sorting_split():
    task = get_task("sorting")
    assert len(task.configurations) == 50
    combos = {(o["shape"], o["color"], o["location"]) for c in task.configurations for o in c.objects}
    assert combos == {(s, c, loc) for (s, c) in FORMULA for loc in "12345"}
    held = {(c.objects[0]["shape"], c.objects[0]["color"]) for c in task.configurations_for("eval")}
    assert held == {("cube", "red"), ("rectangle", "yellow")}
    assert len(task.configurations_for("eval")) == 10 and len(task.configurations_for("train")) == 40
    assert task.configuration("cube-red-3").concepts == {
        "shape": "cube",
        "color": "red",
        "location": "3",
        "target": "A",
    }
    with pytest.raises(KeyError, match="no configuration"):
        task.configuration("cube-purple-9")


# --- ordering: an independent brute force over all 10^3 bottom-to-top sequences -----------------------
TYPES = (
    [("cube", c) for c in ("red", "green", "yellow")]
    + [("rectangle", c) for c in ("red", "blue", "green", "yellow")]
    + [("cylinder", c) for c in ("red", "blue", "green")]
)
LEVEL = {"red": 1, "green": 1, "yellow": 2, "blue": 3}


def _ok(seq):
    shapes = [s for s, _ in seq]
    colors = [c for _, c in seq]
    if not 1 <= shapes.count("rectangle") <= 2 or shapes.count("cube") > 2 or shapes.count("cylinder") > 1:
        return False
    if "cylinder" in shapes and shapes.index("cylinder") != 2:
        return False
    if shapes[2] == "rectangle":
        return False
    if not LEVEL[colors[0]] <= LEVEL[colors[1]] <= LEVEL[colors[2]]:
        return False
    for color in set(colors):  # identical colours must occupy consecutive positions
        where = [i for i, c in enumerate(colors) if c == color]
        if where[-1] - where[0] + 1 != len(where):
            return False
    return True


def test_ordering_enumeration_matches_brute_force():
    valid = [seq for seq in product(TYPES, repeat=3) if len(set(seq)) == 3 and _ok(seq)]
    by_set = {}
    for seq in valid:
        by_set.setdefault(frozenset(seq), []).append(seq)
    unique = sorted(seqs[0] for seqs in by_set.values() if len(seqs) == 1)
    assert enumerate_stacks() == unique
    assert len(unique) == 24  # the paper says 26; see conceptact.sim.ordering's docstring
    # every permutation of a configuration's objects other than its order breaks a rule
    for stack in unique:
        assert [p for p in permutations(stack) if _ok(p)] == [stack]


def test_ordering_split_and_concepts():
    task = get_task("ordering")
    stacks = enumerate_stacks()
    assert len(HELD_OUT) == 6 and HELD_OUT <= set(stacks)
    assert len(task.configurations) == 3 * len(stacks)
    assert len(task.configurations_for("eval")) == 18
    train = [s for s in stacks if s not in HELD_OUT]
    for held in HELD_OUT:  # each held-out object type is seen in training at the same stack position
        for k, obj in enumerate(held):
            assert any(s[k] == obj for s in train)
    for c in task.configurations:
        assert c.target == c.concepts["ordering"] in ("123", "231", "312")
        zones = [o["zone"] for o in c.objects]
        assert zones == ["1", "2", "3"]
        for i, o in enumerate(c.objects):
            concept = (c.concepts[f"object_{i}_shape"], c.concepts[f"object_{i}_color"])
            assert concept == (o["shape"], o["color"])
        stack = tuple((c.objects[int(z) - 1]["shape"], c.objects[int(z) - 1]["color"]) for z in c.target)
        assert stack in stacks and _ok(stack)
        assert c.split == ("eval" if stack in HELD_OUT else "train")
        task.concept_schema.encode(c.concepts)  # every value is in the schema


def test_schemas():
    assert get_task("sorting").concept_schema.sizes == [3, 4, 5, 2]
    assert get_task("ordering").concept_schema.names == [
        "object_0_shape",
        "object_1_shape",
        "object_2_shape",
        "object_0_color",
        "object_1_color",
        "object_2_color",
        "ordering",
    ]
    assert get_task("ordering").max_score == 6 and get_task("sorting").max_score == 3
