"""Encoding a dataset's video must not leave the process at a real-time priority (SVT-AV1 sets one as root)."""

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_getscheduler"), reason="Linux scheduling calls")

# Run in a child: a process left at SCHED_FIFO 99 would starve the rest of the test run.
WRITE = """
import os, pathlib, sys, tempfile
import numpy as np
from conceptact.data.video import VideoFileWriter

def policies():
    return sorted({os.sched_getscheduler(int(t)) for t in os.listdir("/proc/self/task")})

writer = VideoFileWriter(pathlib.Path(tempfile.mkdtemp()) / "cam.mp4", 30, 64, 64, codec=sys.argv[1])
writer.append(np.zeros((4, 64, 64, 3), np.uint8))
during = policies()
writer.close()
print(during, policies())
"""

DEMOTE = """
import os, threading
from conceptact.data.video import _demote_realtime_threads

os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
started = threading.Event()
stop = threading.Event()
worker = threading.Thread(target=lambda: (started.set(), stop.wait()))  # inherits SCHED_FIFO
worker.start()
started.wait()
before = os.sched_getscheduler(worker.native_id)
_demote_realtime_threads((os.SCHED_OTHER, 0))
print(before, os.sched_getscheduler(0), os.sched_getscheduler(worker.native_id), os.getpriority(os.PRIO_PROCESS, 0))
stop.set()
"""


def _child(code: str, *args: str) -> str:
    run = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    return run.stdout.strip()


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_writing_a_video_leaves_every_thread_at_its_normal_policy(codec):
    # As root, libsvtav1 switched the encoding thread and its own threads to SCHED_FIFO 99 (without the fix
    # this printed "[0, 1] [0, 1]"); without privileges it cannot, and the assertion holds either way.
    normal = str(sorted({os.sched_getscheduler(0)}))
    assert _child(WRITE, codec) == f"{normal} {normal}"


def test_real_time_threads_go_back_to_the_normal_policy_and_keep_their_nice():
    probe = subprocess.run(
        [sys.executable, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"]
    )
    if probe.returncode:
        pytest.skip("this user may not set a real-time policy (the encoder could not either)")
    niceness = os.getpriority(os.PRIO_PROCESS, 0)
    before, main, worker, nice = (int(v) for v in _child(DEMOTE).split())
    assert before == os.SCHED_FIFO  # the thread did inherit the real-time policy
    assert (main, worker) == (os.SCHED_OTHER, os.SCHED_OTHER)
    assert nice == niceness
