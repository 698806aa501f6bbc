"""The score arrays a view compares: which rows, strata and seeds count, and what is dropped (``excluded``)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from conceptact.experiments.report.paper_results import BOTH, paper_method
from conceptact.experiments.sweep.config import MethodSpec, cell_id
from conceptact.experiments.sweep.results_table import FAILED, OK, RESULTS_FILE, ResultsTable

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


def _ok(rows: list[dict]) -> list[dict]:
    """Evaluations with a score (a null score is treated as a missing evaluation, never as NaN)."""
    return [r for r in rows if r["status"] == OK and r["normalized_score"] is not None]
