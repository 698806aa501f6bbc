"""The CLI's front: help that answers without loading torch, every page described, override mistakes in one
line that write nothing, and a reference (docs/cli.md) that matches the parsers.
"""

import subprocess
import sys
from pathlib import Path

import pytest

from conceptact.cli.main import build_parser, main
from tests.data.conftest import make_dataset

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "numpy", "pyarrow", "mujoco", "gymnasium", "av")


def test_building_every_parser_imports_nothing_heavy():
    code = (
        "import sys\nfrom conceptact.cli.main import build_parser\nbuild_parser()\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_option_choices_are_the_task_registry():
    from conceptact.cli.choices import SPLITS, TASKS
    from conceptact.sim import tasks

    assert TASKS == tasks.task_names() and SPLITS == tasks.SPLITS


def _pages():
    from conceptact.cli.reference import _verbs

    return list(_verbs(build_parser()))


@pytest.mark.parametrize("path", [p for p, _ in _pages()])
def test_every_page_has_a_description_and_marks_required_options(path):
    page = dict(_pages())[path]
    assert page.description and "``" not in page.description
    for action in page._actions:
        if action.required and action.option_strings:
            assert "required" in action.help, (path, action.dest)
    text = page.format_help()
    if path == "collect":
        assert "(default: train)" in text and "--seed SEED" in text and "(default: 0)" in text


def test_docs_cli_md_is_current():
    from conceptact.cli.reference import reference

    current = (ROOT / "docs" / "cli.md").read_text()
    assert current == reference(), "docs/cli.md is stale: python -m conceptact.cli.reference > docs/cli.md"


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("front") / "ds")


def _train(tiny_data, out, *overrides):
    args = ["train", "--dataset", str(tiny_data), "--out", str(out), "--steps", "1", "--no-progress"]
    return main([*args, "--policy.image_size=[32,32]", *overrides])  # the tiny frames are below ResNet's 32


@pytest.mark.parametrize(
    ("override", "said"),
    [
        (
            "--policy.concept_weigth=0.1",
            "--policy.concept_weigth: no such policy field of ConceptACTConfig; did you mean concept_weight",
        ),
        ("--policy.concept_weight=abc", "--policy.concept_weight='abc': expected a number"),
        ("--policy.concept_weight=-1", "concept_weight=-1: must be ≥ 0"),
        ("--policy.concept_loss=softmax", "--policy.concept_loss='softmax': expected one of 'paper', 'nll'"),
        ("--batchsize=4", "--train.batchsize: no such training field of TrainConfig; did you mean batch_size"),
        ("--batch_size=four", "--train.batch_size='four': expected a whole number"),
        ("--eval.episodez=3", "--eval.episodez: no such evaluation field of EvalConfig; did you mean episodes"),
    ],
    ids=[
        "unknown policy field",
        "wrong type",
        "out of range",
        "not a choice",
        "unknown training field",
        "wrong training type",
        "unknown eval field",
    ],
)
def test_an_override_mistake_is_one_line_and_writes_nothing(tiny_data, tmp_path, capsys, override, said):
    out = tmp_path / "run"
    assert _train(tiny_data, out, override) == 2
    err = capsys.readouterr().err.strip()
    assert said in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_template_that_matches_no_task_says_it_must_match_the_whole_string(tmp_path, capsys):
    ds = make_dataset(tmp_path / "ds", concepts=False)  # tasks "Pick up the red cube", …
    assert main(["annotate", str(ds), "--template", "Pick up the {color} {shape} at location {location}"]) == 2
    err = capsys.readouterr().err
    assert "must match the whole task string, not its start" in err
    assert "the nearest task is 'Pick up the" in err and "--skip-unmatched" not in err
    assert main(["annotate", str(ds), "--template", "Pick up the {color} {shape}"]) == 0  # the whole string


def test_a_configuration_of_the_other_split_suggests_split(tmp_path, capsys):
    assert main(["collect", "--task", "sorting", "--configs", "cube-red-1", "--out", str(tmp_path / "d")]) == 2
    assert "cube-red-1 is in split 'eval': pass --split eval (or all)" in capsys.readouterr().err
    from conceptact.evaluation.rollout import other_split_hint
    from conceptact.sim import get_task

    assert other_split_hint(get_task("sorting"), ["cube-green-1"]) == (
        "; cube-green-1 is in split 'train': pass --split train (or all)"
    )
    assert not (tmp_path / "d").exists()


def test_the_version_is_the_changelogs_newest(capsys):
    import re

    import tomllib

    import conceptact

    newest = re.search(r"^## \[(\d+\.\d+\.\d+)\]", (ROOT / "CHANGELOG.md").read_text(), re.MULTILINE).group(1)
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert newest == declared == conceptact.__version__
    with pytest.raises(SystemExit):
        main(["--version"])
    printed = capsys.readouterr().out.split()[-1]
    assert printed == declared  # the installed metadata (make reinstalls when pyproject.toml changes)
