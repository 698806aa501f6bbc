import pytest

from conceptact.policies import make_config, make_policy
from conceptact.sim import get_task

TINY = dict(pretrained_backbone=False, dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=2,
            n_vae_encoder_layers=1, chunk_size=5, n_action_steps=5, image_size=(64, 64), dropout=0.0)


def tiny_policy(method: str = "conceptact", task: str = "sorting", **overrides):
    """A random-init policy small enough for a rollout step in milliseconds."""
    config = make_config(method, "paper", **{**TINY, "concept_schema": get_task(task).concept_schema, **overrides})
    return make_policy(config)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return tiny_policy("conceptact").save_pretrained(tmp_path_factory.mktemp("ckpt") / "conceptact")
