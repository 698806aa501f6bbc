"""``conceptact report DIR``: a sweep's results as the paper's tables, a JSON summary and plots.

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
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from conceptact import stats
from conceptact.atomic import atomic_write_bytes
from conceptact.experiments import report_plots
from conceptact.experiments.paper_results import BOTH, beside_the_paper, paper_method
from conceptact.experiments.report_evals import ALL_HELD_OUT, concept_accuracy, final_evals, per_object_results
from conceptact.experiments.results_table import FAILED, OK, RESULTS_FILE, ResultsTable
from conceptact.experiments.sweep_config import MethodSpec, cell_id
from conceptact.experiments.sweep_status import cell_costs, cell_times
from conceptact.machine import machine_label, read_machines

REPORT_DIR = "report"
METRICS = {"optimality_gap": stats.optimality_gap, "iqm": stats.iqm, "mean": stats.mean}
STRATUM_DEFINITION = (
    "a stratum is one (task, data fraction, evaluation step); a run is one seed; a run's score in a stratum is "
    "that evaluation's normalized_score (mean over episodes of score / task maximum). Sample efficiency: all "
    "fractions x steps; learning efficiency: the largest fraction (1.0) only, strata = steps. Both: the tasks' "
    "strata side by side, over the seeds kept in every task."
)


@dataclass
class View:
    """One view's score arrays, keyed by task (and ``both``): the strata (columns) and each method's seeds (rows)."""

    strata: dict[str, list[tuple[str, float, int]]] = field(default_factory=dict)  # key -> [(task, fraction, step)]
    seeds: dict[str, dict[str, list[int]]] = field(default_factory=dict)  # key -> method -> seeds
    scores: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # key -> method -> (seeds, strata)
    excluded: list[dict] = field(default_factory=list)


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
        + missing_objects,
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


def read_results(
    sweep_dir: Path,
) -> tuple[list[dict], list[str], dict[str, str | None], dict[str, str | None], dict[str, MethodSpec]]:
    """(rows, tasks with results in sweep.json's order, {method: policy} in sweep.json's order, {method: the
    paper's method it is an instance of, or None}, {method: its spec, with the tasks sweep.json limits it to}).

    Without sweep.json, or for names it does not list, the order of first appearance in the table.
    """
    table = ResultsTable(sweep_dir)
    if not sweep_dir.is_dir() or not table.exists():
        raise FileNotFoundError(f"{sweep_dir / RESULTS_FILE}: no such file (is {sweep_dir} a sweep's directory?)")
    rows = table.rows()
    if not any(r["status"] == OK for r in rows):
        raise ValueError(f"{table.path}: nothing has finished yet ({len(failed_cells(rows))} failed cell(s))")
    config_path = sweep_dir / "sweep.json"
    try:
        config = json.loads(config_path.read_text()) if config_path.is_file() else {}
        specs = {
            spec.name: spec
            for i, item in enumerate(config.get("methods", []))
            for spec in [MethodSpec.parse(item, f"{config_path}: methods[{i}]")]
        }
        listed_tasks = list(config.get("tasks", []))
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError, KeyError, TypeError) as err:
        raise ValueError(f"{config_path}: not a sweep config with tasks and methods[].name ({err!r})") from err
    for r in rows:  # a method the table has and sweep.json does not list: its policy from the table
        specs.setdefault(r["method"], MethodSpec(r["method"], r["policy"]))
    order = list(dict.fromkeys(list(specs) + [r["method"] for r in rows]))
    seen = {r["method"] for r in rows}
    ok_tasks = {r["task"] for r in rows if r["status"] == OK}
    tasks = [t for t in dict.fromkeys(listed_tasks + [r["task"] for r in rows]) if t in ok_tasks]
    kept = [m for m in order if m in seen]
    identities = {m: paper_method(specs[m].policy, specs[m].overrides) for m in kept}
    return rows, tasks, {m: specs[m].policy for m in kept}, identities, {m: specs[m] for m in kept}


def learning_fractions(rows: list[dict], tasks: list[str]) -> dict[str, float]:
    """Per task, the fraction of the learning-efficiency view: 1.0, or the largest evaluated."""
    out = {}
    for task in tasks:
        fractions = {r["fraction"] for r in _ok(rows) if r["task"] == task}
        out[task] = 1.0 if 1.0 in fractions else max(fractions)
    return out


def at_last_step(rows: list[dict]) -> list[dict]:
    """The rows of each task's last evaluated step (and every row that is not an ok evaluation, for the
    reasons a seed is dropped).
    """
    last: dict[str, int] = {}
    for r in _ok(rows):
        last[r["task"]] = max(last.get(r["task"], r["step"]), r["step"])
    return at_steps(rows, last)


def at_steps(rows: list[dict], steps: Mapping[str, int]) -> list[dict]:
    """Each task's evaluations at ``steps[task]`` (and every row that is not an ok evaluation)."""
    return [r for r in rows if r["status"] != OK or r["step"] == steps.get(r["task"])]


def score_arrays(
    rows: list[dict], tasks: list[str], methods: Mapping[str, object], fractions: Mapping[str, float] | None = None
) -> View:
    """Score arrays over the strata each task's methods share, plus ``both``; ``fractions`` keeps one per task."""
    view = View()
    status = {r["cell"]: r["status"] for r in rows}
    for task in tasks:
        all_seeds = sorted({r["seed"] for r in rows if r["task"] == task})
        ok = [r for r in _ok(rows) if r["task"] == task and (fractions is None or r["fraction"] == fractions[task])]
        results = {}  # method -> {(seed, fraction, step): score}
        for method in methods:
            got = {(r["seed"], r["fraction"], r["step"]): r["normalized_score"] for r in ok if r["method"] == method}
            if not got:
                view.excluded.append({"task": task, "method": method, "reason": "no ok evaluation"})
                continue
            results[method] = got
        # The strata every method has results in, then each method's seeds complete over those: a seed is
        # dropped only for a stratum that is compared. A method left with no seed drops out, and the strata
        # are taken again over the others.
        while True:
            shared = sorted(set.intersection(*({k[1:] for k in got} for got in results.values()))) if results else []
            kept = {}  # method -> (seeds, {(seed, fraction, step): score})
            for method, got in results.items():
                kept[method] = ([s for s in all_seeds if all((s, *st) in got for st in shared)], got)
            empty = [m for m, (seeds, _) in kept.items() if not seeds]
            if not empty:
                break
            for method in empty:
                view.excluded.append({"task": task, "method": method, "reason": "no seed has every evaluation"})
                del results[method]
        for method, (seeds, got) in kept.items():
            for s in sorted(set(all_seeds) - set(seeds)):
                missing = sorted(st for st in shared if (s, *st) not in got)
                view.excluded.append(_dropped_seed(status, task, method, s, missing))
        for method, (_, got) in kept.items():
            for fraction, step in sorted({k[1:] for k in got} - set(shared)):
                view.excluded.append(
                    {
                        "task": task,
                        "method": method,
                        "stratum": [fraction, step],
                        "reason": "not shared by every method",
                    }
                )
        if not shared:
            view.excluded.append({"task": task, "reason": "the methods share no (fraction, step) with results"})
            continue
        view.strata[task] = [(task, f, step) for f, step in shared]
        view.seeds[task] = {m: seeds for m, (seeds, _) in kept.items()}
        view.scores[task] = {
            m: np.array([[got[(s, *st)] for st in shared] for s in seeds]) for m, (seeds, got) in kept.items()
        }
    if len(tasks) > 1:
        _add_both(view, tasks, methods)
    return view


def _add_both(view: View, tasks: list[str], methods: Mapping[str, object]) -> None:
    """Concatenate the tasks' columns, over each method's seeds kept in every task."""
    if not all(t in view.scores for t in tasks):
        view.excluded.append({"task": BOTH, "reason": "a task has no shared strata"})
        return
    seeds, scores = {}, {}
    for method in methods:
        lacking = [t for t in tasks if method not in view.scores[t]]
        common = sorted(set.intersection(*(set(view.seeds[t][method]) for t in tasks))) if not lacking else []
        for s in sorted({s for t in tasks if not lacking for s in view.seeds[t][method]} - set(common)):
            view.excluded.append({"task": BOTH, "method": method, "seed": s, "reason": "not kept in every task"})
        if not common:
            reason = f"no scores for {', '.join(lacking)}" if lacking else "no seed kept in every task"
            view.excluded.append({"task": BOTH, "method": method, "reason": reason})
            continue
        seeds[method] = common
        scores[method] = np.hstack(
            [view.scores[t][method][[view.seeds[t][method].index(s) for s in common]] for t in tasks]
        )
    if scores:
        view.strata[BOTH] = [st for t in tasks for st in view.strata[t]]
        view.seeds[BOTH], view.scores[BOTH] = seeds, scores


def _dropped_seed(status: dict[str, str], task: str, method: str, seed: int, missing: list[tuple[float, int]]) -> dict:
    """Why ``seed`` lacks some of ``method``'s strata (``status``: cell -> ok/failed), one reason per cell."""
    reasons = []
    for fraction in sorted({f for f, _ in missing}):
        cell = cell_id(task, method, fraction, seed)
        steps = [step for f, step in missing if f == fraction]
        if status.get(cell) == FAILED:
            reasons.append(f"{cell} failed")
        elif cell not in status:
            reasons.append(f"{cell} is not in the table (unfinished)")
        else:
            reasons.append(f"{cell} has no ok evaluation at step(s) {steps}")
    return {"task": task, "method": method, "seed": seed, "missing_strata": len(missing), "reason": "; ".join(reasons)}


def metric_estimates(view: View, reps: int, confidence: float, seed: int) -> dict:
    """``{metric: {key: {method: estimate dict}}}`` for optimality gap, IQM and mean."""
    return {
        name: {
            key: _dicts(stats.interval_estimates(scores, fn, reps, confidence, seed))
            for key, scores in view.scores.items()
        }
        for name, fn in METRICS.items()
    }


def comparison_pairs(methods: Mapping[str, str | None]) -> list[tuple[str, str]]:
    """The pairs the paper's table reports: every ConceptACT-Transformer method (a policy of type
    ``conceptact``, e.g. the preset's and the paper-λ variant) over each method of another type, and every
    ConceptACT-Heads over each ACT. A sweep with neither: every method over each one listed after it.
    """
    pairs = [(x, y) for x, p in methods.items() if p == "conceptact" for y, q in methods.items() if q != "conceptact"]
    pairs += [(x, y) for x, p in methods.items() if p == "conceptact-heads" for y, q in methods.items() if q == "act"]
    if pairs:
        return pairs
    order = list(methods)
    return [(x, y) for i, x in enumerate(order) for y in order[i + 1 :]]


def poi_estimates(view: View, pairs: list[tuple[str, str]], reps: int, confidence: float, seed: int) -> dict:
    """``{key: {"X > Y": estimate dict}}`` for each pair whose two methods have scores under ``key``."""
    out = {}
    for key, scores in view.scores.items():
        arrays = {f"{x} > {y}": (scores[x], scores[y]) for x, y in pairs if x in scores and y in scores}
        out[key] = _dicts(stats.interval_estimates(arrays, stats.probability_of_improvement, reps, confidence, seed))
    return out


def poi_per_step(
    rows: list[dict],
    tasks: list[str],
    methods: Mapping[str, object],
    pairs: list[tuple[str, str]],
    reps: int,
    confidence: float,
    seed: int,
) -> dict:
    """``{task: {step: {"X > Y": estimate dict}}}``, each step's strata the fractions evaluated there (steps
    as strings, as report.json writes them). Each task's last step is the *final* view's estimate.
    """
    out = {}
    for task in tasks:
        out[task] = {}
        for step in sorted({r["step"] for r in _ok(rows) if r["task"] == task}):
            view = score_arrays(at_steps(rows, {task: step}), [task], methods)
            if task in view.scores:
                out[task][str(step)] = poi_estimates(view, pairs, reps, confidence, seed)[task]
    return out


def failed_cells(rows: list[dict]) -> list[dict]:
    return [{"cell": r["cell"], "error": r["error"]} for r in rows if r["status"] == FAILED]


def _by_design(excluded: list[dict], specs: Mapping[str, MethodSpec], tasks: list[str]) -> list[dict]:
    """A method sweep.json limits to some tasks is not *excluded* from the others, it never ran there: those
    entries go, and its absence from Both says why.
    """
    out = []
    for e in excluded:
        spec = specs.get(e.get("method", ""))
        if spec is None or spec.tasks is None:
            out.append(e)
        elif e["task"] == BOTH:
            ran = ", ".join(t for t in tasks if spec.runs_on(t))
            if e.get("seed") is None:
                out.append({**e, "reason": f"run on {ran} only (sweep.json)"})
        elif spec.runs_on(e["task"]):
            out.append(e)
    return out


def mean_scores(rows: list[dict], tasks: list[str], methods: list[str]) -> dict:
    """``{task: {"steps": [...], "rows": [{method, fraction, seeds, score, success}]}}``: per method and data
    fraction (the sweep's order, larger fraction first), the mean over seeds of the normalised held-out score
    and of the success rate at each evaluation step, lists aligned with ``steps`` (None: no seed evaluated
    there), and how many seeds each score mean is over: the learning curves' numbers, fraction by fraction.
    """
    ok = _ok(rows)
    out = {}
    for task in tasks:
        mine = [r for r in ok if r["task"] == task]
        steps = sorted({r["step"] for r in mine})
        curves = {}  # fraction -> (score curves, success curves), larger fraction first
        for fraction in sorted({r["fraction"] for r in mine}, reverse=True):
            at = [r for r in mine if r["fraction"] == fraction]
            curves[fraction] = (
                _curves(methods, at, "step", "normalized_score"),
                _curves(methods, at, "step", "success_rate"),
            )
        out[task] = {
            "steps": steps,
            "rows": [
                {
                    "method": m,
                    "fraction": fraction,
                    "seeds": [len(score[m].get(step, [])) for step in steps],
                    "score": [_mean(score[m].get(step)) for step in steps],
                    "success": [_mean(success.get(m, {}).get(step)) for step in steps],
                }
                for m in methods
                for fraction, (score, success) in curves.items()
                if m in score
            ],
        }
    return out


def _mean(values: list[float] | None) -> float | None:
    return float(np.mean(values)) if values else None


def per_cell_scores(rows: list[dict], tasks: list[str], methods: list[str], sweep_dir: Path) -> dict:
    """``{task: {"steps": [...], "cells": [{cell, task, method, fraction, seed, scores, train_s, trained_on}]}}``:
    every finished cell's normalised score at each evaluation, by method (the sweep's order), larger
    fraction first, then the order the cells finished in. ``trained_on``: the machines its run recorded, in
    the order it trained on them (empty for a run from before they were recorded).
    """
    cells: dict[str, dict] = {}
    for r in _ok(rows):
        c = cells.setdefault(
            r["cell"],
            {"cell": r["cell"], "task": r["task"], "method": r["method"], "fraction": r["fraction"], "seed": r["seed"]},
        )
        c.setdefault("scores", {})[r["step"]] = r["normalized_score"]
    times = cell_times(rows)
    rank = {m: i for i, m in enumerate(methods)}
    out = {}
    for task in tasks:
        mine = sorted(
            (c for c in cells.values() if c["task"] == task),
            key=lambda c: (rank.get(c["method"], len(rank)), -c["fraction"]),
        )
        steps = sorted({step for c in mine for step in c["scores"]})
        for c in mine:  # a list aligned with ``steps`` (None: not evaluated), not a dict: JSON keys are strings
            c["scores"] = [c["scores"].get(step) for step in steps]
        out[task] = {
            "steps": steps,
            "cells": [
                {
                    "train_s": times[c["cell"]]["train"] if c["cell"] in times else None,
                    **c,
                    "trained_on": _trained_on(sweep_dir, c["cell"]),
                }
                for c in mine
            ],
        }
    return out


def _trained_on(sweep_dir: Path, cell: str) -> list[str]:
    return list(dict.fromkeys(machine_label(m) for m in read_machines(sweep_dir / "runs" / cell)))


def _ok(rows: list[dict]) -> list[dict]:
    """Evaluations with a score (a null score is treated as a missing evaluation, never as NaN)."""
    return [r for r in rows if r["status"] == OK and r["normalized_score"] is not None]


def _dicts(estimates: Mapping[str, stats.Estimate]) -> dict:
    return {k: e.to_dict() for k, e in estimates.items()}


def _strata_summary(view: View) -> dict:
    return {
        key: {
            "count": len(strata),
            "strata": [{"task": t, "fraction": f, "step": s} for t, f, s in strata],
            "seeds": view.seeds[key],
        }
        for key, strata in view.strata.items()
    }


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
    key = BOTH if BOTH in report["optimality_gap"] else report["tasks"][0]
    if report["optimality_gap"].get(key):
        panels = {label: report[name][key] for name, label in _METRIC_LABELS.items()}
        title = f"learning efficiency, {_label(key)} ({report['settings']['confidence']:.0%} CI)"
        paths.append(report_plots.plot_interval_estimates(panels, title, out / "interval_estimates.png"))
    return paths


def _curves(methods: list[str], rows: list[dict], x: str, y: str) -> dict[str, dict]:
    """{method: {x: [y over seeds]}}, for the methods with any non-null y."""
    out: dict[str, dict] = {}
    for r in rows:
        if r[y] is not None:
            out.setdefault(r["method"], {}).setdefault(r[x], []).append(r[y])
    return {m: out[m] for m in methods if m in out}


# --- markdown ----------------------------------------------------------------------------------------------
_METRIC_LABELS = {"iqm": "IQM", "mean": "Mean", "optimality_gap": "Optimality gap"}


def render_markdown(report: dict, sweep_dir: Path) -> str:
    """report.md: a header saying what was aggregated, then the tables."""
    s, cells = report["settings"], report["cells"]
    lines = [
        f"# Sweep report: {sweep_dir}",
        "",
        f"- Cells: {cells['finished']} finished, {cells['failed']} failed; seeds {cells['seeds']}.",
        f"- Strata: {STRATUM_DEFINITION}",
        f"- Strata per view: {_strata_counts(report)}.",
        f"- Learning-efficiency fraction per task: {_learning_fraction_note(report)}.",
        f"- Intervals: {s['confidence']:.0%} percentile intervals over {s['reps']} stratified bootstrap resamples "
        f"(numpy default_rng seed {s['seed']}).",
        "",
        "## Probability of improvement (sample efficiency)",
        "",
        poi_markdown(report),
        "",
        "## Probability of improvement at the last evaluation (strata: the fractions at the task's last step)",
        "",
        poi_markdown(report, "probability_of_improvement_final"),
        "",
        "## Probability of improvement at each evaluation (strata: the fractions at that step)",
        "",
        _per_step_markdown(report),
        "",
        "## Optimality gap (learning efficiency; lower is better)",
        "",
        _learning_table(report),
        "",
        "## Beside the paper",
        "",
        _paper_tables(report),
        "",
        "## Aggregate metrics (sample efficiency)",
        "",
        _aggregate_table(report),
        "",
        "## Concept-prediction accuracy (held-out configurations, final evaluation, first query)",
        "",
        _concept_table(report),
        "",
        "## Held-out results per object type (final evaluation, pooled over seeds and fractions)",
        "",
        _object_table(report),
    ]
    lines += ["", "## Mean held-out score at each evaluation (over seeds, per data fraction)", ""]
    lines += [_mean_table(report)]
    lines += ["", "## Cost (finished cells, as measured)", "", _cost_table(report)]
    lines += ["", "## Every finished cell (normalised held-out score at each evaluation)", "", _cell_table(report)]
    if report["excluded"]:
        lines += ["", "## Excluded", ""] + _excluded_lines(report["excluded"])
    if report["failed_cells"]:
        lines += ["", "## Failed cells", ""] + [f"- `{c['cell']}`: {c['error']}" for c in report["failed_cells"]]
    lines += ["", "## Plots", ""] + [f"![{name}]({name})" for name in report["plots"]]
    return "\n".join(lines) + "\n"


def poi_markdown(report: dict, key: str = "probability_of_improvement") -> str:
    """The paper's layout: per method X, rows "> Y" for each Y it is compared with; a column per task and Both.
    ``key``: which view's estimates (the whole trajectory's, or the last evaluation's).
    """
    pairs = report.get("poi_pairs") or []
    if not pairs:
        return "Only one method: no probability of improvement to report."
    keys = _keys(report)
    lines = _header(["Method", "", *(_label(k) for k in keys)])
    previous = None
    for x, y in pairs:
        cells = [_estimate(report.get(key, {}).get(k, {}).get(f"{x} > {y}"), poi=True) for k in keys]
        lines.append(_row([x if x != previous else "", f"> {y}", *cells]))
        previous = x
    return "\n".join(lines + ["", "Bold: the interval excludes 0.5."])


def _per_step_markdown(report: dict) -> str:
    """Per task, a row per pair and a column per evaluation step."""
    pairs = report.get("poi_pairs") or []
    if not pairs:
        return "Only one method: no probability of improvement to report."
    parts = []
    for task, by_step in report["probability_of_improvement_per_step"].items():
        rows, previous = [], None
        for x, y in pairs:
            key = f"{x} > {y}"
            if not any(key in estimates for estimates in by_step.values()):  # a pair not compared on this task
                continue
            cells = [_estimate(estimates.get(key), poi=True) for estimates in by_step.values()]
            rows.append(_row([x if x != previous else "", f"> {y}", *cells]))
            previous = x
        if rows:
            parts.append("\n".join([f"{_label(task)}:", "", *_header(["Method", "", *by_step]), *rows]))
    if not parts:
        return "No pair of methods has scores at the same step."
    return "\n\n".join(parts + ["Bold: the interval excludes 0.5."])


def _learning_table(report: dict) -> str:
    keys, total = _keys(report), _keys(report)[-1]
    header = ["Method", *(f"OG {_label(k)}" for k in keys), f"IQM {_label(total)}", f"Mean {_label(total)}"]
    lines = _header(header)
    for m in (m["name"] for m in report["methods"]):
        cells = [_estimate(report["optimality_gap"].get(k, {}).get(m)) for k in keys]
        cells += [_estimate(report[name].get(total, {}).get(m)) for name in ("iqm", "mean")]
        lines.append(_row([m, *cells]))
    return "\n".join(lines)


def _paper_tables(report: dict) -> str:
    """Each PoI pair and optimality gap the paper reports, this study's estimate next to the paper's."""
    paper = report["paper"]
    if not paper["probability_of_improvement"] and not paper["optimality_gap"]:
        return "No method of this sweep is one the paper's tables report."
    lines = [
        "The paper's figures are from its tables (a real SO-100 arm; its own steps, fractions and seeds). A "
        "probability of improvement *agrees* when both intervals say the same: above 0.5 (better), below "
        "(worse), or across it (unclear).",
    ]
    if paper["probability_of_improvement"]:
        lines += [
            "",
            *_header(["Pair", "The paper's pair", "Task", "This study", "Paper", "This study says", "Paper says"]),
        ]
    for entry in paper["probability_of_improvement"]:
        for key in _keys(report):
            if key in entry:
                e = entry[key]
                says = e["ours_says"] or "—"
                if e["agrees"] is not None:
                    says += " (agrees)" if e["agrees"] else " (differs)"
                cells = [_estimate(e["ours"], poi=True), _estimate(e["paper"], poi=True), says, e["paper_says"]]
                lines.append(_row([entry["pair"], entry["paper_pair"], _label(key), *cells]))
    if paper["optimality_gap"]:
        lines += ["", *_header(["Method", "The paper's method", "Task", "OG this study", "OG paper"])]
        for e in paper["optimality_gap"]:
            cells = [e["method"], e["paper_method"], _label(e["task"]), _estimate(e["ours"]), _estimate(e["paper"])]
            lines.append(_row(cells))
    return "\n".join(lines)


def _aggregate_table(report: dict) -> str:
    lines = _header(["Task", "Method", "Optimality gap", "IQM", "Mean"])
    sample = report["sample_efficiency"]
    for key in _keys(report):
        for m in (m["name"] for m in report["methods"]):
            if m in sample["optimality_gap"].get(key, {}):
                lines.append(_row([_label(key), m, *(_estimate(sample[n][key][m]) for n in METRICS)]))
    return "\n".join(lines)


def _concept_table(report: dict) -> str:
    accuracy = report["concept_accuracy"]
    if not accuracy:
        return "No cell's eval.json has concept accuracies at the first query."
    lines = _header(["Task", "Method", "Concept class", "Accuracy", "Cells"])
    for task, by_method in accuracy.items():
        for method, by_class in by_method.items():
            for name, e in by_class.items():
                lines.append(_row([task, method, name, f"{e['mean']:.2f}", str(e["cells"])]))
    return "\n".join(lines)


def _object_table(report: dict) -> str:
    """Per task, method and held-out object type: grasped, sorted right, and where it went (sorting: the area
    it ended in; ordering: each stack position right, and the first pick); after a method's types, where it has
    more than one, the same over all of them at once.
    """
    objects = report.get("per_object") or {}
    if not objects:
        return "No cell's eval.json has a per-object table."
    lines = _header(["Task", "Method", "Object", "Episodes", "Grasp", "Correct", "Where it went"])
    for task, by_method in objects.items():
        for method, rows in by_method.items():
            for name, r in rows.items():
                if not r["held_out"]:
                    continue
                lines.append(_object_row(task, method, name, r))
            pooled = (report.get("per_object_pooled") or {}).get(task, {}).get(method)
            if pooled and sum(r["held_out"] for r in rows.values()) > 1:
                lines.append(_object_row(task, method, f"*{ALL_HELD_OUT}*", pooled))
    return "\n".join(lines)


def _object_row(task: str, method: str, name: str, r: dict) -> str:
    where = ", ".join(f"{a}: {n}" for a, n in (r.get("areas") or {}).items())
    where = where or ", ".join(f"{k} {v:.0%}" for k, v in (r.get("position_rates") or {}).items())
    grasp, success = r.get("grasp_rate"), r.get("success_rate")
    grasp, success = (f"{x:.0%}" if x is not None else "—" for x in (grasp, success))
    return _row([task, method, name, str(r["episodes"]), grasp, success, where or "-"])


def _mean_table(report: dict) -> str:
    """Per task, a row per method and fraction: the mean score at each step, the success rate at the last."""
    parts = []
    for task, t in (report.get("mean_scores") or {}).items():
        if not t["rows"]:
            continue
        last = t["steps"][-1]
        lines = [f"{_label(task)}:", ""]
        lines += _header(["Method", "Fraction", "Seeds", *(f"step {s}" for s in t["steps"]), f"Success at {last}"])
        for r in t["rows"]:
            seeds = sorted(set(r["seeds"]))
            seeds = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}–{seeds[-1]}"
            cells = [f"{x:.2f}" if x is not None else "—" for x in r["score"]]
            success = f"{r['success'][-1]:.0%}" if r["success"][-1] is not None else "—"
            lines.append(_row([r["method"], f"{r['fraction']:.2f}", seeds, *cells, success]))
        parts.append("\n".join(lines))
    return "\n\n".join(parts) or "No finished evaluation."


def _cost_table(report: dict) -> str:
    """Minutes per cell and the total, per task and method: what the study cost on the machine it ran on."""
    lines = _header(["Task", "Method", "Cells", "Training per cell", "Evaluation per cell", "Cell-hours"])
    for task, by_method in report["cost"].items():
        for method, c in by_method.items():
            times = [f"{c['train_s'] / 60:.1f} min", f"{c['eval_s'] / 60:.1f} min", f"{c['cell_hours']:.2f}"]
            lines.append(_row([task, method, str(c["cells"]), *times]))
    return "\n".join(lines)


def _cell_table(report: dict) -> str:
    """Per task, a row per finished cell: its score at each evaluation step and its training time."""
    parts = []
    for t in report["per_cell"].values():
        lines = _header(["Cell", *(f"step {s}" for s in t["steps"]), "Training", "Trained on"])
        for c in t["cells"]:
            scores = [f"{x:.2f}" if x is not None else "—" for x in c["scores"]]
            train = f"{c['train_s']:.0f} s" if c["train_s"] is not None else "—"
            machines = " → ".join(c.get("trained_on") or []) or "not recorded"
            lines.append(_row([c["cell"], *scores, train, machines]))
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def _keys(report: dict) -> list[str]:
    return report["tasks"] + ([BOTH] if len(report["tasks"]) > 1 else [])


TASK_LABELS = {"sorting": "Task 1 (sorting)", "ordering": "Task 2 (ordering)", BOTH: "Both"}  # the paper's columns


def _label(key: str) -> str:
    return TASK_LABELS.get(key, key)


def _estimate(e: dict | None, poi: bool = False) -> str:
    if e is None:
        return "—"
    text = f"{e['point']:.2f} [{e['ci'][0]:.2f}, {e['ci'][1]:.2f}]"
    return f"**{text}**" if poi and (e["ci"][0] > 0.5 or e["ci"][1] < 0.5) else text


def _header(names: list[str]) -> list[str]:
    return [_row(names), _row(["---"] * len(names))]


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _strata_counts(report: dict) -> str:
    views = report["strata"]
    return "; ".join(
        f"{view.replace('_', ' ')}: " + ", ".join(f"{_label(k)} {v['count']}" for k, v in views[view].items())
        for view in ("sample_efficiency", "learning_efficiency", "final")
    )


def _learning_fraction_note(report: dict) -> str:
    fractions = report["strata"]["learning_fraction"]
    return ", ".join(f"{t} {f}" + ("" if f == 1.0 else " (1.0 not swept: the largest)") for t, f in fractions.items())


def _excluded_lines(excluded: list[dict]) -> list[str]:
    """One line per dropped seed, stratum or method; missing eval.json files counted per task and method."""
    views, no_eval = {}, {}  # the same exclusion in several views is one line naming them
    for e in excluded:
        if e["view"] in ("concept_accuracy", "per_object"):
            stale = "last query" in e["reason"] or "per-object table" in e["reason"]
            no_eval.setdefault((e["view"], e["task"], e["method"], stale), []).append(e["cell"])
            continue
        what = ", ".join(f"{k} {e[k]}" for k in ("task", "method", "seed", "stratum") if k in e)
        views.setdefault((what, e["reason"]), []).append(e["view"].replace("_", " "))
    lines = [f"- {', '.join(dict.fromkeys(v))}: {what}: {reason}" for (what, reason), v in views.items()]
    stale_why = {
        "concept_accuracy": "whose eval.json holds the last query's accuracy only (written before the first query "
        "was recorded)",
        "per_object": "whose eval.json has no per-object table (written before it existed)",
    }
    for (view, task, method, stale), cells in no_eval.items():
        why = stale_why[view] if stale else "without a readable eval.json"
        lines.append(f"- {view.replace('_', ' ')}: {task}, {method}: {len(cells)} cell(s) {why}")
    return lines
