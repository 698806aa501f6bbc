"""The OpenMP thread policy: one process keeps libgomp's defaults, several sharing the cores don't."""

import os
import subprocess
import sys

import pytest

from conceptact.threads import PROCESSES_VAR, configure, processes_sharing, thread_settings


def test_one_process_keeps_the_spinning_default_and_several_wait_passively():
    one, two = thread_settings(cores=2, processes=1), thread_settings(cores=2, processes=2)
    assert one == {}  # libgomp's spinning wait: 1.8× faster than PASSIVE for a lone process here
    assert two == {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}
    assert one != two
    assert thread_settings(cores=16, processes=4)["OMP_NUM_THREADS"] == "4"
    assert thread_settings(cores=2, processes=8)["OMP_NUM_THREADS"] == "1"  # never zero threads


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
    assert configure({}, cores=2) == {}


@pytest.mark.parametrize("extra, expected", [({}, "None None"), ({"LOCAL_WORLD_SIZE": "2"}, "PASSIVE 1")])
def test_importing_the_package_applies_the_policy(extra, expected):
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", "LOCAL_WORLD_SIZE", PROCESSES_VAR)
    }
    code = "import os, conceptact; print(os.environ.get('OMP_WAIT_POLICY'), os.environ.get('OMP_NUM_THREADS'))"
    out = subprocess.run([sys.executable, "-c", code], env={**env, **extra}, capture_output=True, text=True, check=True)
    if expected == "PASSIVE 1" and (os.cpu_count() or 1) > 2:
        expected = f"PASSIVE {len(os.sched_getaffinity(0)) // 2}"
    assert out.stdout.strip() == expected


def test_an_empty_setting_counts_as_unset():
    # libgomp ignores OMP_NUM_THREADS="" and would start one spinning thread per core in every worker.
    env = {PROCESSES_VAR: "2", "OMP_NUM_THREADS": " "}
    assert configure(env, cores=2) == {"OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}


def test_the_thread_count_applies_when_torch_was_imported_first():
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", "LOCAL_WORLD_SIZE")}
    code = "import torch, conceptact; print(torch.get_num_threads())"
    out = subprocess.run(
        [sys.executable, "-c", code], env={**env, PROCESSES_VAR: "2"}, capture_output=True, text=True, check=True
    )
    assert int(out.stdout) == max(1, len(os.sched_getaffinity(0)) // 2)
