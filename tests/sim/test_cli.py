"""CLI smoke runs with tiny budgets: tasks show, collect (read back by the data layer), render."""

import json

import numpy as np
import pytest

from conceptact.cli.main import main
from conceptact.constants import ACTION, OBS_STATE
from tests.processes import HAS_PROC, alive, children, command_line


def test_tasks_show_json(capsys):
    assert main(["tasks", "show", "sorting", "--rule", "prose", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["task"] == "sorting" and len(out["configurations"]) == 50
    first = out["configurations"][0]
    assert set(first) >= {"id", "split", "objects", "target", "concepts"}
    assert set(first["objects"][0]) == {"shape", "color", "location"}
    assert main(["tasks", "show", "ordering", "--split", "eval"]) == 0
    text = capsys.readouterr().out
    assert "18 configurations" in text and "s00-123" in text


def test_collect_writes_a_dataset_with_concepts(tmp_path, capsys):
    from conceptact.data import LeRobotDataset

    out = tmp_path / "sorting_eval"
    args = [
        "collect",
        "--task",
        "sorting",
        "--split",
        "eval",
        "--configs",
        "cube-red-2",
        "rectangle-yellow-5",
        "--episodes-per-config",
        "1",
        "--out",
        str(out),
        "--image-size",
        "48",
        "64",
        "--video-codec",
        "h264",
        "--no-progress",
    ]
    assert main(args) == 0
    ds = LeRobotDataset(out)
    assert ds.num_episodes == 2
    assert ds.concepts.schema.names == ["shape", "color", "location", "target"]
    assert ds.concepts.get(0) == {"shape": "cube", "color": "red", "location": "2", "target": "A"}
    assert ds.concepts.get(1) == {"shape": "rectangle", "color": "yellow", "location": "5", "target": "B"}
    assert ds.episode_tasks[0] == "Pick up the red cube at location 2 and place it in area A"
    ep = ds.episode(0)
    assert ep[OBS_STATE].shape[1] == 6 and ep[ACTION].shape == ep[OBS_STATE].shape
    assert 100 < len(ep[ACTION]) <= 200
    # the recorded action at t is the target the state then moves towards
    assert np.abs(ep[ACTION][1:-1, 0] - ep[OBS_STATE][2:, 0]).mean() < np.abs(ep[ACTION][1:-1, 0]).mean()
    assert ds.frames(0, "observation.images.wrist").shape[1:] == (48, 64, 3)
    capsys.readouterr()
    assert main(args) == 2  # refuses to overwrite
    assert "--overwrite" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", [".png", ".mp4"])
def test_render(tmp_path, suffix):
    out = tmp_path / f"pic{suffix}"
    args = ["render", "--task", "sorting", "--config", "cube-green-1", "--out", str(out), "--size", "96", "128"]
    assert main(args + (["--step", "40"] if suffix == ".png" else [])) == 0
    assert out.stat().st_size > 1000
    if suffix == ".png":
        from PIL import Image

        assert Image.open(out).size == (128, 96 + 48)  # front view above scene | wrist


def test_two_collection_workers_write_the_dataset_one_process_writes(tmp_path, capsys):
    """Workers run the demonstrator, the parent writes in order: same frames, tasks and concepts, any split."""
    from conceptact.data import LeRobotDataset

    base = ["collect", "--task", "sorting", "--split", "eval", "--configs", "cube-red-2", "rectangle-yellow-5"]
    base += ["--episodes-per-config", "2", "--image-size", "48", "64", "--video-codec", "h264", "--no-progress"]
    for workers in (1, 2):
        assert main([*base, "--out", str(tmp_path / f"w{workers}"), "--workers", str(workers)]) == 0
    one, two = LeRobotDataset(tmp_path / "w1"), LeRobotDataset(tmp_path / "w2")
    assert one.num_episodes == two.num_episodes == 4
    assert one.episode_tasks == two.episode_tasks
    assert [one.concepts.get(e) for e in range(4)] == [two.concepts.get(e) for e in range(4)]
    for e in range(4):
        a, b = one.episode(e), two.episode(e)
        np.testing.assert_array_equal(a[ACTION], b[ACTION])
        np.testing.assert_array_equal(a[OBS_STATE], b[OBS_STATE])
        # The same scenes, rendered in other processes: equal but for rounding at a few edge pixels (seen
        # under load: 0.8 % of the pixels, by up to 37 levels); a different scene differs almost everywhere.
        f1 = one.frames(e, "observation.images.scene").astype(np.int16)
        f2 = two.frames(e, "observation.images.scene").astype(np.int16)
        assert f1.shape == f2.shape
        assert np.mean(f1 != f2) < 0.02 and np.abs(f1 - f2).mean() < 0.5
    # the two demonstrations of one configuration are different draws
    assert not np.array_equal(one.episode(0)[ACTION][:50], one.episode(1)[ACTION][:50])
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "w0"), "--workers", "0"]) == 2
    assert "workers=0" in capsys.readouterr().err


def test_every_attempt_of_every_job_draws_its_own_streams():
    from conceptact.sim.collect import MAX_ATTEMPTS, attempt_seeds

    jobs = 7
    seen = [attempt_seeds(3, j, jobs, a) for j in range(jobs) for a in range(MAX_ATTEMPTS)]
    assert len({tuple(rng) for rng, _ in seen}) == len({reset for _, reset in seen}) == jobs * MAX_ATTEMPTS
    # a job's first attempt does not depend on how many jobs there are (datasets extend, they do not reshuffle)
    assert attempt_seeds(3, 2, 5, 0) == attempt_seeds(3, 2, 50, 0) == ([3, 2], 3 * 1_000_003 + 2)


@pytest.mark.skipif(not HAS_PROC, reason="reads process states from /proc")
def test_a_terminated_collection_stops_its_workers_and_leaves_nothing_half_written(tmp_path):
    """SIGTERM (a scheduler, a session ending) runs the same clean-up as an error: no orphan, no staging."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "data"
    cmd = [sys.executable, "-m", "conceptact.cli.main", "collect", "--task", "sorting", "--split", "eval"]
    cmd += ["--episodes-per-config", "20", "--image-size", "48", "64", "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen([*cmd, "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 180
        while len(workers := [c for c in children(proc.pid) if "spawn_main" in command_line(c)]) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the collection workers never started"
            time.sleep(0.2)
        time.sleep(2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 128 + signal.SIGTERM
        assert [w for w in workers if alive(w)] == []
        assert not out.exists()
        assert list(tmp_path.iterdir()) == []  # the writer's staging folder went with it
    finally:
        proc.kill()
