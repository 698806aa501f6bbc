"""Two gloo processes under torchrun follow the one-process run at the same global batch."""

import os
import subprocess
import sys

import pytest

from conceptact.policies import load_policy
from conceptact.training.logger import read_metrics

from .conftest import TINY_POLICY


def _args(dataset, out):
    policy = [f"--policy.{k}={v}".replace(" ", "") for k, v in TINY_POLICY.items()]
    # No dropout and no VAE noise (the runs draw random numbers in different process layouts); chunk 1 and
    # fully annotated episodes so per-process means average exactly to the global-batch mean.
    return [
        "train",
        "--dataset",
        str(dataset),
        "--method",
        "act",
        "--steps",
        "4",
        "--out",
        str(out),
        "--no-progress",
        "--batch_size=4",
        "--log_every=1",
        "--val_every=100",
        "--save_every=4",
        *policy,
        "--policy.dropout=0",
        "--policy.use_vae=false",
        "--policy.chunk_size=1",
        "--policy.n_action_steps=1",
    ]


def _weights(run, steps=4):
    return load_policy(run / "checkpoints" / f"{steps:07d}" / "pretrained_model").state_dict()


def test_two_process_gloo_matches_one_process(dataset, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cli = [sys.executable, "-m", "conceptact.cli.main"]
    subprocess.run([*cli, *_args(dataset, tmp_path / "one")], check=True, env=env, timeout=300)
    # Reference for "how far did training move the weights": the same run at learning rate 0.
    subprocess.run(
        [*cli, *_args(dataset, tmp_path / "still"), "--policy.lr=0", "--policy.lr_backbone=0"],
        check=True,
        env=env,
        timeout=300,
    )
    ddp = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "2",
        "-m",
        "conceptact.cli.main",
        *_args(dataset, tmp_path / "two"),
    ]
    proc = subprocess.run(ddp, env=env, timeout=300, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    one = [r["loss"] for r in read_metrics(tmp_path / "one") if r["split"] == "train"]
    two = [r["loss"] for r in read_metrics(tmp_path / "two") if r["split"] == "train"]
    assert len(one) == len(two) == 4
    assert two == pytest.approx(one, rel=1e-4)
    # Weights: the one/two difference is float noise next to the distance training moved them (measured
    # ≈1e-6; without gradient averaging each process would follow its own half batch, ≈1e-1).
    a, b, start = _weights(tmp_path / "one"), _weights(tmp_path / "two"), _weights(tmp_path / "still")
    moved = sum((a[k] - start[k]).abs().sum() for k in a)
    apart = sum((a[k] - b[k]).abs().sum() for k in a)
    assert moved > 0 and apart / moved < 1e-3
