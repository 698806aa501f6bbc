"""Read-only support for LeRobot v2.0/v2.1 datasets: one parquet and one mp4 per episode, jsonl metadata.

v2.1 layout (LeRobot's LEGACY_* constants): ``meta/episodes.jsonl`` rows ``{episode_index, tasks,
length}``, ``meta/tasks.jsonl`` rows ``{task_index, task}``, data at
``data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet`` and video at
``videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4`` (the templates are read
from info.json), where ``episode_chunk = episode_index // chunks_size``. Each episode's video starts
at time 0, and its rows follow the previous episode's in the global order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conceptact.data import format as fmt
from conceptact.data.episode_index import EpisodeIndex


def load_v21(root: Path, info: dict) -> EpisodeIndex:
    episodes = fmt.read_jsonl(root / fmt.LEGACY_EPISODES_PATH)
    where = root / fmt.LEGACY_EPISODES_PATH
    for n, row in enumerate(episodes):
        absent = [k for k in ("episode_index", "length") if k not in row]
        if absent:
            raise ValueError(f"{where}: row {n + 1} lacks {absent}")
    episodes.sort(key=lambda r: int(r["episode_index"]))
    indices = [int(r["episode_index"]) for r in episodes]
    if indices != list(range(len(indices))):
        raise ValueError(f"{where}: episode indices must be 0..{len(indices) - 1} without gaps")
    lengths = np.asarray([int(r["length"]) for r in episodes], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    chunks_size = int(info.get("chunks_size", fmt.DEFAULT_CHUNK_SIZE))

    def path(template: str, ep: int, **kw) -> Path:
        return root / template.format(episode_chunk=ep // chunks_size, episode_index=ep, **kw)

    data_files = [path(info["data_path"], ep) for ep in indices]
    tasks = [(r.get("tasks") or [""])[0] for r in episodes]
    idx = EpisodeIndex(lengths, starts, tasks, data_files, episode_files=data_files)
    for key in fmt.video_keys(info["features"]):
        idx.videos[key] = [(path(info["video_path"], ep, video_key=key), 0.0) for ep in indices]
    task_rows = fmt.read_jsonl(root / fmt.LEGACY_TASKS_PATH)
    idx.all_tasks = [r["task"] for r in sorted(task_rows, key=lambda r: int(r["task_index"]))]
    return idx
