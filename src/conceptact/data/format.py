"""The LeRobot dataset layout: path templates, info.json, feature specs, and safe file writes.

Facts here follow LeRobot's own ``datasets/utils.py`` and ``dataset_metadata.py`` (codebase v3.0) so
that a dataset written by ``conceptact`` loads in LeRobot and vice versa; the v2.1 templates are kept
for reading older datasets. Everything that touches the disk goes through :func:`atomic_write_bytes`
so a killed process leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from conceptact.atomic import atomic_write_bytes  # noqa: F401  (re-exported)
from conceptact.constants import EPISODE_INDEX, FRAME_INDEX, INDEX, TASK_INDEX, TIMESTAMP

CODEBASE_VERSION = "v3.0"
LEGACY_VERSIONS = ("v2.0", "v2.1")

# LeRobot's defaults: files per chunk directory, and the size at which a data/video file is rolled over.
DEFAULT_CHUNK_SIZE = 1000
DEFAULT_DATA_FILE_SIZE_IN_MB = 100
DEFAULT_VIDEO_FILE_SIZE_IN_MB = 500

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
CONCEPTS_PATH = "meta/concepts.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
CHUNK_FILE_PATTERN = "chunk-{chunk_index:03d}/file-{file_index:03d}"
EPISODES_PATH = EPISODES_DIR + "/" + CHUNK_FILE_PATTERN + ".parquet"
DATA_PATH = "data/" + CHUNK_FILE_PATTERN + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE_PATTERN + ".mp4"

LEGACY_EPISODES_PATH = "meta/episodes.jsonl"
LEGACY_TASKS_PATH = "meta/tasks.jsonl"
LEGACY_EPISODES_STATS_PATH = "meta/episodes_stats.jsonl"

# Columns the writer adds to every frame (LeRobot's DEFAULT_FEATURES).
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    TIMESTAMP: {"dtype": "float32", "shape": [1], "names": None},
    FRAME_INDEX: {"dtype": "int64", "shape": [1], "names": None},
    EPISODE_INDEX: {"dtype": "int64", "shape": [1], "names": None},
    INDEX: {"dtype": "int64", "shape": [1], "names": None},
    TASK_INDEX: {"dtype": "int64", "shape": [1], "names": None},
}

REQUIRED_INFO_FIELDS = ("codebase_version", "fps", "features", "data_path", "total_episodes", "total_frames")
NUMERIC_DTYPES = ("float32", "float64", "int64", "int32", "int16", "int8", "uint8", "bool")
VISUAL_DTYPES = ("video", "image")


# --- feature specs ----------------------------------------------------------------------------------
def validate_features(features: Mapping[str, Mapping]) -> dict[str, dict]:
    """Check user features (LeRobot info.json style) and return a clean copy, default columns excluded."""
    out: dict[str, dict] = {}
    for key, ft in features.items():
        if key in DEFAULT_FEATURES:
            continue  # the writer owns these columns
        if "/" in key:
            raise ValueError(f"feature name {key!r} must not contain '/' (LeRobot uses it in episode columns)")
        if not isinstance(ft, Mapping) or "dtype" not in ft or "shape" not in ft:
            raise ValueError(f"feature {key!r}: expected {{'dtype': ..., 'shape': [...], 'names': ...}}, got {ft!r}")
        dtype, shape = ft["dtype"], [int(s) for s in ft["shape"]]
        if dtype in VISUAL_DTYPES:
            if dtype == "image":
                raise ValueError(f"feature {key!r}: dtype 'image' is not written by conceptact; use 'video'")
            if len(shape) != 3 or shape[2] != 3:
                raise ValueError(f"feature {key!r}: video shape must be [height, width, 3], got {shape}")
            names = list(ft.get("names") or ["height", "width", "channels"])
        elif dtype in NUMERIC_DTYPES:
            if len(shape) != 1:
                raise ValueError(f"feature {key!r}: only 1-D numeric features are supported, got shape {shape}")
            names = ft.get("names")
            if names is not None and len(names) != shape[0]:
                raise ValueError(f"feature {key!r}: {len(names)} names for shape {shape}")
        else:
            raise ValueError(
                f"feature {key!r}: unsupported dtype {dtype!r}; expected one of {list(NUMERIC_DTYPES + ('video',))}"
            )
        out[key] = {"dtype": dtype, "shape": shape, "names": names}
        if "info" in ft:
            out[key]["info"] = dict(ft["info"])
    return out


def video_keys(features: Mapping[str, Mapping]) -> list[str]:
    return [k for k, ft in features.items() if ft["dtype"] == "video"]


def numeric_keys(features: Mapping[str, Mapping]) -> list[str]:
    return [k for k, ft in features.items() if ft["dtype"] in NUMERIC_DTYPES]


def arrow_type(ft: Mapping) -> pa.DataType:
    """Shape (1,) → a scalar column; (n,) → fixed-size list, as HF ``datasets`` Value/Sequence(length=n)."""
    scalar = pa.from_numpy_dtype(np.dtype(ft["dtype"]))
    shape = list(ft["shape"])
    return scalar if shape == [1] else pa.list_(scalar, shape[0])


def column_to_numpy(column: pa.ChunkedArray | pa.Array, ft: Mapping, where: str) -> np.ndarray:
    """Arrow column → ``(N,)`` for shape (1,) or ``(N, n)``; accepts fixed-size and variable lists."""
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    dtype = np.dtype(ft["dtype"])
    shape = list(ft["shape"])
    if pa.types.is_list(arr.type) or pa.types.is_large_list(arr.type) or pa.types.is_fixed_size_list(arr.type):
        flat = arr.flatten().to_numpy(zero_copy_only=False)
        width = shape[0]
        if flat.size != len(arr) * width:
            raise ValueError(f"{where}: expected {width} values per row, found {flat.size} in {len(arr)} rows")
        return flat.reshape(len(arr), width).astype(dtype, copy=False)
    values = arr.to_numpy(zero_copy_only=False).astype(dtype, copy=False)
    return values if shape == [1] else values.reshape(len(arr), *shape)


# --- info.json ----------------------------------------------------------------------------------------
def create_info(
    fps: int,
    features: dict,
    robot_type: str | None,
    *,
    chunks_size: int = DEFAULT_CHUNK_SIZE,
    data_files_size_in_mb: int = DEFAULT_DATA_FILE_SIZE_IN_MB,
    video_files_size_in_mb: int = DEFAULT_VIDEO_FILE_SIZE_IN_MB,
) -> dict:
    """An empty v3.0 info dict with LeRobot's key order."""
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": 0,
        "total_frames": 0,
        "total_tasks": 0,
        "chunks_size": chunks_size,
        "data_files_size_in_mb": data_files_size_in_mb,
        "video_files_size_in_mb": video_files_size_in_mb,
        "fps": fps,
        "splits": {},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if video_keys(features) else None,
        "features": {**features, **DEFAULT_FEATURES},
    }


def load_info(root: Path) -> dict:
    path = root / INFO_PATH
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found; is {root} a LeRobot dataset?")
    info = read_json(path)
    if not isinstance(info, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(info).__name__}")
    missing = [k for k in REQUIRED_INFO_FIELDS if k not in info]
    if video_keys_from_info(info) and not info.get("video_path"):
        missing.append("video_path")
    if missing:
        raise ValueError(f"{path}: missing field(s) {missing}")
    version = str(info["codebase_version"])
    if version != CODEBASE_VERSION and version not in LEGACY_VERSIONS:
        raise ValueError(
            f"{path}: codebase_version {version!r} is not supported; expected "
            f"{CODEBASE_VERSION!r} or one of {list(LEGACY_VERSIONS)}"
        )
    for key, ft in info["features"].items():
        if not isinstance(ft, dict) or "dtype" not in ft or "shape" not in ft:
            raise ValueError(f"{path}: feature {key!r} lacks 'dtype' or 'shape'")
        ft["shape"] = [int(s) for s in ft["shape"]]
    return info


def video_keys_from_info(info: Mapping) -> list[str]:
    feats = info.get("features")
    if not isinstance(feats, Mapping):
        return []
    return [k for k, ft in feats.items() if isinstance(ft, Mapping) and ft.get("dtype") == "video"]


# --- files ------------------------------------------------------------------------------------------
def read_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: invalid JSON ({err.msg} at line {err.lineno})") from None


def read_jsonl(path: Path) -> list[dict]:
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: not found")
    rows = []
    for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as err:
                raise ValueError(f"{path}:{n}: invalid JSON ({err.msg})") from None
    return rows


def read_parquet(path: Path, columns: list[str] | None = None) -> pa.Table:
    """``pq.read_table`` with one clear error for a missing, truncated or non-parquet file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: parquet file not found")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as err:
        raise ValueError(f"{path}: cannot read parquet (truncated or corrupt?): {err}") from None
    if columns is not None:
        absent = [c for c in columns if c not in table.column_names]
        if absent:
            raise ValueError(f"{path}: missing column(s) {absent}; has {table.column_names}")
        table = table.select(columns)
    return table


def json_bytes(data: Any) -> bytes:
    """The exact bytes :func:`write_json` writes (so a writer can know the digest of what it wrote)."""
    return (json.dumps(data, indent=4, ensure_ascii=False) + "\n").encode("utf-8")


def write_json(path: Path, data: Any) -> None:
    atomic_write_bytes(path, json_bytes(data))


def write_parquet(path: Path, table: pa.Table) -> None:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="snappy")
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


def tasks_table(tasks: list[str]) -> pa.Table:
    """``meta/tasks.parquet`` as LeRobot writes it: a pandas frame indexed by ``task``, column ``task_index``.

    pandas is not a dependency here, so the pandas metadata that turns the ``task`` column back into
    the index (which LeRobot's ``tasks.loc[task]`` relies on) is written by hand.
    """
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
