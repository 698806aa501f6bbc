"""A run directory across starts: what a new run writes first, and what a resumed one is put back from (its last
checkpoint, with the evaluations and metrics logged after it dropped, to be written again).
"""

from __future__ import annotations

import json
from pathlib import Path

from conceptact.policies import load_policy
from conceptact.policies.common.pretrained import atomic_write_bytes
from conceptact.run_layout import CHECKPOINTS_DIR, CONFIG_FILE, METRICS_FILE, eval_paths
from conceptact.training.checkpoint import POLICY_DIR, last_checkpoint, load_training_state, set_rng_state
from conceptact.training.config import TrainConfig
from conceptact.training.ema import EMAWeights
from conceptact.training.logger import read_metrics


def prepare_run_dir(run_dir: Path, cfg: TrainConfig, policy_config, data) -> None:
    if (run_dir / CHECKPOINTS_DIR).exists():
        raise FileExistsError(
            f"{run_dir}: already holds a run; use --resume {run_dir} to continue it or choose another --out"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    saved = {
        "train": cfg.to_dict(),
        "policy": policy_config.to_dict(),
        "episodes": {"train": data.train_episodes, "val": data.val_episodes},
    }
    atomic_write_bytes(run_dir / CONFIG_FILE, json.dumps(saved, indent=2).encode())
    (run_dir / METRICS_FILE).unlink(missing_ok=True)
    drop_evals_after(run_dir, -1)  # from an attempt killed before its first checkpoint


def restore(run_dir: Path, policy, optimizer, scheduler, ema: EMAWeights | None = None) -> tuple[int, float]:
    path = last_checkpoint(run_dir)
    saved = load_policy(path / POLICY_DIR)
    policy.load_state_dict(saved.state_dict())
    policy.processor = saved.processor
    state = load_training_state(path)
    if ema is not None:
        if "ema" not in state:
            raise ValueError(f"{path}: trained without a weight average; resume it with ema_decay=0 as it was trained")
        ema.load(saved, state["ema"])  # the saved policy is the average
    if "raw_policy" in state:
        policy.load_state_dict(state["raw_policy"])  # what the optimiser was stepping
    optimizer.load_state_dict(state["optimizer"])
    scheduler.load_state_dict(state["scheduler"])
    set_rng_state(state["rng"])
    step = int(state["step"])
    drop_evals_after(run_dir, step)
    logged = truncate_metrics(run_dir / METRICS_FILE, step)
    return step, float(state.get("train_time_s", logged))  # checkpoints before it had the log's figure only


def drop_evals_after(run_dir: Path, step: int) -> None:
    for at, path in eval_paths(run_dir):
        if at > step:
            path.unlink()


def truncate_metrics(path: Path, step: int) -> float:
    """Drop records logged after the checkpoint we resume from (they will be logged again); returns the
    training time logged by then, so a resumed run's time axis continues where it stopped.
    """
    if not path.is_file():
        return 0.0
    keep = [r for r in read_metrics(path.parent) if r["step"] <= step]
    atomic_write_bytes(path, "".join(json.dumps(r) + "\n" for r in keep).encode())
    return max((float(r.get("train_time_s", 0.0)) for r in keep), default=0.0)
