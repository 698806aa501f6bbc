"""benchmarks/bench_interventions.py's per-object placements: records written before episodes carried their
configuration are rebuilt as the rollouts chose them."""

import importlib.util
from pathlib import Path

import pytest

from conceptact.evaluation.rollout import _configurations
from conceptact.sim import get_task

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_interventions.py"
spec = importlib.util.spec_from_file_location("bench_interventions", BENCH)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)


@pytest.mark.parametrize(("split", "episodes"), [("train", 20), ("eval", 20), ("eval", 7)])
def test_rebuilt_episode_configurations_are_the_ones_the_rollouts_play(split, episodes):
    task = get_task("sorting")
    wanted = [c.id for c in task.spread_configurations("train", episodes)] if split == "train" else None
    chosen = _configurations(task, split, wanted)
    played = [chosen[i % len(chosen)].id for i in range(episodes)]  # evaluate_policy: episode i on chosen[i % n]
    record = {"task": "sorting", "split": split, "episodes": episodes}
    assert bench.episode_configs(record) == played
    assert bench.episode_configs({**record, "configs": ["cube-red-3"] * episodes}) == ["cube-red-3"] * episodes


def test_placements_count_each_object_where_it_ended():
    configs = [c.id for c in get_task("sorting").configurations_for("eval")][:2]  # a red cube, then another
    record = {"label": "x", "task": "sorting", "split": "eval", "episodes": 2, "configs": configs}
    rows = [
        {**record, "interventions": {}, "outcomes": [{"area": "A"}, {"area": None}]},
        {**record, "interventions": {"target": "B"}, "outcomes": [{"area": "B"}, {"area": "B"}]},
        {**record, "interventions": {"color": "uniform"}, "outcomes": [{"area": "B"}, {"area": "B"}]},
        {**record, "split": "train", "interventions": {}, "outcomes": [{"area": "A"}, {"area": "A"}]},
    ]
    lines = bench.placements(rows)
    assert lines[3:] == ["| x | none | red cube | 1 | 0 | 1 |", "| x | target=B | red cube | 0 | 2 | 0 |"]


def test_the_rounding_control_is_read_against_the_policy_left_alone_not_taken_for_it(tmp_path):
    import json

    record = {"label": "x", "task": "sorting", "split": "train", "episodes": 2, "configs": ["a", "b"]}
    score = {"mean_score": 3.0, "max_score": 3, "success_rate": 1.0, "grasp_rate": 1.0, "followed_rate": None}
    rows = [
        {**record, **score, "interventions": {}, "outcomes": [{"area": "A"}, {"area": "B"}], "would_follow": {}},
        {**record, **score, "interventions": {}, "control": bench.CONTROL, "outcomes": [{"area": "A"}, {"area": "A"}]},
        {**record, **score, "interventions": {"target": "A"}, "outcomes": [{"area": "A"}, {"area": "B"}]},
    ]
    rows[0]["would_follow"] = {"target=A": 0.5}
    rows[2]["followed_rate"] = 0.5
    (tmp_path / "rollouts.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    lines = bench.table(tmp_path).splitlines()
    assert "| x | train | none | - | - | 100% | 100% | 3.00 / 3 | - |" in lines
    assert "| x | train | none (control: batch 1) | - | - | 100% | 100% | 3.00 / 3 | 1 of 2 |" in lines
    assert "| x | train | target=A | 50% | 50% | 100% | 100% | 3.00 / 3 | 0 of 2 |" in lines  # against the batch-4 run
    keys = {bench._key(r["label"], r["split"], r["interventions"], r.get("control")) for r in rows}
    assert len(keys) == 3  # a rerun skips the control only where the control itself is recorded
