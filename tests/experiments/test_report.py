"""conceptact report on synthetic sweep directories: hand-computed statistics, exclusions, files and the CLI."""

import itertools
import json

import pytest

from conceptact.cli.main import main
from conceptact.experiments.report import write_report
from conceptact.experiments.report.paper_results import LAV_ACT_DEFAULT_MODE, paper_method, verdict
from conceptact.experiments.sweep.results_table import ResultsTable
from conceptact.policies.lav_act.configuration_lav_act import LAVACTConfig

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MAX_SCORE = {"sorting": 3, "ordering": 6}


def cell_id(task, method, fraction, seed):
    return f"{task}/{method}/f{fraction:.2f}/s{seed}"


def make_sweep(
    root,
    score,
    tasks=("sorting", "ordering"),
    methods=(("conceptact", "conceptact"), ("act", "act")),
    fractions=(0.5, 1.0),
    seeds=(0, 1, 2),
    steps=(100, 200),
    skip=(),  # (cell, step) evaluations left out
    failed=(),  # cells that raised
    val_loss=True,
    config=True,
):
    table = ResultsTable(root)
    for task, (method, policy), fraction, seed in itertools.product(tasks, methods, fractions, seeds):
        cell = cell_id(task, method, fraction, seed)
        base = {"task": task, "method": method, "policy": policy, "fraction": fraction, "seed": seed}
        if cell in failed:
            table.replace_cell(cell, [{**base, "status": "failed", "error": "RuntimeError: boom"}])
            continue
        rows = [
            {
                **base,
                "status": "ok",
                "step": step,
                "max_score": MAX_SCORE[task],
                "normalized_score": score(task, method, fraction, seed, step),
                "val_loss": 1.0 / step if val_loss else None,
            }
            for step in steps
            if (cell, step) not in skip
        ]
        table.replace_cell(cell, rows)
    if config:
        methods_json = [{"name": m, "policy": p} for m, p in methods]
        (root / "sweep.json").write_text(json.dumps({"tasks": list(tasks), "methods": methods_json}))
    return root


def write_eval(root, cell, accuracy, at="first_query"):
    path = root / "runs" / cell / "eval.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    result = {"task": cell.split("/")[0], "concept_accuracy": accuracy, "episodes": []}
    if at is not None:
        result["concept_accuracy_at"] = at
    path.write_text(json.dumps(result))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Two tasks; ConceptACT beats ACT in every stratum; one seed misses a step, one cell failed."""
    root = tmp_path_factory.mktemp("sweep")
    make_sweep(
        root,
        lambda task, method, fraction, seed, step: (0.8 if method == "conceptact" else 0.2) + 0.01 * seed,
        skip={(cell_id("sorting", "act", 0.5, 2), 200)},
        failed={cell_id("ordering", "conceptact", 0.5, 1)},
    )
    for method, fraction, seed in itertools.product(("conceptact", "act"), (0.5, 1.0), (0, 1, 2)):
        accuracy = {"color": 1.0 if seed == 0 else 0.5, "shape": 0.25} if method == "conceptact" else {}
        write_eval(root, cell_id("sorting", method, fraction, seed), accuracy)
    return root, write_report(root, reps=200)


def test_probability_of_improvement_is_one_when_a_method_always_wins(sweep):
    _, report = sweep
    for key in ("sorting", "ordering", "both"):
        assert report["probability_of_improvement"][key] == {"conceptact > act": {"point": 1.0, "ci": [1.0, 1.0]}}


def test_optimality_gap_is_one_minus_the_mean_for_scores_up_to_one(sweep):
    _, report = sweep
    # learning efficiency: fraction 1.0, every seed complete: mean of 0.80, 0.81, 0.82
    assert report["optimality_gap"]["sorting"]["conceptact"]["point"] == pytest.approx(0.19)
    assert report["optimality_gap"]["both"]["act"]["point"] == pytest.approx(0.79)
    for view in (report, report["sample_efficiency"]):
        for key, by_method in view["optimality_gap"].items():
            for method, e in by_method.items():
                assert e["point"] == pytest.approx(1 - view["mean"][key][method]["point"])


def test_strata_are_fractions_times_steps_and_both_concatenates(sweep):
    _, report = sweep
    sample, learning = report["strata"]["sample_efficiency"], report["strata"]["learning_efficiency"]
    assert {k: v["count"] for k, v in sample.items()} == {"sorting": 4, "ordering": 4, "both": 8}
    assert {k: v["count"] for k, v in learning.items()} == {"sorting": 2, "ordering": 2, "both": 4}
    assert {s["fraction"] for s in learning["sorting"]["strata"]} == {1.0}
    assert report["strata"]["learning_fraction"] == {"sorting": 1.0, "ordering": 1.0}


def test_the_last_evaluation_view_keeps_each_tasks_last_step_only(tmp_path):
    """ACT leads at the first evaluation, ConceptACT at the last: over the trajectory they are even, at the
    end ConceptACT wins every pair of runs.
    """

    def score(task, method, fraction, seed, step):
        return (0.7 if method == "conceptact" else 0.3) if step == 200 else (0.1 if method == "conceptact" else 0.4)

    report = write_report(make_sweep(tmp_path, score), reps=100)
    for key in ("sorting", "ordering", "both"):
        assert report["probability_of_improvement"][key]["conceptact > act"]["point"] == pytest.approx(0.5)
        assert report["probability_of_improvement_final"][key] == {"conceptact > act": {"point": 1.0, "ci": [1.0, 1.0]}}
    final = report["strata"]["final"]
    assert {k: v["count"] for k, v in final.items()} == {"sorting": 2, "ordering": 2, "both": 4}
    assert {(s["fraction"], s["step"]) for s in final["sorting"]["strata"]} == {(0.5, 200), (1.0, 200)}
    text = (tmp_path / "report" / "report.md").read_text()
    section = text.split("## Probability of improvement at the last evaluation")[1].split("\n## ")[0]
    assert "| conceptact | > act | **1.00 [1.00, 1.00]** | **1.00 [1.00, 1.00]** | **1.00 [1.00, 1.00]** |" in section
    assert "final: Task 1 (sorting) 2, Task 2 (ordering) 2, Both 4" in text


def test_the_per_step_view_says_where_a_pair_crosses_and_ends_as_the_final_view(tmp_path):
    """ACT leads every pair of runs at step 100, ConceptACT at 200: one row per pair, a column per step."""

    def score(task, method, fraction, seed, step):
        return (0.7 if method == "conceptact" else 0.3) if step == 200 else (0.1 if method == "conceptact" else 0.4)

    report = write_report(make_sweep(tmp_path, score, steps=(100, 200, 300)), reps=100)
    per_step = report["probability_of_improvement_per_step"]
    assert list(per_step) == ["sorting", "ordering"]
    for task in per_step:
        assert list(per_step[task]) == ["100", "200", "300"]
        assert per_step[task]["100"] == {"conceptact > act": {"point": 0.0, "ci": [0.0, 0.0]}}
        assert per_step[task]["200"] == {"conceptact > act": {"point": 1.0, "ci": [1.0, 1.0]}}
        assert per_step[task]["300"] == report["probability_of_improvement_final"][task]
    written = json.loads((tmp_path / "report" / "report.json").read_text())
    assert written["probability_of_improvement_per_step"] == per_step
    text = (tmp_path / "report" / "report.md").read_text()
    section = text.split("## Probability of improvement at each evaluation")[1].split("\n## ")[0]
    assert section.count("| Method |  | 100 | 200 | 300 |") == 2 and "Task 2 (ordering):" in section
    assert "| conceptact | > act | **0.00 [0.00, 0.00]** | **1.00 [1.00, 1.00]** | **0.00 [0.00, 0.00]** |" in section


def test_the_per_step_view_drops_a_seed_only_at_the_step_it_misses(tmp_path):
    """ACT's seed 2, the one that beats ConceptACT, has no evaluation at step 200: the whole trajectory drops it
    everywhere, the per-step view only at 200.
    """

    def score(task, method, fraction, seed, step):
        return 0.5 if method == "conceptact" else (0.6 if seed == 2 else 0.4)

    skip = {(cell_id(task, "act", f, 2), 200) for task in ("sorting", "ordering") for f in (0.5, 1.0)}
    report = write_report(make_sweep(tmp_path, score, skip=skip), reps=100)
    for task in ("sorting", "ordering"):
        assert report["probability_of_improvement"][task]["conceptact > act"]["point"] == 1.0
        by_step = report["probability_of_improvement_per_step"][task]
        assert by_step["100"]["conceptact > act"]["point"] == pytest.approx(2 / 3)
        assert by_step["200"]["conceptact > act"]["point"] == 1.0


def test_the_per_step_table_leaves_out_a_task_where_no_pair_was_compared(tmp_path):
    score = lambda task, method, fraction, seed, step: 0.5 + 0.1 * seed  # noqa: E731
    make_sweep(tmp_path, score, tasks=("ordering",), methods=(("conceptact", "conceptact"),))
    make_sweep(tmp_path, score, tasks=("sorting",), config=False)
    report = write_report(tmp_path, reps=50)
    assert report["probability_of_improvement_per_step"]["ordering"] == {"100": {}, "200": {}}
    assert report["probability_of_improvement_per_step"]["sorting"]["100"]["conceptact > act"]["point"] == 0.5
    text = (tmp_path / "report" / "report.md").read_text()
    section = text.split("## Probability of improvement at each evaluation")[1].split("\n## ")[0]
    assert "Task 1 (sorting):" in section and "Task 2 (ordering)" not in section


def test_a_seed_missing_a_stratum_or_with_a_failed_cell_is_dropped_and_listed(sweep):
    _, report = sweep
    sample = report["strata"]["sample_efficiency"]
    assert sample["sorting"]["seeds"] == {"conceptact": [0, 1, 2], "act": [0, 1]}
    assert sample["ordering"]["seeds"] == {"conceptact": [0, 2], "act": [0, 1, 2]}
    assert sample["both"]["seeds"] == {"conceptact": [0, 2], "act": [0, 1]}
    # fraction 1.0 alone: nothing is missing
    assert report["strata"]["learning_efficiency"]["sorting"]["seeds"]["act"] == [0, 1, 2]
    dropped = {(e["view"], e["task"], e["method"], e.get("seed")): e["reason"] for e in report["excluded"]}
    assert "has no ok evaluation at step(s) [200]" in dropped[("sample_efficiency", "sorting", "act", 2)]
    assert "ordering/conceptact/f0.50/s1 failed" in dropped[("sample_efficiency", "ordering", "conceptact", 1)]
    assert ("sample_efficiency", "both", "conceptact", 1) in dropped
    assert not any(e["view"] == "learning_efficiency" for e in report["excluded"])
    assert report["failed_cells"] == [{"cell": "ordering/conceptact/f0.50/s1", "error": "RuntimeError: boom"}]
    assert report["cells"] == {"finished": 23, "failed": 1, "seeds": [0, 1, 2]}


def test_a_seed_lacking_only_a_stratum_no_other_method_has_is_kept(tmp_path):
    """A grid under way: ConceptACT's 50 % cells have begun (seed 0 finished), ACT's have not. The 50 % strata
    are not shared, so they are left out, and ConceptACT keeps its three 100 % seeds (it kept seed 0 alone).
    """
    make_sweep(
        tmp_path,
        lambda task, method, fraction, seed, step: 0.1 * seed if method == "conceptact" else 0.15,
        tasks=("ordering",),
        fractions=(1.0,),
    )
    table = ResultsTable(tmp_path)
    base = {"task": "ordering", "method": "conceptact", "policy": "conceptact", "fraction": 0.5, "seed": 0}
    rows = [{**base, "status": "ok", "step": step, "max_score": 6, "normalized_score": 0.0} for step in (100, 200)]
    table.replace_cell(cell_id("ordering", "conceptact", 0.5, 0), rows)
    report = write_report(tmp_path, reps=50)
    sample = report["strata"]["sample_efficiency"]["ordering"]
    assert sample["seeds"] == {"conceptact": [0, 1, 2], "act": [0, 1, 2]}
    assert {(s["fraction"], s["step"]) for s in sample["strata"]} == {(1.0, 100), (1.0, 200)}
    assert report["probability_of_improvement"]["ordering"]["conceptact > act"]["point"] == pytest.approx(
        1 / 3
    )  # seed 2 wins
    unshared = [e for e in report["excluded"] if e.get("reason") == "not shared by every method"]
    assert {(e["method"], tuple(e["stratum"])) for e in unshared} == {
        ("conceptact", (0.5, 100)),
        ("conceptact", (0.5, 200)),
    }
    assert not any(e.get("seed") is not None for e in report["excluded"] if e["view"] == "sample_efficiency")


def test_concept_accuracy_averages_cells_and_names_missing_eval_files(sweep):
    _, report = sweep
    by_class = report["concept_accuracy"]["sorting"]["conceptact"]
    assert by_class["color"] == {"mean": pytest.approx(4 / 6), "cells": 6}  # seed 0 of both fractions is right
    assert by_class["shape"] == {"mean": 0.25, "cells": 6}
    assert "act" not in report["concept_accuracy"]["sorting"]  # plain ACT: empty concept_accuracy
    assert "ordering" not in report["concept_accuracy"]
    missing = [e["cell"] for e in report["excluded"] if e["view"] == "concept_accuracy"]
    # the 6 ordering ConceptACT cells, one failed; ACT cells predict no concepts and are not looked for
    assert "ordering/conceptact/f1.00/s0" in missing and len(missing) == 5
    assert not any("/act/" in cell for cell in missing)


def test_concept_accuracy_of_the_last_query_only_is_left_out_and_said(tmp_path):
    """eval.json files from before the first query was recorded hold the last query's accuracy, read after
    the object left its location: the report does not present it as the concepts' accuracy.
    """
    root = make_sweep(tmp_path, lambda *a: 0.5, seeds=(0,), tasks=("sorting",), fractions=(1.0,))
    write_eval(root, cell_id("sorting", "conceptact", 1.0, 0), {"shape": 1.0}, at=None)
    report = write_report(root, reps=50)
    assert report["concept_accuracy"] == {}
    (entry,) = [e for e in report["excluded"] if e["view"] == "concept_accuracy"]
    assert "last query" in entry["reason"]


def test_report_files_are_written(sweep):
    root, report = sweep
    out = root / "report"
    names = {f"{p}_{t}.png" for p in ("score_vs_fraction", "learning") for t in ("sorting", "ordering")}
    assert set(report["plots"]) == names | {"interval_estimates.png"}
    for name in report["plots"]:
        assert (out / name).read_bytes().startswith(PNG_MAGIC)
    assert json.loads((out / "report.json").read_text()) == json.loads(json.dumps(report))
    assert set(report) >= {"probability_of_improvement", "optimality_gap", "iqm", "mean", "sample_efficiency"}
    assert set(report) >= {"concept_accuracy", "strata", "excluded", "failed_cells", "settings"}
    assert report["settings"] == {"reps": 200, "confidence": 0.95, "seed": 0}
    md = (out / "report.md").read_text()
    assert "| conceptact | > act | **1.00 [1.00, 1.00]** | **1.00 [1.00, 1.00]** | **1.00 [1.00, 1.00]** |" in md
    assert "OG Both" in md and "(task, data fraction, evaluation step)" in md
    assert "ordering/conceptact/f0.50/s1" in md


def test_equal_methods_give_one_half_no_both_with_one_task_and_a_failed_method_is_left_out(tmp_path):
    make_sweep(
        tmp_path,
        lambda task, method, fraction, seed, step: fraction / 10 + step / 1000,  # same for every seed
        tasks=("sorting",),
        methods=(("a", "conceptact"), ("b", "act"), ("c", "lav-act")),
        failed={cell_id("sorting", "c", f, s) for f in (0.5, 1.0) for s in (0, 1, 2)},
    )
    report = write_report(tmp_path, reps=200)
    poi = report["probability_of_improvement"]
    assert poi == {"sorting": {"a > b": {"point": 0.5, "ci": pytest.approx([0.5, 0.5])}}}
    left_out = {"view": "sample_efficiency", "task": "sorting", "method": "c", "reason": "no ok evaluation"}
    assert left_out in report["excluded"] and len(report["failed_cells"]) == 6
    assert "both" not in report["optimality_gap"] and "both" not in report["strata"]["sample_efficiency"]
    md = (tmp_path / "report" / "report.md").read_text()
    poi_section = md.split("## Probability of improvement")[1].split("## Optimality gap")[0]
    assert "| a | > b | 0.50 [0.50, 0.50] |" in poi_section
    assert "**" not in poi_section and "Both" not in poi_section


def test_one_task_one_method_one_seed_without_config_or_val_loss(tmp_path):
    make_sweep(
        tmp_path,
        lambda *_: 0.5,
        tasks=("ordering",),
        methods=(("act", "act"),),
        fractions=(0.25, 0.5),
        seeds=(3,),
        val_loss=False,
        config=False,
    )
    report = write_report(tmp_path, reps=200)
    assert report["methods"] == [{"name": "act", "policy": "act", "paper_method": "act"}]
    assert report["probability_of_improvement"] == {"ordering": {}}
    assert report["optimality_gap"]["ordering"]["act"] == {"point": 0.5, "ci": [0.5, 0.5]}
    assert report["strata"]["learning_fraction"] == {"ordering": 0.5}
    md = (tmp_path / "report" / "report.md").read_text()
    assert "Only one method" in md and "1.0 not swept" in md
    assert (tmp_path / "report" / "learning_ordering.png").read_bytes().startswith(PNG_MAGIC)


def test_order_without_sweep_json_is_first_appearance(tmp_path):
    make_sweep(
        tmp_path, lambda *_: 0.5, tasks=("ordering", "sorting"), methods=(("b", "act"), ("a", "act")), seeds=(0,)
    )
    (tmp_path / "sweep.json").unlink()
    report = write_report(tmp_path, reps=10)
    assert report["tasks"] == ["ordering", "sorting"]
    assert list(report["probability_of_improvement"]["both"]) == ["b > a"]


def test_nothing_finished_is_a_clear_error(tmp_path):
    cell = cell_id("sorting", "act", 1.0, 0)
    row = {"task": "sorting", "method": "act", "policy": "act", "fraction": 1.0, "seed": 0, "status": "failed"}
    ResultsTable(tmp_path).replace_cell(cell, [{**row, "error": "boom"}])
    with pytest.raises(ValueError, match=r"results\.parquet: nothing has finished"):
        write_report(tmp_path, reps=10)
    with pytest.raises(FileNotFoundError, match="results.parquet"):
        write_report(tmp_path / "absent")


def test_cli_prints_json_and_the_table(tmp_path, capsys):
    make_sweep(
        tmp_path,
        lambda t, method, *_: 0.9 if method == "a" else 0.1,
        tasks=("sorting",),
        methods=(("a", "act"), ("b", "act")),
    )
    assert main(["report", str(tmp_path), "--json", "--reps", "200"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["probability_of_improvement"]["sorting"]["a > b"]["point"] == 1.0
    assert main(["report", str(tmp_path), "--reps", "50"]) == 0
    out = capsys.readouterr().out
    assert "report.md" in out and "| a | > b | **1.00 [1.00, 1.00]** |" in out


def test_cli_errors_name_the_results_file(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2  # empty directory
    assert "results.parquet" in capsys.readouterr().err
    (tmp_path / "results.parquet").write_bytes(b"not a parquet file")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "results.parquet" in err and err.count("\n") == 1


PAPER_METHODS = (
    ("conceptact", "conceptact"),
    ("conceptact-lam0.2", "conceptact"),
    ("conceptact-heads", "conceptact-heads"),
    ("lav-act-specific", "lav-act"),
    ("lav-act-generic", "lav-act"),
    ("act", "act"),
)


def test_the_paper_layout_five_methods_two_tasks(tmp_path):
    """PoI of each ConceptACT-Transformer over every other method, and Heads over ACT, in Task 1 / Task 2 /
    Both; the optimality gap of every method.
    """
    rank = {m: i for i, (m, _) in enumerate(PAPER_METHODS)}
    make_sweep(
        tmp_path,
        lambda task, method, fraction, seed, step: 0.9 - 0.1 * rank[method] + 0.01 * seed,
        methods=PAPER_METHODS,
        seeds=(0, 1),
    )
    report = write_report(tmp_path, reps=100)
    others = ["conceptact-heads", "lav-act-specific", "lav-act-generic", "act"]
    expected = [f"{x} > {y}" for x in ("conceptact", "conceptact-lam0.2") for y in others] + ["conceptact-heads > act"]
    assert report["poi_pairs"] == [p.split(" > ") for p in expected]
    for key in ("sorting", "ordering", "both"):
        assert list(report["probability_of_improvement"][key]) == expected
        assert set(report["optimality_gap"][key]) == {m for m, _ in PAPER_METHODS}
    assert report["probability_of_improvement"]["both"]["conceptact > act"]["point"] == 1.0
    md = (tmp_path / "report" / "report.md").read_text()
    poi = md.split("## Probability of improvement")[1].split("## Optimality gap")[0]
    assert "| Method |  | Task 1 (sorting) | Task 2 (ordering) | Both |" in poi
    assert "| conceptact | > conceptact-heads |" in poi and "|  | > lav-act-specific |" in poi
    assert "| conceptact-heads | > act |" in poi and "> conceptact-lam0.2" not in poi
    assert "OG Task 1 (sorting)" in md and "| lav-act-generic |" in md.split("## Optimality gap")[1]
    assert list(report["probability_of_improvement_per_step"]["ordering"]["200"]) == expected
    per_step = md.split("## Probability of improvement at each evaluation")[1].split("\n## ")[0]
    assert "| conceptact-heads | > act |" in per_step and "|  | > lav-act-generic |" in per_step


def test_beside_the_paper_matches_methods_by_kind_and_says_where_verdicts_agree(tmp_path):
    """Methods are matched to the paper's by policy and description mode, and each PoI cell says whether the
    study's interval and the paper's fall on the same side of 0.5; the optimality gap is set beside Task 1's.
    """
    # ConceptACT > ACT and the LAV-ACTs everywhere (as the paper), ConceptACT-Heads > ACT (the paper: worse).
    rank = {"conceptact": 0, "conceptact-lam0.2": 0, "conceptact-heads": 1, "act": 2}
    methods = (*PAPER_METHODS[:3], ("lav-act-generic", "lav-act"), ("act", "act"))
    config_methods = [{"name": m, "policy": p} for m, p in methods]
    config_methods[3]["overrides"] = {"description_mode": "generic"}
    make_sweep(
        tmp_path,
        lambda task, method, fraction, seed, step: 0.9 - 0.1 * rank.get(method, 3) + 0.01 * seed,
        methods=methods,
        seeds=(0, 1, 2),
    )
    (tmp_path / "sweep.json").write_text(json.dumps({"tasks": ["sorting", "ordering"], "methods": config_methods}))
    report = write_report(tmp_path, reps=100)
    assert [m["paper_method"] for m in report["methods"]] == [
        "conceptact",
        "conceptact",
        "conceptact-heads",
        "lav-act-generic",
        "act",
    ]
    poi = {e["pair"]: e for e in report["paper"]["probability_of_improvement"]}
    assert set(poi) == {f"{x} > {y}" for x, y in report["poi_pairs"]}
    generic = poi["conceptact-lam0.2 > lav-act-generic"]
    assert generic["paper_pair"] == "ConceptACT-Transformer > LAV-ACT Generic"
    assert generic["ordering"]["paper"] == {"point": 0.83, "ci": [0.72, 0.92]}
    assert all(generic[k]["ours_says"] == "better" and generic[k]["agrees"] for k in ("sorting", "ordering", "both"))
    heads = poi["conceptact-heads > act"]
    assert heads["sorting"]["paper_says"] == "worse" and heads["sorting"]["ours_says"] == "better"
    assert heads["both"]["agrees"] is False
    gap = {e["method"]: e for e in report["paper"]["optimality_gap"]}
    assert set(gap) == {"conceptact", "conceptact-lam0.2", "conceptact-heads", "act"}  # LAV-ACT: not in the paper's
    assert gap["act"]["paper"]["point"] == 0.549 and gap["act"]["task"] == "sorting"
    assert gap["act"]["ours"] == report["optimality_gap"]["sorting"]["act"]
    md = (tmp_path / "report" / "report.md").read_text().split("## Beside the paper")[1].split("## Aggregate")[0]
    assert "| conceptact-heads > act | ConceptACT-Heads > ACT | Task 2 (ordering) |" in md
    assert "**0.13 [0.04, 0.25]** | better (differs) | worse |" in md


def test_paper_verdicts_and_identities():
    assert [verdict(0.6, 0.51, 0.7), verdict(0.4, 0.3, 0.49), verdict(0.5, 0.5, 0.6)] == ["better", "worse", "unclear"]
    assert paper_method("lav-act") == paper_method("lav-act", {"description_mode": "specific"}) == "lav-act-specific"
    assert paper_method("lav-act", {"description_mode": "generic"}) == "lav-act-generic"
    assert paper_method("conceptact", {"concept_weight": 0.2}) == "conceptact" and paper_method("mlp") is None
    assert LAV_ACT_DEFAULT_MODE == LAVACTConfig().description_mode


def test_per_object_results_pool_cells_and_skip_files_without_a_table(tmp_path):
    root = make_sweep(tmp_path, lambda *a: 0.5, tasks=("sorting",), fractions=(1.0,), seeds=(0, 1))

    def write(cell, per_object):
        path = root / "runs" / cell / "eval.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"concept_accuracy_at": "first_query", "per_object": per_object, "episodes": []}))

    cube = lambda n, grasp, right, areas: {  # noqa: E731
        "held_out": True,
        "episodes": n,
        "grasp_rate": grasp,
        "success_rate": right,
        "mean_score": 0.0,
        "areas": areas,
    }
    trained = {**cube(20, 1.0, 1.0, {"A": 20}), "held_out": False}
    first = {"red cube": cube(5, 1.0, 0.8, {"B": 1, "A": 4}), "yellow rectangle": cube(5, 0.4, 0.0, {"A": 2})}
    write(cell_id("sorting", "conceptact", 1.0, 0), {**first, "x": trained})
    write(cell_id("sorting", "conceptact", 1.0, 1), {"red cube": cube(5, 0.6, 0.2, {"A": 1, "B": 2, "None": 2})})
    (root / "runs" / cell_id("sorting", "act", 1.0, 0)).mkdir(parents=True)
    write(cell_id("sorting", "act", 1.0, 1), {})  # an eval.json from before per-object tables
    report = write_report(root, reps=50)
    row = report["per_object"]["sorting"]["conceptact"]["red cube"]
    assert row["cells"] == 2 and row["episodes"] == 10
    assert row["grasp_rate"] == pytest.approx(0.8) and row["success_rate"] == pytest.approx(0.5)
    assert list(row["areas"].items()) == [("A", 5), ("B", 3), ("None", 2)]  # by area, not placed last
    assert "act" not in report["per_object"]["sorting"]
    skipped = {e["cell"]: e["reason"] for e in report["excluded"] if e["view"] == "per_object"}
    assert "no " in skipped[cell_id("sorting", "act", 1.0, 0)]
    assert "no per-object table" in skipped[cell_id("sorting", "act", 1.0, 1)]
    md = (root / "report" / "report.md").read_text()
    assert "| sorting | conceptact | red cube | 10 | 80% | 50% | A: 5, B: 3, None: 2 |" in md
    # Over every held-out type at once (the training type left out): each cell counted once, no areas.
    pooled = report["per_object_pooled"]["sorting"]["conceptact"]
    assert pooled["cells"] == 2 and pooled["episodes"] == 15 and "areas" not in pooled
    assert pooled["grasp_rate"] == pytest.approx(10 / 15) and pooled["success_rate"] == pytest.approx(5 / 15)
    assert "| sorting | conceptact | *all held-out* | 15 | 67% | 33% | - |" in md


def test_the_pooled_held_out_row_weighs_stack_positions_by_episodes(tmp_path):
    root = make_sweep(tmp_path, lambda *a: 0.5, tasks=("ordering",), fractions=(1.0,), seeds=(0,))
    path = root / "runs" / cell_id("ordering", "conceptact", 1.0, 0) / "eval.json"
    path.parent.mkdir(parents=True)
    sets = {
        "s00": {"held_out": True, "episodes": 3, "grasp_rate": 1.0, "success_rate": 1 / 3,
                "position_rates": {"bottom": 1.0, "top": 1 / 3}},
        "s07": {"held_out": True, "episodes": 1, "grasp_rate": 0.0, "success_rate": 0.0,
                "position_rates": {"bottom": 0.0, "top": 0.0}},
    }  # fmt: skip
    path.write_text(json.dumps({"per_object": sets, "episodes": []}))
    report = write_report(root, reps=20)
    pooled = report["per_object_pooled"]["ordering"]["conceptact"]
    assert pooled["position_rates"] == pytest.approx({"bottom": 0.75, "top": 0.25})
    md = (root / "report" / "report.md").read_text()
    assert "| ordering | conceptact | *all held-out* | 4 | 75% | 25% | bottom 75%, top 25% |" in md
    assert "act" not in report["per_object_pooled"]["ordering"]  # no eval.json: no row, and listed as skipped


def test_mean_scores_per_fraction_and_step_say_how_many_seeds_each_is_over(sweep):
    root, report = sweep
    sorting = report["mean_scores"]["sorting"]
    assert sorting["steps"] == [100, 200]
    keys = [(r["method"], r["fraction"]) for r in sorting["rows"]]
    assert keys == [("conceptact", 1.0), ("conceptact", 0.5), ("act", 1.0), ("act", 0.5)]
    gap = sorting["rows"][3]  # act 0.5: seed 2 has no step-200 evaluation
    assert gap["seeds"] == [3, 2] and gap["score"] == pytest.approx([0.21, 0.205])
    assert gap["success"] == [None, None]  # the table holds no success rate: said, never taken as 0
    ordering = {(r["method"], r["fraction"]): r for r in report["mean_scores"]["ordering"]["rows"]}
    assert ordering[("conceptact", 0.5)]["seeds"] == [2, 2]  # seed 1's cell failed
    assert ordering[("conceptact", 0.5)]["score"] == pytest.approx([0.81, 0.81])
    md = (root / "report" / "report.md").read_text().split("## Mean held-out score")[1].split("## Cost")[0]
    assert "| act | 0.50 | 2–3 | 0.21 |" in md and "| conceptact | 1.00 | 3 | 0.81 | 0.81 | — |" in md


def test_a_method_run_on_one_task_only_is_compared_where_it_ran(tmp_path):
    """cpu-paper's λ = 0.2 ConceptACT runs on sorting only: its pairs have a Task 1 figure and no Task 2 one."""
    rank = {m: i for i, (m, _) in enumerate(PAPER_METHODS)}
    score = lambda task, method, fraction, seed, step: 0.9 - 0.1 * rank[method] + 0.01 * seed  # noqa: E731
    make_sweep(tmp_path, score, tasks=("ordering",), methods=PAPER_METHODS[:1] + PAPER_METHODS[2:], seeds=(0, 1))
    make_sweep(tmp_path, score, tasks=("sorting",), methods=PAPER_METHODS, seeds=(0, 1), config=False)
    report = write_report(tmp_path, reps=100)
    poi = report["probability_of_improvement"]
    assert "conceptact-lam0.2 > act" in poi["sorting"] and "conceptact-lam0.2 > act" not in poi["ordering"]
    assert poi["sorting"]["conceptact-lam0.2 > act"]["point"] == 1.0
    assert "conceptact > act" in poi["ordering"] and "conceptact-lam0.2" not in report["optimality_gap"]["ordering"]


def test_beside_the_paper_leaves_out_the_tasks_a_method_is_not_run_on(tmp_path):
    """sweep.json limits λ = 0.2 to sorting (cpu-paper's `tasks = ["sorting"]`): its pairs are set beside the
    paper's Task 1 figure only, while a pair whose methods run on both tasks keeps all three columns.
    """
    score = lambda task, method, fraction, seed, step: 0.5 + 0.01 * seed  # noqa: E731
    make_sweep(tmp_path, score, tasks=("ordering",), methods=PAPER_METHODS[:1] + PAPER_METHODS[2:], seeds=(0, 1))
    make_sweep(tmp_path, score, tasks=("sorting",), methods=PAPER_METHODS, seeds=(0, 1), config=False)
    methods = [
        {"name": m, "policy": p} | ({"tasks": ["sorting"]} if m == "conceptact-lam0.2" else {})
        for m, p in PAPER_METHODS
    ]
    (tmp_path / "sweep.json").write_text(json.dumps({"tasks": ["sorting", "ordering"], "methods": methods}))
    report = write_report(tmp_path, reps=20)
    entries = {e["pair"]: e for e in report["paper"]["probability_of_improvement"]}
    assert {"sorting"} == {k for k in ("sorting", "ordering", "both") if k in entries["conceptact-lam0.2 > act"]}
    assert {"sorting", "ordering", "both"} <= set(entries["conceptact > act"])
    md = (tmp_path / "report" / "report.md").read_text().split("## Beside the paper")[1].split("\n## ")[0]
    assert "| conceptact-lam0.2 > act | ConceptACT-Transformer > ACT | Task 1 (sorting) |" in md
    assert "| conceptact-lam0.2 > act | ConceptACT-Transformer > ACT | Task 2 (ordering) |" not in md
    assert "| conceptact > act | ConceptACT-Transformer > ACT | Task 2 (ordering) |" in md
    views = ("sample_efficiency", "learning_efficiency", "final")
    lam = [e for e in report["excluded"] if e["view"] in views and e.get("method") == "conceptact-lam0.2"]
    assert lam and all(e["task"] == "both" and e["reason"] == "run on sorting only (sweep.json)" for e in lam)
    excluded = (tmp_path / "report" / "report.md").read_text().split("## Excluded")[1].split("\n## ")[0]
    line = "- sample efficiency, learning efficiency, final: task both, method conceptact-lam0.2: run on sorting only"
    assert line in excluded and "ordering, method conceptact-lam0.2" not in excluded  # one line, three views


def test_cost_is_the_last_training_time_plus_every_evaluation_per_cell(tmp_path):
    table = ResultsTable(tmp_path)
    base = {
        "task": "sorting",
        "policy": "act",
        "fraction": 1.0,
        "status": "ok",
        "max_score": 3,
        "normalized_score": 0.5,
    }
    for seed, train in ((0, (100.0, 300.0)), (1, (200.0, 500.0))):
        cell = cell_id("sorting", "act", 1.0, seed)
        rows = [
            {**base, "method": "act", "seed": seed, "step": step, "train_time_s": t, "eval_wall_time_s": 30.0}
            for step, t in zip((100, 200), train)
        ]
        table.replace_cell(cell, rows[::-1])  # the last step's time counts, whatever the rows' order
    table.replace_cell(cell_id("sorting", "act", 1.0, 2), [{**base, "method": "act", "seed": 2, "status": "failed"}])
    report = write_report(tmp_path, reps=20)
    cost = report["cost"]["sorting"]["act"]
    assert cost["cells"] == 2 and cost["train_s"] == 400.0 and cost["eval_s"] == 60.0
    assert cost["cell_hours"] == pytest.approx((800 + 120) / 3600)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "| sorting | act | 2 | 6.7 min | 1.0 min | 0.26 |" in md


def test_every_finished_cell_is_listed_with_its_score_at_each_step(sweep):
    root, report = sweep
    sorting = report["per_cell"]["sorting"]
    assert sorting["steps"] == [100, 200]
    assert [c["cell"] for c in sorting["cells"]][:3] == [cell_id("sorting", "conceptact", 1.0, s) for s in (0, 1, 2)]
    assert {c["method"] for c in sorting["cells"][6:]} == {"act"}  # the sweep's method order, 1.0 before 0.5
    gap = next(c for c in sorting["cells"] if c["cell"] == cell_id("sorting", "act", 0.5, 2))
    assert gap["scores"] == [pytest.approx(0.22), None]
    assert cell_id("ordering", "conceptact", 0.5, 1) not in [c["cell"] for c in report["per_cell"]["ordering"]["cells"]]
    md = (root / "report" / "report.md").read_text().split("## Every finished cell")[1]
    assert "| sorting/act/f0.50/s2 | 0.22 | — | — | not recorded |" in md
    assert "| sorting/conceptact/f1.00/s1 | 0.81 | 0.81 | — | not recorded |" in md


def test_the_machines_a_cell_trained_on_are_listed_in_order(tmp_path):
    root = make_sweep(tmp_path, lambda *_: 0.5, tasks=("sorting",), methods=(("act", "act"),), seeds=(0,))
    epyc = {"from_step": 0, "cpu": "AMD EPYC", "cpu_features": ["avx2"], "device": "cpu"}
    xeon = {"from_step": 100, "cpu": "Intel Xeon", "cpu_features": ["avx2", "avx512f", "amx_bf16"], "device": "cpu"}
    lines = [epyc, {**epyc, "from_step": 50}, xeon]  # resumed twice: on the same machine, then on another
    run = root / "runs" / cell_id("sorting", "act", 1.0, 0)
    run.mkdir(parents=True)
    (run / "machines.jsonl").write_text("".join(json.dumps(m) + "\n" for m in lines) + '{"from_step"')
    report = write_report(root, reps=10)
    cells = {c["cell"]: c["trained_on"] for c in report["per_cell"]["sorting"]["cells"]}
    assert cells == {
        cell_id("sorting", "act", 1.0, 0): ["AMD EPYC (AVX2)", "Intel Xeon (AMX)"],
        cell_id("sorting", "act", 0.5, 0): [],
    }
    md = (root / "report" / "report.md").read_text()
    assert "| sorting/act/f1.00/s0 | 0.50 | 0.50 | — | AMD EPYC (AVX2) → Intel Xeon (AMX) |" in md


def test_concept_learning_is_the_window_mean_of_the_training_batch_accuracy(tmp_path):
    """metrics.jsonl's concept_acc/CLASS averaged within the 20 windows of the task's steps, per seed, with
    the mean over classes and chance from the run's schema; a concept cell without the file is listed.
    """
    root = make_sweep(
        tmp_path,
        lambda *a: 0.5,
        tasks=("sorting",),
        methods=(("conceptact", "conceptact"), ("heads", "conceptact-heads"), ("act", "act")),
        fractions=(1.0,),
        seeds=(0, 1),
    )
    schema = [{"name": "color", "values": ["red", "green"]}, {"name": "shape", "values": ["a", "b", "c", "d"]}]
    for method, seed in itertools.product(("conceptact", "act"), (0, 1)):
        run = root / "runs" / cell_id("sorting", method, 1.0, seed)
        run.mkdir(parents=True, exist_ok=True)
        (run / "config.json").write_text(json.dumps({"policy": {"concept_schema": schema}}))
        lines = [{"step": s, "split": "train", "loss": 1.0} for s in (50, 100, 2000)]
        if method == "conceptact":  # windows of 2000 / 20 = 100 steps: 50 and 100 share the first
            lines[0].update({"concept_acc/color": 0.2 + seed, "concept_acc/shape": 0.4})
            lines[1].update({"concept_acc/color": 0.4 + seed, "concept_acc/shape": 0.6})
            lines[2].update({"concept_acc/color": 1.0, "concept_acc/shape": 0.5})
            lines.append({"step": 2000, "split": "val", "concept_acc/color": 0.0})  # validation: not read
        (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    report = write_report(root, reps=50)
    learned = report["concept_learning"]["sorting"]
    assert learned["chance"] == pytest.approx((1 / 2 + 1 / 4) / 2)
    assert list(learned["methods"]) == ["conceptact"]  # ACT logs no concept accuracy
    curves = learned["methods"]["conceptact"]
    assert curves["color"] == {"100": [pytest.approx(0.3), pytest.approx(1.3)], "2000": [1.0, 1.0]}
    assert curves["shape"]["100"] == [pytest.approx(0.5)] * 2
    assert curves["mean"]["100"] == [pytest.approx(0.4), pytest.approx(0.9)]
    assert curves["mean"]["2000"] == [pytest.approx(0.75)] * 2
    missing = [e for e in report["excluded"] if e["view"] == "concept_learning"]
    assert {e["cell"] for e in missing} == {cell_id("sorting", "heads", 1.0, s) for s in (0, 1)}
    assert all("metrics.jsonl unreadable" in e["reason"] for e in missing)
    assert "concept_learning_sorting.png" in report["plots"]
    assert (root / "report" / "concept_learning_sorting.png").read_bytes().startswith(PNG_MAGIC)
