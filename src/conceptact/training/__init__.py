"""Training: config, deterministic step sampler, checkpoints with exact resume, logging, data parallelism."""

from conceptact.training.config import TrainConfig, apply_overrides, load_run_config
from conceptact.training.trainer import TrainResult, train

__all__ = ["TrainConfig", "TrainResult", "apply_overrides", "load_run_config", "train"]
