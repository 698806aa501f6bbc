"""`conceptact sweep ... --export DEST` on hand-made sweep directories: what is carried, what is left behind,
exporting again as a study goes on, and the refusals.
"""

import json

import pytest

from conceptact.cli.main import main
from conceptact.experiments.sweep.config import SweepConfig
from conceptact.experiments.sweep.export import export_sweep
from conceptact.experiments.sweep.protocol import record_sweep
from conceptact.experiments.sweep.results_table import FAILED, OK, ResultsTable
from conceptact.experiments.sweep.status import sweep_status
from conceptact.run_layout import EVALS_DIR as EVALS

SWEEP = dict(name="carry", tasks=["sorting"], methods=["act", "conceptact"], fractions=[1.0], seeds=[0, 1], steps=100)
CELL_FILES = ["config.json", "eval.json", "evals/step_0000050.json", "evals/step_0000100.json", "metrics.jsonl"]


def finish(out, cell, score=0.5):
    """A finished cell as a sweep leaves it: its rows, its light files, and a checkpoint and TensorBoard log."""
    task, method, _, seed = cell.split("/")
    run = out / "runs" / cell
    for step in (50, 100):
        result = {"step": step, "episodes": [{"score": 1, "max_score": 3}], "mean_normalized_score": score}
        (run / EVALS).mkdir(parents=True, exist_ok=True)
        (run / EVALS / f"step_{step:07d}.json").write_text(json.dumps(result))
    (run / "eval.json").write_text(json.dumps({"mean_normalized_score": score}))
    (run / "config.json").write_text(json.dumps({"method": method, "seed": int(seed[1:])}))
    (run / "metrics.jsonl").write_text(json.dumps({"step": 100, "split": "eval", "train_time_s": 60.0}) + "\n")
    (run / "checkpoints" / "0000100").mkdir(parents=True)
    (run / "checkpoints" / "0000100" / "model.safetensors").write_bytes(b"weights")
    (run / "tensorboard").mkdir()
    (run / "tensorboard" / "events.out").write_bytes(b"events")
    base = {"task": task, "method": method, "policy": method, "fraction": 1.0, "seed": int(seed[1:])}
    rows = [{**base, "status": OK, "step": s, "train_time_s": s * 0.6, "normalized_score": score} for s in (50, 100)]
    ResultsTable(out).replace_cell(cell, rows)


def files_under(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


@pytest.fixture
def study(tmp_path):
    """Two finished cells, one failed, one half-trained (a checkpoint, no evaluation in the table)."""
    out = tmp_path / "study"
    record_sweep(SweepConfig.from_dict(SWEEP), out)
    finish(out, "sorting/act/f1.00/s0")
    finish(out, "sorting/conceptact/f1.00/s0")
    base = {"task": "sorting", "method": "act", "policy": "act", "fraction": 1.0, "seed": 1}
    ResultsTable(out).replace_cell("sorting/act/f1.00/s1", [{**base, "status": FAILED, "error": "boom"}])
    half = out / "runs" / "sorting/conceptact/f1.00/s1"
    (half / "checkpoints").mkdir(parents=True)
    (half / "checkpoints" / "last").write_text("0000050")
    (half / "metrics.jsonl").write_text(json.dumps({"step": 50, "split": "train"}) + "\n")
    return out


def test_export_carries_the_finished_cells_without_their_weights(study, tmp_path):
    dest = tmp_path / "carried"
    before = {p: (study / p).read_bytes() for p in files_under(study)}
    done = export_sweep(study, dest)

    assert (done.cells, done.new, done.updated, done.unchanged, done.kept) == (2, 2, 0, 0, 0)
    assert files_under(dest) == sorted(
        ["results.parquet", "sweep.json"]
        + [f"runs/sorting/{m}/f1.00/s0/{f}" for m in ("act", "conceptact") for f in CELL_FILES]
    )
    for cell in ("sorting/act/f1.00/s0", "sorting/conceptact/f1.00/s0"):
        for name in CELL_FILES:
            assert (dest / "runs" / cell / name).read_bytes() == (study / "runs" / cell / name).read_bytes()
    assert json.loads((dest / "sweep.json").read_text()) == json.loads((study / "sweep.json").read_text())
    rows = ResultsTable(dest).rows()
    assert {r["cell"] for r in rows} == {"sorting/act/f1.00/s0", "sorting/conceptact/f1.00/s0"}
    assert rows == [r for r in ResultsTable(study).rows() if r["status"] == OK]  # rows as they were, stamps too
    # DEST is a sweep directory: the status (the sweep's own skip test reads the same table) sees two finished
    status = sweep_status(SweepConfig.from_dict(SWEEP), dest, workers=2)
    assert status["states"] == {"finished": 2, "failed": 0, "started": 0, "not started": 2}
    assert {p: (study / p).read_bytes() for p in files_under(study)} == before  # DIR only read


def test_exporting_again_adds_updates_and_keeps(study, tmp_path):
    dest = tmp_path / "carried"
    export_sweep(study, dest)
    (dest / "README.md").write_text("the study, written up")
    # a cell DEST holds whose run is gone from DIR (DIR was restored from an older copy, say)
    gone = "sorting/conceptact/f1.00/s0"
    rows_gone = [r for r in ResultsTable(study).rows() if r["cell"] == gone]
    ResultsTable(study).replace_cell(gone, [])
    # a stale evaluation file in DEST that DIR's copy of a cell no longer has
    (dest / "runs/sorting/act/f1.00/s0" / EVALS / "step_0000075.json").write_text("{}")
    finish(study, "sorting/act/f1.00/s1", score=0.9)  # the failed cell, rerun and finished

    done = export_sweep(study, dest)
    assert (done.cells, done.new, done.updated, done.unchanged, done.kept) == (3, 1, 1, 0, 1)
    assert (dest / "README.md").read_text() == "the study, written up"
    assert not (dest / "runs/sorting/act/f1.00/s0" / EVALS / "step_0000075.json").exists()
    assert all((dest / "runs" / gone / name).is_file() for name in CELL_FILES)
    rows = ResultsTable(dest).rows()
    assert {r["cell"] for r in rows} == {"sorting/act/f1.00/s0", "sorting/act/f1.00/s1", gone}
    assert [r for r in rows if r["cell"] == gone] == rows_gone
    assert {r["normalized_score"] for r in rows if r["cell"] == "sorting/act/f1.00/s1"} == {0.9}

    again = export_sweep(study, dest)
    assert (again.new, again.updated, again.unchanged, again.kept) == (0, 0, 2, 1)


def test_a_grown_grid_is_carried_and_another_protocol_refused(study, tmp_path):
    dest = tmp_path / "carried"
    export_sweep(study, dest)
    grown = study.parent / "grown"
    record_sweep(SweepConfig.from_dict({**SWEEP, "seeds": [0, 1, 2]}), grown)
    finish(grown, "sorting/act/f1.00/s2")
    assert export_sweep(grown, dest).cells == 3
    assert json.loads((dest / "sweep.json").read_text())["seeds"] == [0, 1, 2]

    other = study.parent / "other"
    record_sweep(SweepConfig.from_dict({**SWEEP, "steps": 200}), other)
    finish(other, "sorting/act/f1.00/s0")
    table = (dest / "results.parquet").read_bytes()
    with pytest.raises(ValueError, match=r"another study .*sweep\.json: steps differ"):
        export_sweep(other, dest)
    formula = study.parent / "formula"
    record_sweep(SweepConfig.from_dict({**SWEEP, "eval": {"rule": "formula"}}), formula)
    with pytest.raises(ValueError, match="sorting rule is 'prose' there and 'formula'"):
        export_sweep(formula, dest)
    assert (dest / "results.parquet").read_bytes() == table


def test_bad_sources_are_clear_errors_and_write_nothing(study, tmp_path):
    dest = tmp_path / "carried"
    with pytest.raises(ValueError, match="the sweep directory itself"):
        export_sweep(study, study)
    with pytest.raises(FileNotFoundError, match=r"not a sweep directory"):
        export_sweep(tmp_path / "nowhere", dest)
    (study / "runs/sorting/conceptact/f1.00/s0/eval.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"lists sorting/conceptact/f1.00/s0 as finished.*eval\.json"):
        export_sweep(study, dest)
    assert not dest.exists()


def test_cli_export(study, tmp_path, capsys):
    sweep_file = tmp_path / "carry.toml"
    sweep_file.write_text(
        'name = "carry"\ntasks = ["sorting"]\nmethods = ["act", "conceptact"]\nfractions = [1.0]\n'
        "seeds = [0, 1]\nsteps = 100\n"
    )
    dest = tmp_path / "carried"
    assert main(["sweep", str(sweep_file), "--out", str(study), "--export", str(dest)]) == 0
    out = capsys.readouterr().out
    assert f"{dest}: 2 finished cells (2 new, 0 updated, 0 unchanged" in out and f"report {dest}" in out
    assert main(["sweep", str(sweep_file), "--out", str(study), "--export", str(dest), "--status"]) == 2
    assert "--status and --export" in capsys.readouterr().err


def test_the_machines_a_cell_trained_on_travel_with_it_when_recorded(study, tmp_path):
    # act s0 recorded where it trained; conceptact s0 ran before machines were recorded: exported without
    recorded = study / "runs" / "sorting/act/f1.00/s0" / "machines.jsonl"
    recorded.write_text(json.dumps({"from_step": 0, "cpu": "AMD EPYC", "cpu_features": ["avx2"]}) + "\n")
    dest = tmp_path / "carried"
    export_sweep(study, dest)
    assert (dest / "runs" / "sorting/act/f1.00/s0" / "machines.jsonl").read_bytes() == recorded.read_bytes()
    assert not (dest / "runs" / "sorting/conceptact/f1.00/s0" / "machines.jsonl").exists()
