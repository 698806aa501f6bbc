"""Decoded-frame cache: each episode's video is decoded once, sequentially, and served from uint8 arrays.

Random access into an mp4 costs a seek to the previous key frame plus decoding up to the frame; doing
that per training sample is where LeRobot users lose most loading time. Here an episode window is
decoded in one forward pass (thousands of 96×128 frames/s) the first time any of its frames is asked
for, optionally resized once to the policy's input size, and kept as ``(T, H, W, 3)`` uint8:

- in memory (default; a 300-frame 96×128 episode is 11 MB per camera), or
- as ``.npy`` files in ``cache_dir`` opened with ``mmap_mode="r"``, shared by DataLoader workers through
  the page cache and reused across runs. File names hash the video path, its size and mtime, the
  window and the size, so an edited video is never served stale.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np


def resize_frames(frames: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(T, H, W, 3)`` uint8 → ``(T, h, w, 3)`` uint8, bilinear with antialiasing (torchvision's default)."""
    if tuple(frames.shape[1:3]) == tuple(size):
        return frames
    import torch
    import torch.nn.functional as F

    out = []
    for start in range(0, len(frames), 256):  # bounded float memory for long episodes
        x = torch.from_numpy(frames[start : start + 256]).permute(0, 3, 1, 2).float()  # (T, 3, H, W)
        y = F.interpolate(x, size=tuple(size), mode="bilinear", antialias=True, align_corners=False)
        out.append(y.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy())
    return np.concatenate(out)


class FrameCache:
    """Maps (video file, window, size) → decoded frames; thread-safe, one decode per key."""

    def __init__(self, cache_dir: str | Path | None = None):
        self.cache_dir = Path(cache_dir) if cache_dir is not None else None
        self._mem: dict[tuple, np.ndarray] = {}
        self._lock = threading.Lock()
        self.decodes = 0  # number of windows actually decoded (benchmarks and tests read it)

    def get(
        self,
        video: Path,
        from_ts: float,
        num_frames: int,
        size: tuple[int, int] | None,
        decode: Callable[[], np.ndarray],
    ) -> np.ndarray:
        key = (str(video), round(from_ts, 6), num_frames, tuple(size) if size else None)
        hit = self._mem.get(key)
        if hit is not None:
            return hit
        with self._lock:
            hit = self._mem.get(key)
            if hit is None:
                hit = self._load_or_decode(key, video, size, decode)
                self._mem[key] = hit
        return hit

    def _load_or_decode(self, key: tuple, video: Path, size, decode) -> np.ndarray:
        path = self._file_for(key, video) if self.cache_dir is not None else None
        if path is not None and path.is_file():
            try:
                return np.load(path, mmap_mode="r")
            except (ValueError, OSError):
                path.unlink(missing_ok=True)  # a torn file from a killed run: decode again
        frames = decode()
        self.decodes += 1
        if size is not None:
            frames = resize_frames(frames, size)
        if path is None:
            return frames
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.save(f, frames)
        os.replace(tmp, path)
        return np.load(path, mmap_mode="r")

    def _file_for(self, key: tuple, video: Path) -> Path:
        st = Path(video).stat()
        digest = hashlib.sha1(repr((str(Path(video).resolve()), st.st_size, st.st_mtime_ns) + key[1:]).encode())
        return self.cache_dir / f"{Path(video).stem}-{digest.hexdigest()[:16]}.npy"

    def clear(self) -> None:
        with self._lock:
            self._mem.clear()

    def __getstate__(self) -> dict:
        # DataLoader workers under "spawn" get an empty memory cache rather than a pickled copy.
        state = self.__dict__.copy()
        state["_mem"], state["_lock"] = {}, None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()
