"""The two distributions as a release ships them: built as wheels, installed where no source tree is on the
path, with their licence and the package data the commands need."""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "plugins" / "lerobot_policy_conceptact"
SKIP = shutil.ignore_patterns(".git", ".venv*", "outputs", "build", "*.egg-info", "__pycache__", "runs", "demo_output")

ANNOTATION_PAGE = """
import sys
from starlette.testclient import TestClient
from conceptact.annotator.app import create_app
from conceptact.annotator.store import AnnotationStore
client = TestClient(create_app(AnnotationStore.open(sys.argv[1], None)), base_url="http://127.0.0.1")
page = client.get("/")
assert page.status_code == 200 and "<html" in page.text.lower(), page.status_code
for asset in ("static/annotator.js", "static/annotator.css"):
    assert client.get("/" + asset).status_code == 200, asset
print("page ok")
"""


def build_wheel(project: Path, out: Path) -> tuple[Path, str]:
    """The wheel of a copy of ``project`` (the tree stays clean) and what the build printed."""
    src = out / "src" / project.name
    shutil.copytree(project, src, ignore=SKIP)
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--ignore-requires-python"]
        + ["-w", str(out), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    (wheel,) = out.glob(f"{project.name.replace('-', '_')}-*.whl") if project is PLUGIN else out.glob("conceptact-*")
    return wheel, done.stdout + done.stderr


@pytest.mark.slow
def test_the_wheels_carry_their_licence_and_run_without_the_source_tree(tmp_path):
    wheels = tmp_path / "wheels"
    built = {name: build_wheel(project, wheels) for name, project in (("conceptact", ROOT), ("plugin", PLUGIN))}
    for name, (wheel, log) in built.items():
        assert "deprecated" not in log, log  # e.g. setuptools' warning on a TOML-table licence
        with zipfile.ZipFile(wheel) as z:
            names = z.namelist()
            (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
            assert "License-Expression: Apache-2.0" in z.read(metadata).decode(), name
            assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), name

    # a venv of its own; its dependencies (torch, mujoco, ...) from this one, but not this one's editable hook
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    purelib = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    (Path(purelib) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    wheel = built["conceptact"][0]
    subprocess.run(
        [python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True, timeout=300
    )

    def run(*args: str) -> str:
        done = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
        return done.stdout

    where = run(str(python), "-c", "import conceptact; print(conceptact.__file__)")
    assert where.startswith(purelib) and str(ROOT / "src") not in where
    conceptact = str(venv / "bin" / "conceptact")
    assert "50 configurations" in run(conceptact, "tasks", "show", "sorting")
    parse = "from conceptact.experiments.sweep.config import load_sweep; print(len(load_sweep('paper').cells()))"
    cells = run(str(python), "-c", parse)
    assert int(cells) > 0
    dataset = tmp_path / "one"
    run(conceptact, "collect", "--task", "sorting", "--configs", "cube-green-1", "--out", str(dataset),
        "--image-size", "48", "64", "--video-codec", "h264", "--no-progress")  # fmt: skip
    assert "page ok" in run(str(python), "-c", ANNOTATION_PAGE, str(dataset))
