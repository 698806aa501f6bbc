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
