"""``conceptact sweep FILE --out DIR --restart-task TASK``: one task of a study begun again under a protocol of
its own, the other tasks' cells kept.

A sweep directory keeps the protocol it started with, so a changed ``[per_task.TASK]`` entry (say, more
evaluation episodes for that task) is refused: the task's finished cells would stand beside cells measured
differently. When only that entry changed, this sets the task's cells aside, so that the sweep runs them
again under the new entry, and keeps every other task's, whose protocol is unchanged (with the entry
unchanged it simply begins the task again, e.g. after a fix to its simulation). Nothing is deleted:
the task's runs (checkpoints included), its rows of the results table and the sweep.json they ran under move
to ``DIR/superseded/TASK-<UTC time>/``. The demonstrations stay: a dataset that no longer fits is collected
again by the sweep as usual. A sweep running in DIR is refused (``sweep_lock``): stop it first.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from conceptact.atomic import atomic_write_bytes
from conceptact.experiments.sweep.config import SweepConfig
from conceptact.experiments.sweep.lock import holding
from conceptact.experiments.sweep.protocol import SWEEP_FILE, as_saved, protocol_conflict, saved_sweep
from conceptact.experiments.sweep.results_table import OK, ResultsTable

SUPERSEDED_DIR = "superseded"


@dataclass
class RestartSummary:
    task: str
    aside: Path  # where the task's cells went
    finished: int  # finished cells set aside
    other: int  # failed or unfinished cells (run directories without a finished row) set aside
    entry: dict  # the task's [per_task] entry it runs under from now on
    changed: bool  # whether that entry differs from the one its set-aside cells ran under


def restart_task(sweep: SweepConfig, out: str | Path, task: str) -> RestartSummary:
    out = Path(out)
    if task not in sweep.tasks:
        known = ", ".join(sweep.tasks)
        raise ValueError(f"--restart-task {task}: not a task of sweep {sweep.name!r} (it has: {known})")
    path = out / SWEEP_FILE
    if not path.is_file():
        raise FileNotFoundError(f"--restart-task {task}: {path} not found; {out} is not a sweep directory")
    with holding(out, f"a restart of {task}"):  # a running sweep's workers write into runs/{task}
        saved = saved_sweep(path)
        current = as_saved(sweep)
        entry = current.get("per_task", {}).get(task, {})
        renewed = {**saved, "per_task": {**(saved.get("per_task") or {}), task: entry}}
        if not entry:
            del renewed["per_task"][task]
        conflict = protocol_conflict(renewed, current, out)
        if conflict:
            raise ValueError(f"--restart-task {task}: more than {task}'s own settings changed, so {conflict}")

        table = ResultsTable(out)
        rows = table.rows()
        theirs = [r for r in rows if r["task"] == task]
        runs = out / "runs" / task
        aside = out / SUPERSEDED_DIR / f"{task}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
        aside.mkdir(parents=True)  # a second restart within the same second is refused, not merged
        # Copies first, then the moves: a restart cut short leaves everything at least once, in DIR or aside.
        atomic_write_bytes(aside / SWEEP_FILE, path.read_bytes())
        ResultsTable(aside).write(theirs, what=f"{task}'s rows")
        finished = {r["cell"] for r in theirs if r["status"] == OK}
        started = set()  # run directories: finished, failed or under way
        if runs.is_dir():
            started = {str(p.relative_to(out / "runs")) for p in runs.glob("*/*/*") if p.is_dir()}
            (aside / "runs").mkdir()
            shutil.move(str(runs), str(aside / "runs" / task))
        table.write([r for r in rows if r["task"] != task], what=f"the rows of the tasks other than {task}")
        atomic_write_bytes(path, json.dumps(renewed, indent=2).encode())
    others = {r["cell"] for r in theirs} | started
    return RestartSummary(task, aside, len(finished), len(others - finished), entry, renewed != saved)
