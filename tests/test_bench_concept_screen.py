"""benchmarks/bench_concept_screen.py at a toy size: it trains the references and a variant, records what the
protocol judges on (concept accuracy windows, validation L1, training-configuration rollouts, reach), resumes
by skipping finished jobs, and tables the means."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from conceptact.testing import TINY_POLICY

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_concept_screen.py"
spec = importlib.util.spec_from_file_location("bench_concept_screen", BENCH)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)


def test_concept_windows_are_the_mean_per_500_steps():
    lines = [
        {"step": 50, "split": "train", "concept_acc/a": 0.2, "concept_acc/b": 0.4},
        {"step": 500, "split": "train", "concept_acc/a": 0.4, "concept_acc/b": 0.6},
        {"step": 550, "split": "train", "concept_acc/a": 1.0, "concept_acc/b": 0.0},
        {"step": 500, "split": "val", "concept_acc/a": 0.0},  # validation: not a training batch
        {"step": 600, "split": "train", "loss": 1.0},  # no concept accuracy logged
    ]
    assert bench.concept_windows(lines) == {
        "a": {"500": 0.3, "1000": 1.0},
        "b": {"500": 0.5, "1000": 0.0},
        "mean": {"500": 0.4, "1000": 0.5},
    }


def test_full_budget_is_each_tasks_demo_budget():
    from conceptact.experiments.demo import DEMO_STEPS

    assert bench.budget(bench.steps_arg("full"), "sorting") == DEMO_STEPS["sorting"]
    assert bench.budget(bench.steps_arg("full"), "ordering") == DEMO_STEPS["ordering"]
    assert bench.budget(bench.steps_arg("3000"), "ordering") == 3000
    for bad in ("0", "-5", "lots"):
        with pytest.raises(Exception, match="whole number of steps"):
            bench.steps_arg(bad)


def test_the_tables_compare_a_variant_with_the_references_on_the_seeds_both_have(tmp_path):
    def record(variant, seed, mean, colours, val_l1=0.1):
        windows = lambda values: dict(zip(("500", "2000", "4000", "5000"), [0.0, *values]))  # noqa: E731
        accuracy = {"mean": windows(mean), "ordering": windows(mean)}
        accuracy |= {f"object_{i}_color": windows(v) for i, v in enumerate(colours)}
        path = tmp_path / "ordering" / bench.slug(variant) / f"s{seed}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        fields = {"task": "ordering", "variant": variant, "seed": seed, "steps": 5000, "concept_accuracy": accuracy}
        fields |= {"val_l1": val_l1, "train_configs": {"mean_score": 1.0, "success_rate": 0.5}}
        path.write_text(json.dumps({**fields, "concept_signal": [0.1], "reach": {}}))

    assert bench.points(5000) == [2000, 4000, 5000] and bench.points(4000) == [2000, 4000]
    record("Heads as shipped", 0, [0.5, 0.7, 0.8], [[0.5, 0.7, 0.8]])
    record("as shipped", 0, [0.3, 0.3, 0.3], [[0.3, 0.3, 0.3]], val_l1=0.10)
    record("nll", 0, [0.6, 0.6, 0.9], [[0.2, 0.4, 0.6], [0.4, 0.6, 1.0]], val_l1=0.11)
    record("nll", 1, [0.2, 0.6, 0.9], [[0.2, 0.4, 0.8], [0.4, 0.6, 1.0]], val_l1=0.20)
    rows = {line.split(" | ")[1]: line for line in bench.along(tmp_path).splitlines()[2:]}
    # means over seeds, read at 2000, 4000 and the end (not the 500 window)
    assert "| nll | 2 | 0.40 / 0.60 / 0.90 |" in rows["nll"]
    # against Heads on seed 0 only, the one Heads has: 0.6 ≥ 0.5 at 2000 (both seeds' 0.4 would not be)
    assert "| yes no yes |" in rows["nll"]
    assert "| 0.30 / 0.50 / 0.85 | object_0_color 0.70 |" in rows["nll"]
    assert "| 0.50 / 0.70 / 0.80 | - |" in rows["Heads as shipped"]
    # the validation L1 against the shipped layer's on the same seeds: 0.11 / 0.10, not 0.155 / 0.10
    row = next(line for line in bench.table(tmp_path).splitlines() if "| nll |" in line)
    assert "| 0.1550 (1.100) |" in row


def test_the_stopping_rule_stops_what_stays_at_the_shipped_layers_level(tmp_path):
    def record(task, variant, seed, at2000, at3000, steps=3000):
        path = tmp_path / task / bench.slug(variant) / f"s{seed}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        accuracy = {"mean": {"500": 0.3, "2000": at2000, "3000": at3000}}
        fields = {"task": task, "variant": variant, "seed": seed, "steps": steps, "concept_accuracy": accuracy}
        fields |= {"val_l1": 0.1, "train_configs": {"mean_score": 1.0, "success_rate": 0.5}, "concept_signal": []}
        path.write_text(json.dumps(fields))

    variants = ["flat", "learns", "late", "elsewhere"]
    for seed in (0, 1):
        record("ordering", "as shipped", seed, 0.40, 0.40)
        record("ordering", "Heads as shipped", seed, 0.40, 0.40)  # a reference is never stopped
        record("ordering", "flat", seed, 0.44, 0.42)  # within 0.05 at both points, on both seeds
        record("ordering", "learns", seed, 0.70, 0.80)
    record("ordering", "late", 0, 0.42, 0.40)
    record("ordering", "late", 1, 0.42, 0.50)  # 0.10 above at the end: not flat on this seed
    record("ordering", "elsewhere", 0, 0.41, 0.41)
    record("ordering", "elsewhere", 1, 0.41, 0.41, steps=12000)  # no shipped record at this budget
    assert bench.stopped(bench.grouped(tmp_path)) == {"flat"}
    assert "stopped" in bench.skip_reason(tmp_path, "sorting", "flat", variants)  # on both tasks
    spec = {"stop": True, "out": str(tmp_path), "task": "sorting", "variant": "flat", "seed": 2}
    assert bench.job({**spec, "variants": variants}) is None  # read at the job's start: nothing trains
    # three left (learns, late, elsewhere): the third seeds still run
    assert bench.skip_reason(tmp_path, "ordering", "learns", variants) is None
    record("ordering", "elsewhere", 2, 0.41, 0.42)
    record("ordering", "as shipped", 2, 0.40, 0.40)
    assert bench.stopped(bench.grouped(tmp_path)) == {"flat", "elsewhere"}
    # two left, each with two ordering seeds: no job gives a (task, variant) its third seed
    assert "settled: learns and late left" in bench.skip_reason(tmp_path, "ordering", "learns", variants)
    assert bench.skip_reason(tmp_path, "ordering", "Heads as shipped", variants).startswith("settled")
    assert bench.skip_reason(tmp_path, "sorting", "learns", variants) is None  # sorting has none of its seeds
    # a variant only ordering screens counts among those left, for sorting's jobs too
    record("ordering", "pool first", 0, 0.70, 0.70)
    record("ordering", "pool first", 1, 0.70, 0.70)
    for seed in (0, 1):
        record("sorting", "learns", seed, 0.9, 0.9)
    assert bench.skip_reason(tmp_path, "sorting", "learns", variants) is None
    assert bench.skip_reason(tmp_path, "sorting", "learns", [*variants, "pool first"]) is None
    rows = bench.table(tmp_path, stop=True) + bench.along(tmp_path, stop=True)
    assert "| ordering | flat (*stopped*) | 2 |" in rows and "| ordering | learns | 2 |" in rows
    assert "(*stopped*)" not in bench.table(tmp_path)  # marked only when asked


def test_a_job_another_process_holds_or_has_recorded_is_not_run(tmp_path):
    run = tmp_path / "ordering" / "nll" / "runs" / "s1"
    spec = {"task": "ordering", "variant": "nll", "seed": 1, "run": str(run), "result": str(run.parents[1] / "s1.json")}
    first = bench._hold(run)
    assert first is not None and bench._hold(run) is None  # flock: one holder per run
    assert bench.job(spec) is None and not run.exists()  # skipped before any training
    first.close()
    Path(spec["result"]).write_text("{}")  # another process finished it after this one planned it
    assert bench.job(spec) is None and not run.exists()
    assert bench._hold(run) is not None  # released: the next holder gets it


@pytest.mark.slow
def test_screening_at_a_toy_size(tmp_path):
    from conceptact.sim.collect import collect_demonstrations

    data = tmp_path / "sorting"
    collect_demonstrations("sorting", data, configs=["cube-green-1", "cylinder-blue-2"], progress=False)
    tiny = [f"--policy.{k}={json.dumps(v)}" for k, v in TINY_POLICY.items()]
    cmd = [sys.executable, str(BENCH), "--dataset", str(data), "--seeds", "0", "--steps", "4", "--episodes", "1"]
    cmd += ["--max-steps", "8", "--out", str(tmp_path / "out"), "--workers", "1"]
    cmd += ["--variant", "nll: --policy.concept_loss=nll", *tiny]  # the tiny model for every job
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    records = {r["variant"]: r for r in bench.read_records(tmp_path / "out")}
    assert set(records) == {"Heads as shipped", "as shipped", "nll"}
    shipped = records["as shipped"]
    assert shipped["steps"] == 4 and shipped["train_configs"]["episodes"] == 1
    assert shipped["train_time_s"] > 0  # the run's own training time, whichever call trained it
    assert set(shipped["reach"]) == {"shape", "color", "location", "target"}
    assert "reach" not in records["Heads as shipped"]  # no concept pathway into its actions
    assert shipped["concept_accuracy"]["mean"] and shipped["val_l1"] is not None
    assert records["nll"]["overrides"][0] == "--policy.concept_loss=nll"
    table = bench.table(tmp_path / "out")
    assert "| sorting | nll | 1 |" in table and "| sorting | as shipped | 1 |" in table and "(1.000)" in table
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)  # everything recorded
    assert again.returncode == 0 and "concept accuracy at the end" not in again.stdout
