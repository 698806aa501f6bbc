import pytest

from conceptact.policies import make_config, make_policy
from conceptact.sim import get_task
from conceptact.testing import TINY_POLICY as TINY


def tiny_policy(method: str = "conceptact", task: str = "sorting", **overrides):
    """A random-init policy small enough for a rollout step in milliseconds."""
    config = make_config(method, "paper", **{**TINY, "concept_schema": get_task(task).concept_schema, **overrides})
    return make_policy(config)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return tiny_policy("conceptact").save_pretrained(tmp_path_factory.mktemp("ckpt") / "conceptact")
