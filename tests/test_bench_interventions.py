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
