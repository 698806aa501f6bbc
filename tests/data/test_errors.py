"""Every broken-dataset case gives one clear error naming the file (and CLI: one line, exit code 2)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from conceptact.cli.main import main
from conceptact.data import EpisodeFrameDataset, LeRobotDataset
from conceptact.data.video import VideoFileWriter

from .conftest import CAMERAS, H, W, image

DATA = "data/chunk-000/file-000.parquet"
SCENE = f"videos/{CAMERAS[0]}/chunk-000/file-000.mp4"


def truncate(path, keep=0.5):
    raw = path.read_bytes()
    path.write_bytes(raw[: int(len(raw) * keep)])


def test_missing_parquet(fresh_root):
    (fresh_root / DATA).unlink()
    with pytest.raises(FileNotFoundError, match=f"{fresh_root / DATA}: parquet file not found"):
        LeRobotDataset(fresh_root)


def test_truncated_parquet(fresh_root):
    truncate(fresh_root / DATA)
    with pytest.raises(ValueError, match=f"{fresh_root / DATA}: cannot read parquet \\(truncated"):
        LeRobotDataset(fresh_root)


def test_truncated_episode_metadata(fresh_root):
    path = fresh_root / "meta/episodes/chunk-000/file-000.parquet"
    truncate(path, 0.3)
    with pytest.raises(ValueError, match=str(path)):
        LeRobotDataset(fresh_root)


def test_missing_mp4(fresh_root):
    (fresh_root / SCENE).unlink()
    with pytest.raises(FileNotFoundError, match=f"{fresh_root / SCENE}: video file not found"):
        LeRobotDataset(fresh_root)


@pytest.mark.parametrize("keep", [0.5, 0.01])  # packets cut off / header cut off
def test_truncated_mp4(fresh_root, keep):
    truncate(fresh_root / SCENE, keep)
    with pytest.raises(ValueError, match=f"{fresh_root / SCENE}: .*truncated"):
        LeRobotDataset(fresh_root)


def test_info_json_missing_fields(fresh_root):
    path = fresh_root / "meta/info.json"
    info = json.loads(path.read_text())
    del info["fps"], info["features"]
    path.write_text(json.dumps(info))
    with pytest.raises(ValueError, match=f"{path}: missing field\\(s\\) \\['fps', 'features'\\]"):
        LeRobotDataset(fresh_root)


def test_info_json_absent(tmp_path):
    (tmp_path / "meta").mkdir()
    with pytest.raises(FileNotFoundError, match="info.json: not found"):
        LeRobotDataset(tmp_path)


def test_video_shorter_than_parquet(fresh_root):
    path = fresh_root / SCENE
    v = VideoFileWriter(path, 10, H, W)  # 2 frames fewer than the 19 the data holds
    v.append(np.stack([image(0, t, 0) for t in range(17)]))
    v.close()
    with pytest.raises(ValueError, match=f"{path}: has 17 frames but the parquet data needs 19; frame counts"):
        LeRobotDataset(fresh_root)


def test_parquet_rows_disagree_with_episode_metadata(fresh_root):
    path = fresh_root / DATA
    table = pq.read_table(path)
    pq.write_table(table.slice(0, table.num_rows - 1), path)
    with pytest.raises(ValueError, match=f"{path}: holds 18 frames but the episode metadata assigns it 19"):
        LeRobotDataset(fresh_root)


def test_camera_key_absent_from_videos(fresh_root):
    path = fresh_root / "meta/info.json"
    info = json.loads(path.read_text())
    info["features"]["observation.images.top"] = dict(info["features"][CAMERAS[0]])
    path.write_text(json.dumps(info))
    with pytest.raises(
        ValueError,
        match="camera 'observation.images.top' is declared in meta/info.json but is absent from the videos",
    ):
        LeRobotDataset(fresh_root)


def test_nonexistent_episode(dataset_root):
    ds = LeRobotDataset(dataset_root)
    with pytest.raises(IndexError, match="episode 7 does not exist"):
        ds.episode(7)
    with pytest.raises(ValueError, match=r"episodes \[7\] do not exist"):
        EpisodeFrameDataset(ds, chunk_size=2, episodes=[[0, 7]])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--file", "{csv}"], "concept 'color': unknown value 'purple'"),
        (["--file", "{badclass}"], "unknown concept class(es) ['size']"),
        (["--file", "{badep}"], "episode 9 does not exist (dataset has episodes 0..2)"),
        (
            ["--template", "Pick up the {{color}} {{shape}}", "--class", "color=red,green"],
            "would orphan existing annotations: episode 2: color='blue'",
        ),
    ],
)
def test_annotation_errors_leave_disk_unchanged(fresh_root, tmp_path, capsys, args, message):
    files = {
        "csv": "episode_index,shape,color\n0,cube,purple\n",
        "badclass": "episode_index,size\n0,big\n",
        "badep": "episode_index,shape\n9,cube\n",
    }
    paths = {}
    for name, text in files.items():
        paths[name] = tmp_path / f"{name}.csv"
        paths[name].write_text(text)
    concepts = fresh_root / "meta/concepts.json"
    # episode 2 becomes blue first, so that shrinking the colour class orphans it
    assert main(["annotate", str(fresh_root), "--template", "Pick up the {color} {shape}"]) == 0
    before = concepts.read_bytes()
    capsys.readouterr()
    rc = main(["annotate", str(fresh_root), *[a.format(**paths) for a in args]])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert concepts.read_bytes() == before


def test_cli_reports_broken_dataset_in_one_line(fresh_root, capsys):
    truncate(fresh_root / DATA)
    assert main(["concepts", "show", str(fresh_root)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(fresh_root / DATA) in err and "Traceback" not in err
