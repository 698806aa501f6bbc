"""benchmarks/bench_draws.py's stopping rule (docs/learning.md, 'Order and stopping'), on records written by hand:
a lever stops only once its running lowest grasp is below both the target and the best completed recipe's."""

import importlib.util
import json
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_draws.py"
spec = importlib.util.spec_from_file_location("bench_draws", BENCH)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)

SEEDS, METHODS = [0, 1, 2], ["act", "conceptact"]


def record(out: Path, label: str, seed: int, method: str, grasp: float, **fields) -> None:
    part = {"grasp_rate": grasp, "success_rate": grasp, "mean_score": 3 * grasp, "median_closing_error_mm": 5.0}
    part["episodes"] = 20
    r = {"label": label, "seed": seed, "method": method, "machines": [], "train_configs": part, **fields}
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


def test_shipped_ranges_reach_the_demo_summary_only_for_the_recipe_measured(tmp_path):
    from conceptact.experiments.draw_ranges import load_ranges, ranges_markdown
    from conceptact.sim.collect import collect_demonstrations

    data = tmp_path / "data"
    collect_demonstrations("sorting", data, configs=["cube-green-1"], episodes_per_config=2, progress=False)
    out = tmp_path / "draws"
    for seed, (act, cact) in enumerate([(0.25, 0.7), (1.0, 0.9), (0.5, 0.8)]):
        for method, grasp in (("act", act), ("conceptact", cact)):
            record(out, "cpu", seed, method, grasp)
            path = out / "cpu" / f"s{seed}_{method}.json"
            r = json.loads(path.read_text())
            path.write_text(json.dumps({**r, "steps": 5000, "overrides": [], "datasets": [str(data)]}))
    ranges = tmp_path / "draw_ranges.json"
    entry = bench.ship(out, "cpu", ranges)
    assert entry["recipe"] == {
        "task": "sorting",
        "rule": "prose",
        "steps": 5000,
        "batch_size": 8,
        "holdout": 0.0,
        "episodes_per_config": 2,
        "configs": None,
        "noise": 0.0,
        "policy": {},
        "train_eval_episodes": 20,
    }
    assert entry["seeds"] == [0, 1, 2] and entry["methods"]["act"]["grasp_rate"] == [0.25, 0.5, 1.0]
    bench.ship(out, "cpu", ranges)  # shipping again replaces the recipe's entry
    (saved,) = load_ranges(ranges)
    demo = {**entry["recipe"], "seed": 0}
    lines = ranges_markdown(demo, ["act", "conceptact"], [saved])
    assert "over 3 draws (seeds 0, 1, 2" in lines[0]
    assert "| act | 25% / 50% / 100% | 25% / 50% / 100% | 0.75 / 1.50 / 3.00 |" in lines
    other = ranges_markdown({**demo, "steps": 7500}, ["act"], [saved])
    assert other[0].startswith("No expected range") and "(cpu)" in other[0]


def test_a_lever_with_overrides_is_not_shipped(tmp_path, monkeypatch):
    from conceptact.training.config import TRAIN_PRESETS

    record(tmp_path, "ema", 0, "act", 0.9, overrides=["--train.ema_decay=0.999"])
    with pytest.raises(SystemExit, match="ema_decay"):
        bench.ship(tmp_path, "ema", tmp_path / "ranges.json")
    assert not (tmp_path / "ranges.json").exists()
    monkeypatch.setitem(TRAIN_PRESETS, "cpu", {**TRAIN_PRESETS["cpu"], "ema_decay": 0.999})
    assert bench.overrides_off_preset(bench.read_records(tmp_path)) == []  # the training preset took it


def test_a_lever_ships_once_the_preset_has_taken_it(tmp_path, monkeypatch):
    from conceptact.policies.act import configuration_act

    out = tmp_path / "draws"
    for seed in (0, 1):
        record(out, "shift4", seed, "act", 0.9, overrides=["--policy.image_shift=4"], datasets=["d"], steps=5000)
    with pytest.raises(SystemExit, match="image_shift=4"):
        bench.ship(out, "shift4", tmp_path / "ranges.json")
    cpu = {**configuration_act.PRESETS["cpu"], "image_shift": 4}
    monkeypatch.setitem(configuration_act.PRESETS, "cpu", cpu)
    assert bench.overrides_off_preset(bench.read_records(out)) == []
    eight = out / "shift4" / "s1_act.json"
    eight.write_text(eight.read_text().replace("image_shift=4", "image_shift=8"))
    assert bench.overrides_off_preset(bench.read_records(out)) == ["--policy.image_shift=8"]


def test_a_batch_lever_ships_as_the_demos_batch_size(tmp_path, monkeypatch):
    from conceptact.experiments import draw_ranges

    out = tmp_path / "draws"
    for seed in (0, 1):
        record(out, "batch9", seed, "act", 0.9, overrides=["--train.batch_size=9"], datasets=["d"], steps=5000)
    data = {"rule": "prose", "episodes_per_config": 3, "noise": 0.0}
    monkeypatch.setattr(bench, "dataset_recipe", lambda dataset: data)
    entry = bench.ship(out, "batch9", tmp_path / "ranges.json")
    assert entry["recipe"]["batch_size"] == 9 and entry["recipe"]["steps"] == 5000
    assert draw_ranges.load_ranges(tmp_path / "ranges.json") == [entry]


def test_make_demos_defaults_are_a_shipped_recipe():
    """If the demo's defaults change, its ranges must be measured again (bench_draws.py --ship)."""
    from dataclasses import asdict

    from conceptact.experiments.demo import DemoConfig
    from conceptact.experiments.draw_ranges import load_ranges, matching_entry

    entry = matching_entry(asdict(DemoConfig()), load_ranges())
    assert entry is not None and len(entry["seeds"]) >= 5
    assert set(entry["methods"]) == set(DemoConfig().methods)


def lever(out: Path, label: str, grasps: list[float], success: float | None = None, **settings) -> None:
    """A recipe's draws (ACT and ConceptACT alike) with its data, steps and overrides."""
    for seed, grasp in enumerate(grasps):
        for method in METHODS:
            record(out, label, seed, method, grasp)
            path = out / label / f"s{seed}_{method}.json"
            r = json.loads(path.read_text())
            if success is not None:
                r["train_configs"]["success_rate"] = success
            r.update({"datasets": ["demo"], "steps": 5000, "overrides": []} | settings)
            path.write_text(json.dumps(r))


def test_the_combination_takes_every_lever_beating_the_base_at_its_better_setting(tmp_path):
    lever(tmp_path, "cpu", [0.25, 1.0, 0.9])
    lever(tmp_path, "noise1", [0.9, 0.05], datasets=["noise1"])  # below the base: left out
    lever(tmp_path, "noise2", [0.5, 0.6, 0.7], datasets=["noise2"])
    lever(tmp_path, "shift4", [0.5, 0.9, 0.9], success=0.6, overrides=["--policy.image_shift=4"])
    lever(tmp_path, "shift8", [0.5, 0.9, 0.9], success=0.8, overrides=["--policy.image_shift=8"])  # wins on success
    lever(tmp_path, "ema", [0.25, 0.9, 0.9], overrides=["--train.ema_decay=0.999"])  # ties the base: left out
    lever(tmp_path, "steps", [0.3, 0.9, 0.9], steps=5900)
    lever(tmp_path, "batch", [0.6, 0.9, 0.9], overrides=["--train.batch_size=9"])  # L4's better setting
    levers = ["noise1", "shift4", "ema", "noise2", "shift8", "steps", "batch", "never-ran"]
    args, why = bench.combination(tmp_path, "cpu", levers)
    assert args == ["--dataset", "noise2", "--steps", "5000", "--policy.image_shift=8", "--train.batch_size=9"]
    assert why.startswith("combining batch, noise2, shift8")
    (tmp_path / "noise2" / bench.STOPPED).write_text("{}")  # stopped, but its figure still beats the base's
    assert bench.combination(tmp_path, "cpu", levers)[0][:2] == ["--dataset", "noise2"]
    lever(tmp_path, "batch", [0.28, 0.9, 0.9], overrides=["--train.batch_size=9"])
    args, _ = bench.combination(tmp_path, "cpu", levers)
    assert args[2:4] == ["--steps", "5900"] and "--train.batch_size=9" not in args  # now steps is L4's better


def test_no_combination_when_a_lever_meets_the_target_or_only_one_beats_the_base(tmp_path):
    lever(tmp_path, "cpu", [0.25, 1.0])
    lever(tmp_path, "shift4", [0.5, 0.9], overrides=["--policy.image_shift=4"])
    args, why = bench.combination(tmp_path, "cpu", ["shift4"])
    assert args == [] and "shift4" in why and "nothing to combine" in why
    lever(tmp_path, "ema", [0.9, 0.95], overrides=["--train.ema_decay=0.999"])
    args, why = bench.combination(tmp_path, "cpu", ["shift4", "ema"])
    assert args == [] and "ema met the 90% target" in why
    with pytest.raises(SystemExit, match="base 'L0'"):
        bench.combination(tmp_path, "L0", ["ema"])


def test_a_lever_meets_the_target_only_over_every_draw_and_the_base_overrides_carry_into_the_combination(tmp_path):
    lever(tmp_path, "base", [0.25, 1.0, 0.9], overrides=["--policy.chunk_size=10"])
    lever(tmp_path, "ema", [0.95], overrides=["--policy.chunk_size=10", "--train.ema_decay=0.999"])  # 1 of 3 draws
    lever(tmp_path, "shift4", [0.5, 0.9, 0.9], overrides=["--policy.chunk_size=10", "--policy.image_shift=4"])
    args, why = bench.combination(tmp_path, "base", ["ema", "shift4"])
    assert "met" not in why and why.startswith("combining ema, shift4")
    assert args[4:] == ["--policy.chunk_size=10", "--train.ema_decay=0.999", "--policy.image_shift=4"]


def test_a_label_refuses_draws_at_other_settings(tmp_path, monkeypatch):
    """A label is one recipe: resuming it at another budget would mix two recipes in one row of the table."""
    lever(tmp_path, "base", [0.9], datasets=["demo"], steps=5000)
    argv = ["bench_draws.py", "--out", str(tmp_path), "--dataset", "demo", "--label", "base", "--seeds", "1"]
    monkeypatch.setattr("sys.argv", argv)  # no --steps: the demo's budget, which is no longer 5000
    with pytest.raises(SystemExit, match=r"--label base: its draws .* ran with .*'steps': 5000"):
        bench.main()
    assert sorted(p.name for p in (tmp_path / "base").iterdir()) == ["s0_act.json", "s0_conceptact.json"]
