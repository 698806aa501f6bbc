"""Atomic writes leave files with an ordinary file's mode, not mkstemp's 0600 (datasets are shared)."""

import os
import stat

import torch

from conceptact.atomic import atomic_write_bytes
from conceptact.policies.common.pretrained import atomic_save_tensors


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_written_files_get_the_mode_the_umask_gives(tmp_path):
    before = os.umask(0o022)
    try:
        atomic_write_bytes(tmp_path / "a.json", b"{}")
        atomic_save_tensors({"w": torch.zeros(2)}, tmp_path / "m.safetensors")
        os.umask(0o077)  # a private umask is respected too
        atomic_write_bytes(tmp_path / "b.json", b"{}")
    finally:
        os.umask(before)
    assert _mode(tmp_path / "a.json") == 0o644
    assert _mode(tmp_path / "m.safetensors") == 0o644
    assert _mode(tmp_path / "b.json") == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json", "m.safetensors"]  # no temp left


def test_a_checkpoint_staging_directory_gets_an_ordinary_directory_mode(tmp_path):
    from conceptact.atomic import temp_dir_beside

    before = os.umask(0o022)
    try:
        staged = temp_dir_beside(tmp_path / "0001000")  # what save_checkpoint renames onto the checkpoint
    finally:
        os.umask(before)
    assert staged.parent == tmp_path and staged.name.startswith(".0001000.") and _mode(staged) == 0o755
