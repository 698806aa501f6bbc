"""`conceptact sweep`: cells, the results table, restarts, failures, executors, shipped sweeps."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conceptact.cli.main import main
from conceptact.experiments.sweep.config import PAPER_FRACTIONS, PAPER_SEEDS, SweepConfig, load_sweep, shipped_sweeps
from conceptact.experiments.sweep.executors import LocalExecutor, RayExecutor
from conceptact.experiments.sweep.results_table import FAILED, OK, ResultsTable
from conceptact.experiments.sweep.run import cell_job, run_sweep
from conceptact.testing import TINY_POLICY
from conceptact.training import train
from conceptact.training.logger import read_metrics

MICRO_POLICY = {**TINY_POLICY, "chunk_size": 4, "n_action_steps": 4}


@pytest.fixture(scope="module")
def sorting_data(tmp_path_factory) -> Path:
    from conceptact.sim.collect import collect_demonstrations

    path = tmp_path_factory.mktemp("sweep") / "sorting"
    collect_demonstrations(
        "sorting", path, configs=["cube-green-1", "cylinder-blue-2"], video_codec="h264", progress=False
    )
    return path


def micro(sorting_data, **changes) -> SweepConfig:
    return SweepConfig.from_dict(micro_settings(sorting_data, **changes))


def micro_settings(sorting_data, **changes) -> dict:
    values = dict(
        name="micro",
        tasks=["sorting"],
        methods=["act", "conceptact"],
        fractions=[1.0],
        seeds=[1],
        steps=2,
        eval_every=1,
        batch_size=2,
        holdout=0.0,
        eval={"episodes": 1, "max_steps": 3},
        data={"paths": {"sorting": str(sorting_data)}},
        policy=dict(MICRO_POLICY),
    )
    values.update(changes)
    return values


def _mtimes(run: Path) -> dict[str, int]:
    return {str(p.relative_to(run)): p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()}


def test_sweep_tables_every_evaluation_skips_finished_and_records_failures(tmp_path, sorting_data):
    methods = ["act", "conceptact", {"name": "broken", "policy": "act", "overrides": {"chunk_size": 0}}]
    sweep = micro(sorting_data, methods=methods)
    out = tmp_path / "sweep"
    summary = run_sweep(sweep, out, LocalExecutor(1), progress=False)
    assert (summary.cells, summary.finished, summary.skipped) == (3, 2, 0)
    assert [c for c, _ in summary.failed] == ["sorting/broken/f1.00/s1"]
    rows = ResultsTable(out).rows()
    ok = [r for r in rows if r["status"] == OK]
    assert sorted((r["method"], r["step"]) for r in ok) == [
        ("act", 1),
        ("act", 2),
        ("conceptact", 1),
        ("conceptact", 2),
    ]
    for r in ok:
        assert len(r["scores"]) == 1 and r["max_score"] == 3 and 0.0 <= r["normalized_score"] <= 1.0
        assert r["normalized_score"] == r["scores"][0] / 3 and r["train_time_s"] > 0 and r["seed"] == 1
        assert (r["concept_accuracy"] is None) == (r["policy"] == "act")  # only concept methods predict concepts
    (bad,) = [r for r in rows if r["status"] == FAILED]
    assert "chunk_size" in bad["error"] and bad["scores"] is None
    cell_run = out / "runs" / "sorting" / "act" / "f1.00" / "s1"
    assert json.loads((cell_run / "eval.json").read_text())["settings"]["max_steps"] == 3
    assert [p.name for p in (cell_run / "checkpoints").iterdir() if p.name.isdigit()] == ["0000002"]  # newest only
    before = _mtimes(cell_run)

    again = run_sweep(sweep, out, LocalExecutor(1), progress=False)  # finished cells skipped, the failed retried
    assert (again.skipped, again.finished, len(again.failed)) == (2, 0, 1)
    assert _mtimes(cell_run) == before  # nothing retrained or rewritten
    rows = ResultsTable(out).rows()
    assert len(rows) == 5 and sum(r["status"] == FAILED for r in rows) == 1  # the failure replaced, not added


def test_interrupted_cell_resumes_from_its_checkpoint(tmp_path, sorting_data):
    sweep = micro(sorting_data, methods=["conceptact"], steps=3)
    out = tmp_path / "sweep"
    (cell,) = sweep.cells()
    job = cell_job(sweep, cell, sorting_data, out)
    from conceptact.training import TrainConfig

    # What a kill after step 2's checkpoint leaves: a run at step 2 of 3, with its evaluations so far.
    partial = TrainConfig.from_dict({**job.train, "steps": 2})
    train(partial)
    run = Path(job.train["out"])
    first = (run / "evals" / "step_0000001.json").stat().st_mtime_ns
    summary = run_sweep(sweep, out, LocalExecutor(1), progress=False)
    assert summary.finished == 1 and not summary.failed
    assert [r["step"] for r in ResultsTable(out).rows()] == [1, 2, 3]
    assert (run / "evals" / "step_0000001.json").stat().st_mtime_ns == first  # resumed, not retrained
    train_steps = [r["step"] for r in map(json.loads, (run / "metrics.jsonl").read_text().splitlines())]
    assert train_steps.count(1) == train_steps.count(3) >= 1


def test_a_directory_keeps_its_protocol_but_the_grid_may_grow(tmp_path, sorting_data):
    out = tmp_path / "sweep"
    run_sweep(micro(sorting_data, methods=["act"]), out, LocalExecutor(1), progress=False)
    with pytest.raises(ValueError, match=r"other settings \(steps differ"):
        run_sweep(micro(sorting_data, methods=["act"], steps=3), out, LocalExecutor(1), progress=False)
    grown = run_sweep(micro(sorting_data, methods=["act"], seeds=[1, 2]), out, LocalExecutor(1), progress=False)
    assert (grown.skipped, grown.finished) == (1, 1)
    assert json.loads((out / "sweep.json").read_text())["seeds"] == [1, 2]


def test_sweep_records_its_rule_and_a_directory_of_one_rule_refuses_the_other(tmp_path, sorting_data):
    assert micro(sorting_data).eval.rule == "prose"  # resolved when parsed, so sweep.json never says null
    out = tmp_path / "sweep"
    run_sweep(micro(sorting_data, methods=["act"]), out, LocalExecutor(1), progress=False)
    assert json.loads((out / "sweep.json").read_text())["eval"]["rule"] == "prose"
    cell = out / "runs" / "sorting" / "act" / "f1.00" / "s1"
    assert json.loads((cell / "eval.json").read_text())["rule"] == "prose"
    formula = micro(sorting_data, methods=["act"], eval={"episodes": 1, "max_steps": 3, "rule": "formula"})
    with pytest.raises(ValueError, match=r"under the sorting rule 'prose'.*asks for 'formula'"):
        run_sweep(formula, out, LocalExecutor(1), progress=False)
    # a sweep.json from before the rule was recorded ran under the default of its day, formula
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    saved = micro(sorting_data, methods=["act"]).to_dict()
    saved["eval"]["rule"] = None
    (legacy / "sweep.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"under the sorting rule 'formula'.*asks for 'prose'"):
        run_sweep(micro(sorting_data, methods=["act"]), legacy, LocalExecutor(1), progress=False)
    assert not (legacy / "runs").exists()


def test_corrupt_table_is_a_clear_error_before_any_training(tmp_path, sorting_data, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "results.parquet").write_bytes(b"PAR1 not really")
    sweep_file = tmp_path / "micro.toml"
    sweep_file.write_text(
        'tasks = ["sorting"]\nmethods = ["act"]\nfractions = [1.0]\nseeds = [1]\nsteps = 1\neval_every = 1\n'
        f'[data.paths]\nsorting = "{sorting_data}"\n'
    )
    assert main(["sweep", str(sweep_file), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "results.parquet: not a readable parquet file" in err and "rerun the sweep" in err
    assert not (out / "runs").exists()


def test_partial_table_names_missing_columns(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"cell": ["a"], "status": ["ok"]}), tmp_path / "results.parquet")
    with pytest.raises(ValueError, match=r"results.parquet: missing column\(s\) \['task', 'method'"):
        ResultsTable(tmp_path).read()


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"tasks": ["sortin"]}, r"sweep tasks\[0\]='sortin': expected one of \['sorting', 'ordering'\]"),
        ({"methods": ["actt"]}, r"sweep methods\[0\].policy='actt'"),
        ({"fractions": [0.5, 1.5]}, r"fractions: \[1.5\] outside \(0, 1\]"),
        ({"seeds": [1, 1]}, r"seeds: \[1, 1\] lists a value twice"),
        ({"eval": {"episodse": 2}}, r"unknown evaluation field\(s\) \['episodse'\]"),
        ({"train": {"seed": 3}}, r"\['seed'\] are set by the sweep itself"),
        ({"stepz": 3}, r"unknown key\(s\) \['stepz'\]"),
    ],
)
def test_sweep_file_errors_name_the_key(sorting_data, changes, message):
    with pytest.raises(ValueError, match=message):
        micro(sorting_data, **changes)


def test_shipped_sweeps():
    assert shipped_sweeps() == ["cpu", "cpu-paper", "paper", "tiny"]
    from conceptact.cli.sweep import SHIPPED

    assert sorted(SHIPPED) == shipped_sweeps()  # what `conceptact sweep --help` lists
    paper = load_sweep("paper")
    assert paper.fractions == PAPER_FRACTIONS and paper.seeds == PAPER_SEEDS and paper.preset == "paper"
    assert paper.tasks == ("sorting", "ordering") and len(paper.cells()) == 2 * 5 * 5 * 10
    generic = next(m for m in paper.methods if m.name == "lav-act-generic")
    assert generic.policy == "lav-act" and generic.overrides == {"description_mode": "generic"}
    assert len(load_sweep("tiny").cells()) == 12 and load_sweep("cpu").preset == "cpu"
    with pytest.raises(FileNotFoundError, match="not a shipped sweep \\(cpu, cpu-paper, paper, tiny\\)"):
        load_sweep("huge")


def test_the_cpu_paper_sweep_has_the_five_methods_on_both_tasks_and_the_lambda_variant_on_sorting():
    study = load_sweep("cpu-paper")
    assert study.tasks == ("sorting", "ordering") and study.eval.rule == "prose"
    cells = study.cells()
    per_task = {t: {c.method.name for c in cells if c.task == t} for t in study.tasks}
    five = {"conceptact", "conceptact-heads", "lav-act-specific", "lav-act-generic", "act"}
    assert per_task == {"sorting": five | {"conceptact-lam0.2"}, "ordering": five}
    variant = next(m for m in study.methods if m.name == "conceptact-lam0.2")
    assert variant.policy == "conceptact" and variant.overrides == {"concept_weight": 0.2}
    assert len(study.seeds) >= 4 and study.fractions == (0.5, 1.0)
    assert len(cells) == (6 + 5) * 2 * len(study.seeds)
    assert study.task_settings("ordering")["steps"] > study.task_settings("sorting")["steps"] == 5900
    from conceptact.experiments.demo import DEMO_EPISODES_PER_CONFIG, DEMO_STEPS

    for task in study.tasks:  # each task at its demo's data and steps
        own = study.task_settings(task)
        assert (own["episodes_per_config"], own["steps"]) == (DEMO_EPISODES_PER_CONFIG[task], DEMO_STEPS[task])
    # a restricted method round-trips through sweep.json; an unrestricted one is written as before
    again = SweepConfig.from_dict(json.loads(json.dumps(study.to_dict())))
    assert again.cells() == cells and "tasks" not in study.to_dict()["methods"][0]
    with pytest.raises(ValueError, match="not all among"):
        SweepConfig(tasks=("sorting",), methods=[{"name": "x", "policy": "act", "tasks": ["ordering"]}])


@pytest.mark.parametrize("name", ["cpu-paper", "paper"])
def test_the_studies_evaluate_every_held_out_configuration_once(name):
    from conceptact.sim.tasks import get_task

    study = load_sweep(name)
    for task in study.tasks:  # sorting 10, ordering 18: the first 10 of ordering's would leave 2 object sets out
        held_out = get_task(task, study.eval.rule).configurations_for("eval")
        assert study.task_settings(task)["eval"].episodes == len(held_out) and study.eval.split == "eval"


def test_part_of_the_grid_now_the_rest_later(tmp_path, sorting_data):
    sweep, out = micro(sorting_data, seeds=[1, 2]), tmp_path / "sweep"
    with pytest.raises(ValueError, match=r"--methods lav: not in sweep 'micro' \(it has: act, conceptact\)"):
        run_sweep(sweep, out, LocalExecutor(1), progress=False, methods=["act", "lav"])
    with pytest.raises(ValueError, match=r"--tasks ordering: not in sweep 'micro' \(it has: sorting\)"):
        run_sweep(sweep, out, LocalExecutor(1), progress=False, tasks=["ordering"])
    assert not out.exists()  # refused before anything was written
    part = run_sweep(sweep, out, LocalExecutor(1), progress=False, methods=["conceptact"])
    assert (part.cells, part.finished, part.skipped, part.left) == (4, 2, 0, 2)
    assert ResultsTable(out).cells(OK) == {"sorting/conceptact/f1.00/s1", "sorting/conceptact/f1.00/s2"}
    rest = run_sweep(sweep, out, LocalExecutor(1), progress=False)
    assert (rest.finished, rest.skipped, rest.left) == (2, 2, 0)
    assert len(ResultsTable(out).cells(OK)) == 4


def test_two_local_workers(tmp_path, sorting_data):
    summary = run_sweep(micro(sorting_data, seeds=[1, 2]), tmp_path / "sweep", LocalExecutor(2), progress=False)
    assert summary.finished == 4 and not summary.failed
    assert len(ResultsTable(tmp_path / "sweep").rows()) == 8


@pytest.mark.slow
def test_ray_executor_on_a_local_ray_instance(tmp_path, sorting_data, monkeypatch):
    # A throwaway single-node instance: no token (Ray ≥ 2.5x defaults to token auth), no usage reporting.
    # Set before Ray is imported: it reads them once.
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    pytest.importorskip("ray")
    ray_bin = Path(sys.executable).with_name("ray")
    port = 26379 + os.getpid() % 1000  # outside the worker ports Ray takes (10002–19999)
    env = dict(os.environ)
    start = [str(ray_bin), "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false"]
    subprocess.run(start, check=True, capture_output=True, env=env, timeout=120)
    try:
        executor = RayExecutor(address=f"127.0.0.1:{port}", cpus_per_cell=1)
        summary = run_sweep(micro(sorting_data), tmp_path / "sweep", executor, progress=False)
        assert summary.finished == 2 and not summary.failed
        assert {r["method"] for r in ResultsTable(tmp_path / "sweep").rows()} == {"act", "conceptact"}
    finally:
        subprocess.run([str(ray_bin), "stop", "--force"], capture_output=True, env=env, timeout=120)


@pytest.mark.slow
def test_tiny_sweep_killed_and_rerun_then_reported(tmp_path):
    """The shipped `tiny` sweep end to end: killed once a cell is tabled, rerun, nothing finished retrained."""
    out = tmp_path / "tiny"
    cmd = [sys.executable, "-m", "conceptact.cli.main", "sweep", "tiny", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    table = ResultsTable(out)
    try:
        deadline = time.monotonic() + 600
        while not (table.exists() and table.cells(OK)):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no cell finished in 10 minutes"
            time.sleep(0.5)
        time.sleep(3.0)  # into the next cell
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finished = table.cells(OK)
    assert 1 <= len(finished) < 12
    runs = {c: _mtimes(out / "runs" / c) for c in finished}
    assert main(["sweep", "tiny", "--out", str(out), "--no-progress"]) == 0
    assert all(_mtimes(out / "runs" / c) == before for c, before in runs.items())  # not retrained
    rows = table.rows()
    assert len(table.cells(OK)) == 12 and all(r["status"] == OK for r in rows)
    assert sorted({r["step"] for r in rows}) == [30, 60] and len(rows) == 24

    assert main(["report", str(out), "--reps", "200"]) == 0
    report = json.loads((out / "report" / "report.json").read_text())
    assert set(report["probability_of_improvement"]["sorting"]) == {
        "conceptact > conceptact-heads",
        "conceptact > act",
        "conceptact-heads > act",
    }
    for name in ("report.md", "score_vs_fraction_sorting.png", "learning_sorting.png", "interval_estimates.png"):
        assert (out / "report" / name).stat().st_size > 0


def test_per_task_settings_reach_their_cells_and_a_task_added_later_brings_its_own(tmp_path, sorting_data):
    sweep = micro(sorting_data, tasks=["sorting", "ordering"], per_task={"ordering": {"steps": 7, "eval_every": 7}})
    jobs = {c.task: cell_job(sweep, c, sorting_data, tmp_path) for c in sweep.cells() if c.method.name == "act"}
    assert (jobs["sorting"].train["steps"], jobs["sorting"].train["eval_every"]) == (2, 1)
    assert (jobs["ordering"].train["steps"], jobs["ordering"].train["eval_every"]) == (7, 7)
    assert jobs["ordering"].train["save_every"] == 7  # resumes from its own evaluations
    assert [sweep.task_settings(t)["episodes_per_config"] for t in ("sorting", "ordering")] == [2, 2]
    own_eval = micro(sorting_data, tasks=["sorting", "ordering"], per_task={"ordering": {"eval": {"episodes": 18}}})
    evals = {c.task: cell_job(own_eval, c, sorting_data, tmp_path).train["eval"] for c in own_eval.cells()}
    assert (evals["sorting"]["episodes"], evals["ordering"]["episodes"]) == (1, 18)
    assert evals["ordering"]["max_steps"] == 3 and evals["ordering"]["task"] == "ordering"  # the rest is [eval]'s
    out = tmp_path / "sweep"
    run_sweep(micro(sorting_data, methods=["act"]), out, LocalExecutor(1), progress=False)
    from conceptact.experiments.sweep.protocol import record_sweep

    grown = micro(sorting_data, methods=["act"], tasks=["sorting", "ordering"], per_task={"ordering": {"steps": 7}})
    record_sweep(grown, out)  # ordering is new: its entry is accepted with it
    assert json.loads((out / "sweep.json").read_text())["per_task"] == {"ordering": {"steps": 7}}
    changed = micro(sorting_data, methods=["act"], per_task={"sorting": {"steps": 3}})
    with pytest.raises(ValueError, match=r"other settings \(per_task differ"):
        record_sweep(changed, out)  # sorting has run with the sweep's own steps


def test_a_task_collects_its_own_number_of_demonstrations(tmp_path, monkeypatch, sorting_data):
    from conceptact.experiments.sweep import collection
    from conceptact.experiments.sweep import run as sweep_module

    asked = {}
    monkeypatch.setattr(collection, "ensure_demonstrations", lambda task, path, n, *a, **k: asked.setdefault(task, n))
    sweep = micro(
        sorting_data,
        tasks=["sorting", "ordering"],
        data={"episodes_per_config": 2},
        per_task={"sorting": {"episodes_per_config": 3}},
    )
    for task in sweep.tasks:
        sweep_module._dataset(sweep, task, tmp_path, progress=False)
    assert asked == {"sorting": 3, "ordering": 2}


def test_data_noise_reaches_the_collection_and_a_directory_from_before_it_still_continues(
    tmp_path, monkeypatch, sorting_data
):
    from conceptact.experiments.sweep import collection
    from conceptact.experiments.sweep import run as sweep_module
    from conceptact.experiments.sweep.protocol import record_sweep

    asked = {}
    monkeypatch.setattr(collection, "ensure_demonstrations", lambda task, *a, noise: asked.setdefault(task, noise))
    noisy = micro(sorting_data, data={"noise": 1})
    sweep_module._dataset(noisy, "sorting", tmp_path, progress=False)
    assert asked == {"sorting": 1.0}
    assert noisy.to_dict()["data"]["noise"] == 1.0
    plain = micro(sorting_data)
    assert "noise" not in plain.to_dict()["data"]  # as every sweep.json written before the key
    record_sweep(plain, tmp_path)
    with pytest.raises(ValueError, match="differ"):
        record_sweep(noisy, tmp_path)  # other demonstrations: another study
    with pytest.raises(ValueError, match=r"sweep \[data\] noise='1': expected degrees between 0 \(off\) and 10"):
        micro(sorting_data, data={"noise": "1"})


@pytest.mark.parametrize(
    "per_task, message",
    [
        ({"sortng": {}}, r"\[per_task\] 'sortng'"),
        ({"sorting": {"stepz": 3}}, r"unknown key\(s\) \['stepz'\]"),
        ({"sorting": {"steps": 0}}, r"steps=0: expected a whole number ≥ 1"),
        ({"sorting": {"episodes_per_config": 0}}, r"episodes_per_config=0: expected a whole number ≥ 1"),
        ({"sorting": {"train": {"seed": 1}}}, r"\[per_task.sorting.train\]: \['seed'\]"),
        ({"sorting": 5}, "expected a table"),
        ({"sorting": {"eval": 5}}, r"\[per_task.sorting.eval\]: expected a table"),
        ({"sorting": {"eval": {"rule": "formula"}}}, r"\[per_task.sorting.eval\]: \['rule'\] are the whole sweep's"),
        ({"sorting": {"eval": {"episodz": 3}}}, r"\[per_task.sorting.eval\].*episodz"),
        ({"sorting": {"eval": {"episodes": 0}}}, r"\[per_task.sorting.eval\]: .*episodes=0: expected a whole"),
    ],
)
def test_per_task_errors_name_the_task_and_key(sorting_data, per_task, message):
    with pytest.raises(ValueError, match=message):
        micro(sorting_data, per_task=per_task)


def _toml(value) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(value)  # strings, numbers and booleans are spelt alike in TOML


def test_sigterm_keeps_each_running_cells_last_step_and_the_rerun_goes_on_from_there(tmp_path, sorting_data):
    """What a session's end (or a scheduler's preemption) does to a sweep: SIGTERM to the driver stops its
    workers, each keeping the step it was training in a checkpoint, so a rerun trains nothing twice.
    """
    settings = micro_settings(sorting_data, name="stop", steps=400, eval_every=200)
    sweep_file = tmp_path / "stop.toml"
    sweep_file.write_text("".join(f"{k} = {_toml(v)}\n" for k, v in settings.items()))
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "conceptact.cli.main", "sweep", str(sweep_file), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen([*cmd, "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    runs = [out / "runs" / c.id for c in SweepConfig.from_dict(settings).cells()]
    try:
        deadline = time.monotonic() + 300
        while not all((r / "metrics.jsonl").is_file() and read_metrics(r) for r in runs):  # both training
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the cells did not start training in 5 minutes"
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 128 + signal.SIGTERM
        said = proc.stderr.read().decode()
    finally:
        proc.kill()
    assert f"{out}: stopped." in said and "run the same command to go on" in said
    assert "Traceback" not in said and "leaked semaphore" not in said, said[-2000:]
    for run in runs:
        step = int((run / "checkpoints" / "last").read_text())
        assert step >= max(r["step"] for r in read_metrics(run)) > 0  # kept where it stopped: nothing lost
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    for run in runs:
        logged = [r["step"] for r in read_metrics(run) if r["split"] == "train"]
        assert logged == sorted(set(logged)) and logged[-1] == 400  # each step logged once: none trained twice
    assert sorted(r["step"] for r in ResultsTable(out).rows()) == [200, 200, 400, 400]
