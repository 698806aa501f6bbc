"""The annotation page's server: time to open a dataset, list it, open an episode and save one pick.

    .venv/bin/python benchmarks/bench_annotator.py [--episodes 300 --picks 200]

Writes a synthetic dataset (2 cameras, 4 concept classes, every episode annotated, so meta/concepts.json
is as large as a finished 300-episode annotation), then times each request through the real app (Starlette's
test client, the same routes and store the browser uses): GET /api/dataset, GET /api/episodes/N, and
PUT /api/episodes/N (re-read, compare the episode's version, validate, backup, atomic write) with the version
each reply returns for its episode. `bench_annotator_load.py` measures many annotators at once.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from starlette.testclient import TestClient

from conceptact.annotator.app import create_app
from conceptact.annotator.store import AnnotationStore
from conceptact.concepts import ConceptSchema
from conceptact.data import LeRobotDatasetWriter

SCHEMA = ConceptSchema.from_dict(
    {
        "shape": ["cube", "rectangle", "cylinder"],
        "color": ["red", "green", "yellow", "blue"],
        "location": ["1", "2", "3", "4", "5"],
        "target": ["A", "B"],
    }
)


def write(root: Path, episodes: int) -> Path:
    feats = {
        "observation.state": {"dtype": "float32", "shape": [6], "names": None},
        "action": {"dtype": "float32", "shape": [6], "names": None},
    }
    for cam in ("observation.images.scene", "observation.images.wrist"):
        feats[cam] = {"dtype": "video", "shape": [24, 32, 3], "names": ["height", "width", "channels"]}
    w = LeRobotDatasetWriter.create(root, fps=10, features=feats, concept_schema=SCHEMA)
    rng = np.random.default_rng(0)
    for ep in range(episodes):
        for _ in range(2):
            frame = {k: rng.normal(size=6).astype(np.float32) for k in ("observation.state", "action")}
            frame.update({cam: np.full((24, 32, 3), ep % 255, np.uint8) for cam in feats if "images" in cam})
            w.add_frame(frame)
        values = {c.name: c.values[(ep + i) % len(c.values)] for i, c in enumerate(SCHEMA.classes)}
        w.save_episode(task=f"episode {ep}", concepts=values)
    return w.finalize()


def timed(fn, n: int) -> tuple[float, float]:
    times = []
    for i in range(n):
        t = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3, max(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--picks", type=int, default=200)
    args = parser.parse_args()
    root = write(Path(tempfile.mkdtemp()) / "ds", args.episodes)
    size_kb = (root / "meta" / "concepts.json").stat().st_size / 1024
    t = time.perf_counter()
    store = AnnotationStore.open(root, None)
    open_ms = (time.perf_counter() - t) * 1e3
    client = TestClient(create_app(store))
    versions = {e["index"]: e["version"] for e in client.get("/api/dataset").json()["episodes"]}

    def pick(i: int) -> None:
        cls, ep = SCHEMA.classes[i % len(SCHEMA.classes)], i % args.episodes
        body = {"values": {cls.name: cls.values[i % len(cls.values)]}, "version": versions[ep]}
        reply = client.put(f"/api/episodes/{ep}", json=body)
        assert reply.status_code == 200, reply.text
        versions[ep] = reply.json()["version"]

    rows = [
        ("GET /api/dataset", timed(lambda i: client.get("/api/dataset"), 30)),
        ("GET /api/episodes/N", timed(lambda i: client.get(f"/api/episodes/{i % args.episodes}"), 100)),
        ("PUT /api/episodes/N (one pick)", timed(pick, args.picks)),
    ]
    print(f"{args.episodes} episodes, concepts.json {size_kb:.0f} KiB; opening the dataset {open_ms:.0f} ms")
    for name, (median, worst) in rows:
        print(f"{name:32s} median {median:6.2f} ms   max {worst:6.2f} ms")


if __name__ == "__main__":
    main()
