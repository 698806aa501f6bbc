"""`conceptact sweep … --restart-task TASK`: one task begun again under its own new entry, the others kept."""

import json
from pathlib import Path

import pytest

from conceptact.cli.main import main
from conceptact.experiments.sweep.config import SweepConfig, cell_id
from conceptact.experiments.sweep.protocol import record_sweep
from conceptact.experiments.sweep.restart import SUPERSEDED_DIR, restart_task
from conceptact.experiments.sweep.results_table import FAILED, OK, ResultsTable

TOML = (
    'name = "two"\ntasks = ["sorting", "ordering"]\nmethods = ["act"]\nfractions = [1.0]\nseeds = [1, 2]\n'
    "steps = 10\neval_every = 5\n[eval]\nepisodes = 10\n[per_task.ordering]\nsteps = 40\n"
)


def two_tasks(**ordering) -> SweepConfig:
    entry = {"steps": 40, **ordering}
    return SweepConfig.from_dict(
        {
            "name": "two",
            "tasks": ["sorting", "ordering"],
            "methods": ["act"],
            "fractions": [1.0],
            "seeds": [1, 2],
            "steps": 10,
            "eval_every": 5,
            "eval": {"episodes": 10},
            "per_task": {"ordering": entry},
        }
    )


def _row(task: str, seed: int, step: int, status: str = OK) -> dict:
    cell = cell_id(task, "act", 1.0, seed)
    row = {"cell": cell, "task": task, "method": "act", "policy": "act", "fraction": 1.0, "seed": seed}
    if status == FAILED:
        return {**row, "status": FAILED, "error": "boom"}
    return {**row, "status": OK, "step": step, "scores": [1, 2], "max_score": 3, "normalized_score": 0.5}


@pytest.fixture
def study(tmp_path) -> Path:
    """Sorting: both seeds finished. Ordering: seed 1 finished, seed 2 under way (a checkpoint, no row)."""
    out = tmp_path / "study"
    record_sweep(two_tasks(), out)
    rows = [_row("sorting", s, step) for s in (1, 2) for step in (5, 10)] + [_row("ordering", 1, 40)]
    ResultsTable(out).write([{**{k: None for k in ("step", "error", "recorded_at")}, **r} for r in rows])
    for task, seed in (("sorting", 1), ("sorting", 2), ("ordering", 1), ("ordering", 2)):
        run = out / "runs" / cell_id(task, "act", 1.0, seed)
        (run / "checkpoints" / "0000005").mkdir(parents=True)
        (run / "config.json").write_text(json.dumps({"seed": seed}))
    return out


def test_a_changed_task_entry_is_refused_until_that_task_restarts_and_the_other_task_is_kept(study):
    changed = two_tasks(eval={"episodes": 18})
    with pytest.raises(ValueError, match=r"\(per_task differ.*or begin ordering again with --restart-task ordering"):
        record_sweep(changed, study)
    sorting_before = [r for r in ResultsTable(study).rows() if r["task"] == "sorting"]

    done = restart_task(changed, study, "ordering")

    assert (done.finished, done.other, done.changed) == (1, 1, True)
    assert done.entry == {"steps": 40, "eval": {"episodes": 18}}
    assert done.aside.parent == study / SUPERSEDED_DIR and done.aside.name.startswith("ordering-")
    assert ResultsTable(study).rows() == sorting_before  # the other task's rows, untouched
    assert sorted(p.name for p in (study / "runs").iterdir()) == ["sorting"]
    assert (study / "runs" / "sorting/act/f1.00/s2/checkpoints/0000005").is_dir()
    # Everything of the old ordering cells is aside: their rows, runs (checkpoints too) and protocol.
    assert [r["cell"] for r in ResultsTable(done.aside).rows()] == ["ordering/act/f1.00/s1"]
    assert (done.aside / "runs/ordering/act/f1.00/s2/checkpoints/0000005").is_dir()
    assert json.loads((done.aside / "sweep.json").read_text())["per_task"]["ordering"] == {"steps": 40}
    # The directory now records the new entry, and the changed sweep runs in it.
    assert json.loads((study / "sweep.json").read_text())["per_task"]["ordering"] == done.entry
    record_sweep(changed, study)


def test_a_restart_cannot_carry_a_change_to_the_other_tasks_protocol_and_moves_nothing(study):
    wider = SweepConfig.from_dict({**two_tasks(eval={"episodes": 18}).to_dict(), "steps": 11})
    before = ResultsTable(study).rows()
    with pytest.raises(ValueError, match=r"--restart-task ordering: more than ordering's own settings .*steps"):
        restart_task(wider, study, "ordering")
    assert ResultsTable(study).rows() == before and not (study / SUPERSEDED_DIR).exists()
    assert (study / "runs" / "ordering").is_dir()
    with pytest.raises(ValueError, match=r"--restart-task stacking: not a task of sweep 'two'"):
        restart_task(two_tasks(), study, "stacking")
    with pytest.raises(FileNotFoundError, match=r"--restart-task ordering: .*sweep.json not found"):
        restart_task(two_tasks(), study.parent / "nothing", "ordering")


def test_an_unchanged_entry_begins_the_task_again_and_a_failed_cell_goes_aside_too(study):
    table = ResultsTable(study)
    table.replace_cell("ordering/act/f1.00/s2", [_row("ordering", 2, 0, FAILED)])
    done = restart_task(two_tasks(), study, "ordering")
    assert (done.finished, done.other, done.changed) == (1, 1, False)
    assert {r["task"] for r in table.rows()} == {"sorting"}
    assert {r["status"] for r in ResultsTable(done.aside).rows()} == {OK, FAILED}


def test_cli_restart_task(study, tmp_path, capsys):
    sweep_file = tmp_path / "two.toml"
    sweep_file.write_text(TOML + "[per_task.ordering.eval]\nepisodes = 18\n")
    assert main(["sweep", str(sweep_file), "--out", str(study), "--restart-task", "ordering"]) == 0
    out = capsys.readouterr().out
    assert f"{study}: ordering's 1 finished and 1 other cells set aside in {study / SUPERSEDED_DIR}" in out
    assert "[per_task.ordering] entry {'steps': 40, 'eval': {'episodes': 18}}" in out
    assert f"next: conceptact sweep {sweep_file} --out {study}" in out
    assert main(["sweep", str(sweep_file), "--out", str(study), "--restart-task", "ordering", "--status"]) == 2
    assert "--status and --restart-task each do one thing" in capsys.readouterr().err
