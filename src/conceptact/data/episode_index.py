"""``EpisodeIndex``: what the reader needs per episode, whatever the on-disk version. Its own module, so the
v3.0 reader and the v2.1 loader (``data/legacy.py``) both build it without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class EpisodeIndex:
    """What the reader needs per episode, whatever the on-disk version."""

    lengths: np.ndarray  # (E,) int64
    starts: np.ndarray  # (E,) int64 first global row of each episode
    tasks: list[str]  # (E,) the episode's task string (the first, when several)
    data_files: list[Path]  # data files in global row order
    videos: dict[str, list[tuple[Path, float]]] = field(default_factory=dict)  # key → per episode (file, from_ts)
    all_tasks: list[str] = field(default_factory=list)  # by task_index
    episode_files: list[Path] = field(default_factory=list)  # (E,) the data file holding each episode
