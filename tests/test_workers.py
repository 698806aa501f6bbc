"""Jobs in worker processes: ordered results, each worker told its share of the cores, failures surface."""

import os

import pytest

from conceptact.threads import PROCESSES_VAR, available_cores
from conceptact.workers import WorkerDied, each_in_processes, imap_in_processes, map_in_processes, worker_count
from tests.processes import HAS_PROC, alive


def _report(x: int) -> tuple[int, int, str | None, int]:
    import torch

    return x * x, os.getpid(), os.environ.get(PROCESSES_VAR), torch.get_num_threads()


def _fail(x: int) -> int:
    if x == 1:
        raise ValueError(f"job {x} failed")
    return x


def test_worker_count_is_one_per_job_up_to_the_cores_or_the_request():
    cores = available_cores()
    assert worker_count(1) == 1
    assert worker_count(100) == cores
    assert worker_count(5, requested=3) == 3
    assert worker_count(2, requested=8) == 2
    with pytest.raises(ValueError, match="workers=0"):
        worker_count(2, requested=0)


def test_jobs_run_in_spawned_workers_that_share_the_cores():
    results = map_in_processes(_report, [1, 2, 3], workers=2, poll_s=0.1)
    assert [r[0] for r in results] == [1, 4, 9]  # in the order of the items
    assert all(pid != os.getpid() for _, pid, _, _ in results)
    assert {share for _, _, share, _ in results} == {"2"}
    assert {threads for *_, threads in results} == {max(1, available_cores() // 2)}  # no oversubscription
    assert os.environ.get(PROCESSES_VAR) is None  # the parent's environment is left as it was


def _square_late_first(x: int) -> int:
    import time

    if x == 6:
        raise ValueError("job 6 failed")
    time.sleep(0.3 * max(0, 5 - x))  # the first items finish last
    return x * x


def test_streamed_results_come_in_order_and_a_failure_at_its_turn():
    got = imap_in_processes(_square_late_first, range(8), workers=2)
    assert [next(got) for _ in range(6)] == [0, 1, 4, 9, 16, 25]
    with pytest.raises(ValueError, match="job 6 failed"):
        next(got)


def test_streamed_jobs_share_persistent_workers():
    results = list(imap_in_processes(_report, range(6), workers=2))
    assert [r[0] for r in results] == [0, 1, 4, 9, 16, 25]
    pids = {pid for _, pid, _, _ in results}
    assert len(pids) <= 2 and os.getpid() not in pids  # a worker's start is paid once, not once per job
    assert {share for _, _, share, _ in results} == {"2"}


def test_a_streamed_job_whose_worker_is_killed_raises_instead_of_hanging():
    with pytest.raises(WorkerDied, match="job 1: its worker process was killed by SIGKILL"):
        list(imap_in_processes(_killed_at_one, range(4), workers=2))  # at once: job 0 may not be out yet


def test_one_worker_runs_in_this_process():
    assert [r[1] for r in map_in_processes(_report, [1, 2], workers=1)] == [os.getpid()] * 2


def test_a_failing_job_raises_its_own_error():
    with pytest.raises(ValueError, match="job 1 failed"):
        map_in_processes(_fail, [0, 1, 2], workers=2, poll_s=0.1)


def _killed_at_one(x: int) -> int:
    import signal

    if x == 1:
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would
    return x


def test_a_worker_killed_mid_job_is_reported_not_waited_for():
    with pytest.raises(WorkerDied, match="job 1: its worker process was killed by SIGKILL"):
        map_in_processes(_killed_at_one, [0, 1, 2], workers=2, poll_s=0.1)
    # a sweep records that cell as failed and goes on with the others
    got = dict(each_in_processes(_killed_at_one, [0, 1, 2], workers=2, died=lambda i, err: f"failed: {err}"))
    assert got[0] == 0 and got[2] == 2 and got[1].startswith("failed: job 1") and "out of memory?" in got[1]


def test_a_job_error_carries_the_worker_traceback():
    with pytest.raises(ValueError, match="job 1 failed") as info:
        map_in_processes(_fail, [1], workers=2)
    assert "in _fail" in str(info.value.__cause__)  # where in the worker it was raised


def _slow_or_fail(x: int) -> int:
    import time

    if x == 0:
        time.sleep(300)
    raise RuntimeError(f"job {x} crashed")


def test_a_failure_stops_the_other_jobs_at_once():
    import time

    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="job 1 crashed"):
        map_in_processes(_slow_or_fail, [0, 1], workers=2, poll_s=0.1)
    assert time.perf_counter() - start < 120  # not the 300 s the other job would have taken


def _write_pid_and_wait(path: str) -> None:
    import time
    from pathlib import Path

    Path(path).write_text(str(os.getpid()))
    time.sleep(300)


_PARENT = """
import sys
from conceptact.workers import map_in_processes
from tests.test_workers import _write_pid_and_wait
map_in_processes(_write_pid_and_wait, [sys.argv[1] + ".0", sys.argv[1] + ".1"], workers=2, poll_s=0.1)
"""


@pytest.mark.skipif(not HAS_PROC, reason="reads process states from /proc")
def test_workers_stop_with_a_parent_that_is_killed(tmp_path):
    """No orphan goes on working (a training worker would write into a run that a resumed sweep writes)."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    base = tmp_path / "worker"
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, str(base)], cwd=Path(__file__).resolve().parents[1])
    try:
        deadline = time.monotonic() + 120
        files = [Path(f"{base}.{i}") for i in range(2)]
        while not all(f.exists() and f.read_text() for f in files):
            assert parent.poll() is None, "the parent ended before its workers started"
            assert time.monotonic() < deadline, "the workers never started"
            time.sleep(0.1)
        pids = [int(f.read_text()) for f in files]
        assert all(alive(pid) for pid in pids)
        parent.kill()  # SIGKILL: the parent gets no chance to stop them
        parent.wait(timeout=60)
        deadline = time.monotonic() + 20
        while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert [pid for pid in pids if alive(pid)] == []
    finally:
        parent.kill()


def _bar_then_sigterm(x: int) -> int:
    import signal

    from tqdm import tqdm

    with tqdm(total=1, disable=True):  # a training run's bar (disabled in a sweep's workers, made all the same)
        os.kill(os.getpid(), signal.SIGTERM)  # a stopped sweep's worker: it dies of the signal
    return x


_STOPPED = """
from conceptact.workers import each_in_processes
from tests.test_workers import _bar_then_sigterm
print(dict(each_in_processes(_bar_then_sigterm, [0, 1], workers=2, died=lambda i, err: str(err))))
"""


def test_workers_ended_by_a_signal_leave_no_semaphore_for_the_tracker_to_warn_about():
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run(
        [sys.executable, "-c", _STOPPED], cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count("was killed by SIGTERM") == 2  # both died of the signal, as a stopped sweep's do
    assert "leaked semaphore" not in done.stderr, done.stderr[-2000:]
