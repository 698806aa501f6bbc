"""Training: config, deterministic step sampler, checkpoints with exact resume, logging, data parallelism.

The names load on first use, so ``conceptact train --help`` reads ``TrainConfig`` without importing torch.
"""

import importlib

_LAZY = {
    "TrainConfig": "conceptact.training.config",
    "apply_overrides": "conceptact.training.config",
    "load_run_config": "conceptact.training.config",
    "TrainResult": "conceptact.training.trainer",
    "train": "conceptact.training.trainer",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_LAZY)
