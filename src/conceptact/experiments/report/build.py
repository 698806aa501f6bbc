"""``write_report``: a sweep's results as the paper's tables, ``report.json`` and plots (``conceptact report DIR``).

The paper aggregates "across the full training trajectory", so a *stratum* (a "task" in rliable's sense: a
column of the ``(runs, tasks)`` arrays ``conceptact.stats`` consumes) is one (task, data fraction,
evaluation step) combination, and a *run* is one seed. A run's score in a stratum is that evaluation's
``normalized_score`` (the mean over its episodes of score / task maximum). Two views:

- *sample efficiency*: every fraction × step (the paper's probability-of-improvement table);
- *learning efficiency*: fraction 1.0 only, so the strata are the steps (the paper's optimality-gap table);
  the largest fraction when 1.0 was not swept;
- *final*: each task's last evaluation step only, so the strata are the fractions: the probability of
  improvement where training ended, beside the paper's aggregate over the whole trajectory (in which early
  evaluations, where every method is near zero, count as much as the last);
- *per step*: the same at each evaluation step of each task, so that where along training a pair separates
  (or crosses) is read off one row instead of guessed from the two aggregates.

"Both" concatenates the tasks' strata (columns) over the seeds a method keeps in every task. Per method and
task, only seeds with an ok evaluation in every stratum of that method's cells are kept (a failed or
unfinished cell drops its seed), and the compared methods share one set of strata, the intersection of
theirs; everything dropped is listed under ``excluded``. The table is read only through ``ResultsTable``.
"""

from __future__ import annotations

import json
from pathlib import Path

from conceptact.atomic import atomic_write_bytes
from conceptact.experiments.report import plots as report_plots
from conceptact.experiments.report.aggregate_tables import _METRIC_LABELS
from conceptact.experiments.report.concept_learning import concept_learning
from conceptact.experiments.report.estimates import (
    _strata_summary,
    comparison_pairs,
    metric_estimates,
    poi_estimates,
    poi_per_step,
)
from conceptact.experiments.report.evals import concept_accuracy, final_evals, per_object_results
from conceptact.experiments.report.format import _keys, _label
from conceptact.experiments.report.markdown import render_markdown
from conceptact.experiments.report.paper_results import BOTH, beside_the_paper
from conceptact.experiments.report.scores import _curves, mean_scores, per_cell_scores
from conceptact.experiments.report.views import (
    STRATUM_DEFINITION,
    _by_design,
    _ok,
    at_last_step,
    failed_cells,
    learning_fractions,
    read_results,
    score_arrays,
)
from conceptact.experiments.sweep.results_table import OK
from conceptact.experiments.sweep.status import cell_costs

REPORT_DIR = "report"


def write_report(sweep_dir: str | Path, reps: int = 2000, confidence: float = 0.95, seed: int = 0) -> dict:
    """Write ``DIR/report/`` (report.md, report.json, PNGs) and return the report.json dict."""
    if reps < 1 or not 0.0 < confidence < 1.0:
        raise ValueError(f"reps={reps}, confidence={confidence}: reps must be >= 1 and confidence in (0, 1)")
    sweep_dir = Path(sweep_dir)
    rows, tasks, methods, identities, specs = read_results(sweep_dir)
    settings = {"reps": reps, "confidence": confidence, "seed": seed}
    learning_fraction = learning_fractions(rows, tasks)
    sample = score_arrays(rows, tasks, methods)
    learning = score_arrays(rows, tasks, methods, learning_fraction)
    final = score_arrays(at_last_step(rows), tasks, methods)
    evals = final_evals(sweep_dir, rows)  # each finished cell's eval.json, read once
    accuracy, missing_evals = concept_accuracy(evals, tasks, methods)
    objects, objects_pooled, missing_objects = per_object_results(evals, tasks, methods)
    learned, missing_metrics = concept_learning(sweep_dir, rows, tasks, list(methods), learning_fraction)
    failed = failed_cells(rows)
    pairs = comparison_pairs(methods)
    report = {
        "tasks": tasks,
        "methods": [{"name": m, "policy": p, "paper_method": identities[m]} for m, p in methods.items()],
        "poi_pairs": [list(pair) for pair in pairs],
        "probability_of_improvement": poi_estimates(sample, pairs, **settings),
        "probability_of_improvement_final": poi_estimates(final, pairs, **settings),
        "probability_of_improvement_per_step": poi_per_step(rows, tasks, methods, pairs, **settings),
        **metric_estimates(learning, **settings),
        "sample_efficiency": metric_estimates(sample, **settings),
        "concept_accuracy": accuracy,
        "concept_learning": learned,
        "per_object": objects,
        "per_object_pooled": objects_pooled,
        "strata": {
            "definition": STRATUM_DEFINITION,
            "sample_efficiency": _strata_summary(sample),
            "learning_efficiency": _strata_summary(learning),
            "final": _strata_summary(final),
            "learning_fraction": learning_fraction,
        },
        "excluded": _by_design(
            [{"view": "sample_efficiency", **e} for e in sample.excluded]
            + [{"view": "learning_efficiency", **e} for e in learning.excluded]
            + [{"view": "final", **e} for e in final.excluded],
            specs,
            tasks,
        )
        + missing_evals
        + missing_objects
        + missing_metrics,
        "failed_cells": failed,
        "cost": cell_costs(rows, tasks, list(methods)),
        "mean_scores": mean_scores(rows, tasks, list(methods)),
        "per_cell": per_cell_scores(rows, tasks, list(methods), sweep_dir),
        "cells": {
            "finished": len({r["cell"] for r in rows if r["status"] == OK}),
            "failed": len(failed),
            "seeds": sorted({r["seed"] for r in rows}),
        },
        "settings": settings,
    }
    report["paper"] = beside_the_paper(report, identities, _keys(report), specs)
    out = sweep_dir / REPORT_DIR
    report["plots"] = [p.name for p in _plots(report, rows, learning_fraction, out)]
    atomic_write_bytes(out / "report.json", (json.dumps(report, indent=2) + "\n").encode())
    atomic_write_bytes(out / "report.md", render_markdown(report, sweep_dir).encode())
    return report


# --- plots -------------------------------------------------------------------------------------------------
def _plots(report: dict, rows: list[dict], learning_fraction: dict[str, float], out: Path) -> list[Path]:
    methods = [m["name"] for m in report["methods"]]
    ok = _ok(rows)
    last = {}  # cell -> its final evaluation
    for r in ok:
        if r["cell"] not in last or r["step"] > last[r["cell"]]["step"]:
            last[r["cell"]] = r
    paths = []
    for task in report["tasks"]:
        final = _curves(methods, [r for r in last.values() if r["task"] == task], "fraction", "normalized_score")
        paths.append(report_plots.plot_score_vs_fraction(final, task, out / f"score_vs_fraction_{task}.png"))
        at = [r for r in ok if r["task"] == task and r["fraction"] == learning_fraction[task]]
        score = _curves(methods, at, "step", "normalized_score")
        val = _curves(methods, at, "step", "val_loss")
        fraction = learning_fraction[task]
        paths.append(report_plots.plot_learning(score, val, task, fraction, out / f"learning_{task}.png"))
        if report["concept_learning"].get(task, {}).get("methods"):
            learned = report["concept_learning"][task]
            paths.append(report_plots.plot_concept_learning(learned, task, out / f"concept_learning_{task}.png"))
    key = BOTH if BOTH in report["optimality_gap"] else report["tasks"][0]
    if report["optimality_gap"].get(key):
        panels = {label: report[name][key] for name, label in _METRIC_LABELS.items()}
        title = f"learning efficiency, {_label(key)} ({report['settings']['confidence']:.0%} CI)"
        paths.append(report_plots.plot_interval_estimates(panels, title, out / "interval_estimates.png"))
    return paths
