"""`conceptact sweep ... --status` on a hand-made sweep directory: states, cost per cell and the time left."""

import json

import pytest

from conceptact.cli.main import main
from conceptact.experiments.results_table import ResultsTable
from conceptact.experiments.sweep_config import SweepConfig
from conceptact.experiments.sweep_status import render_status, sweep_status

SWEEP = dict(
    name="status",
    tasks=["sorting", "ordering"],
    methods=["act", "conceptact"],
    fractions=[1.0],
    seeds=[0, 1],
    steps=100,
    eval_every=50,
    per_task={"ordering": {"steps": 400, "eval_every": 200}},
)


def finished(table, cell, train_s, eval_s):
    task, method, _, seed = cell.split("/")
    base = {"task": task, "method": method, "policy": method, "fraction": 1.0, "seed": int(seed[1:])}
    rows = [
        {
            **base,
            "status": "ok",
            "step": step,
            "train_time_s": t,
            "eval_wall_time_s": eval_s / 2,
            "normalized_score": 0.5,
        }
        for step, t in ((50, train_s / 2), (100, train_s))
    ]
    table.replace_cell(cell, rows)


def started(out, cell, step, checkpoint=None, torn_line=False):
    run = out / "runs" / cell
    run.mkdir(parents=True)
    lines = "".join(json.dumps({"step": s, "split": "train", "l1_loss": 0.1}) + "\n" for s in range(10, step + 1, 10))
    (run / "metrics.jsonl").write_text(lines + ('{"step": 99' if torn_line else ""))
    if checkpoint is not None:
        (run / "checkpoints").mkdir()
        (run / "checkpoints" / "last").write_text(f"{checkpoint:07d}")


@pytest.fixture
def sweep_dir(tmp_path):
    """sorting: act s0, s1 and conceptact s0 finished, conceptact s1 half-way; ordering: act s0 failed, the rest
    not started.
    """
    out = tmp_path / "study"
    table = ResultsTable(out)
    finished(table, "sorting/act/f1.00/s0", 600.0, 60.0)  # 12 min a cell
    finished(table, "sorting/act/f1.00/s1", 1200.0, 120.0)  # 24 min
    finished(table, "sorting/conceptact/f1.00/s0", 1800.0, 90.0)  # 33 min
    started(out, "sorting/conceptact/f1.00/s1", 70, checkpoint=50, torn_line=True)
    base = {"task": "ordering", "method": "act", "policy": "act", "fraction": 1.0, "seed": 0}
    table.replace_cell("ordering/act/f1.00/s0", [{**base, "status": "failed", "error": "boom"}])
    return out


def test_states_costs_and_the_time_left(sweep_dir):
    status = sweep_status(SweepConfig.from_dict(SWEEP), sweep_dir, workers=2)
    assert status["cells"] == 8
    assert status["states"] == {"finished": 3, "failed": 1, "started": 1, "not started": 3}
    assert status["counts"]["sorting"]["act"] == {"finished": 2}
    assert status["counts"]["ordering"]["act"] == {"failed": 1, "not started": 1}
    act = status["cost"]["sorting"]["act"]
    assert act["cells"] == 2 and act["train_s"] == 900.0 and act["eval_s"] == 90.0
    (running,) = [c for c in status["in_progress"] if c["state"] == "started"]
    assert running["cell"] == "sorting/conceptact/f1.00/s1" and running["step"] == 70 and running["checkpoint"] == 50
    # the half-trained cell costs half of its method's finished cell: (1800 + 90) / 3600 / 2 cell-hours
    assert status["cell_hours_left"] == {"sorting": pytest.approx(1890 / 3600 / 2)}
    assert status["no_estimate"] == ["ordering"] and status["hours_left"] is None
    assert status["hours_left_estimated"] == pytest.approx(1890 / 3600 / 4)
    text = render_status(status)
    assert "3 finished, 1 failed, 1 started, 3 not started" in text
    assert "sorting    act                       2 / 2      16 min" in text  # (11 + 22) / 2 = 16.5
    assert "started  sorting/conceptact/f1.00/s1: step 70 of 100 (checkpoint 50)" in text
    assert "failed   ordering/act/f1.00/s0: no step logged (no checkpoint: from step 0)" in text
    assert "plus ordering (no finished cell yet to estimate from)" in text


def test_a_method_without_finished_cells_is_costed_as_its_task_average(sweep_dir):
    sweep = SweepConfig.from_dict({**SWEEP, "tasks": ["sorting"], "methods": ["act", "conceptact", "lav-act"]})
    status = sweep_status(sweep, sweep_dir, workers=1)
    per_cell = (600 + 60 + 1200 + 120 + 1800 + 90) / 3 / 3600  # every finished sorting cell alike
    assert status["cell_hours_left"]["sorting"] == pytest.approx(1890 / 3600 / 2 + 2 * per_cell)
    assert status["hours_left"] == pytest.approx(status["cell_hours_left"]["sorting"])


def test_an_empty_directory_has_every_cell_to_do_and_no_estimate(tmp_path):
    status = sweep_status(SweepConfig.from_dict(SWEEP), tmp_path / "nothing", workers=2)
    assert status["states"]["not started"] == 8 and status["cell_hours_left"] == {}
    assert status["hours_left"] is None and not (tmp_path / "nothing").exists()


def test_cli_status_prints_json_and_writes_nothing(sweep_dir, tmp_path, capsys):
    sweep_file = tmp_path / "status.toml"
    sweep_file.write_text(
        'name = "status"\ntasks = ["sorting", "ordering"]\nmethods = ["act", "conceptact"]\nfractions = [1.0]\n'
        "seeds = [0, 1]\nsteps = 100\neval_every = 50\n[per_task.ordering]\nsteps = 400\neval_every = 200\n"
    )
    before = sorted(p.relative_to(sweep_dir) for p in sweep_dir.rglob("*"))
    assert main(["sweep", str(sweep_file), "--out", str(sweep_dir), "--status", "--json", "--workers", "2"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["states"]["finished"] == 3 and status["workers"] == 2
    assert sorted(p.relative_to(sweep_dir) for p in sweep_dir.rglob("*")) == before  # no sweep.json, no datasets
    assert main(["sweep", str(sweep_file), "--out", str(sweep_dir), "--json"]) == 2
    assert "--json is for --status" in capsys.readouterr().err


def test_a_directory_started_with_another_protocol_is_said_to_refuse_a_rerun(sweep_dir):
    from conceptact.experiments.sweep import record_sweep

    record_sweep(SweepConfig.from_dict(SWEEP), sweep_dir)
    assert sweep_status(SweepConfig.from_dict(SWEEP), sweep_dir, workers=2)["refused"] is None
    status = sweep_status(SweepConfig.from_dict({**SWEEP, "steps": 200}), sweep_dir, workers=2)
    assert "steps differ" in status["refused"] and str(sweep_dir / "sweep.json") in status["refused"]
    assert "a rerun of this sweep file would be refused:" in render_status(status)
    grown = sweep_status(SweepConfig.from_dict({**SWEEP, "seeds": [0, 1, 2]}), sweep_dir, workers=2)
    assert grown["refused"] is None and grown["cells"] == 12  # a grown grid is the same study
