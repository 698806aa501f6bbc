from pathlib import Path

import pytest

from conceptact.testing import TINY_POLICY as TINY
from conceptact.training import TrainConfig
from tests.data.conftest import make_dataset

# Tiny policy: 32×32 images (1×1 feature map per camera), d=32; a step takes tens of milliseconds.
TINY_POLICY = {**TINY, "chunk_size": 4, "n_action_steps": 4, "image_size": [32, 32]}


@pytest.fixture(scope="package")
def dataset(tmp_path_factory) -> Path:
    """5 annotated-ish episodes (episode 2 has no concepts), 2 cameras, 24×32 frames."""
    return make_dataset(tmp_path_factory.mktemp("train") / "ds", lengths=(12, 10, 9, 11, 10))


def tiny_config(dataset: Path, out: Path, **overrides) -> TrainConfig:
    values = dict(
        datasets=[str(dataset)],
        method="conceptact",
        preset="cpu",
        steps=6,
        batch_size=4,
        seed=3,
        out=str(out),
        policy=dict(TINY_POLICY),
        log_every=1,
        val_every=3,
        save_every=3,
        progress=False,
    )
    values.update(overrides)
    return TrainConfig(**values)
