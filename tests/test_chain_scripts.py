"""The long-run chain scripts (benchmarks/*.sh) parse, and take their set-up from the one shared file."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
CHAINS = ["concept_screen.sh", "draws_levers.sh", "interventions_ordering.sh"]


@pytest.mark.parametrize("name", CHAINS)
def test_chain_parses_and_sources_the_shared_setup(name):
    script = BENCH / name
    subprocess.run(["bash", "-n", str(script)], check=True)
    assert 'source "$(dirname "${BASH_SOURCE[0]}")/chain_env.sh"' in script.read_text()


def test_shared_setup_points_python_at_the_snapshot(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHON", "MUJOCO_GL")}
    env["SNAP"] = "../snapX"
    out = subprocess.run(
        ["bash", "-c", f'set -euo pipefail; source "{BENCH / "chain_env.sh"}"; echo "$PY|$PYTHONPATH|$MUJOCO_GL"'],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert out == ".venv/bin/python|../snapX/src|egl"
