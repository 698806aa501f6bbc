import numpy as np
import pytest

from conceptact.sim.demonstrator import ScriptedDemonstrator, run_episode
from conceptact.sim.env import make_env


@pytest.fixture(scope="session")
def sorting_env():
    env = make_env("sorting", cameras=(), terminate_on_success=False)
    yield env
    env.close()


@pytest.fixture(scope="session")
def ordering_env():
    env = make_env("ordering", cameras=(), terminate_on_success=False)
    yield env
    env.close()


def demo_episode(env, config, seed=0, **demo_kwargs):
    """Run one scripted episode; returns the final info (with ``steps``)."""
    demo = ScriptedDemonstrator(env, rng=np.random.default_rng(seed), **demo_kwargs)
    return run_episode(env, demo, seed=seed, config=config)
