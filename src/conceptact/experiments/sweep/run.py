"""``conceptact sweep``: every cell of a sweep file trained, evaluated and tabled, restartably.

A sweep directory::

    sweep.json          the sweep as resolved when it started (its protocol is kept: see protocol.py)
    results.parquet     one row per evaluation of each finished cell, one per failed cell (results_table)
    datasets/<task>/    the demonstrations, collected once (or the paths the sweep file names)
    runs/<task>/<method>/f<fraction>/s<seed>/   each cell's training run (config, metrics, checkpoints,
                        evals/step_N.json, eval.json = its last evaluation)
    .sweep.driver.json  who is writing to the directory now, while a driver, restart or export runs

Rerunning the same command skips cells the table holds as finished, resumes a cell that was interrupted
from its last checkpoint (checkpoints are written at every evaluation, only the newest kept), and retries
cells recorded as failed. One driver at a time: a second on the same directory is refused (``lock.py``).
``methods``/``tasks`` run part of the grid now (what no open question can change first, say); the protocol
is the whole sweep's either way, and a later run without them does the rest.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from conceptact.experiments.sweep.cell import CellJob, CellOutcome
from conceptact.experiments.sweep.config import Cell, SweepConfig
from conceptact.experiments.sweep.lock import holding
from conceptact.experiments.sweep.protocol import record_sweep
from conceptact.experiments.sweep.results_table import FAILED, OK, ResultsTable


@dataclass
class SweepSummary:
    cells: int
    skipped: int  # finished before this invocation
    left: int  # neither finished nor run now: outside the ``methods``/``tasks`` asked for
    finished: int  # finished by this invocation
    failed: list[tuple[str, str]]  # (cell, error) of this invocation
    wall_time_s: float

    @property
    def cells_per_hour(self) -> float:
        ran = self.finished + len(self.failed)
        return 3600.0 * ran / self.wall_time_s if ran and self.wall_time_s > 0 else 0.0


def run_sweep(
    sweep: SweepConfig,
    out: str | Path,
    executor,
    progress: bool = True,
    methods: Sequence[str] | None = None,
    tasks: Sequence[str] | None = None,
) -> SweepSummary:
    start = time.perf_counter()
    out = Path(out)
    wanted = _wanted(sweep, methods, tasks)  # checked before anything is written
    with holding(out, f"sweep {sweep.name!r}"):  # a second driver would train the same cells into the same runs
        record_sweep(sweep, out)
        table = ResultsTable(out / "results.parquet")
        finished = table.cells(OK)  # reads (and checks) the table before any training starts
        cells = sweep.cells()
        unfinished = [c for c in cells if c.id not in finished]
        todo = [c for c in unfinished if wanted(c)]
        needed = [task for task in sweep.tasks if any(c.task == task for c in todo)]
        datasets = {task: _dataset(sweep, task, out, progress) for task in needed}
        jobs = [cell_job(sweep, c, datasets[c.task], out) for c in todo]
        labels = {j.cell: j.labels for j in jobs}
        failed: list[tuple[str, str]] = []
        done_now = 0
        bar = _bar(len(cells), len(cells) - len(unfinished), progress)  # cells left for later are not done
        later = f"; {len(unfinished) - len(todo)} left for later" if len(todo) < len(unfinished) else ""
        print(
            f"{len(cells)} cells, {len(cells) - len(unfinished)} already finished; "
            f"running {len(todo)} ({executor.describe()}){later}"
        )

        def on_done(outcome: CellOutcome) -> None:
            nonlocal done_now
            table.replace_cell(outcome.cell, outcome.table_rows(labels[outcome.cell]))
            if outcome.status == FAILED:
                failed.append((outcome.cell, outcome.error or ""))
                _write(f"failed {outcome.cell}: {outcome.error}", bar)
            else:
                done_now += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=len(failed), last=outcome.cell)

        try:
            if jobs:
                executor.run(jobs, on_done)
        finally:
            if bar is not None:
                bar.close()
    return SweepSummary(
        cells=len(cells),
        skipped=len(cells) - len(unfinished),
        left=len(unfinished) - len(todo),
        finished=done_now,
        failed=failed,
        wall_time_s=time.perf_counter() - start,
    )


def _wanted(sweep: SweepConfig, methods: Sequence[str] | None, tasks: Sequence[str] | None) -> Callable[[Cell], bool]:
    """The cells to run now: those of ``methods`` (names as the sweep gives them) on ``tasks``; None: all."""
    for asked, known, flag in (
        (methods, [m.name for m in sweep.methods], "--methods"),
        (tasks, sweep.tasks, "--tasks"),
    ):
        unknown = [x for x in asked or () if x not in known]
        if unknown:
            raise ValueError(f"{flag} {' '.join(unknown)}: not in sweep {sweep.name!r} (it has: {', '.join(known)})")
    return lambda c: (methods is None or c.method.name in methods) and (tasks is None or c.task in tasks)


def run_dir(out: Path, cell: Cell) -> Path:
    return out / "runs" / cell.id


def cell_job(sweep: SweepConfig, cell: Cell, dataset: Path, out: Path) -> CellJob:
    """The cell's training config: the sweep's protocol, the cell's coordinates, the same train() as the CLI."""
    from conceptact.training import TrainConfig

    own = sweep.task_settings(cell.task)  # the sweep's settings, with the task's [per_task] entry over them
    train, every = own["train"], own["eval_every"]
    cfg = TrainConfig.from_dict(
        {
            **train,
            "datasets": [str(dataset)],
            "method": cell.method.policy,
            "preset": sweep.preset,
            "steps": own["steps"],
            "batch_size": sweep.batch_size,
            "seed": cell.seed,
            "data_fraction": cell.fraction,
            "holdout": sweep.holdout,
            "out": str(run_dir(out, cell)),
            "policy": {**own["policy"], **cell.method.overrides},
            "eval_every": every,
            "eval": own["eval"].replace(task=cell.task),
            "val_every": train.get("val_every", every),  # a hold-out loss beside each evaluation
            "save_every": train.get("save_every", every),  # resume from the last evaluation
            "keep_checkpoints": train.get("keep_checkpoints", 1),
            "log_every": train.get("log_every", min(50, every)),
            "progress": False,
        },
        where=f"sweep cell {cell.id}",
    )
    labels = {
        "task": cell.task,
        "method": cell.method.name,
        "policy": cell.method.policy,
        "fraction": cell.fraction,
        "seed": cell.seed,
    }
    return CellJob(cell.id, labels, cfg.to_dict())


def _dataset(sweep: SweepConfig, task: str, out: Path, progress: bool) -> Path:
    if task in sweep.data.paths:
        path = Path(sweep.data.paths[task])
        if not path.is_dir():
            raise FileNotFoundError(f"sweep [data.paths] {task} = {str(path)!r}: no dataset there")
        return path
    from conceptact.experiments.sweep.collection import ensure_demonstrations

    data, episodes = sweep.data, sweep.task_settings(task)["episodes_per_config"]
    return ensure_demonstrations(
        task, out / "datasets" / task, episodes, data.configs, data.seed, progress, sweep.eval.rule, noise=data.noise
    )


def _bar(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="cell", desc="sweep", dynamic_ncols=True)


def _write(message: str, bar) -> None:
    if bar is None:
        print(message, flush=True)
    else:
        bar.write(message)
