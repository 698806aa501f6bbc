"""Every scoring branch, produced by a real physical episode (no hand-set object states)."""

import numpy as np
import pytest

from conceptact.sim.ordering import stack_levels
from conceptact.sim.tasks import ObjectState

from .conftest import demo_episode


def test_sorting_untouched_object_scores_0(sorting_env):
    env = sorting_env
    _, info = env.reset(seed=0, options={"config": "cube-green-3"})
    for _ in range(20):  # close the gripper in the air above the table
        _, _, _, _, info = env.step(env.home_deg * np.array([1, 1, 1, 1, 1, 0], dtype=np.float32))
    assert info["score"] == 0 and not info["is_success"]


def test_sorting_grasped_but_not_in_an_area_scores_1(sorting_env):
    info = demo_episode(sorting_env, "cylinder-red-2", place_override=(0.16, -0.02))
    state = sorting_env.scene.object_states()[0]
    assert state.grasped and state.resting and state.bottom_z < 0.005  # it really was put down
    assert info["score"] == 1


def test_sorting_wrong_area_scores_2(sorting_env):
    config = sorting_env.task.configuration("rectangle-blue-4")
    wrong = "A" if config.target == "B" else "B"
    info = demo_episode(sorting_env, config.id, place_override=sorting_env.task.layout.area(wrong).xy)
    assert info["score"] == 2


def test_sorting_right_area_scores_3(sorting_env):
    info = demo_episode(sorting_env, "cube-yellow-5")
    assert info["score"] == 3 and info["is_success"] and info["max_score"] == 3


@pytest.mark.parametrize("order,expected", [("", 0), ("12", 4), ("213", 2)])
def test_ordering_partial_stacks(ordering_env, order, expected):
    # s19: red rectangle, green rectangle, green cube (bottom to top) on zones 1, 2, 3 with ordering 123;
    # two rectangles so a swapped order still makes a physically sound stack.
    config = "s19-123"
    assert ordering_env.task.configuration(config).objects[0]["shape"] == "rectangle"
    if order == "":
        _, info = ordering_env.reset(seed=0, options={"config": config})
    else:
        info = demo_episode(ordering_env, config, order_override=order)
    assert info["score"] == expected


def test_ordering_full_stack_scores_6(ordering_env):
    info = demo_episode(ordering_env, "s19-231")
    assert info["score"] == 6 and info["is_success"]
    config = ordering_env.task.configuration("s19-231")
    states = ordering_env.scene.object_states()
    assert sorted(o.grasp_rank for o in states) == [0, 1, 2]  # each grasped once, in the demonstrator's order
    outcome = ordering_env.task.outcome(config, states)
    assert outcome["stack"] == ["2", "3", "1"] and outcome["first_pick"] == "2" and outcome["first_pick_correct"]
    assert all(p["picked"] and p["in_area"] and p["at_position"] for p in outcome["positions"].values())


def _state(x, bottom, top, resting=True, touching=False):
    return ObjectState("cube", "red", (x, 0.0, (bottom + top) / 2), bottom, top, resting, touching, True)


def test_stack_levels_hand_cases():
    inside = lambda x, y: abs(x) < 0.05  # noqa: E731
    objs = [_state(0.0, 0.03, 0.06), _state(0.0, 0.0, 0.03), _state(0.001, 0.06, 0.09)]
    assert stack_levels(objs, inside) == [1, 0, 2]
    objs[1] = _state(0.0, 0.0, 0.03, touching=True)  # bottom still held: nothing counts above it
    assert stack_levels(objs, inside) == []
    objs = [_state(0.0, 0.0, 0.03), _state(0.2, 0.0, 0.03), _state(0.0, 0.05, 0.08)]  # outside, floating
    assert stack_levels(objs, inside) == [0]


def _placed(zone_x, bottom, top, rank, resting=True, touching=False, grasped=True):
    """An object of s19-231 at x = zone_x (the area is around x = 0 in these hand cases)."""
    return ObjectState("cube", "green", (zone_x, 0.0, 0.0), bottom, top, resting, touching, grasped, rank)


def _ordering_outcome(objects):
    from dataclasses import replace

    from conceptact.sim import get_task

    task = get_task("ordering")
    inside = type("Area", (), {"contains": staticmethod(lambda x, y: abs(x) < 0.05), "name": "A"})()
    task = replace(task, layout=replace(task.layout, areas=(inside,)))
    config = task.configuration("s19-231")  # zones 1, 2, 3 hold cube, rectangle, rectangle; stack order 2, 3, 1
    return task.score(config, objects), task.outcome(config, objects)


@pytest.mark.parametrize(
    "case, objects, score, at, picked, in_area, stack, first",
    [
        (  # every position right, picked bottom first
            "all right",
            [_placed(0.0, 0.06, 0.09, 2), _placed(0.0, 0.0, 0.03, 0), _placed(0.0, 0.03, 0.06, 1)],
            6,
            [True, True, True],
            [True] * 3,
            [True] * 3,
            ["2", "3", "1"],
            "2",
        ),
        (  # middle and top swapped: only the bottom counts
            "swapped pair",
            [_placed(0.0, 0.03, 0.06, 1), _placed(0.0, 0.0, 0.03, 0), _placed(0.0, 0.06, 0.09, 2)],
            2,
            [True, False, False],
            [True] * 3,
            [True] * 3,
            ["2", "1", "3"],
            "2",
        ),
        (  # the top object put down outside the area
            "left outside",
            [_placed(0.2, 0.0, 0.03, 2), _placed(0.0, 0.0, 0.03, 0), _placed(0.0, 0.03, 0.06, 1)],
            4,
            [True, True, False],
            [True] * 3,
            [True, True, False],
            ["2", "3"],
            "2",
        ),
        (  # the stack fell: all three on the table in the area, side by side; the top one never picked, the
            # middle one first
            "fallen stack",
            [_placed(0.01, 0.0, 0.03, None, grasped=False), _placed(0.0, 0.0, 0.03, 1), _placed(0.04, 0.0, 0.03, 0)],
            0,  # one table-level object counts as the stack's base (the first found: zone 1's, wrong there)
            [False, False, False],
            [True, True, False],
            [True] * 3,
            ["1"],
            "3",
        ),
    ],
)
def test_ordering_outcome_per_position(case, objects, score, at, picked, in_area, stack, first):
    got, outcome = _ordering_outcome(objects)
    assert got == score, case
    positions = outcome["positions"]
    assert list(positions) == ["bottom", "middle", "top"]
    assert [p["zone"] for p in positions.values()] == ["2", "3", "1"]
    assert [p["at_position"] for p in positions.values()] == at, case
    assert [p["picked"] for p in positions.values()] == picked, case
    assert [p["in_area"] for p in positions.values()] == in_area, case
    assert outcome["stack"] == stack and outcome["first_pick"] == first, case
    assert outcome["first_pick_correct"] == (first == "2")
    # two points per position holding its object: the score is what the diagnostics say
    assert score == 2 * sum(at)
