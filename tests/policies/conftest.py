import pytest

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.policies import make_config, make_policy

SCHEMA = ConceptSchema((
    ConceptClass("shape", ("cube", "rectangle", "cylinder")),
    ConceptClass("color", ("red", "green", "yellow", "blue")),
    ConceptClass("target", ("A", "B")),
))
TINY = dict(pretrained_backbone=False, dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=2,
            n_vae_encoder_layers=1, chunk_size=5, n_action_steps=5, image_size=(64, 64), dropout=0.0,
            concept_schema=SCHEMA)
METHODS = ["act", "conceptact", "conceptact-heads"]


def tiny_config(method: str, **overrides):
    return make_config(method, "paper", **{**TINY, **overrides})


def tiny_policy(method: str, **overrides):
    return make_policy(tiny_config(method, **overrides))


@pytest.fixture(params=METHODS)
def method(request):
    return request.param
