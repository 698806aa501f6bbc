"""Tiny synthetic LeRobot datasets shared by the data tests (2 cameras, 24×32 images, a few frames)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conceptact.concepts import ConceptSchema
from conceptact.data import LeRobotDatasetWriter

H, W = 24, 32
CAMERAS = ("observation.images.scene", "observation.images.wrist")
SCHEMA = ConceptSchema.from_dict({"shape": ["cube", "cylinder", "rectangle"], "color": ["red", "green", "blue"]})
TASKS = ["Pick up the red cube", "Pick up the green cylinder", "Pick up the blue rectangle"]


def features(cameras=CAMERAS, h=H, w=W) -> dict:
    names = [f"joint{i}.pos" for i in range(6)]
    feats = {
        "observation.state": {"dtype": "float32", "shape": [6], "names": names},
        "action": {"dtype": "float32", "shape": [6], "names": names},
    }
    for cam in cameras:
        feats[cam] = {"dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"]}
    return feats


def image(ep: int, t: int, cam: int, h=H, w=W) -> np.ndarray:
    """A smooth frame that changes with episode, time and camera (codec-friendly, so errors stay small)."""
    y, x = np.mgrid[0:h, 0:w]
    r = (x * 255 / w + 9 * t) % 256
    g = np.full_like(r, 40 + 60 * ep)
    b = (y * 255 / h) * (0.5 + 0.5 * cam)
    return np.stack([r, g, b], axis=-1).astype(np.uint8)


def episode_arrays(ep: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(ep)
    return rng.normal(size=(length, 6)).astype(np.float32), rng.normal(size=(length, 6)).astype(np.float32)


def make_dataset(root: Path, lengths=(6, 8, 5), cameras=CAMERAS, concepts=True, codec="av1", **kwargs) -> Path:
    """Write a v3.0 dataset; episode e uses TASKS[e % 3] and (if ``concepts``) matching concepts."""
    schema = SCHEMA if concepts else None
    w = LeRobotDatasetWriter.create(
        root,
        fps=10,
        features=features(cameras),
        robot_type="so100",
        concept_schema=schema,
        video_codec=codec,
        **kwargs,
    )
    for ep, length in enumerate(lengths):
        states, actions = episode_arrays(ep, length)
        for t in range(length):
            frame = {"observation.state": states[t], "action": actions[t]}
            frame.update({cam: image(ep, t, c) for c, cam in enumerate(cameras)})
            w.add_frame(frame)
        values = {
            "shape": ["cube", "cylinder", "rectangle"][ep % 3],
            "color": ["red", "green", "blue"][ep % 3],
        }
        w.save_episode(task=TASKS[ep % 3], concepts=values if concepts and ep != 2 else None)
    return w.finalize()


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory) -> Path:
    """A read-only shared dataset: 3 episodes (6, 8, 5 frames), episode 2 unannotated."""
    return make_dataset(tmp_path_factory.mktemp("ds") / "sort")


@pytest.fixture
def fresh_root(tmp_path) -> Path:
    """A dataset this test may modify."""
    return make_dataset(tmp_path / "sort")
