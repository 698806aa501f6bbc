"""benchmarks/bench_draws.py's stopping rule (docs/learning.md, 'Order and stopping'), on records written by hand:
a lever stops only once its running lowest grasp is below both the target and the best completed recipe's."""

import importlib.util
import json
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_draws.py"
spec = importlib.util.spec_from_file_location("bench_draws", BENCH)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)

SEEDS, METHODS = [0, 1, 2], ["act", "conceptact"]


def record(out: Path, label: str, seed: int, method: str, grasp: float) -> None:
    part = {"grasp_rate": grasp, "success_rate": grasp, "mean_score": 3 * grasp, "median_closing_error_mm": 5.0}
    r = {"label": label, "seed": seed, "method": method, "machines": [], "train_configs": part}
    (out / label).mkdir(parents=True, exist_ok=True)
    (out / label / f"s{seed}_{method}.json").write_text(json.dumps(r))


def test_a_lever_stops_only_below_the_target_and_the_best_completed_recipe(tmp_path):
    for seed, (act, cact) in enumerate([(0.5, 0.7), (1.0, 0.85), (0.6, 0.9)]):
        record(tmp_path, "base", seed, "act", act)
        record(tmp_path, "base", seed, "conceptact", cact)
    assert bench.best_complete(tmp_path, SEEDS, METHODS, but="lever") == ("base", 0.5)
    record(tmp_path, "lever", 0, "act", 0.55)
    record(tmp_path, "lever", 0, "conceptact", 0.95)
    assert bench.should_stop(tmp_path, "lever", SEEDS, METHODS) is None  # 55 % still beats base's 50 %
    record(tmp_path, "lever", 1, "act", 0.95)
    record(tmp_path, "lever", 1, "conceptact", 0.45)  # the worse method decides
    why = bench.should_stop(tmp_path, "lever", SEEDS, METHODS)
    assert why is not None and "45%" in why and "base's 50%" in why


def test_no_completed_recipe_or_a_lever_on_target_never_stops(tmp_path):
    record(tmp_path, "base", 0, "act", 0.1)  # base incomplete: nothing to compare against
    record(tmp_path, "lever", 0, "act", 0.2)
    record(tmp_path, "lever", 0, "conceptact", 0.2)
    assert bench.best_complete(tmp_path, SEEDS, METHODS, but="lever") is None
    assert bench.should_stop(tmp_path, "lever", SEEDS, METHODS) is None
    for seed in SEEDS:
        for method in METHODS:
            record(tmp_path, "base", seed, method, 1.0)
            record(tmp_path, "top", seed, method, 0.9)
    assert bench.should_stop(tmp_path, "top", SEEDS, METHODS) is None  # at the target, whatever base does


def test_a_stopped_recipe_is_not_a_reference_and_is_marked_in_the_table(tmp_path):
    for seed in SEEDS:
        for method in METHODS:
            record(tmp_path, "done", seed, method, 0.8)
    (tmp_path / "done" / bench.STOPPED).write_text(json.dumps({"why": "test"}))
    assert bench.best_complete(tmp_path, SEEDS, METHODS, but="x") is None
    assert "| done (stopped) | act | 3 |" in bench.table(tmp_path)
