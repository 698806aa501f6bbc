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
