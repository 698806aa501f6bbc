"""The files of a training run's directory, named once.

The trainer writes them; the sweep's status, export and report read them in processes that never load torch,
so the names live here rather than in the trainer. ::

    RUN/config.json            the run's TrainConfig and resolved policy config
    RUN/metrics.jsonl          one line per logged step (training, validation, evaluations)
    RUN/machines.jsonl         one line per start, resume or thread change: where it trained
    RUN/evals/step_NNNNNNN.json  each periodic evaluation's full result
    RUN/eval.json              a sweep cell's last evaluation (`conceptact eval`'s format): the cell is done
    RUN/checkpoints/NNNNNNN/   a checkpoint; RUN/checkpoints/last names the newest
"""

from __future__ import annotations

from pathlib import Path

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.jsonl"
MACHINES_FILE = "machines.jsonl"
EVALS_DIR = "evals"
EVAL_FILE = "eval.json"
CHECKPOINTS_DIR = "checkpoints"
LAST_POINTER = "last"  # a file in CHECKPOINTS_DIR holding the newest checkpoint's directory name


def eval_path(run_dir: Path, step: int) -> Path:
    """Where the evaluation at ``step`` keeps every episode's result; its absence at a checkpoint's step where
    one was due means a stop cut it short.
    """
    return run_dir / EVALS_DIR / f"step_{step:07d}.json"


def eval_paths(run_dir: Path) -> list[tuple[int, Path]]:
    """The run's periodic evaluation files with their steps, in step order (files of other names ignored)."""
    out = []
    for path in (run_dir / EVALS_DIR).glob("step_*.json"):
        step = path.stem.removeprefix("step_")
        if step.isdigit():
            out.append((int(step), path))
    return sorted(out)


def last_pointer(run_dir: Path) -> Path:
    return run_dir / CHECKPOINTS_DIR / LAST_POINTER
