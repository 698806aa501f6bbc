import pytest

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.policies import POLICIES, make_config, make_policy
from conceptact.testing import TINY_POLICY

SCHEMA = ConceptSchema(
    (
        ConceptClass("shape", ("cube", "rectangle", "cylinder")),
        ConceptClass("color", ("red", "green", "yellow", "blue")),
        ConceptClass("target", ("A", "B")),
    )
)
TINY = {**TINY_POLICY, "concept_schema": SCHEMA}
METHODS = list(POLICIES)  # every registered method, read off the registry


def tiny_config(method: str, **overrides):
    return make_config(method, "paper", **{**TINY, **overrides})


def tiny_policy(method: str, **overrides):
    return make_policy(tiny_config(method, **overrides))


@pytest.fixture(params=METHODS)
def method(request):
    return request.param
