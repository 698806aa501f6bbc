"""One sweep cell, start to finish, in whatever process an executor puts it: train (or resume, or find it
complete) through the same ``train()`` as ``conceptact train``, then read its evaluations back as rows.

A cell never raises: a failure comes back as a ``CellOutcome`` with its error, so one bad cell is recorded
and the sweep goes on with the others.
"""

from __future__ import annotations

import json
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from conceptact.atomic import atomic_write_bytes
from conceptact.experiments.sweep.results_table import FAILED, OK
from conceptact.run_layout import EVAL_FILE, eval_paths


@dataclass
class CellJob:
    cell: str
    labels: dict[str, Any]  # task, method, policy, fraction, seed: the row's identifying columns
    train: dict[str, Any]  # TrainConfig.to_dict() of the cell's run
    threads: int | None = None  # torch threads in this cell's process (None: the process's own policy)


@dataclass
class CellOutcome:
    cell: str
    status: str
    rows: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None
    wall_time_s: float = 0.0

    def table_rows(self, labels: dict[str, Any]) -> list[dict[str, Any]]:
        if self.status == OK:
            return self.rows
        return [{**labels, "status": FAILED, "error": self.error}]


def run_cell(job: CellJob) -> CellOutcome:
    start = time.perf_counter()
    try:
        if job.threads:
            import torch

            torch.set_num_threads(job.threads)
        _train(job)
        rows = read_rows(Path(job.train["out"]), job.labels)
        if not rows:
            raise RuntimeError(f"{job.train['out']}: training finished without an evaluation (eval_every unset?)")
        return CellOutcome(job.cell, OK, rows, wall_time_s=time.perf_counter() - start)
    except Exception as err:  # recorded, not raised: the sweep goes on
        where = traceback.extract_tb(err.__traceback__)[-1]
        error = f"{type(err).__name__}: {err} (at {Path(where.filename).name}:{where.lineno})"
        return CellOutcome(job.cell, FAILED, error=error, wall_time_s=time.perf_counter() - start)


def _train(job: CellJob) -> None:
    """Train the cell's run, resuming from its last checkpoint when it has one (nothing if it is complete)."""
    from conceptact.training import TrainConfig, resume_or_train

    cfg = TrainConfig.from_dict(job.train, where=f"cell {job.cell}")
    run_dir = Path(cfg.out)
    if (run_dir / EVAL_FILE).is_file():
        return  # finished (its rows may just not have reached the table)
    resume_or_train(cfg)
    last = last_eval(run_dir)
    if last is not None:
        atomic_write_bytes(run_dir / EVAL_FILE, last.read_bytes())


def last_eval(run_dir: Path) -> Path | None:
    paths = eval_paths(run_dir)
    return paths[-1][1] if paths else None


def read_rows(run_dir: Path, labels: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per evaluation the run logged: its per-episode scores, and the hold-out loss at that step."""
    from conceptact.experiments.report.evals import first_query_accuracy
    from conceptact.training.logger import read_metrics

    records = read_metrics(run_dir)
    val = {r["step"]: r for r in records if r["split"] == "val"}
    timing = {r["step"]: r for r in records if r["split"] == "eval"}
    rows = []
    for step, path in eval_paths(run_dir):
        result = json.loads(path.read_text())
        episodes = result["episodes"]
        accuracy = list((first_query_accuracy(result) or {}).values())
        v = val.get(step, {})
        rows.append(
            {
                **labels,
                "status": OK,
                "step": step,
                "train_time_s": timing.get(step, {}).get("train_time_s"),
                "eval_wall_time_s": result.get("wall_time_s"),
                "scores": [int(e["score"]) for e in episodes],
                "max_score": int(episodes[0]["max_score"]),
                "normalized_score": sum(e["score"] / e["max_score"] for e in episodes) / len(episodes),
                "success_rate": sum(bool(e["success"]) for e in episodes) / len(episodes),
                "val_loss": v.get("loss"),
                "val_l1": v.get("l1_loss"),
                "concept_accuracy": sum(accuracy) / len(accuracy) if accuracy else None,
            }
        )
    return rows
