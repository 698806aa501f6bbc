"""OpenMP thread settings chosen from how many torch processes share this machine's cores.

Measured on the 2-core dev machine (``benchmarks/bench_threads.py``): with one torch process, libgomp's
default spinning wait is fastest (``cpu``-preset ACT step 444 ms vs 788 ms with ``OMP_WAIT_POLICY=PASSIVE``);
with several processes on the same cores, spinning threads steal the cores their peers need (up to 7×
slower), so each process then gets ``cores // processes`` threads and passive waiting.

The number of processes comes from torchrun (``LOCAL_WORLD_SIZE``) or from ``CONCEPTACT_PROCESSES``, which
the sweep executor and tests that start several workers set for their children. A value the user put in
the environment always wins. This runs from ``conceptact/__init__.py``, before torch is imported: OpenMP
reads its variables once, when the runtime starts (if torch came first, the thread count is still set).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping

PROCESSES_VAR = "CONCEPTACT_PROCESSES"


def processes_sharing(env: Mapping[str, str]) -> int:
    """How many torch processes of one job run on this machine (1 when nothing says otherwise)."""
    for var in ("LOCAL_WORLD_SIZE", PROCESSES_VAR):
        value = env.get(var, "").strip()
        if value:
            try:
                return max(1, int(value))
            except ValueError:
                raise ValueError(f"environment variable {var}={value!r}: expected a whole number") from None
    return 1


def thread_settings(cores: int, processes: int) -> dict[str, str]:
    """OpenMP variables for ``processes`` torch processes on ``cores`` cores; empty means libgomp's defaults."""
    if processes <= 1:
        return {}
    return {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": str(max(1, cores // processes))}


def available_cores() -> int:
    """Cores this process may run on (its affinity mask, which containers and ``taskset`` narrow)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def configure(env: MutableMapping[str, str] = os.environ, cores: int | None = None) -> dict[str, str]:
    """Apply :func:`thread_settings` to ``env`` without overriding what is already set; returns what it set."""
    if cores is None:
        cores = available_cores()
    applied = {}
    for key, value in thread_settings(cores, processes_sharing(env)).items():
        if not env.get(key, "").strip():  # an empty value is unset to libgomp too (it warns and ignores it)
            env[key] = value
            applied[key] = value
    if "OMP_NUM_THREADS" in applied and env is os.environ and "torch" in sys.modules:
        # torch was imported before this package, so OpenMP has read its variables already: the thread
        # count can still change at run time (the wait policy cannot).
        sys.modules["torch"].set_num_threads(int(applied["OMP_NUM_THREADS"]))
    return applied
