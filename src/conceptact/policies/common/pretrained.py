"""Checkpoint directories: ``config.json`` + ``model.safetensors`` + ``stats.safetensors``.

One format for every policy; the ``type`` field in config.json says which class may load it, so loading an
ACT checkpoint as ConceptACT (or a truncated weights file) fails with a message naming the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from conceptact.atomic import atomic_write_bytes, shared_mode, temp_file_beside  # noqa: F401  (atomic_write_bytes re-exported)

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
STATS_FILE = "stats.safetensors"


class CheckpointError(ValueError):
    """A checkpoint directory that is missing, corrupt, or of another policy type."""


def atomic_save_tensors(tensors: dict[str, torch.Tensor], path: Path, metadata: dict[str, str] | None = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = temp_file_beside(path)
    os.close(fd)
    try:
        save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, tmp, metadata=metadata)
        os.chmod(tmp, shared_mode(0o666))  # safetensors writes the file anew, 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_config(directory: str | os.PathLike) -> dict:
    path = Path(directory) / CONFIG_FILE
    if not Path(directory).is_dir():
        raise CheckpointError(f"checkpoint directory {str(directory)!r} does not exist")
    if not path.is_file():
        raise CheckpointError(f"{path}: missing; not a conceptact checkpoint directory")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CheckpointError(f"{path}: not valid JSON ({err})") from err
    if not isinstance(data, dict) or "type" not in data:
        raise CheckpointError(f"{path}: expected an object with a 'type' field (the policy type)")
    return data


def load_tensors(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{path}: corrupt or unreadable safetensors file ({err})") from err
