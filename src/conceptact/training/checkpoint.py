"""Training checkpoints: ``RUN_DIR/checkpoints/<step>/`` with the policy (a loadable checkpoint directory)
and ``training_state.pt`` (optimiser, scheduler, RNG states, step). Each is built in a temporary directory
and renamed into place, and ``checkpoints/last`` names the newest complete one, so a run killed
mid-save never leaves a half-written checkpoint behind.
"""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import numpy as np
import torch

from conceptact.atomic import temp_dir_beside
from conceptact.policies.common.pretrained import CheckpointError, atomic_write_bytes
from conceptact.run_layout import CHECKPOINTS_DIR, LAST_POINTER, last_pointer

POLICY_DIR = "pretrained_model"
STATE_FILE = "training_state.pt"
TRAINING_DATA_FILE = "training_data.json"  # in POLICY_DIR: the datasets, task and rule the policy learnt


def rng_state() -> dict:
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def read_training_data(policy_dir: Path) -> dict | None:
    """The ``training_data.json`` a trainer saved beside the policy, or None (exported or older checkpoints)."""
    path = Path(policy_dir) / TRAINING_DATA_FILE
    try:
        return json.loads(path.read_text()) if path.is_file() else None
    except json.JSONDecodeError as err:
        raise CheckpointError(f"{path}: not valid JSON ({err})") from err


def save_checkpoint(
    run_dir: Path,
    step: int,
    policy,
    optimizer,
    scheduler,
    training_data: dict | None = None,
    train_time_s: float | None = None,
    extra_state: dict | None = None,
) -> Path:
    """Save ``policy`` as the checkpoint's loadable policy and the optimiser, scheduler, RNG states and
    ``extra_state`` (the weight average's bookkeeping and the raw weights) as its training state.
    """
    root = run_dir / CHECKPOINTS_DIR
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"{step:07d}"
    tmp = temp_dir_beside(final)
    try:
        policy.save_pretrained(tmp / POLICY_DIR)
        if training_data is not None:
            atomic_write_bytes(tmp / POLICY_DIR / TRAINING_DATA_FILE, json.dumps(training_data, indent=2).encode())
        torch.save(
            {
                "step": step,
                "optimizer": optimizer.state_dict(),
                "scheduler": scheduler.state_dict(),
                "rng": rng_state(),
                **({} if train_time_s is None else {"train_time_s": train_time_s}),  # a resumed run's time axis
                **(extra_state or {}),
            },
            tmp / STATE_FILE,
        )
        if final.exists():
            shutil.rmtree(final)
        tmp.rename(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    atomic_write_bytes(root / LAST_POINTER, final.name.encode())
    return final


def prune_checkpoints(run_dir: Path, keep: int) -> None:
    """Delete all but the newest ``keep`` checkpoints (never the one ``checkpoints/last`` names)."""
    root = run_dir / CHECKPOINTS_DIR
    last = last_checkpoint(run_dir).name
    steps = sorted((p for p in root.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: int(p.name))
    for path in steps[:-keep] if keep > 0 else []:
        if path.name != last:
            shutil.rmtree(path)


def last_checkpoint(run_dir: Path) -> Path:
    pointer = last_pointer(run_dir)
    if not pointer.is_file():
        raise CheckpointError(f"{run_dir}: no checkpoint to resume from (missing {pointer})")
    path = run_dir / CHECKPOINTS_DIR / pointer.read_text().strip()
    if not (path / STATE_FILE).is_file():
        raise CheckpointError(f"{pointer} names {path}, which has no {STATE_FILE}")
    return path


def load_training_state(path: Path) -> dict:
    try:
        return torch.load(path / STATE_FILE, map_location="cpu", weights_only=False)
    except Exception as err:  # truncated pickle, zip errors
        raise CheckpointError(f"{path / STATE_FILE}: corrupt or unreadable ({type(err).__name__}: {err})") from err


def resolve_policy_dir(path: str | Path) -> Path:
    """A policy directory from what a user is likely to pass: the policy itself, a training checkpoint
    (``…/checkpoints/0001000``) or a run directory (its last checkpoint), ours or ``lerobot-train``'s.
    """
    from conceptact.policies.lerobot_checkpoint import resolve_lerobot_dir

    path = Path(path)
    lerobot = resolve_lerobot_dir(path)
    if lerobot is not None:
        return lerobot
    if (path / "config.json").is_file() and (path / "model.safetensors").exists():
        return path
    if (path / POLICY_DIR).is_dir():
        return path / POLICY_DIR
    if last_pointer(path).is_file():
        return last_checkpoint(path) / POLICY_DIR
    return path  # let the loader report what is missing
