"""``conceptact sweep FILE --out DIR --status``: how far a sweep directory has come and what the rest should
cost, read from what the directory holds (the results table, each run's metrics log and last checkpoint).
It starts nothing and writes nothing, so it is safe beside a running sweep, and says whether one is running
(``lock.py``).

A cell is *finished* or *failed* as the table says, *started* when its run directory has logged a step (a
rerun resumes it from its last checkpoint), else *not started*. The time left is estimated from the cost
of the finished cells (training plus evaluations, as measured where they ran): per cell, the mean of its
method's finished cells on that task, else of every method's there, scaled by the share of its steps still
to train from its checkpoint. A task with no finished cell yet is estimated, provisionally, from its cells
under way: their training seconds per step so far, over the task's steps, plus their evaluations' seconds
so far per evaluation, times the task's evaluations (training alone until one has run; the status says
which). A task with neither has no estimate, and says so. When the directory was started with another
protocol than the sweep file's, the status says that a rerun would be refused, and why.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from conceptact.experiments.sweep.config import SweepConfig
from conceptact.experiments.sweep.lock import holder
from conceptact.experiments.sweep.protocol import SWEEP_FILE, as_saved, protocol_conflict, saved_sweep
from conceptact.experiments.sweep.results_table import FAILED, OK, RESULTS_FILE, ResultsTable
from conceptact.run_layout import METRICS_FILE, eval_paths, last_pointer

FINISHED, STARTED, NOT_STARTED = "finished", "started", "not started"


def cell_times(rows: list[dict]) -> dict[str, dict]:
    """``{cell: {task, method, step, train, eval}}`` over finished cells' evaluations: a cell's training time is
    its last evaluation's ``train_time_s`` (cumulative), its evaluation time the sum of its evaluations'
    ``eval_wall_time_s``.
    """
    per_cell: dict[str, dict] = {}
    for r in rows:
        if r["status"] != OK or r["train_time_s"] is None:
            continue
        c = per_cell.setdefault(r["cell"], {"task": r["task"], "method": r["method"], "step": -1, "eval": 0.0})
        c["eval"] += r["eval_wall_time_s"] or 0.0
        if r["step"] > c["step"]:
            c["step"], c["train"] = r["step"], r["train_time_s"]
    return per_cell


def cell_costs(rows: list[dict], tasks: Sequence[str], methods: Sequence[str]) -> dict:
    """``{task: {method: {cells, train_s, eval_s, cell_hours}}}`` over finished cells (``cell_times``):
    ``train_s`` / ``eval_s`` are means per cell, ``cell_hours`` the total of both.
    """
    per_cell = cell_times(rows)
    out: dict[str, dict] = {}
    for task in tasks:
        for method in methods:
            cells = [c for c in per_cell.values() if c["task"] == task and c["method"] == method]
            if cells:
                train, evals = sum(c["train"] for c in cells), sum(c["eval"] for c in cells)
                out.setdefault(task, {})[method] = {
                    "cells": len(cells),
                    "train_s": train / len(cells),
                    "eval_s": evals / len(cells),
                    "cell_hours": (train + evals) / 3600,
                }
    return out


def sweep_status(sweep: SweepConfig, out: str | Path, workers: int) -> dict:
    """Every cell's state, per task and method counts, and the cell-hours and hours (at ``workers``) left."""
    out = Path(out)
    table = ResultsTable(out / RESULTS_FILE)
    rows = table.rows() if table.exists() else []
    status = {r["cell"]: r["status"] for r in rows}  # a cell's rows share one status
    names = [m.name for m in sweep.methods]
    costs = cell_costs(rows, sweep.tasks, names)
    under_way = _under_way_costs(sweep, out, status, costs)
    cells, left, unknown = [], {}, set()
    for cell in sweep.cells():
        steps = sweep.task_settings(cell.task)["steps"]
        run = out / "runs" / cell.id
        entry = {"cell": cell.id, "task": cell.task, "method": cell.method.name, "steps": steps}
        if status.get(cell.id) == OK:
            cells.append({**entry, "state": FINISHED})
            continue
        step, checkpoint = _last_logged_step(run / METRICS_FILE), _checkpoint_step(last_pointer(run))
        state = FAILED if status.get(cell.id) == FAILED else STARTED if step is not None else NOT_STARTED
        cells.append({**entry, "state": state, "step": step, "checkpoint": checkpoint})
        cost = _cell_cost(costs.get(cell.task, {}), cell.method.name)
        if cost is None and cell.task in under_way:
            cost = under_way[cell.task]["cell_hours"]
        if cost is None:
            unknown.add(cell.task)
            continue
        left[cell.task] = left.get(cell.task, 0.0) + cost * (1.0 - min(checkpoint or 0, steps) / steps)
    counts: dict[str, dict[str, dict[str, int]]] = {}
    for c in cells:
        by_state = counts.setdefault(c["task"], {}).setdefault(c["method"], {})
        by_state[c["state"]] = by_state.get(c["state"], 0) + 1
    total = sum(left.values())
    return {
        "dir": str(out),
        "sweep": sweep.name,
        "refused": _refusal(sweep, out),
        "running": holder(out),  # who writes to DIR now (sweep_lock), or None: nobody
        "cells": len(cells),
        "states": {s: sum(c["state"] == s for c in cells) for s in (FINISHED, FAILED, STARTED, NOT_STARTED)},
        "counts": counts,
        "cost": costs,
        "provisional": under_way,
        "cell_hours_left": left,
        "no_estimate": sorted(unknown),
        "workers": workers,
        "hours_left": total / workers if not unknown else None,
        "hours_left_estimated": total / workers,
        "in_progress": [c for c in cells if c["state"] in (STARTED, FAILED)],
    }


def render_status(status: Mapping) -> str:
    """A few lines: the totals, a row per task and method, the cells under way, and the time left."""
    s = status["states"]
    lines = [
        f"{status['dir']} ({status['sweep']}): {status['cells']} cells: {s[FINISHED]} finished, {s[FAILED]} failed, "
        f"{s[STARTED]} started, {s[NOT_STARTED]} not started",
        _running(status["running"]),
        "",
        f"{'task':<10} {'method':<22} {'finished':>9} {'per cell':>10}",
    ]
    for task, by_method in status["counts"].items():
        for method, by_state in by_method.items():
            n = sum(by_state.values())
            cost = status["cost"].get(task, {}).get(method)
            per_cell = f"{(cost['train_s'] + cost['eval_s']) / 60:.0f} min" if cost else "—"
            lines.append(f"{task:<10} {method:<22} {by_state.get(FINISHED, 0):>4} / {n:<2} {per_cell:>10}")
    if status["in_progress"]:
        lines.append("")
        for c in status["in_progress"]:
            at = f"step {c['step']} of {c['steps']}" if c["step"] is not None else "no step logged"
            resume = f"checkpoint {c['checkpoint']}" if c["checkpoint"] is not None else "no checkpoint: from step 0"
            lines.append(f"{c['state']:<8} {c['cell']}: {at} ({resume})")
    left = ", ".join(f"{t} {h:.1f}" for t, h in status["cell_hours_left"].items()) or "none"
    lines += ["", f"left: {left} cell-hours"]
    for task, p in status.get("provisional", {}).items():
        evals = (
            f"{p['eval_s_per_eval']:.0f} s per evaluation ({p['evaluations']} done)"
            if p["eval_s_per_eval"] is not None
            else "no evaluation run yet: training alone"
        )
        lines.append(
            f"{task}: no finished cell; ≈ {p['cell_hours'] * 60:.0f} min per cell from {p['cells']} under way "
            f"({p['s_per_step'] * 1000:.0f} ms per step, {evals}; provisional)"
        )
    hours = f"≈ {status['hours_left_estimated']:.1f} h with {status['workers']} worker(s)"
    if status["no_estimate"]:
        hours += f", plus {', '.join(status['no_estimate'])} (no finished cell or cell under way to estimate from)"
    lines.append(hours)
    if status["refused"]:
        lines += ["", f"a rerun of this sweep file would be refused: {status['refused']}"]
    return "\n".join(lines)


def _running(running: Mapping | None) -> str:
    if running is None:
        return "nothing is running in it now"
    if not running:
        return "running now: a process that has not said who it is yet"
    return (
        f"running now: {running.get('doing')}, process {running.get('pid')} on {running.get('host')} "
        f"since {running.get('started')}"
    )


def _refusal(sweep: SweepConfig, out: Path) -> str | None:
    """Why rerunning this sweep on ``out`` would be refused (it was started with another protocol), or None."""
    saved = saved_sweep(out / SWEEP_FILE)
    return None if saved is None else protocol_conflict(saved, as_saved(sweep), out)


def _under_way_costs(sweep: SweepConfig, out: Path, status: Mapping[str, str], costs: Mapping) -> dict:
    """``{task: {cells, s_per_step, eval_s_per_eval, evaluations, cell_hours}}`` for each task with no finished
    cell whose unfinished cells have logged training time: the cost of one whole cell at their pace so far.
    """
    seen: dict[str, dict] = {}
    for cell in sweep.cells():
        if cell.task in costs or status.get(cell.id) == OK:
            continue
        run = out / "runs" / cell.id
        trained = _last_train_time(run / METRICS_FILE)
        if trained is None:
            continue
        t = seen.setdefault(cell.task, {"cells": 0, "steps": 0, "train_s": 0.0, "evaluations": 0, "eval_s": 0.0})
        t["cells"] += 1
        t["steps"] += trained[0]
        t["train_s"] += trained[1]
        for _, path in eval_paths(run):
            wall = _eval_wall_time(path)
            if wall is not None:
                t["evaluations"] += 1
                t["eval_s"] += wall
    out_costs = {}
    for task, t in seen.items():
        settings = sweep.task_settings(task)
        per_step = t["train_s"] / t["steps"]
        per_eval = t["eval_s"] / t["evaluations"] if t["evaluations"] else None
        evals_per_cell = settings["steps"] // settings["eval_every"] if settings["eval_every"] else 0
        seconds = per_step * settings["steps"] + (per_eval or 0.0) * evals_per_cell
        out_costs[task] = {
            "cells": t["cells"],
            "s_per_step": per_step,
            "eval_s_per_eval": per_eval,
            "evaluations": t["evaluations"],
            "cell_hours": seconds / 3600,
        }
    return out_costs


def _last_train_time(path: Path) -> tuple[int, float] | None:
    """(step, training seconds) of the metrics log's last complete training row that has both, or None."""
    for row in _tail_rows(path):
        if row.get("split") == "train" and row.get("train_time_s") and row.get("step"):
            try:
                return int(row["step"]), float(row["train_time_s"])
            except (TypeError, ValueError):
                continue
    return None


def _eval_wall_time(path: Path) -> float | None:
    try:
        wall = json.loads(path.read_text()).get("wall_time_s")
    except (OSError, ValueError, AttributeError):
        return None  # being written, or not an evaluation
    return float(wall) if isinstance(wall, (int, float)) else None


def _cell_cost(costs: Mapping[str, dict], method: str) -> float | None:
    if method in costs:
        return costs[method]["cell_hours"] / costs[method]["cells"]
    if costs:
        return sum(c["cell_hours"] for c in costs.values()) / sum(c["cells"] for c in costs.values())
    return None


def _last_logged_step(path: Path) -> int | None:
    """The step of the metrics log's last complete line (a line being written is skipped)."""
    for row in _tail_rows(path):
        try:
            return int(row["step"])
        except (ValueError, KeyError, TypeError):
            continue
    return None


def _tail_rows(path: Path):
    """The metrics log's last lines as dicts, last first; a line being written (or not JSON) is skipped."""
    if not path.is_file():
        return
    with path.open("rb") as f:
        f.seek(0, 2)
        f.seek(max(0, f.tell() - 65536))
        tail = f.read().decode("utf-8", errors="replace").splitlines()
    for line in reversed(tail):
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict):
            yield row


def _checkpoint_step(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None
