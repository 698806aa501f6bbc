"""Write LeRobot v3.0 datasets: frames → many-episode parquet and mp4 files plus metadata.

Usage::

    w = LeRobotDatasetWriter.create(root, fps=30, features=features, concept_schema=schema)
    for episode in demos:
        for frame in episode:
            w.add_frame(frame)
        w.save_episode(task="Pick up the red cube ...", concepts={"shape": "cube", "color": "red"})
    w.finalize()

Crash safety: everything is written into a hidden staging directory beside ``root`` and renamed onto
``root`` only by :meth:`finalize`, after all metadata exists. A killed process therefore leaves no
directory that looks like a complete dataset, and an existing dataset is replaced (with
``overwrite=True``) only at that final rename. The staging directory is named after the writing process
(``.NAME.writing-PID-*``); the next writer of the same dataset removes those of processes no longer running.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
import uuid
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from conceptact.concepts import ConceptSchema
from conceptact.constants import EPISODE_INDEX, FRAME_INDEX, INDEX, TASK, TASK_INDEX, TIMESTAMP
from conceptact.data import format as fmt
from conceptact.data.concepts_io import ConceptAnnotations
from conceptact.data.stats import aggregate, array_stats, image_stats, write_stats
from conceptact.data.video import VideoFileWriter, lerobot_video_info


def remove_stale_staging(root: Path) -> list[Path]:
    """Remove the staging directories of ``root`` left by writers that were killed (their process is gone)."""
    pattern = re.compile(rf"\.{re.escape(root.name)}\.writing-(\d+)-[0-9a-f]+")
    removed = []
    for path in sorted(root.parent.glob(f".{root.name}.writing-*")) if root.parent.is_dir() else []:
        m = pattern.fullmatch(path.name)
        if m and path.is_dir() and not _running(int(m.group(1))):
            shutil.rmtree(path, ignore_errors=True)
            print(
                f"removed {path}: the partial dataset of process {m.group(1)}, which is no longer running",
                file=sys.stderr,
            )
            removed.append(path)
    return removed


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _next_file(chunk: int, file: int, chunks_size: int) -> tuple[int, int]:
    """LeRobot's ``update_chunk_file_indices``: files fill a chunk directory, then the next chunk starts."""
    return (chunk + 1, 0) if file == chunks_size - 1 else (chunk, file + 1)


def _arrow_column(values: np.ndarray, ft: Mapping) -> pa.Array:
    typ = fmt.arrow_type(ft)
    if pa.types.is_fixed_size_list(typ):
        flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=typ.value_type)
        return pa.FixedSizeListArray.from_arrays(flat, typ.list_size)
    return pa.array(np.asarray(values).reshape(-1), type=typ)


class LeRobotDatasetWriter:
    """Streams episodes into a v3.0 dataset; use :meth:`create`, not the constructor."""

    def __init__(
        self,
        root: Path,
        staging: Path,
        info: dict,
        concept_schema: ConceptSchema | None,
        video_codec: str,
        overwrite: bool,
        concept_source: Mapping[str, str] | None = None,
    ):
        self.root, self.staging, self.info = root, staging, info
        self.features: dict[str, dict] = info["features"]
        self.user_keys = [k for k in self.features if k not in fmt.DEFAULT_FEATURES]
        self.video_keys = fmt.video_keys(self.features)
        self.video_codec, self.overwrite = video_codec, overwrite
        self.concepts = None
        if concept_schema is not None:
            self.concepts = ConceptAnnotations(concept_schema, source=concept_source)
        self._buffer: dict[str, list[np.ndarray]] = {k: [] for k in self.user_keys}
        self._buffer_tasks: list[str] = []
        self._tasks: dict[str, int] = {}
        self._episodes: list[dict] = []
        self._episode_stats: list[dict] = []
        self._num_frames = 0
        self._data = {"chunk": 0, "file": 0, "writer": None, "bytes": 0}
        self._videos: dict[str, dict] = {}
        self._closed = False

    @classmethod
    def create(
        cls,
        root: str | Path,
        fps: int,
        features: Mapping[str, Mapping],
        robot_type: str | None = None,
        concept_schema: ConceptSchema | None = None,
        concept_source: Mapping[str, str] | None = None,
        video_codec: str = "av1",
        overwrite: bool = False,
        chunks_size: int = fmt.DEFAULT_CHUNK_SIZE,
        data_files_size_in_mb: int = fmt.DEFAULT_DATA_FILE_SIZE_IN_MB,
        video_files_size_in_mb: int = fmt.DEFAULT_VIDEO_FILE_SIZE_IN_MB,
    ) -> LeRobotDatasetWriter:
        root = Path(root)
        if root.exists() and not overwrite:
            raise FileExistsError(f"{root}: already exists; pass overwrite=True (--overwrite) to replace it")
        if int(fps) <= 0:
            raise ValueError(f"fps must be a positive integer, got {fps!r}")
        from conceptact.data.video import ENCODERS

        if video_codec not in ENCODERS:
            raise ValueError(f"video_codec {video_codec!r} is not supported; expected one of {list(ENCODERS)}")
        info = fmt.create_info(
            int(fps),
            fmt.validate_features(features),
            robot_type,
            chunks_size=chunks_size,
            data_files_size_in_mb=data_files_size_in_mb,
            video_files_size_in_mb=video_files_size_in_mb,
        )
        remove_stale_staging(root)
        staging = root.parent / f".{root.name}.writing-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        staging.mkdir(parents=True)
        return cls(root, staging, info, concept_schema, video_codec, overwrite, concept_source)

    # --- frames -----------------------------------------------------------------------------------
    def add_frame(self, frame: Mapping[str, object]) -> None:
        """Buffer one frame: every user feature, numeric as ``(n,)``, cameras as uint8 ``(H, W, 3)``."""
        self._check_open()
        keys = set(frame) - {TASK}
        missing, extra = sorted(set(self.user_keys) - keys), sorted(keys - set(self.user_keys))
        if missing or extra:
            raise ValueError(f"frame keys do not match the features: missing {missing}, unexpected {extra}")
        checked = {key: self._check_value(key, frame[key]) for key in self.user_keys}
        for key, value in checked.items():
            self._buffer[key].append(value)
        if TASK in frame:
            self._buffer_tasks.append(str(frame[TASK]))

    def _check_value(self, key: str, value: object) -> np.ndarray:
        ft = self.features[key]
        shape = tuple(ft["shape"])
        arr = np.asarray(value)
        if ft["dtype"] == "video":
            if arr.ndim == 3 and arr.shape == (shape[2], shape[0], shape[1]):
                arr = arr.transpose(1, 2, 0)  # accept CHW like LeRobot
            if arr.shape != shape:
                raise ValueError(f"feature {key!r}: image shape {arr.shape}, expected {shape} (H, W, C)")
            if arr.dtype != np.uint8:
                if not np.issubdtype(arr.dtype, np.floating) or arr.min() < 0 or arr.max() > 1:
                    raise ValueError(f"feature {key!r}: images must be uint8 or float in [0, 1], got {arr.dtype}")
                arr = np.round(arr * 255).astype(np.uint8)
            return np.ascontiguousarray(arr)
        if arr.shape != shape and not (shape == (1,) and arr.shape == ()):
            raise ValueError(f"feature {key!r}: shape {arr.shape}, expected {shape}")
        if not np.can_cast(arr.dtype, ft["dtype"], casting="same_kind"):
            raise ValueError(f"feature {key!r}: dtype {arr.dtype} cannot be stored as {ft['dtype']}")
        return arr.astype(ft["dtype"]).reshape(shape)

    def clear_episode_buffer(self) -> None:
        """Drop the frames added since the last :meth:`save_episode` (e.g. a failed demonstration)."""
        self._buffer = {k: [] for k in self.user_keys}
        self._buffer_tasks = []

    @property
    def num_episodes(self) -> int:
        return len(self._episodes)

    # --- episodes ---------------------------------------------------------------------------------
    def save_episode(self, task: str | None = None, concepts: Mapping[str, str | int | None] | None = None) -> int:
        """Write the buffered frames as the next episode; returns its index. Validates before writing."""
        self._check_open()
        length = len(self._buffer[self.user_keys[0]]) if self.user_keys else 0
        if length == 0:
            raise ValueError("save_episode: no frames added since the last episode")
        if task is None:
            if not self._buffer_tasks or len(set(self._buffer_tasks)) != 1:
                raise ValueError("save_episode: give task= (one task string per episode)")
            task = self._buffer_tasks[0]
        if not isinstance(task, str) or not task:
            raise ValueError(f"save_episode: task must be a non-empty string, got {task!r}")
        ep = len(self._episodes)
        if concepts is not None:
            if self.concepts is None:
                raise ValueError("save_episode: concepts given but the writer was created without concept_schema")
            self.concepts.validated(concepts)  # raises on unknown class/value before any write
        columns = {k: np.stack(v) for k, v in self._buffer.items()}
        task_index = self._tasks.setdefault(task, len(self._tasks))
        start = self._num_frames
        columns[TIMESTAMP] = (np.arange(length) / self.info["fps"]).astype(np.float32)
        columns[FRAME_INDEX] = np.arange(length, dtype=np.int64)
        columns[EPISODE_INDEX] = np.full(length, ep, dtype=np.int64)
        columns[INDEX] = np.arange(start, start + length, dtype=np.int64)
        columns[TASK_INDEX] = np.full(length, task_index, dtype=np.int64)

        row = {EPISODE_INDEX: ep, "tasks": [task], "length": length}
        row.update(self._write_data(columns))
        row.update({"dataset_from_index": start, "dataset_to_index": start + length})
        for key in self.video_keys:
            row.update(self._write_video(key, columns[key]))
        row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        stats = {k: image_stats(columns[k]) if k in self.video_keys else array_stats(columns[k]) for k in self.features}
        for key, s in stats.items():
            for name, value in s.items():
                row[f"stats/{key}/{name}"] = np.asarray(value).tolist()
        self._episodes.append(row)
        self._episode_stats.append(stats)
        self._num_frames += length
        if concepts is not None:
            self.concepts.set(ep, concepts)
        self.clear_episode_buffer()
        return ep

    def _write_data(self, columns: dict[str, np.ndarray]) -> dict:
        d = self._data
        limit = self.info["data_files_size_in_mb"] * 1024**2
        if d["writer"] is not None and d["bytes"] >= limit:
            d["writer"].close()
            d["writer"], d["bytes"] = None, 0
            d["chunk"], d["file"] = _next_file(d["chunk"], d["file"], self.info["chunks_size"])
        keys = [k for k in self.features if self.features[k]["dtype"] != "video"]
        table = pa.table({k: _arrow_column(columns[k], self.features[k]) for k in keys})
        if d["writer"] is None:
            path = self.staging / fmt.DATA_PATH.format(chunk_index=d["chunk"], file_index=d["file"])
            path.parent.mkdir(parents=True, exist_ok=True)
            d["writer"] = pq.ParquetWriter(path, table.schema, compression="snappy")
        d["writer"].write_table(table)
        d["bytes"] += table.nbytes
        return {"data/chunk_index": d["chunk"], "data/file_index": d["file"]}

    def _write_video(self, key: str, frames: np.ndarray) -> dict:
        v = self._videos.get(key)
        limit = self.info["video_files_size_in_mb"] * 1024**2
        if v is not None and v["writer"].estimated_bytes >= limit:
            v["writer"].close()
            chunk, file = _next_file(v["chunk"], v["file"], self.info["chunks_size"])
            v = None
        elif v is None:
            chunk, file = 0, 0
        if v is None:
            path = self.staging / fmt.VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file)
            h, w, _ = self.features[key]["shape"]
            v = self._videos[key] = {
                "chunk": chunk,
                "file": file,
                "writer": VideoFileWriter(path, self.info["fps"], h, w, self.video_codec),
            }
        from_ts, to_ts = v["writer"].append(frames)
        return {
            f"videos/{key}/chunk_index": v["chunk"],
            f"videos/{key}/file_index": v["file"],
            f"videos/{key}/from_timestamp": from_ts,
            f"videos/{key}/to_timestamp": to_ts,
        }

    # --- finish -----------------------------------------------------------------------------------
    def finalize(self) -> Path:
        """Close files, write metadata (episodes, tasks, stats, info, concepts), then publish ``root``."""
        self._check_open()
        if any(self._buffer[k] for k in self.user_keys):
            raise ValueError("finalize: frames were added after the last save_episode(); save or clear them")
        if not self._episodes:
            raise ValueError("finalize: no episodes were saved")
        self._close_files()
        s = self.staging
        fmt.write_parquet(
            s / fmt.EPISODES_PATH.format(chunk_index=0, file_index=0), pa.Table.from_pylist(self._episodes)
        )
        fmt.write_parquet(s / fmt.TASKS_PATH, fmt.tasks_table(list(self._tasks)))
        write_stats(s, aggregate(self._episode_stats))
        for key in self.video_keys:
            first = s / fmt.VIDEO_PATH.format(video_key=key, chunk_index=0, file_index=0)
            self.features[key]["info"] = lerobot_video_info(first)
        self.info.update(
            total_episodes=len(self._episodes),
            total_frames=self._num_frames,
            total_tasks=len(self._tasks),
            splits={"train": f"0:{len(self._episodes)}"},
        )
        if self.concepts is not None:
            self.concepts.num_episodes = len(self._episodes)
            self.concepts.save(s)
        fmt.write_json(s / fmt.INFO_PATH, self.info)  # last: a dataset without info.json is not a dataset
        self._publish()
        self._closed = True
        return self.root

    def _publish(self) -> None:
        old = None
        if self.root.exists():
            if not self.overwrite:
                kept = self.root.parent / f"{self.root.name}.new-{uuid.uuid4().hex[:8]}"
                os.replace(self.staging, kept)  # visible, and not a staging folder a later writer would clean
                self._closed = True
                raise FileExistsError(f"{self.root}: appeared while writing; the new dataset is kept in {kept}")
            old = self.root.parent / f".{self.root.name}.old-{uuid.uuid4().hex[:8]}"
            os.replace(self.root, old)
        os.replace(self.staging, self.root)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _close_files(self) -> None:
        if self._data["writer"] is not None:
            self._data["writer"].close()
            self._data["writer"] = None
        for v in self._videos.values():
            v["writer"].close()

    def abort(self) -> None:
        """Discard everything written so far (the staging directory); ``root`` is left untouched."""
        if not self._closed:
            try:
                self._close_files()
            finally:
                shutil.rmtree(self.staging, ignore_errors=True)
                self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"writer for {self.root} is already finalized or aborted")

    def __enter__(self) -> LeRobotDatasetWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and not self._closed:
            self.finalize()
        else:
            self.abort()
