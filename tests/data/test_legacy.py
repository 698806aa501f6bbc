"""Reading a LeRobot v2.1 dataset (per-episode files, jsonl metadata) built here by hand."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from conceptact.data import EpisodeFrameDataset, LeRobotDataset
from conceptact.data.video import VideoFileWriter

from .conftest import CAMERAS, H, W, episode_arrays, features, image

LENGTHS = (5, 7)
TASKS = ["stack the cubes", "sort the cylinder"]


def write_v21(root: Path) -> Path:
    """The v2.1 layout: data/chunk-000/episode_000000.parquet, videos/chunk-000/<key>/episode_000000.mp4."""
    feats = features()
    for cam in CAMERAS:
        feats[cam]["info"] = {
            "video.fps": 10.0,
            "video.height": H,
            "video.width": W,
            "video.codec": "h264",
            "video.pix_fmt": "yuv420p",
            "has_audio": False,
        }
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        feats[key] = {"dtype": "float32" if key == "timestamp" else "int64", "shape": [1], "names": None}
    info = {
        "codebase_version": "v2.1",
        "robot_type": "so100",
        "total_episodes": 2,
        "total_frames": sum(LENGTHS),
        "total_tasks": 2,
        "total_videos": 4,
        "total_chunks": 1,
        "chunks_size": 1000,
        "fps": 10,
        "splits": {"train": "0:2"},
        "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
        "video_path": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
        "features": feats,
    }
    (root / "meta").mkdir(parents=True)
    (root / "meta/info.json").write_text(json.dumps(info))
    (root / "meta/episodes.jsonl").write_text(
        "".join(
            json.dumps({"episode_index": e, "tasks": [TASKS[e]], "length": n}) + "\n" for e, n in enumerate(LENGTHS)
        )
    )
    (root / "meta/tasks.jsonl").write_text(
        "".join(json.dumps({"task_index": i, "task": t}) + "\n" for i, t in enumerate(TASKS))
    )
    start = 0
    for ep, n in enumerate(LENGTHS):
        states, actions = episode_arrays(ep, n)
        table = pa.table(
            {  # variable-length lists, as older HF `datasets` wrote them
                "observation.state": pa.array(states.tolist(), pa.list_(pa.float32())),
                "action": pa.array(actions.tolist(), pa.list_(pa.float32())),
                "timestamp": pa.array(np.arange(n) / 10, pa.float32()),
                "frame_index": pa.array(range(n), pa.int64()),
                "episode_index": pa.array([ep] * n, pa.int64()),
                "index": pa.array(range(start, start + n), pa.int64()),
                "task_index": pa.array([ep] * n, pa.int64()),
            }
        )
        path = root / f"data/chunk-000/episode_{ep:06d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)
        for c, cam in enumerate(CAMERAS):
            v = VideoFileWriter(root / f"videos/chunk-000/{cam}/episode_{ep:06d}.mp4", 10, H, W, "h264")
            v.append(np.stack([image(ep, t, c) for t in range(n)]))
            v.close()
        start += n
    return root


@pytest.fixture(scope="module")
def v21_root(tmp_path_factory) -> Path:
    return write_v21(tmp_path_factory.mktemp("v21") / "legacy")


def test_reads_v21_metadata_data_and_frames(v21_root):
    ds = LeRobotDataset(v21_root)
    assert ds.version == "v2.1" and ds.num_episodes == 2 and ds.num_frames == 12
    assert ds.episode_tasks == TASKS and ds.tasks == TASKS
    np.testing.assert_array_equal(ds.episode(1)["action"], episode_arrays(1, 7)[1])
    np.testing.assert_array_equal(ds.episode(1)["index"], np.arange(5, 12))
    want = np.stack([image(1, t, 1) for t in range(7)]).astype(int)
    assert np.abs(ds.frames(1, CAMERAS[1]).astype(int) - want).mean() < 6


def test_v21_without_stats_json_recomputes_stats(v21_root):
    ds = LeRobotDataset(v21_root)
    assert not (v21_root / "meta/stats.json").exists()
    states = np.concatenate([episode_arrays(e, n)[0] for e, n in enumerate(LENGTHS)])
    np.testing.assert_allclose(ds.stats["observation.state"]["mean"], states.mean(0), rtol=1e-5, atol=1e-6)
    assert ds.stats[CAMERAS[0]]["std"].shape == (3, 1, 1)


def test_v21_feeds_the_training_dataset(v21_root):
    sample = EpisodeFrameDataset(LeRobotDataset(v21_root), chunk_size=4)[4]  # last frame of episode 0
    assert sample["action_is_pad"].tolist() == [False, True, True, True]
    assert sample["task"] == TASKS[0] and "concepts" not in sample
