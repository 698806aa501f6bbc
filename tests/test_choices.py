"""The Literal types of config fields are the registries they name, so a new method or task cannot drift."""

from typing import get_args

import pytest

from conceptact.choices import Method, Preset, Rule, Split, TaskName, check_choice
from conceptact.policies import POLICIES
from conceptact.policies.act.configuration_act import PRESETS
from conceptact.sim.sorting import RULES
from conceptact.sim.tasks import SPLITS, task_names
from conceptact.training.config import TRAIN_PRESETS


def test_literals_match_the_registries():
    assert set(get_args(Method)) == set(POLICIES)
    assert set(get_args(Preset)) == set(PRESETS) == set(TRAIN_PRESETS)
    assert set(get_args(TaskName)) == set(task_names())
    assert set(get_args(Rule)) == {*RULES, "default"}
    assert set(get_args(Split)) == {*SPLITS, "all"}


def test_check_choice_names_field_and_choices():
    check_choice("X.task", None, TaskName, optional=True)
    with pytest.raises(ValueError, match=r"X.task='sortin': expected one of \['sorting', 'ordering'\] or None"):
        check_choice("X.task", "sortin", TaskName, optional=True)
    with pytest.raises(ValueError, match=r"X.task=None: expected one of"):
        check_choice("X.task", None, TaskName)


def test_check_literal_fields_checks_every_closed_set_and_only_those():
    from dataclasses import dataclass
    from typing import Literal

    from conceptact.choices import check_literal_fields
    from conceptact.policies.conceptact.configuration_conceptact import ConceptACTConfig

    @dataclass
    class Toy:
        mode: Literal["a", "b"] = "a"
        maybe: Literal["x"] | None = None
        free: str = "anything"

    check_literal_fields(Toy())  # defaults fit; None fits the optional one; a plain str is not a closed set
    check_literal_fields(Toy(maybe="x", free="zzz"))
    with pytest.raises(ValueError, match=r"Toy\.mode='c': expected one of 'a', 'b'"):
        check_literal_fields(Toy(mode="c"))
    with pytest.raises(ValueError, match=r"Toy\.maybe='y': expected one of 'x' or null"):
        check_literal_fields(Toy(maybe="y"))
    # a policy config built directly, not through overrides, checks each of its Literal fields
    schema = {"target": ["A", "B"]}
    for field in ("concept_loss", "concept_proj_init", "concept_embedding_init", "concept_pool", "concept_arrangement"):
        with pytest.raises(ValueError, match=rf"ConceptACTConfig\.{field}='nope': expected one of"):
            ConceptACTConfig(concept_schema=schema, **{field: "nope"})
