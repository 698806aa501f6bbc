"""Independent jobs (one training run each) in worker processes that share the cores without fighting.

Measured on the 2-core dev machine: one `cpu`-preset training process gains only ≈ 1.3× from its second
OpenMP thread (ACT 112 ms per step on the demo's data with two threads, ≈ 170 ms with one), while two
one-thread processes run side by side at their one-thread speed. Two runs in two processes therefore finish
≈ 1.25× sooner than the same runs one after the other with two threads each, and rollouts (MuJoCo and
rendering are single-threaded) ≈ 1.7× sooner. Each worker learns of its share through
``CONCEPTACT_PROCESSES`` (``conceptact/threads.py``), read when the worker imports the package.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import TypeVar

from conceptact.threads import PROCESSES_VAR, available_cores

T = TypeVar("T")
R = TypeVar("R")


def worker_count(jobs: int, requested: int | None = None) -> int:
    """How many processes to use for ``jobs`` jobs: one per job, at most one per core (or ``requested``)."""
    if requested is not None and requested < 1:
        raise ValueError(f"workers={requested}: expected a whole number ≥ 1")
    limit = requested if requested is not None else available_cores()
    return max(1, min(jobs, limit))


def map_in_processes(
    fn: Callable[[T], R],
    items: Sequence[T],
    workers: int,
    on_wait: Callable[[], None] | None = None,
    poll_s: float = 5.0,
) -> list[R]:
    """``[fn(x) for x in items]``, in ``workers`` spawned processes when ``workers > 1``; results in order.

    ``fn`` must be importable (a module-level function) and its arguments and results picklable. The first
    job to fail re-raises its exception here, after the jobs still queued are cancelled. ``on_wait`` is
    called every ``poll_s`` seconds while jobs run (the parent's progress display).
    """
    if workers <= 1:
        return [fn(x) for x in items]
    with _children_share_cores(workers), ProcessPoolExecutor(workers, mp_context=_spawn()) as pool:
        futures = [pool.submit(fn, x) for x in items]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=poll_s, return_when=FIRST_EXCEPTION)
            failed = [f for f in done if f.exception() is not None]
            if failed:
                pool.shutdown(wait=True, cancel_futures=True)
                raise failed[0].exception()
            if on_wait is not None:
                on_wait()
        return [f.result() for f in futures]


def _spawn() -> multiprocessing.context.BaseContext:
    # A fresh interpreter per worker: it imports torch after reading its thread share (fork would inherit
    # the parent's already-started OpenMP runtime, and forking a process with threads is unsafe).
    return multiprocessing.get_context("spawn")


@contextmanager
def _children_share_cores(workers: int) -> Iterator[None]:
    """Tell processes spawned inside the block that ``workers`` of them share the cores."""
    before = os.environ.get(PROCESSES_VAR)
    os.environ[PROCESSES_VAR] = str(workers)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(PROCESSES_VAR, None)
        else:
            os.environ[PROCESSES_VAR] = before
