"""The OpenMP thread policy: one process keeps libgomp's defaults, several sharing the cores don't."""

import io
import os
import subprocess
import sys

import pytest

from conceptact.threads import PROCESSES_VAR, busy_cores, busy_ratio, configure, processes_sharing, thread_settings

PRINT_POLICY = "import os, conceptact; print(os.environ.get('OMP_WAIT_POLICY'), os.environ.get('OMP_NUM_THREADS'))"
SPIN = "import time\nend = time.monotonic() + 60\nwhile time.monotonic() < end:\n    pass"


def _bare_env() -> dict[str, str]:
    """This environment without anything that decides the thread policy, for a child that imports the package."""
    decides = ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", "LOCAL_WORLD_SIZE", PROCESSES_VAR)
    return {k: v for k, v in os.environ.items() if k not in decides}


def test_one_process_keeps_the_spinning_default_and_several_wait_passively():
    one, two = thread_settings(cores=2, processes=1), thread_settings(cores=2, processes=2)
    assert one == {}  # libgomp's spinning wait: 1.8× faster than PASSIVE for a lone process here
    assert two == {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}
    assert one != two
    assert thread_settings(cores=16, processes=4)["OMP_NUM_THREADS"] == "4"
    assert thread_settings(cores=2, processes=8)["OMP_NUM_THREADS"] == "1"  # never zero threads


def test_a_lone_process_beside_a_busy_job_waits_passively_on_the_cores_left():
    assert thread_settings(cores=2, processes=1, busy=0.3) == {}  # a daemon's blip is not a job
    assert thread_settings(cores=2, processes=1, busy=2.0) == {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}
    assert thread_settings(cores=2, processes=1, busy=1.0)["OMP_NUM_THREADS"] == "1"
    assert thread_settings(cores=16, processes=1, busy=3.8)["OMP_NUM_THREADS"] == "12"
    # a job of several processes already takes its share: the other job's load does not shrink it
    assert thread_settings(cores=16, processes=4, busy=8.0)["OMP_NUM_THREADS"] == "4"


def _stat(*cpus: tuple[int, int, int, int]) -> str:
    """A /proc/stat text: an aggregate line (which must be ignored), then (user, nice, system, idle) per cpu."""
    lines = ["cpu  999 999 999 999 0 0 0 0 0 0"]
    lines += [f"cpu{i} {u} {n} {s} {idle} 0 0 0 0 0 0" for i, (u, n, s, idle) in enumerate(cpus)]
    return "\n".join(lines + ["intr 12345 0 0", "procs_running 3"]) + "\n"


def test_busy_cores_come_from_the_ticks_of_this_process_cpus():
    before = _stat((100, 100, 10, 100), (100, 0, 10, 100), (0, 0, 0, 0))
    # over 10 ticks per cpu: cpu0 5 user + 5 nice, cpu1 8 user + 2 idle; cpu2 (not ours) fully busy
    after = _stat((105, 105, 10, 100), (108, 0, 10, 102), (10, 0, 0, 0))
    assert busy_ratio(before, after, {0, 1}, count_nice=True) == pytest.approx(1.8)
    assert busy_ratio(before, after, {0, 1}, count_nice=False) == pytest.approx(1.3)  # nice'd work yields
    assert busy_ratio(before, after, {0, 1}, count_nice=True, own_ticks=8) == pytest.approx(1.0)
    assert busy_ratio(before, after, {1}, count_nice=True) == pytest.approx(0.8)
    assert busy_ratio(before, after, {1, 7}, count_nice=True) == pytest.approx(0.8)  # cpu7 is offline: no line
    assert busy_ratio(after, after, {0, 1}, count_nice=True) == 0.0  # no tick passed: nothing known


def test_an_unreadable_proc_stat_means_nothing_is_known_to_be_busy(monkeypatch):
    real_open = open

    def garbled(path, *args, **kwargs):
        if path == "/proc/stat":
            return io.StringIO("cpu0 12 x 3\n")
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr("builtins.open", garbled)
    assert busy_cores(0.01) == 0.0


def test_a_spinning_process_at_this_priority_is_seen_as_a_busy_core():
    spinner = subprocess.Popen([sys.executable, "-c", SPIN])
    try:
        assert busy_cores(0.3) >= 0.5
    finally:
        spinner.kill()
        spinner.wait()


def test_processes_come_from_torchrun_or_the_sweep_variable():
    assert processes_sharing({}) == 1
    assert processes_sharing({"LOCAL_WORLD_SIZE": "2"}) == 2
    assert processes_sharing({PROCESSES_VAR: "3"}) == 3
    with pytest.raises(ValueError, match=f"{PROCESSES_VAR}='two'"):
        processes_sharing({PROCESSES_VAR: "two"})


def test_configure_never_overrides_what_the_user_set():
    env = {"LOCAL_WORLD_SIZE": "2", "OMP_NUM_THREADS": "2"}
    applied = configure(env, cores=2)
    assert applied == {"OMP_WAIT_POLICY": "PASSIVE"}
    assert env["OMP_NUM_THREADS"] == "2"
    assert configure({}, cores=2, busy=0.0) == {}
    env = {"OMP_NUM_THREADS": "2"}
    assert configure(env, cores=2, busy=2.0) == {"OMP_WAIT_POLICY": "PASSIVE"}
    assert configure({}, cores=2, busy=2.0) == {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}


@pytest.mark.parametrize(
    "extra, expected", [({PROCESSES_VAR: "1"}, "None None"), ({"LOCAL_WORLD_SIZE": "2"}, "PASSIVE 1")]
)
def test_importing_the_package_applies_the_policy(extra, expected):
    out = subprocess.run(
        [sys.executable, "-c", PRINT_POLICY], env={**_bare_env(), **extra}, capture_output=True, text=True, check=True
    )
    if expected == "PASSIVE 1" and (os.cpu_count() or 1) > 2:
        expected = f"PASSIVE {len(os.sched_getaffinity(0)) // 2}"
    assert out.stdout.strip() == expected


def test_an_empty_setting_counts_as_unset():
    # libgomp ignores OMP_NUM_THREADS="" and would start one spinning thread per core in every worker.
    env = {PROCESSES_VAR: "2", "OMP_NUM_THREADS": " "}
    assert configure(env, cores=2) == {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}


def test_the_thread_count_applies_when_torch_was_imported_first():
    code = "import torch, conceptact; print(torch.get_num_threads())"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={**_bare_env(), PROCESSES_VAR: "2"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert int(out.stdout) == max(1, len(os.sched_getaffinity(0)) // 2)


def test_importing_the_package_beside_a_busy_process_leaves_it_a_core():
    spinner = subprocess.Popen([sys.executable, "-c", SPIN])
    try:
        out = subprocess.run(
            [sys.executable, "-c", PRINT_POLICY], env=_bare_env(), capture_output=True, text=True, check=True
        )
    finally:
        spinner.kill()
        spinner.wait()
    policy, threads = out.stdout.split()
    assert policy == "PASSIVE"
    assert int(threads) <= max(1, len(os.sched_getaffinity(0)) - 1)


PRINT_AUTOGROUP = "import conceptact; print(open('/proc/self/autogroup').read().strip())"


@pytest.mark.skipif(not os.access("/proc/self/autogroup", os.W_OK), reason="no autogroup this process may set")
def test_a_niced_session_leader_gives_its_session_its_nice_and_a_shell_child_does_not():
    own = open("/proc/self/autogroup").read().strip()
    base = os.getpriority(os.PRIO_PROCESS, 0)  # the suite may itself run under nice: children add to it
    cmd = ["nice", "-n", "7", sys.executable, "-c", PRINT_AUTOGROUP]
    leader = subprocess.run(cmd, start_new_session=True, capture_output=True, text=True, check=True).stdout
    assert leader.strip().endswith(f"nice {min(19, base + 7)}")  # setsid nice -n 7: the session ranks as it does
    child = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    assert child.strip() == own  # in our session: lowering it would lower its shell too
    plain = ["nice", "-n", "0", sys.executable, "-c", PRINT_AUTOGROUP]
    alone = subprocess.run(plain, start_new_session=True, capture_output=True, text=True, check=True).stdout
    assert alone.strip().endswith(f"nice {base}")  # nice'd no further than this suite: the session ranks as it


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _watch(stats, own, clock, threads=2, env=None, **kw):
    """A CoreWatch on two cores reading ``stats`` (a list consumed per sample) and ``own`` (CPU seconds)."""
    from conceptact.threads import CoreWatch

    state = {"threads": threads, "set": []}

    def set_threads(n):
        state["threads"] = n
        state["set"].append(n)

    watch = CoreWatch(
        every_s=10.0,
        env=env or {},
        cores=2,
        read_stat=lambda: stats.pop(0),
        own_cpu_s=lambda: own[0],
        clock=clock,
        get_threads=lambda: state["threads"],
        set_threads=set_threads,
        **kw,
    )
    watch.tick_s = 0.01  # USER_HZ = 100, as the stat texts below count
    return watch, state


def test_a_watched_process_narrows_its_team_when_work_comes_beside_it_and_widens_it_after():
    clock, own = _Clock(), [0.0]
    # per 10 s (1000 ticks per cpu): alone, both cores busy with this process (own 20 s of CPU)
    stats = [_stat((0, 0, 0, 0), (0, 0, 0, 0))]
    watch, state = _watch(stats, own, clock)
    assert watch.enabled and watch.full == 2
    clock.now = 5.0
    assert watch.poll() is None and len(stats) == 0  # too soon: nothing read
    clock.now, own[0] = 10.0, 20.0
    stats.append(_stat((1000, 0, 0, 0), (1000, 0, 0, 0)))
    assert watch.poll() is None and state["set"] == []  # all the busy ticks are its own
    # a second job starts: the two cores stay busy, this process gets 1.3 s of them per second
    clock.now, own[0] = 20.0, 33.0
    stats.append(_stat((2000, 0, 0, 0), (2000, 0, 0, 0)))
    assert watch.poll() == 1 and state["threads"] == 1  # others kept 0.7 cores busy: round(2 - 0.7)
    clock.now, own[0] = 30.0, 43.0
    stats.append(_stat((3000, 0, 0, 0), (3000, 0, 0, 0)))
    assert watch.poll() is None  # a core each: it stays at one thread
    # the other job ends: only this process's core is busy
    clock.now, own[0] = 40.0, 53.0
    stats.append(_stat((4000, 0, 0, 0), (3000, 0, 0, 1000)))
    assert watch.poll() == 2 and state["set"] == [1, 2]


def test_nice_work_beside_a_process_of_normal_priority_does_not_narrow_it():
    clock, own = _Clock(), [0.0]
    stats = [_stat((0, 0, 0, 0), (0, 0, 0, 0)), _stat((1000, 0, 0, 0), (0, 1000, 0, 0))]
    watch, state = _watch(stats, own, clock)
    watch.count_nice = False  # this process is not nice'd: the kernel gives it the cores anyway
    clock.now, own[0] = 10.0, 10.0
    assert watch.poll() is None and state["set"] == []


@pytest.mark.parametrize(
    "env, threads",
    [
        ({"OMP_NUM_THREADS": "2"}, 2),  # the user's count
        ({PROCESSES_VAR: "2"}, 1),  # a job of several processes took its share
        ({"LOCAL_WORLD_SIZE": "2"}, 1),
        ({"CONCEPTACT_WATCH_CORES": "0"}, 2),  # asked to keep the start's count
        ({}, 1),  # one thread: no team to narrow
    ],
)
def test_a_process_whose_thread_count_was_decided_is_not_watched(env, threads):
    clock, own = _Clock(), [0.0]
    stats = [_stat((0, 0, 0, 0), (0, 0, 0, 0))]
    watch, state = _watch(stats, own, clock, threads=threads, env=env)
    clock.now = 100.0
    assert not watch.enabled and watch.poll() is None and state["set"] == []


def test_an_unreadable_proc_stat_stops_the_watch():
    def unreadable():
        raise OSError("no /proc here")

    from conceptact.threads import CoreWatch

    watch = CoreWatch(env={}, cores=2, read_stat=unreadable, get_threads=lambda: 2, set_threads=lambda n: None)
    assert not watch.enabled and watch.poll() is None
