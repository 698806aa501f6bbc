"""Read LeRobot datasets (v3.0, and v2.1 through :mod:`conceptact.data.legacy`) without the lerobot package.

``LeRobotDataset(root)`` loads all metadata and the (small) numeric columns into numpy at once and
checks them against each other, so a broken dataset fails at open time with one message naming the
file, not later inside a DataLoader worker. Video frames are decoded lazily per episode through a
:class:`FrameCache`.

v3.0 addressing (LeRobot ``dataset_metadata.py``): ``meta/episodes`` rows give each episode's
``dataset_from_index``/``dataset_to_index`` into the concatenation of all data files in (chunk, file)
order, and per camera ``videos/<key>/{chunk_index,file_index,from_timestamp,to_timestamp}``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from conceptact.constants import EPISODE_INDEX
from conceptact.data import format as fmt
from conceptact.data.concepts_io import ConceptAnnotations
from conceptact.data.episode_index import EpisodeIndex
from conceptact.data.frame_cache import FrameCache
from conceptact.data.stats import Stats, aggregate, array_stats, image_stats, load_stats
from conceptact.data.video import VideoError, decode_window, probe_video


def _load_v30(root: Path, info: dict) -> EpisodeIndex:
    ep_dir = root / fmt.EPISODES_DIR
    files = sorted(ep_dir.glob("chunk-*/file-*.parquet"))
    if not files:
        raise FileNotFoundError(f"{ep_dir}: no episode metadata (expected chunk-XXX/file-XXX.parquet)")
    tables = [fmt.read_parquet(f) for f in files]
    cols = {
        "episode_index",
        "tasks",
        "length",
        "dataset_from_index",
        "dataset_to_index",
        "data/chunk_index",
        "data/file_index",
    }
    for f, t in zip(files, tables, strict=True):
        absent = sorted(cols - set(t.column_names))
        if absent:
            raise ValueError(f"{f}: missing column(s) {absent}")
    keep = sorted(cols | {c for c in tables[0].column_names if c.startswith("videos/")})
    try:
        table = pa.concat_tables(
            [t.select([c for c in keep if c in t.column_names]) for t in tables], promote_options="default"
        )
    except pa.ArrowException as err:
        raise ValueError(f"{ep_dir}: episode metadata files disagree in their columns: {err}") from None
    meta = {c: table.column(c).to_pylist() for c in table.column_names}
    order = np.argsort(meta["episode_index"])
    meta = {c: [v[i] for i in order] for c, v in meta.items()}
    n = len(order)
    if meta["episode_index"] != list(range(n)):
        raise ValueError(f"{ep_dir}: episode indices must be 0..{n - 1} without gaps")
    lengths = np.asarray(meta["length"], dtype=np.int64)
    starts = np.asarray(meta["dataset_from_index"], dtype=np.int64)
    ends = np.asarray(meta["dataset_to_index"], dtype=np.int64)
    bad = np.nonzero(ends - starts != lengths)[0]
    if len(bad):
        raise ValueError(
            f"{ep_dir}: episode {int(bad[0])} has length {lengths[bad[0]]} but index range "
            f"{starts[bad[0]]}..{ends[bad[0]]}"
        )
    pairs = sorted({(int(c), int(f)) for c, f in zip(meta["data/chunk_index"], meta["data/file_index"], strict=True)})
    data_files = [root / info["data_path"].format(chunk_index=c, file_index=f) for c, f in pairs]
    idx = EpisodeIndex(lengths, starts, [t[0] if t else "" for t in meta["tasks"]], data_files)
    idx.episode_files = [
        root / info["data_path"].format(chunk_index=int(c), file_index=int(f))
        for c, f in zip(meta["data/chunk_index"], meta["data/file_index"], strict=True)
    ]
    for key in fmt.video_keys(info["features"]):
        need = [f"videos/{key}/{p}" for p in ("chunk_index", "file_index", "from_timestamp")]
        if any(c not in meta for c in need):
            raise ValueError(
                f"{files[0]}: camera {key!r} is declared in {fmt.INFO_PATH} but is absent from "
                f"the videos (no columns {need})"
            )
        idx.videos[key] = [
            (
                root / info["video_path"].format(video_key=key, chunk_index=int(c), file_index=int(f)),
                float(ts),
            )
            for c, f, ts in zip(*(meta[c] for c in need), strict=True)
        ]
    tasks_path = root / fmt.TASKS_PATH
    tasks = fmt.read_parquet(tasks_path)
    if "task_index" not in tasks.column_names:
        raise ValueError(f"{tasks_path}: missing column 'task_index'")
    text_cols = [
        c
        for c in tasks.column_names  # "task" (named index) or "__index_level_0__" (LeRobot 0.4.4)
        if c != "task_index"
        and (pa.types.is_string(tasks.schema.field(c).type) or pa.types.is_large_string(tasks.schema.field(c).type))
    ]
    if not text_cols:
        raise ValueError(f"{tasks_path}: no task string column (expected 'task')")
    by_index = dict(zip(tasks.column("task_index").to_pylist(), tasks.column(text_cols[0]).to_pylist(), strict=True))
    idx.all_tasks = [by_index[i] for i in sorted(by_index)]
    return idx


class LeRobotDataset:
    """A LeRobot dataset on disk (v3.0 or v2.1): metadata, numeric columns, lazily decoded camera frames."""

    def __init__(self, root: str | Path, cache_dir: str | Path | None = None, check_videos: bool = True):
        self.root = Path(root)
        if not self.root.is_dir():
            raise FileNotFoundError(f"{self.root}: dataset directory not found")
        self.info = fmt.load_info(self.root)
        self.version = str(self.info["codebase_version"])
        self.fps = int(self.info["fps"])
        self.features: dict[str, dict] = self.info["features"]
        self.camera_keys = [k for k, ft in self.features.items() if ft["dtype"] in fmt.VISUAL_DTYPES]
        unsupported = [k for k in self.camera_keys if self.features[k]["dtype"] != "video"]
        if unsupported:
            raise ValueError(
                f"{self.root / fmt.INFO_PATH}: image features {unsupported} (dtype 'image') are "
                "not supported; only 'video' cameras"
            )
        if self.version == fmt.CODEBASE_VERSION:
            self._index = _load_v30(self.root, self.info)
        else:
            from conceptact.data.legacy import load_v21

            self._index = load_v21(self.root, self.info)
        self.num_episodes = len(self._index.lengths)
        self.episode_lengths = self._index.lengths
        self.episode_starts = self._index.starts
        self.episode_tasks = self._index.tasks
        self.tasks = self._index.all_tasks
        self._check_counts()
        self.data = self._load_data()
        self.num_frames = int(self.episode_lengths.sum())
        self.cache = FrameCache(cache_dir)
        if check_videos:
            self._check_videos()
        self.concepts = ConceptAnnotations.load(self.root, num_episodes=self.num_episodes)
        self._stats: Stats | None = None

    # --- loading and checks -----------------------------------------------------------------------
    def _check_counts(self) -> None:
        path = self.root / fmt.INFO_PATH
        if self.num_episodes != int(self.info["total_episodes"]):
            raise ValueError(
                f"{path}: total_episodes={self.info['total_episodes']} but the episode metadata "
                f"lists {self.num_episodes}"
            )
        if int(self._index.lengths.sum()) != int(self.info["total_frames"]):
            raise ValueError(
                f"{path}: total_frames={self.info['total_frames']} but episode lengths sum to "
                f"{int(self._index.lengths.sum())}"
            )

    def _load_data(self) -> dict[str, np.ndarray]:
        keys = fmt.numeric_keys(self.features)
        parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
        expected_rows: dict[Path, int] = {}
        for ep, path in enumerate(self._index.episode_files):
            expected_rows[path] = expected_rows.get(path, 0) + int(self.episode_lengths[ep])
        for path in self._index.data_files:
            table = fmt.read_parquet(path)
            absent = [k for k in keys if k not in table.column_names]
            if absent:
                raise ValueError(f"{path}: missing column(s) {absent} declared in {fmt.INFO_PATH}")
            if table.num_rows != expected_rows.get(path, 0):
                raise ValueError(
                    f"{path}: holds {table.num_rows} frames but the episode metadata assigns it "
                    f"{expected_rows.get(path, 0)}; frame counts disagree"
                )
            for k in keys:
                parts[k].append(fmt.column_to_numpy(table.column(k), self.features[k], f"{path} column {k!r}"))
        data = {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in parts.items()}
        rows = len(data[EPISODE_INDEX]) if EPISODE_INDEX in data else 0
        expected = int(self.episode_lengths.sum())
        if rows != expected:
            where = self._index.data_files[0].parent if self._index.data_files else self.root / "data"
            raise ValueError(f"{where}: data files hold {rows} frames but the episode metadata says {expected}")
        if EPISODE_INDEX in data:
            for ep in range(self.num_episodes):
                s, n = int(self.episode_starts[ep]), int(self.episode_lengths[ep])
                if not np.all(data[EPISODE_INDEX][s : s + n] == ep):
                    raise ValueError(
                        f"{self.data_file(ep)}: rows {s}..{s + n} should hold episode {ep} "
                        "but the episode_index column disagrees"
                    )
        return data

    def _check_videos(self) -> None:
        """Every video file exists, opens, and holds at least the frames the episodes point into."""
        for _key, locs in self._index.videos.items():
            need: dict[Path, int] = {}
            for ep, (path, from_ts) in enumerate(locs):
                end = int(round(from_ts * self.fps)) + int(self.episode_lengths[ep])
                need[path] = max(need.get(path, 0), end)
            for path, frames in need.items():
                have = probe_video(path)["frames"]
                if have and have < frames:
                    raise VideoError(
                        f"{path}: has {have} frames but the parquet data needs {frames}; frame counts disagree"
                    )
                # The header (moov, at the front) survives truncation; decoding the last needed frame
                # proves the packets behind it are there too. One seek, at most a GOP (2 frames).
                try:
                    decode_window(path, (frames - 1) / self.fps, 1, self.fps)
                except VideoError:
                    raise VideoError(
                        f"{path}: truncated or corrupt: cannot decode its last needed frame ({frames - 1})"
                    ) from None

    # --- access -----------------------------------------------------------------------------------
    def _check_episode(self, ep: int) -> int:
        if not 0 <= int(ep) < self.num_episodes:
            raise IndexError(f"episode {ep} does not exist in {self.root} (0..{self.num_episodes - 1})")
        return int(ep)

    def data_file(self, ep: int) -> Path:
        return self._index.episode_files[self._check_episode(ep)]

    def episode(self, ep: int) -> dict[str, np.ndarray]:
        """Numeric columns of one episode, e.g. ``{"observation.state": (T, S), "action": (T, A), ...}``."""
        ep = self._check_episode(ep)
        s, n = int(self.episode_starts[ep]), int(self.episode_lengths[ep])
        return {k: v[s : s + n] for k, v in self.data.items()}

    def video_location(self, ep: int, key: str) -> tuple[Path, float]:
        ep = self._check_episode(ep)
        if key not in self._index.videos:
            raise KeyError(f"camera {key!r} is not in {self.root}; cameras: {self.camera_keys}")
        return self._index.videos[key][ep]

    def frames(self, ep: int, key: str, size: tuple[int, int] | None = None) -> np.ndarray:
        """Camera ``key``, episode ``ep`` → ``(T, H, W, 3)`` uint8; decoded once, then cached."""
        path, from_ts = self.video_location(ep, key)
        n = int(self.episode_lengths[ep])
        return self.cache.get(path, from_ts, n, size, lambda: decode_window(path, from_ts, n, self.fps))

    def preload(self, episodes: list[int] | None = None, size: tuple[int, int] | None = None) -> None:
        """Decode the given (default: all) episodes now, e.g. before forking DataLoader workers."""
        for ep in range(self.num_episodes) if episodes is None else episodes:
            for key in self.camera_keys:
                self.frames(ep, key, size)

    # --- statistics -------------------------------------------------------------------------------
    @property
    def stats(self) -> Stats:
        """``meta/stats.json`` if present, else recomputed from the data (and decoded frames)."""
        if self._stats is None:
            stats = load_stats(self.root)
            missing = [
                k for k in list(fmt.numeric_keys(self.features)) + self.camera_keys if stats is None or k not in stats
            ]
            if missing:
                stats = {**(stats or {}), **self.compute_stats(missing)}
            self._stats = stats
        return self._stats

    def compute_stats(self, keys: list[str] | None = None) -> Stats:
        keys = keys if keys is not None else fmt.numeric_keys(self.features) + self.camera_keys
        out: Stats = {k: array_stats(self.data[k]) for k in keys if k in self.data}
        for key in (k for k in keys if k in self.camera_keys):
            out[key] = aggregate([{key: image_stats(self.frames(ep, key))} for ep in range(self.num_episodes)])[key]
        return out

    def __repr__(self) -> str:
        return (
            f"LeRobotDataset({str(self.root)!r}, version={self.version}, episodes={self.num_episodes}, "
            f"frames={self.num_frames}, fps={self.fps}, cameras={self.camera_keys})"
        )
