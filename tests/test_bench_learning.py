"""benchmarks/bench_learning.py on Task 2 at a toy size: it trains, evaluates and records the ordering
diagnostics (per-position rates) in its results table."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conceptact.testing import TINY_POLICY

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_learning.py"


@pytest.mark.slow
def test_bench_learning_on_ordering_at_a_toy_size(tmp_path):
    from conceptact.sim.collect import collect_demonstrations

    data = tmp_path / "ordering"
    collect_demonstrations(
        "ordering", data, configs=["s01-123"], image_size=(48, 64), video_codec="h264", progress=False
    )
    cmd = [sys.executable, str(BENCH), "--dataset", str(data), "--task", "ordering", "--method", "conceptact"]
    cmd += ["--steps", "4", "--eval-every-min", "1000", "--eval-episodes", "1", "--final-episodes", "1"]
    cmd += ["--max-steps", "8", "--n-action-steps", "2", "--label", "toy", "--out", str(tmp_path / "out")]
    cmd += [f"--policy.{k}={json.dumps(v)}" for k, v in TINY_POLICY.items()]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (row,) = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert row["task"] == "ordering" and row["steps"] == 4
    assert row["execution"] == {"n_action_steps": 2, "temporal_ensemble_coeff": None}  # chunks, not ensembling
    for part in ("held_out", "train_configs"):
        assert row[part]["episodes"] == 1 and row[part]["max_score"] == 6
        (table,) = row[part]["per_object"].values()
        assert set(table["position_rates"]) == {"bottom", "middle", "top", "first_pick"}
    assert set(row["train_configs"]["concept_accuracy"]) >= {"ordering"}
    assert "[toy] final held-out" in done.stdout
