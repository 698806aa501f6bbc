"""The scripted demonstrator: full score on train and held-out configurations, varied, and within budget."""

import numpy as np
import pytest

from conceptact.sim.demonstrator import ScriptedDemonstrator

from .conftest import demo_episode


@pytest.mark.parametrize("config", ["cube-green-2", "cube-red-4", "rectangle-yellow-1", "cylinder-green-5"])
def test_sorting_full_score(sorting_env, config):
    info = demo_episode(sorting_env, config, seed=11)
    assert info["score"] == 3, info
    assert info["steps"] <= 200  # short demonstrations: policies train on 2 cores


@pytest.mark.parametrize("config", ["s01-231", "s00-312"])  # s00 is held out
def test_ordering_full_score(ordering_env, config):
    assert ordering_env.task.configuration("s00-312").split == "eval"
    info = demo_episode(ordering_env, config, seed=5)
    assert info["score"] == 6, info
    assert info["steps"] < ordering_env.task.max_episode_steps


def test_demonstrations_vary(sorting_env):
    runs = []
    for seed in (0, 1):
        sorting_env.reset(seed=0, options={"config": "cube-green-3"})
        demo = ScriptedDemonstrator(sorting_env, rng=np.random.default_rng(seed))
        demo.reset()
        runs.append(np.stack([demo.act() for _ in range(40)]))
    assert np.abs(runs[0] - runs[1]).max() > 1.0  # degrees


def test_formula_rule_demonstrations_follow_the_rule():
    from conceptact.sim.env import make_env

    env = make_env("sorting", rule="formula", cameras=(), terminate_on_success=False)
    config = env.task.configuration("cylinder-blue-3")
    assert config.target == "A"  # the default rule, prose, says B
    assert demo_episode(env, config.id)["score"] == 3
