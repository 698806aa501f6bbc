"""Training: config, deterministic step sampler, checkpoints with exact resume, logging, data parallelism.

The names load on first use, so ``conceptact train --help`` reads ``TrainConfig`` without importing torch.
"""

from conceptact.lazy import lazy_names

_LAZY = {
    "TrainConfig": "conceptact.training.config",
    "apply_overrides": "conceptact.training.config",
    "load_run_config": "conceptact.training.config",
    "TrainResult": "conceptact.training.trainer",
    "resume_or_train": "conceptact.training.trainer",
    "train": "conceptact.training.trainer",
}

__getattr__ = lazy_names(__name__, _LAZY)


__all__ = sorted(_LAZY)
