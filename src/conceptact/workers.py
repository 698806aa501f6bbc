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
                        error = _died(process, i)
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
    _start_worker(parent)
    _reply(conn, fn, x)
    conn.close()


def _reply(conn, fn: Callable, x) -> None:
    """Send ``("ok", fn(x), None)``, or ``("error", exception, traceback)`` to be raised in the parent."""
    try:
        reply = ("ok", fn(x), None)
    except BaseException as err:  # sent back, raised in the parent with this traceback as its cause
        reply = ("error", err, traceback.format_exc())
    try:
        conn.send(reply)
    except Exception as err:  # an unpicklable result or exception: say so rather than die silently
        what = "result" if reply[0] == "ok" else f"exception {reply[1]!r:.200}"
        conn.send(("error", RuntimeError(f"the job's {what} could not be sent back: {err}"), reply[2]))


def _ended(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        import signal

        name = signal.Signals(-exitcode).name
        return f"was killed by {name}" + (" (out of memory?)" if name == "SIGKILL" else "")
    return f"exited with code {exitcode}"


def imap_in_processes(fn: Callable[[T], R], items: Sequence[T], workers: int) -> Iterator[R]:
    """``fn(x)`` for each of ``items`` in ``workers`` spawned processes, yielded in order as they finish,
    with at most ``2 × workers`` jobs between submission and yield (a consumer slower than its workers does
    not pile results up). The workers persist across jobs (a demonstrator's start, ≈ 3 s, is paid once per
    worker) and may keep state between them. A job's exception is raised at its turn; a worker that dies
    mid-job (the OOM killer) raises ``WorkerDied`` at once, where a ``multiprocessing.Pool`` would wait for
    ever. Closing the iterator (or leaving it by an exception) stops the workers at once.
    """
    from multiprocessing.connection import wait

    ctx = spawn_context()
    queued: dict = {}  # a worker's connection → the indices of the jobs sent to it, oldest first
    processes: dict = {}  # a worker's connection → its process
    replies: dict[int, tuple] = {}  # finished jobs not yet yielded
    todo = iter(enumerate(items))
    sent = yielded = 0
    with children_share_cores(workers):
        try:
            for _ in range(workers):
                conn, child_end = ctx.Pipe()
                process = ctx.Process(target=_serve, args=(child_end, fn, os.getpid()))
                process.start()
                child_end.close()  # the worker holds the only other end: its death reads as EOF here
                queued[conn], processes[conn] = deque(), process
            more = True
            while True:
                while more and sent - yielded < 2 * workers:
                    conn = min(queued, key=lambda c: len(queued[c]))  # the least loaded worker
                    if (job := next(todo, None)) is None:
                        more = False
                        break
                    queued[conn].append(job[0])
                    sent += 1
                    try:
                        conn.send(job)  # a job is small: this never waits on a worker busy sending its result
                    except (BrokenPipeError, ConnectionResetError):
                        raise _died(processes[conn], queued[conn][0]) from None
                if yielded in replies:
                    status, value, trace = replies.pop(yielded)
                    if status == "error":
                        raise value from RemoteTraceback(trace)
                    yielded += 1
                    yield value
                    continue
                if yielded == sent:  # nothing left to send or to wait for
                    return
                for conn in wait([c for c in queued if queued[c]]):
                    try:
                        reply = conn.recv()
                    except (EOFError, ConnectionResetError):  # it ended without sending (reset: jobs left unread)
                        raise _died(processes[conn], queued[conn][0]) from None
                    replies[queued[conn].popleft()] = reply
        finally:
            for conn, process in processes.items():
                conn.close()
                process.terminate()
            for process in processes.values():
                process.join()


def _died(process, job: int) -> WorkerDied:
    """The error for a job whose process ended without sending its result (joined here, to read how)."""
    process.join()
    return WorkerDied(f"job {job}: its worker process {_ended(process.exitcode)} without a result")


def _serve(conn, fn: Callable, parent: int) -> None:
    """A persistent worker: ``(i, x)`` in, ``fn(x)``'s reply out, until the parent closes the pipe."""
    _start_worker(parent)
    while True:
        try:
            _, x = conn.recv()
        except EOFError:
            return
        _reply(conn, fn, x)


def _start_worker(parent: int) -> None:
    _die_with_parent(parent)
    _progress_bars_lock_threads_only()


def _progress_bars_lock_threads_only() -> None:
    """The default lock of tqdm's bars is a multiprocessing semaphore, made at a process's first bar. A worker
    that a signal ends (a stopped sweep's: it keeps its step, then dies of the signal) never releases it, and at
    shutdown the resource tracker warns of each one ("leaked semaphore objects"). A worker's bars need a lock
    between its own threads only.
    """
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())


def _die_with_parent(parent: int) -> None:
    """A thread that ends the worker once its parent process is gone.

    Not ``prctl(PR_SET_PDEATHSIG)``: that signal follows the parent *thread* that started the worker, so a
    worker started from a short-lived thread (as ``multiprocessing.Pool`` starts its replacements) would be
    killed while its parent lives on.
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
