"""Independent jobs (one training run each) in worker processes that share the cores without fighting.

Measured on the 2-core dev machine: one `cpu`-preset training process gains only ≈ 1.3× from its second
OpenMP thread (ACT 112 ms per step on the demo's data with two threads, ≈ 170 ms with one), while two
one-thread processes run side by side at their one-thread speed. Two runs in two processes therefore finish
≈ 1.25× sooner than the same runs one after the other with two threads each. Rollouts gain more (MuJoCo
and rendering are single-threaded): 20 held-out episodes of ACT took 110 s alone with two threads and
103 s on one thread beside ConceptACT's. Each worker learns of its share through
``CONCEPTACT_PROCESSES`` (``conceptact/threads.py``), read when the worker imports the package.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import traceback
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from multiprocessing.pool import Pool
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

    ``fn`` must be importable (a module-level function) and its arguments and results picklable. Each job
    gets a fresh process. The first job to fail stops the others at once (a demo should not train on for
    twenty minutes before reporting that its other method crashed) and its exception is raised here.
    ``on_wait`` is called every ``poll_s`` seconds while jobs run (the parent's progress display).
    """
    if workers <= 1:
        return [fn(x) for x in items]
    results: dict[int, R] = {}
    for i, result in each_in_processes(fn, items, workers, on_wait=on_wait, poll_s=poll_s):
        results[i] = result  # the first job to fail raises here; leaving the loop stops the others
    return [results[i] for i in range(len(items))]


class RemoteTraceback(Exception):
    """The worker's traceback, attached as the cause of the exception re-raised in the parent."""

    def __str__(self) -> str:
        return f"\n\n(in the worker process)\n{self.args[0]}"


class WorkerDied(RuntimeError):
    """A job's process ended without a result: killed (the OOM killer, a user), or crashed in native code."""


def each_in_processes(
    fn: Callable[[T], R],
    items: Sequence[T],
    workers: int,
    on_wait: Callable[[], None] | None = None,
    poll_s: float | None = None,
    died: Callable[[int, WorkerDied], R] | None = None,
) -> Iterator[tuple[int, R]]:
    """``(i, fn(items[i]))`` as each job finishes, every job in a fresh spawned process, ``workers`` at once.

    A job's exception is raised here as it arrives. A process that dies without a result raises
    ``WorkerDied`` naming the job and how it ended, or, given ``died``, yields ``(i, died(i, error))`` and the
    other jobs go on (a sweep records that cell as failed). ``multiprocessing.Pool`` would instead wait for
    ever on the lost job. Leaving the iterator early terminates the jobs still running.
    """
    from multiprocessing.connection import wait

    ctx = spawn_context()
    running: dict = {}  # the result pipe's reading end → (job index, process)
    todo = iter(enumerate(items))
    with children_share_cores(workers):
        try:
            while True:
                while len(running) < workers and (job := next(todo, None)) is not None:
                    reader, writer = ctx.Pipe(duplex=False)
                    process = ctx.Process(target=_run_job, args=(writer, fn, job[1], os.getpid()))
                    process.start()
                    writer.close()  # the child holds the only writing end: its death reads as EOF here
                    running[reader] = (job[0], process)
                if not running:
                    return
                ready = wait(list(running), timeout=poll_s)
                for reader in ready:
                    i, process = running.pop(reader)
                    try:
                        reply = reader.recv()
                    except EOFError:  # the process ended without sending anything
                        reply = None
                    finally:
                        reader.close()
                    process.join()
                    if reply is None:
                        error = WorkerDied(f"job {i}: its worker process {_ended(process.exitcode)} without a result")
                        if died is None:
                            raise error
                        reply = ("ok", died(i, error), None)
                    status, value, trace = reply
                    if status == "error":
                        raise value from RemoteTraceback(trace)
                    yield i, value
                if not ready and on_wait is not None:
                    on_wait()
        finally:
            for _, process in running.values():
                process.terminate()
            for _, process in running.values():
                process.join()


def _run_job(conn, fn: Callable, x, parent: int) -> None:
    _die_with_parent(parent)
    try:
        reply = ("ok", fn(x), None)
    except BaseException as err:  # sent back, raised in the parent with this traceback as its cause
        reply = ("error", err, traceback.format_exc())
    try:
        conn.send(reply)
    except Exception as err:  # an unpicklable result or exception: say so rather than die silently
        what = "result" if reply[0] == "ok" else f"exception {reply[1]!r:.200}"
        conn.send(("error", RuntimeError(f"the job's {what} could not be sent back: {err}"), reply[2]))
    conn.close()


def _ended(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        import signal

        name = signal.Signals(-exitcode).name
        return f"was killed by {name}" + (" (out of memory?)" if name == "SIGKILL" else "")
    return f"exited with code {exitcode}"


def imap_in_processes(fn: Callable[[T], R], items: Sequence[T], workers: int) -> Iterator[R]:
    """``fn(x)`` for each of ``items`` in ``workers`` spawned processes, yielded in order as they finish,
    with at most ``2 × workers`` jobs in flight (a consumer slower than its workers does not pile results up).
    A job's exception is raised at its turn; closing the iterator (or leaving it by an exception) stops the
    workers at once.
    """
    with process_pool(workers) as pool:
        pending: deque = deque()
        todo = iter(items)
        for x in todo:
            pending.append(pool.apply_async(fn, (x,)))
            if len(pending) >= 2 * workers:
                break
        while pending:
            result = pending.popleft().get()
            for x in todo:  # one more in for each one out
                pending.append(pool.apply_async(fn, (x,)))
                break
            yield result


@contextmanager
def process_pool(workers: int) -> Iterator[Pool]:
    """A pool of ``workers`` spawned processes told that they share the cores, stopped when the block ends.

    Its workers never outlive this process: leaving the block (normally, by an exception, or by SIGTERM,
    which ``conceptact``'s command turns into an exception) terminates them, and a worker whose parent dies
    without that chance (SIGKILL, the end of a session) stops itself (`_die_with_parent`). An orphaned
    training worker would otherwise go on writing into a run that a resumed sweep is writing too.
    """
    with children_share_cores(workers):
        pool = spawn_context().Pool(workers, initializer=_die_with_parent, initargs=(os.getpid(),))
        try:
            yield pool
            pool.close()
        finally:
            pool.terminate()
            pool.join()


def _die_with_parent(parent: int) -> None:
    """Run in each worker as it starts: a thread that ends the worker once its parent process is gone.

    Not ``prctl(PR_SET_PDEATHSIG)``: that signal follows the parent *thread* that started the worker, and
    a pool starts its replacement workers from a thread that ends at ``close()``, killing an idle worker
    that holds the pool's queue lock and deadlocking the pool's shutdown.
    """
    if os.getppid() != parent:  # gone before this worker started
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="watch-parent", daemon=True).start()


def _watch_parent(parent: int, poll_s: float = 0.5) -> None:
    import time

    while os.getppid() == parent:  # an orphan is re-parented (to init or a subreaper)
        time.sleep(poll_s)
    os._exit(1)


def spawn_context() -> multiprocessing.context.BaseContext:
    # A fresh interpreter per worker: it imports torch after reading its thread share (fork would inherit
    # the parent's already-started OpenMP runtime, and forking a process with threads is unsafe).
    return multiprocessing.get_context("spawn")


@contextmanager
def children_share_cores(workers: int) -> Iterator[None]:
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
