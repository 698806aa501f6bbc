"""Where a sweep's cells run. Each executor calls ``on_done(outcome)`` in the driver as each cell finishes,
so the driver alone writes the results table, one whole cell at a time.

- ``LocalExecutor(workers)``: this machine. One worker runs cells in the driver's own process; N > 1
  runs them in N spawned processes, a fresh one per cell, each told that N share the cores
  (``conceptact.threads``), so N workers never oversubscribe them.
- ``RayExecutor(address)``: a Ray cluster (``pip install 'conceptact[ray]'``). Every cell is a task asking
  for ``cpus_per_cell`` CPUs and ``gpus_per_cell`` GPUs, and sets its torch threads to its CPUs. The
  sweep directory must be on storage every node sees (runs and datasets are read and written there).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

from conceptact.experiments.sweep.cell import CellJob, CellOutcome, run_cell
from conceptact.experiments.sweep.results_table import FAILED
from conceptact.workers import each_in_processes

OnDone = Callable[[CellOutcome], None]


class LocalExecutor:
    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ValueError(f"--workers {workers}: expected a whole number ≥ 1")
        self.workers = workers

    def describe(self) -> str:
        return f"local, {self.workers} worker{'s' if self.workers > 1 else ''}"

    def run(self, jobs: Sequence[CellJob], on_done: OnDone) -> None:
        if self.workers == 1:
            for job in jobs:
                on_done(run_cell(job))
            return

        def died(i: int, error: Exception) -> CellOutcome:  # recorded as failed like any other error
            return CellOutcome(jobs[i].cell, FAILED, error=str(error))

        for _, outcome in each_in_processes(run_cell, jobs, min(self.workers, len(jobs)), died=died):
            on_done(outcome)


class RayExecutor:
    def __init__(self, address: str | None = None, cpus_per_cell: float = 1.0, gpus_per_cell: float = 0.0):
        self.address = address
        self.cpus_per_cell = cpus_per_cell
        self.gpus_per_cell = gpus_per_cell

    def describe(self) -> str:
        where = self.address or "a local Ray instance"
        return f"ray at {where}, {self.cpus_per_cell:g} CPU / {self.gpus_per_cell:g} GPU per cell"

    def run(self, jobs: Sequence[CellJob], on_done: OnDone) -> None:
        try:
            import ray
        except ImportError as err:
            raise ValueError("--executor ray needs Ray: pip install 'conceptact[ray]'") from err
        started = not ray.is_initialized()
        if started:
            ray.init(address=self.address, log_to_driver=False, include_dashboard=False)
        try:
            remote = ray.remote(num_cpus=self.cpus_per_cell, num_gpus=self.gpus_per_cell, max_retries=0)(run_cell)
            threads = max(1, int(self.cpus_per_cell))
            pending = [remote.remote(dataclasses.replace(job, threads=threads)) for job in jobs]
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                on_done(ray.get(done[0]))
        finally:
            if started:
                ray.shutdown()


def make_executor(name: str, workers: int | None = None, address: str | None = None, **ray_options):
    """``local``: ``workers`` processes (None: one per core, as ``conceptact demo`` does); ``ray``: a cluster."""
    if name == "local":
        from conceptact.threads import available_cores

        return LocalExecutor(available_cores() if workers is None else workers)
    if name == "ray":
        return RayExecutor(address, **ray_options)
    raise ValueError(f"--executor {name!r}: expected local or ray")
