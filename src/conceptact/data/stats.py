"""Normalisation statistics (min/max/mean/std/count), as in LeRobot's ``meta/stats.json``.

Numeric features get per-dimension stats over all frames. Camera features get per-channel stats of
pixel values scaled to [0, 1], shaped ``(3, 1, 1)`` so they broadcast over ``(3, H, W)`` images, from a
subsample of frames (LeRobot samples too; the mean of 100 frames per episode is as good as all).
Episode stats are merged with the pooled-variance formula, which is exact for mean and std.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from conceptact.data.format import STATS_PATH, read_json, write_json

STAT_NAMES = ("min", "max", "mean", "std", "count")
MAX_IMAGE_SAMPLES_PER_EPISODE = 100

Stats = dict[str, dict[str, np.ndarray]]


def array_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """``(N,)`` or ``(N, D)`` values → per-dimension stats (float64 internally, as arrays)."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    return {
        "min": x.min(0),
        "max": x.max(0),
        "mean": x.mean(0),
        "std": x.std(0),
        "count": np.array([x.shape[0]], dtype=np.int64),
    }


def image_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """``(T, H, W, 3)`` uint8 frames → per-channel stats in [0, 1], each ``(3, 1, 1)``."""
    step = max(1, len(frames) // MAX_IMAGE_SAMPLES_PER_EPISODE)
    sample = frames[::step]
    px = sample.reshape(-1, 3).astype(np.float64) / 255.0
    s = {"min": px.min(0), "max": px.max(0), "mean": px.mean(0), "std": px.std(0)}
    out = {k: v.reshape(3, 1, 1) for k, v in s.items()}
    out["count"] = np.array([len(sample)], dtype=np.int64)
    return out


def aggregate(stats_list: Sequence[Mapping[str, Mapping[str, np.ndarray]]]) -> Stats:
    """Merge per-episode (or per-dataset) stats; features absent from some inputs use the others."""
    keys: list[str] = []
    for s in stats_list:
        keys += [k for k in s if k not in keys]
    out: Stats = {}
    for key in keys:
        parts = [s[key] for s in stats_list if key in s]
        counts = np.array([float(np.asarray(p["count"]).reshape(-1)[0]) for p in parts])
        w = (counts / counts.sum()).reshape(-1, *([1] * np.asarray(parts[0]["mean"]).ndim))
        means = np.stack([np.asarray(p["mean"], np.float64) for p in parts])
        variances = np.stack([np.asarray(p["std"], np.float64) ** 2 for p in parts])
        mean = (w * means).sum(0)
        var = (w * (variances + (means - mean) ** 2)).sum(0)
        out[key] = {
            "min": np.min(np.stack([np.asarray(p["min"], np.float64) for p in parts]), 0),
            "max": np.max(np.stack([np.asarray(p["max"], np.float64) for p in parts]), 0),
            "mean": mean,
            "std": np.sqrt(np.maximum(var, 0.0)),
            "count": np.array([int(counts.sum())], dtype=np.int64),
        }
    return out


def to_json(stats: Mapping[str, Mapping[str, np.ndarray]]) -> dict:
    return {k: {n: np.asarray(v).tolist() for n, v in s.items()} for k, s in stats.items()}


def from_json(data: Mapping, where: str = STATS_PATH) -> Stats:
    out: Stats = {}
    for key, s in data.items():
        if not isinstance(s, Mapping):
            raise ValueError(f"{where}: feature {key!r} must map stat names to arrays")
        missing = [n for n in ("mean", "std", "min", "max") if n not in s]
        if missing:
            raise ValueError(f"{where}: feature {key!r} lacks {missing}")
        out[key] = {n: np.asarray(v, dtype=np.int64 if n == "count" else np.float64) for n, v in s.items()}
    return out


def load_stats(root: Path) -> Stats | None:
    path = Path(root) / STATS_PATH
    return from_json(read_json(path), str(path)) if path.is_file() else None


def write_stats(root: Path, stats: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    write_json(Path(root) / STATS_PATH, to_json(stats))


def combined_stats(datasets: Iterable, keys: Iterable[str] | None = None) -> Stats:
    """Statistics over several datasets (each ``LeRobotDataset.stats``), weighted by frame counts.

    The policies normalise with one set of statistics even when trained on several datasets, so the
    combination must be the pooled statistics of all frames, not an average of per-dataset stds.
    """
    parts = [ds.stats for ds in datasets]
    if not parts:
        raise ValueError("combined_stats needs at least one dataset")
    stats = aggregate(parts)
    if keys is not None:
        keys = list(keys)
        absent = [k for k in keys if k not in stats]
        if absent:
            raise KeyError(f"no statistics for feature(s) {absent}; have {sorted(stats)}")
        stats = {k: stats[k] for k in keys}
    return stats
