"""Write → read round trips and the on-disk facts LeRobot's loader relies on."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from conceptact.data import LeRobotDataset, LeRobotDatasetWriter
from conceptact.data.stats import load_stats

from .conftest import CAMERAS, TASKS, episode_arrays, features, image, make_dataset

LENGTHS = (6, 8, 5)


def test_states_actions_indices_identical(dataset_root):
    ds = LeRobotDataset(dataset_root)
    assert ds.num_episodes == 3 and ds.num_frames == sum(LENGTHS) and ds.fps == 10
    assert list(ds.episode_lengths) == list(LENGTHS)
    assert ds.camera_keys == list(CAMERAS)
    for ep, length in enumerate(LENGTHS):
        states, actions = episode_arrays(ep, length)
        data = ds.episode(ep)
        np.testing.assert_array_equal(data["observation.state"], states)
        np.testing.assert_array_equal(data["action"], actions)
        np.testing.assert_array_equal(data["frame_index"], np.arange(length))
        np.testing.assert_array_equal(data["episode_index"], np.full(length, ep))
        start = sum(LENGTHS[:ep])
        np.testing.assert_array_equal(data["index"], np.arange(start, start + length))
        np.testing.assert_allclose(data["timestamp"], np.arange(length) / 10, atol=1e-6)
        assert ds.episode_tasks[ep] == TASKS[ep]


def test_images_within_codec_tolerance(dataset_root):
    ds = LeRobotDataset(dataset_root)
    for ep, length in enumerate(LENGTHS):
        for c, cam in enumerate(CAMERAS):
            frames = ds.frames(ep, cam)
            assert frames.shape == (length, 24, 32, 3) and frames.dtype == np.uint8
            want = np.stack([image(ep, t, c) for t in range(length)]).astype(int)
            assert np.abs(frames.astype(int) - want).mean() < 6  # AV1 CRF 30 on a smooth image


def test_h264_option_round_trips(tmp_path):
    root = make_dataset(tmp_path / "h264", lengths=(4, 3), codec="h264")
    ds = LeRobotDataset(root)
    assert ds.features[CAMERAS[0]]["info"]["video.codec"] == "h264"
    want = np.stack([image(1, t, 0) for t in range(3)]).astype(int)
    assert np.abs(ds.frames(1, CAMERAS[0]).astype(int) - want).mean() < 6


def test_many_episodes_share_one_data_and_one_video_file(dataset_root):
    assert [p.name for p in (dataset_root / "data").rglob("*.parquet")] == ["file-000.parquet"]
    for cam in CAMERAS:
        assert [p.name for p in (dataset_root / "videos" / cam).rglob("*.mp4")] == ["file-000.mp4"]
    eps = pq.read_table(dataset_root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    bounds = np.cumsum((0,) + LENGTHS) / 10
    for ep, row in enumerate(eps):
        assert row["dataset_from_index"] == sum(LENGTHS[:ep])
        assert row["dataset_to_index"] == sum(LENGTHS[: ep + 1])
        assert row["data/chunk_index"] == 0 and row["data/file_index"] == 0
        assert row[f"videos/{CAMERAS[0]}/from_timestamp"] == pytest.approx(bounds[ep])
        assert row[f"videos/{CAMERAS[0]}/to_timestamp"] == pytest.approx(bounds[ep + 1])


def test_files_roll_over_and_are_addressed(tmp_path):
    """A tiny size limit forces one data and video file per episode; reading must follow the indices."""
    root = make_dataset(
        tmp_path / "roll",
        lengths=(3, 4, 2),
        data_files_size_in_mb=1e-6,
        video_files_size_in_mb=1e-6,
        chunks_size=2,
    )
    files = sorted(str(p.relative_to(root)) for p in (root / "data").rglob("*.parquet"))
    assert files == [
        "data/chunk-000/file-000.parquet",
        "data/chunk-000/file-001.parquet",
        "data/chunk-001/file-000.parquet",
    ]
    ds = LeRobotDataset(root)
    np.testing.assert_array_equal(ds.episode(2)["observation.state"], episode_arrays(2, 2)[0])
    loc, from_ts = ds.video_location(2, CAMERAS[1])
    assert loc == root / f"videos/{CAMERAS[1]}/chunk-001/file-000.mp4" and from_ts == 0.0
    want = np.stack([image(2, t, 1) for t in range(2)]).astype(int)
    assert np.abs(ds.frames(2, CAMERAS[1]).astype(int) - want).mean() < 6


def test_lerobot_format_facts(dataset_root):
    info = json.loads((dataset_root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    for key in (
        "robot_type",
        "total_episodes",
        "total_frames",
        "total_tasks",
        "chunks_size",
        "data_files_size_in_mb",
        "video_files_size_in_mb",
        "fps",
        "splits",
        "data_path",
        "video_path",
    ):
        assert key in info
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    assert info["splits"] == {"train": "0:3"} and info["total_tasks"] == 3
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert info["features"][key]["shape"] == [1]
    vinfo = info["features"][CAMERAS[0]]["info"]
    assert vinfo["video.codec"] == "av1" and vinfo["video.pix_fmt"] == "yuv420p" and vinfo["video.fps"] == 10
    schema = pq.read_schema(dataset_root / "data/chunk-000/file-000.parquet")
    assert str(schema.field("observation.state").type) == "fixed_size_list<element: float>[6]"
    assert str(schema.field("timestamp").type) == "float" and str(schema.field("index").type) == "int64"
    tasks = pq.read_table(dataset_root / "meta/tasks.parquet")
    assert tasks.column("task").to_pylist() == TASKS and tasks.column("task_index").to_pylist() == [0, 1, 2]
    pandas_meta = json.loads(tasks.schema.metadata[b"pandas"])
    assert pandas_meta["index_columns"] == ["task"]  # LeRobot looks tasks up with tasks.loc[task]
    eps = pq.read_schema(dataset_root / "meta/episodes/chunk-000/file-000.parquet")
    assert {
        "episode_index",
        "tasks",
        "length",
        "meta/episodes/chunk_index",
        f"videos/{CAMERAS[1]}/to_timestamp",
        "stats/action/mean",
    } <= set(eps.names)


def test_stats_match_data_and_are_recomputed_when_absent(fresh_root):
    ds = LeRobotDataset(fresh_root)
    actions = np.concatenate([episode_arrays(e, n)[1] for e, n in enumerate(LENGTHS)])
    s = ds.stats["action"]
    np.testing.assert_allclose(s["mean"], actions.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(s["std"], actions.std(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(s["min"], actions.min(0))
    assert int(s["count"][0]) == sum(LENGTHS)
    assert ds.stats[CAMERAS[0]]["mean"].shape == (3, 1, 1)
    stored = load_stats(fresh_root)
    (fresh_root / "meta/stats.json").unlink()
    again = LeRobotDataset(fresh_root).stats
    np.testing.assert_allclose(again["action"]["std"], stored["action"]["std"], rtol=1e-6)
    np.testing.assert_allclose(again[CAMERAS[0]]["mean"], stored[CAMERAS[0]]["mean"], atol=0.02)


def test_refuses_existing_dir_and_overwrites_only_when_asked(fresh_root):
    with pytest.raises(FileExistsError, match=str(fresh_root)):
        LeRobotDatasetWriter.create(fresh_root, fps=10, features=features())
    make_dataset(fresh_root, lengths=(2,), overwrite=True)
    assert LeRobotDataset(fresh_root).num_episodes == 1
    assert [p.name for p in fresh_root.parent.iterdir()] == ["sort"]  # no staging/old dirs left


def test_crash_mid_write_leaves_no_complete_dataset(tmp_path):
    root = tmp_path / "crash"
    with pytest.raises(RuntimeError):
        with LeRobotDatasetWriter.create(root, fps=10, features=features()) as w:
            states, actions = episode_arrays(0, 2)
            for t in range(2):
                w.add_frame(
                    {
                        "observation.state": states[t],
                        "action": actions[t],
                        **{cam: image(0, t, c) for c, cam in enumerate(CAMERAS)},
                    }
                )
            w.save_episode(task="x")
            raise RuntimeError("killed")
    assert not root.exists() and list(tmp_path.iterdir()) == []
    # while writing, nothing at root looks like a dataset: the staging dir is hidden and lacks info.json
    w = LeRobotDatasetWriter.create(root, fps=10, features=features(cameras=()))
    w.add_frame({"observation.state": states[0], "action": actions[0]})
    w.save_episode(task="x")
    assert not root.exists() and not (w.staging / "meta/info.json").exists()
    w.finalize()
    assert LeRobotDataset(root).num_frames == 1


def test_writer_validates_frames_and_concepts(tmp_path):
    w = LeRobotDatasetWriter.create(tmp_path / "v", fps=10, features=features(cameras=()), concept_schema=None)
    with pytest.raises(ValueError, match="missing \\['action'\\]"):
        w.add_frame({"observation.state": np.zeros(6, np.float32)})
    with pytest.raises(ValueError, match="shape \\(5,\\), expected \\(6,\\)"):
        w.add_frame({"observation.state": np.zeros(5, np.float32), "action": np.zeros(6, np.float32)})
    w.add_frame({"observation.state": np.zeros(6, np.float32), "action": np.zeros(6, np.float32)})
    with pytest.raises(ValueError, match="without concept_schema"):
        w.save_episode(task="t", concepts={"color": "red"})
    w.abort()
    assert not (tmp_path / "v").exists()


def test_reads_tasks_parquet_as_lerobot_0_4_writes_it(fresh_root):
    """LeRobot 0.4.4 stores the tasks as an unnamed pandas index: ``__index_level_0__``, large_string."""
    import pyarrow as pa

    path = fresh_root / "meta/tasks.parquet"
    table = pa.table(
        {
            "task_index": pa.array([0, 1, 2], pa.int64()),
            "__index_level_0__": pa.array(TASKS, pa.large_string()),
        }
    )
    pq.write_table(table, path)
    assert LeRobotDataset(fresh_root).tasks == TASKS


def test_video_index_is_at_the_front(dataset_root):
    head = (dataset_root / f"videos/{CAMERAS[0]}/chunk-000/file-000.mp4").read_bytes()[:64]
    assert b"moov" in head  # faststart, like LeRobot's files


def test_a_killed_writers_staging_is_removed_by_the_next_one_a_running_ones_kept(tmp_path, capsys):
    import subprocess
    import sys

    root = tmp_path / "ds"
    hold = (
        "import sys, time\n"
        "from conceptact.data import LeRobotDatasetWriter\n"
        "from tests.data.conftest import features\n"
        "w = LeRobotDatasetWriter.create(sys.argv[1], fps=10, features=features(cameras=()))\n"
        "print(w.staging, flush=True)\n"
        "time.sleep(60)\n"
    )
    procs = [subprocess.Popen([sys.executable, "-c", hold, str(root)], stdout=subprocess.PIPE, text=True) for _ in "ab"]
    try:
        killed, alive = (Path(p.stdout.readline().strip()) for p in procs)
        procs[0].kill()
        procs[0].wait()
        assert killed.is_dir() and alive.is_dir()
        make_dataset(root, lengths=(2,))
        assert not killed.exists() and alive.is_dir()  # never one whose process still runs
        assert f"removed {killed}" in capsys.readouterr().err
    finally:
        for p in procs:
            p.kill()
            p.wait()


def test_a_dataset_that_appeared_meanwhile_is_kept_and_so_is_the_new_one(tmp_path):
    root = tmp_path / "ds"
    w = LeRobotDatasetWriter.create(root, fps=10, features=features(cameras=()))
    w.add_frame({"observation.state": np.zeros(6, np.float32), "action": np.zeros(6, np.float32)})
    w.save_episode(task="x")
    make_dataset(root, lengths=(3,))  # another writer finished first
    with pytest.raises(FileExistsError, match="kept in") as err:
        w.finalize()
    kept = Path(str(err.value).rsplit("kept in ", 1)[1])
    assert not kept.name.startswith(".") and LeRobotDataset(kept).num_frames == 1
    assert LeRobotDataset(root).num_frames == 3
