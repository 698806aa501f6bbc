"""Data-loading throughput: random-access training samples/s at 96×128 with 2 cameras.

    .venv/bin/python benchmarks/bench_data.py [--episodes 20 --length 150 --samples 3000 --codec av1]

Writes a synthetic dataset to a temp dir, then times (1) writing/encoding, (2) random samples through
EpisodeFrameDataset with a cold cache (each episode decoded on first touch), (3) the same warm, (4) a
DataLoader at batch 16 (the `cpu` preset's batch), and (5) the naive alternative of seeking and
decoding each sample's frames from the video, for comparison.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from conceptact.data import EpisodeFrameDataset, LeRobotDataset, LeRobotDatasetWriter
from conceptact.data.video import decode_window

CAMERAS = ("observation.images.scene", "observation.images.wrist")


def write(root: Path, episodes: int, length: int, h: int, w: int, codec: str) -> float:
    feats = {
        "observation.state": {"dtype": "float32", "shape": [6], "names": None},
        "action": {"dtype": "float32", "shape": [6], "names": None},
    }
    feats.update({c: {"dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"]} for c in CAMERAS})
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:h, 0:w]
    writer = LeRobotDatasetWriter.create(root, fps=30, features=feats, video_codec=codec)
    t0 = time.perf_counter()
    for ep in range(episodes):
        for t in range(length):
            base = np.stack([(x * 2 + t * 3 + ep * 20) % 256, (y * 2 + t) % 256, np.full_like(x, 9 * ep)], -1)
            noise = rng.integers(0, 8, (h, w, 3))
            frame = {
                "observation.state": rng.normal(size=6).astype(np.float32),
                "action": rng.normal(size=6).astype(np.float32),
            }
            frame.update({c: (base + noise * i).clip(0, 255).astype(np.uint8) for i, c in enumerate(CAMERAS)})
            writer.add_frame(frame)
        writer.save_episode(task="bench")
    writer.finalize()
    return time.perf_counter() - t0


def rate(fn, n: int) -> float:
    t0 = time.perf_counter()
    fn(n)
    return n / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--length", type=int, default=150)
    p.add_argument("--height", type=int, default=96)
    p.add_argument("--width", type=int, default=128)
    p.add_argument("--samples", type=int, default=3000)
    p.add_argument("--codec", default="av1", choices=["av1", "h264"])
    p.add_argument("--batch-size", type=int, default=16)
    args = p.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "bench"
        frames = args.episodes * args.length
        secs = write(root, args.episodes, args.length, args.height, args.width, args.codec)
        size = sum(f.stat().st_size for f in (root / "videos").rglob("*.mp4")) / 2**20
        print(
            f"write+encode ({args.codec}): {frames * len(CAMERAS) / secs:7.0f} camera-frames/s "
            f"({frames} frames x {len(CAMERAS)} cameras in {secs:.1f} s, videos {size:.1f} MiB)"
        )
        ds = LeRobotDataset(root)
        fd = EpisodeFrameDataset(ds, chunk_size=100)
        rng = np.random.default_rng(0)

        def sample(n):
            for i in rng.integers(0, len(fd), n):
                fd[int(i)]

        cold = rate(sample, args.samples)
        print(
            f"random access, cold cache : {cold:7.0f} samples/s ({ds.cache.decodes} episode windows decoded, "
            f"{args.samples} samples)"
        )
        print(f"random access, warm cache : {rate(sample, args.samples):7.0f} samples/s")
        loader = torch.utils.data.DataLoader(fd, batch_size=args.batch_size, shuffle=True, num_workers=0)

        def batches(n):
            it = iter(loader)
            for _ in range(n // args.batch_size):
                next(it)

        print(
            f"DataLoader batch {args.batch_size}, 0 workers: {rate(batches, args.samples):7.0f} samples/s "
            f"({rate(batches, args.samples) / args.batch_size:.0f} batches/s)"
        )

        def naive(n):  # what a loader without a cache does: seek + decode per camera per sample
            for i in rng.integers(0, len(fd), n):
                d, ep, t = fd._index[int(i)]
                for key in CAMERAS:
                    path, from_ts = ds.video_location(int(ep), key)
                    decode_window(path, from_ts + t / ds.fps, 1, ds.fps)

        print(f"naive seek+decode/sample  : {rate(naive, max(50, args.samples // 20)):7.0f} samples/s")


if __name__ == "__main__":
    main()
