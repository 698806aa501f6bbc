"""`conceptact sweep ... --status` on a hand-made sweep directory: states, cost per cell and the time left."""

import json

import pytest

from conceptact.cli.main import main
from conceptact.experiments.sweep.config import SweepConfig
from conceptact.experiments.sweep.results_table import ResultsTable
from conceptact.experiments.sweep.status import render_status, sweep_status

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


def started(out, cell, step, checkpoint=None, torn_line=False, s_per_step=None, evals=()):
    """A run under way: a training row every 10 steps (with ``train_time_s`` when ``s_per_step`` is given), an
    evaluation file per (step, seconds) in ``evals``.
    """
    run = out / "runs" / cell
    run.mkdir(parents=True)
    rows = [{"step": s, "split": "train", "l1_loss": 0.1} for s in range(10, step + 1, 10)]
    if s_per_step is not None:
        rows = [{**r, "train_time_s": r["step"] * s_per_step} for r in rows]
    for at, wall in evals:
        (run / "evals").mkdir(exist_ok=True)
        (run / "evals" / f"step_{at:07d}.json").write_text(json.dumps({"mean_score": 0.0, "wall_time_s": wall}))
        rows.insert(at // 10, {"step": at, "split": "eval", "normalized_score": 0.0})
    lines = "".join(json.dumps(r) + "\n" for r in rows)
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
    assert "plus ordering (no finished cell or cell under way to estimate from)" in text


def test_a_task_with_no_finished_cell_is_estimated_from_its_cells_under_way(sweep_dir):
    # ordering (400 steps, evaluated every 200): act s1 at step 250 at 2 s a step, its evaluation at 200 took
    # 60 s; conceptact s0 at step 100 at 4 s a step, no evaluation yet. A torn evaluation file is not counted.
    started(sweep_dir, "ordering/act/f1.00/s1", 250, checkpoint=200, s_per_step=2.0, evals=[(200, 60.0)])
    started(sweep_dir, "ordering/conceptact/f1.00/s0", 100, s_per_step=4.0, torn_line=True)
    (sweep_dir / "runs/ordering/conceptact/f1.00/s0/evals").mkdir()
    (sweep_dir / "runs/ordering/conceptact/f1.00/s0/evals/step_0000100.json").write_text('{"wall_time_s": 9')
    status = sweep_status(SweepConfig.from_dict(SWEEP), sweep_dir, workers=2)
    p = status["provisional"]["ordering"]
    per_step = (250 * 2.0 + 100 * 4.0) / (250 + 100)  # the cells' training seconds over their steps
    assert p["cells"] == 2 and p["s_per_step"] == pytest.approx(per_step)
    assert p["evaluations"] == 1 and p["eval_s_per_eval"] == pytest.approx(60.0)
    per_cell = (per_step * 400 + 60.0 * 2) / 3600
    assert p["cell_hours"] == pytest.approx(per_cell)
    # act s0 (failed) and conceptact s1 from step 0, act s1 from its checkpoint 200 of 400, conceptact s0 from 0
    assert status["cell_hours_left"]["ordering"] == pytest.approx(per_cell * 3.5)
    assert status["no_estimate"] == [] and status["hours_left"] == pytest.approx(
        (status["cell_hours_left"]["sorting"] + per_cell * 3.5) / 2
    )
    assert status["cost"].get("ordering") is None  # the finished cells' table stays finished cells only
    text = render_status(status)
    assert f"ordering: no finished cell; ≈ {per_cell * 60:.0f} min per cell from 2 under way" in text
    assert f"({per_step * 1000:.0f} ms per step, 60 s per evaluation (1 done); provisional)" in text
    assert "no finished cell or cell under way" not in text


def test_cells_under_way_without_a_timed_step_give_no_estimate(sweep_dir):
    started(sweep_dir, "ordering/act/f1.00/s1", 30)  # rows without train_time_s (an older log)
    status = sweep_status(SweepConfig.from_dict(SWEEP), sweep_dir, workers=2)
    assert status["provisional"] == {} and status["no_estimate"] == ["ordering"]


def test_a_provisional_estimate_before_any_evaluation_is_training_alone(sweep_dir):
    started(sweep_dir, "ordering/act/f1.00/s1", 50, s_per_step=3.0)
    status = sweep_status(SweepConfig.from_dict(SWEEP), sweep_dir, workers=1)
    p = status["provisional"]["ordering"]
    assert p["eval_s_per_eval"] is None and p["cell_hours"] == pytest.approx(3.0 * 400 / 3600)
    assert "ms per step, no evaluation run yet: training alone; provisional)" in render_status(status)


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
    from conceptact.experiments.sweep.protocol import record_sweep

    record_sweep(SweepConfig.from_dict(SWEEP), sweep_dir)
    assert sweep_status(SweepConfig.from_dict(SWEEP), sweep_dir, workers=2)["refused"] is None
    status = sweep_status(SweepConfig.from_dict({**SWEEP, "steps": 200}), sweep_dir, workers=2)
    assert "steps differ" in status["refused"] and str(sweep_dir / "sweep.json") in status["refused"]
    assert "a rerun of this sweep file would be refused:" in render_status(status)
    grown = sweep_status(SweepConfig.from_dict({**SWEEP, "seeds": [0, 1, 2]}), sweep_dir, workers=2)
    assert grown["refused"] is None and grown["cells"] == 12  # a grown grid is the same study
