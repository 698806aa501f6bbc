"""The team load test (benchmarks/bench_annotator_load.py) at a small count: no lost write, no refusal of a
save whose episode nobody else touched, exactly one winner per race round."""

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_annotator_load.py"


def test_many_annotators_lose_nothing_and_block_nobody_but_a_rival_on_the_same_episode():
    cmd = [sys.executable, str(BENCH), "--clients", "4", "--saves", "6", "--racing-pairs", "1", "--rounds", "4"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "on an episode nobody else touched 0" in done.stdout
    assert "racing on one episode 4 (expected 4)" in done.stdout and "lost writes 0" in done.stdout
