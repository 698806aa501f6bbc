"""OpenMP thread settings chosen from how many torch processes share this machine's cores.

Measured on the 2-core dev machine (``benchmarks/bench_threads.py``): with one torch process, libgomp's
default spinning wait is fastest (``cpu``-preset ACT step 444 ms vs 788 ms with ``OMP_WAIT_POLICY=PASSIVE``);
with several processes on the same cores, spinning threads steal the cores their peers need (up to 7×
slower), so each process then gets ``cores // processes`` threads and passive waiting.

The number of processes comes from torchrun (``LOCAL_WORLD_SIZE``) or from ``CONCEPTACT_PROCESSES``, which
the sweep executor and tests that start several workers set for their children. A value the user put in
the environment always wins. This runs from ``conceptact/__init__.py``, before torch is imported: OpenMP
reads its variables once, when the runtime starts (if torch came first, the thread count is still set).

A process that is alone in its job may still share the cores with another job (a sweep running beside a
``conceptact eval``): spinning threads then fight that job's threads for the same cores (a ``nice``d eval
beside the ``nice``d ``cpu-paper`` sweep: 40–58 s spinning, 20–25 s on one passive thread; training steps
1000 vs 495 ms, docs/performance.md). So a lone process first looks at how busy its cores are
(:func:`busy_cores`, a 50 ms sample of ``/proc/stat``) and, where others keep them busy, waits passively on
the cores left free. Work at a lower priority than this process's (a ``nice``d job beside an
un-``nice``d command) does not count: the kernel gives this process the cores anyway, within one session.
``CONCEPTACT_PROCESSES=1`` says the process is alone and skips the sample.

Where the kernel schedules by session (autogroup, on by default in most distributions), ``nice`` ranks
processes only inside their session; each session gets its share first. A ``nice -n 19`` eval started with
``setsid`` took half of both cores from two ``nice -n 10`` training runs of another session (16 against
31 samples/s each) until its session's autogroup was set to 19. So a ``nice``d process that leads its own
session (``setsid nice -n 10 conceptact sweep …``) gives the session its nice (:func:`yield_session`);
one that shares a session with a shell leaves it alone, since that would lower the shell too.

The start-up sample cannot see work that starts at the same moment or later; :class:`CoreWatch`, polled
between training and rollout steps, narrows the thread team then (docs/performance.md, "Beside another job").
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Mapping, MutableMapping

PROCESSES_VAR = "CONCEPTACT_PROCESSES"
SHARING_VARS = ("LOCAL_WORLD_SIZE", PROCESSES_VAR)  # torchrun's, then the sweep executor's and the workers'
WATCH_VAR = "CONCEPTACT_WATCH_CORES"  # "0": keep the start's thread count (bit-exact repeats; the test suite)
AUTOGROUP = "/proc/self/autogroup"
SAMPLE_S = 0.05  # long enough for 5 clock ticks (USER_HZ = 100) per core, short beside torch's import
BUSY_FROM = 0.5  # cores kept busy by others before a lone process stops spinning


def processes_sharing(env: Mapping[str, str]) -> int:
    """How many torch processes of one job run on this machine (1 when nothing says otherwise)."""
    for var in SHARING_VARS:
        value = env.get(var, "").strip()
        if value:
            try:
                return max(1, int(value))
            except ValueError:
                raise ValueError(f"environment variable {var}={value!r}: expected a whole number") from None
    return 1


def thread_settings(cores: int, processes: int, busy: float = 0.0) -> dict[str, str]:
    """OpenMP variables for ``processes`` torch processes of one job on ``cores`` cores, ``busy`` of which
    another job keeps busy; empty means libgomp's defaults.
    """
    if processes <= 1:
        if busy < BUSY_FROM:
            return {}
        return {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": str(max(1, round(cores - busy)))}
    return {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": str(max(1, cores // processes))}


def _cpu_ticks(stat: str, cpus: set[int], count_nice: bool) -> tuple[int, int, int]:
    """(busy, total) clock ticks of ``cpus`` in a ``/proc/stat`` text, and how many of them it lists (an
    offline cpu has no line); ``nice`` time is busy only if asked.
    """
    busy = total = listed = 0
    for line in stat.splitlines():
        name, _, rest = line.partition(" ")
        if not (name.startswith("cpu") and name[3:].isdigit() and int(name[3:]) in cpus):
            continue
        # user nice system idle iowait irq softirq steal (guest time is already inside user and nice)
        user, nice, system, idle, iowait, irq, softirq, steal = (int(v) for v in rest.split()[:8])
        busy += user + system + irq + softirq + steal + (nice if count_nice else 0)
        total += user + nice + system + idle + iowait + irq + softirq + steal
        listed += 1
    return busy, total, listed


def busy_ratio(before: str, after: str, cpus: set[int], count_nice: bool, own_ticks: float = 0.0) -> float:
    """Cores of ``cpus`` that others kept busy between two ``/proc/stat`` readings, less ``own_ticks``."""
    busy0, total0, _ = _cpu_ticks(before, cpus, count_nice)
    busy1, total1, listed = _cpu_ticks(after, cpus, count_nice)
    if total1 <= total0:
        return 0.0
    return max(0.0, (busy1 - busy0 - own_ticks) / (total1 - total0)) * listed


def _read_stat() -> str:
    with open("/proc/stat") as f:
        return f.read()


def _affinity() -> set[int]:
    """The cores this process may run on (containers and ``taskset`` narrow the mask)."""
    return os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set(range(os.cpu_count() or 1))


def busy_cores(sample_s: float = SAMPLE_S) -> float:
    """Cores this process may run on that other work at its priority or higher keeps busy (0.0 where
    ``/proc/stat`` cannot be read: then nothing is known to share them).
    """
    try:
        cpus = _affinity()
        before = _read_stat()
        own = time.process_time()
        time.sleep(sample_s)
        own = time.process_time() - own
        after = _read_stat()
        count_nice = os.getpriority(os.PRIO_PROCESS, 0) > 0  # beside a nice'd job, an un-nice'd process wins
        return busy_ratio(before, after, cpus, count_nice, own * os.sysconf("SC_CLK_TCK"))
    except (AttributeError, OSError, ValueError):  # this runs at import: a strange /proc must not stop it
        return 0.0


class CoreWatch:
    """Narrows torch's thread team when other work comes to share this process's cores after it started,
    and widens it back once they are free.

    A lone process that found its cores idle keeps libgomp's spinning threads on all of them (:func:`configure`).
    Work started after it is told to wait passively on the cores left, but the first process's spinning threads
    still hold every core, so each waits on the other: two screening runs started at the same moment (each saw
    idle cores, each spun two threads) trained 100 steps in 15 minutes, against about 600 in 5 minutes once
    they were told that they share the cores. Polled between training steps, this reads ``/proc/stat`` against
    the process's own CPU time over the last ``every_s`` seconds (the start-up sample's measure, with no
    sleep of its own) and sets the team to the cores the others leave. Only the thread count can change at
    run time, not the wait policy; a team of one thread has no peers to spin for.

    It watches only a process whose start left the thread count to libgomp: one the user, a job of several
    processes or the start-up sample has already given a count keeps it, and so does one run with
    ``CONCEPTACT_WATCH_CORES=0``: a changed thread count changes the float rounding, so a run that must repeat
    bit for bit (the test suite's) keeps its start's.
    """

    def __init__(
        self,
        every_s: float = 10.0,
        env: Mapping[str, str] = os.environ,
        cores: int | None = None,
        read_stat=None,
        own_cpu_s=time.process_time,
        clock=time.monotonic,
        get_threads=None,
        set_threads=None,
    ):
        import torch

        self.every_s, self.read_stat, self.own_cpu_s, self.clock = every_s, read_stat or _read_stat, own_cpu_s, clock
        self.get_threads, self.set_threads = get_threads or torch.get_num_threads, set_threads or torch.set_num_threads
        self.full = self.get_threads()
        self.cpus = set(range(cores)) if cores is not None else _affinity()
        self.cores = len(self.cpus)
        told = any(env.get(v, "").strip() for v in ("OMP_NUM_THREADS", *SHARING_VARS))
        self.enabled = self.full > 1 and not told and env.get(WATCH_VAR, "").strip() != "0"
        self.count_nice = os.getpriority(os.PRIO_PROCESS, 0) > 0
        self.tick_s = 1.0 / os.sysconf("SC_CLK_TCK")
        self.stat, self.own, self.at = None, 0.0, 0.0
        if self.enabled:
            self._sample()

    def _sample(self) -> str | None:
        try:
            stat = self.read_stat()
        except OSError:
            self.enabled = False  # nothing to read: the start-up choice stands
            return None
        before, self.stat = self.stat, stat
        self.own, self.at = self.own_cpu_s(), self.clock()
        return before

    def poll(self) -> int | None:
        """The thread count set, where this call changed it; None otherwise (and between samples)."""
        if not self.enabled or self.clock() - self.at < self.every_s:
            return None
        own = self.own
        before = self._sample()
        if before is None or self.stat is None:
            return None
        busy = busy_ratio(before, self.stat, self.cpus, self.count_nice, (self.own - own) / self.tick_s)
        threads = self.full if busy < BUSY_FROM else max(1, min(self.full, round(self.cores - busy)))
        if threads == self.get_threads():
            return None
        self.set_threads(threads)
        return threads


_WATCH: CoreWatch | None = None


def poll_cores() -> int | None:
    """:meth:`CoreWatch.poll` on this process's one watch (made at the first call): the training loop and the
    rollouts call it between steps. Returns the thread count where this call changed it.
    """
    global _WATCH
    if _WATCH is None:
        _WATCH = CoreWatch()
    return _WATCH.poll()


def available_cores() -> int:
    """Cores this process may run on (its affinity mask, which containers and ``taskset`` narrow)."""
    return len(_affinity())


def configure(
    env: MutableMapping[str, str] = os.environ, cores: int | None = None, busy: float | None = None
) -> dict[str, str]:
    """Apply :func:`thread_settings` to ``env`` without overriding what is already set; returns what it set.

    ``busy`` (cores another job keeps busy) is sampled with :func:`busy_cores` when not given, and only
    where it can matter: a lone process whose environment has not settled both variables already.
    """
    if cores is None:
        cores = available_cores()
    processes = processes_sharing(env)
    if busy is None:
        settled = all(env.get(key, "").strip() for key in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS"))
        told = env.get(PROCESSES_VAR, "").strip() != ""  # CONCEPTACT_PROCESSES=1: alone on the machine
        busy = busy_cores() if processes <= 1 and not (settled or told) else 0.0
    applied = {}
    for key, value in thread_settings(cores, processes, busy).items():
        if not env.get(key, "").strip():  # an empty value is unset to libgomp too (it warns and ignores it)
            env[key] = value
            applied[key] = value
    if "OMP_NUM_THREADS" in applied and env is os.environ and "torch" in sys.modules:
        # torch was imported before this package, so OpenMP has read its variables already: the thread
        # count can still change at run time (the wait policy cannot).
        sys.modules["torch"].set_num_threads(int(applied["OMP_NUM_THREADS"]))
    return applied


def yield_session(path: str = AUTOGROUP) -> int | None:
    """Give this process's session its ``nice`` where the process leads the session and the session's
    autogroup ranks higher; returns the nice set (None: nothing to do, or no autogroup to set).
    """
    try:
        nice = os.getpriority(os.PRIO_PROCESS, 0)
        if nice <= 0 or os.getsid(0) != os.getpid():
            return None
        with open(path) as f:  # "/autogroup-184 nice 0"
            current = int(f.read().rsplit("nice", 1)[1])
        if current >= nice:
            return None
        for _ in range(2):
            try:
                with open(path, "w") as f:
                    f.write(str(nice))
                return nice
            except BlockingIOError:  # EAGAIN: the kernel takes one change in 100 ms from a non-root user
                time.sleep(0.11)
        return None
    except (AttributeError, OSError, ValueError, IndexError):  # no autogroup here: nice means what it says
        return None
