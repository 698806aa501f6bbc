"""Where a run trained: one line in ``RUN/machines.jsonl`` each time it starts or resumes, and each time it
changes its thread count because other work came to share its cores (``conceptact.threads.CoreWatch``).

A cell's training time is only comparable with another's on the same kind of machine (the study's ordering
cells train ≈ 1.2× slower on an AVX2-only CPU than on one with AVX-512 and AMX), and a run resumed in another
session may continue elsewhere, so each start records the CPU, the instruction sets that decide torch's kernels, the
threads and the accelerator, with the step it started from. The CPU's family and model go in too: virtual machines
often name every generation alike ("AMD EPYC"), and a first-generation EPYC trains at under half a later one's
speed with the same instruction sets.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING

from conceptact.atomic import atomic_write_bytes
from conceptact.run_layout import MACHINES_FILE
from conceptact.threads import available_cores

if TYPE_CHECKING:
    import torch

CPU_FEATURES = ("avx2", "avx512f", "avx512_bf16", "amx_bf16")  # what torch's CPU kernels dispatch on


def describe_machine(device: torch.device) -> dict:
    """The CPU (with its family and model where the OS gives them), its relevant instruction sets, cores and
    threads, torch, and the accelerator if one is used.
    """
    import torch  # here, so that the report reads machines.jsonl without loading torch

    info = _cpu_info()
    return {
        "host": platform.node(),
        "cpu": info["model name"] or platform.processor() or platform.machine(),
        **({"cpu_generation": info["generation"]} if info["generation"] else {}),
        "cpu_features": [f for f in CPU_FEATURES if f in info["flags"]],
        "cores": available_cores(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else device.type,
    }


def record_machine(run_dir: Path, from_step: int, device: torch.device) -> dict:
    """Append this start's line (the step it trains from, the time, :func:`describe_machine`); returns it."""
    entry = {"from_step": from_step, "at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    entry.update(describe_machine(device))
    path = run_dir / MACHINES_FILE
    before = path.read_bytes() if path.is_file() else b""
    if before and not before.endswith(b"\n"):
        before += b"\n"  # a line cut by a kill mid-write stays a line of its own (readers skip it)
    atomic_write_bytes(path, before + (json.dumps(entry) + "\n").encode())
    return entry


def read_machines(run_dir: Path) -> list[dict]:
    """The run's recorded starts, oldest first; [] for a run from before they were recorded. Unreadable lines
    are skipped.
    """
    path = run_dir / MACHINES_FILE
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(errors="replace").splitlines():
        try:
            entry = json.loads(line)
        except ValueError:
            continue
        if isinstance(entry, dict):
            out.append(entry)
    return out


def machine_label(entry: dict) -> str:
    """Short: the CPU, its widest vector instructions and its generation where recorded, e.g. ``AMD EPYC (AVX2,
    family 23 model 1)``; with a GPU, its name. Runs recorded before the generation was have none.
    """
    features = entry.get("cpu_features") or []
    widest = "AMX" if "amx_bf16" in features else "AVX-512" if "avx512f" in features else "AVX2" if features else ""
    details = ", ".join(d for d in (widest, entry.get("cpu_generation")) if d)
    cpu = f"{entry.get('cpu', '?')}" + (f" ({details})" if details else "")
    device = entry.get("device")
    return cpu if device in (None, "cpu") else f"{device} on {cpu}"


def _cpu_info(text: str | None = None) -> dict:
    """The first CPU's ``model name``, ``generation`` ("family F model M", x86) and ``flags`` from /proc/cpuinfo
    (Linux); None and empty elsewhere.
    """
    if text is None:
        try:
            text = Path("/proc/cpuinfo").read_text(errors="replace")
        except OSError:
            text = ""
    first: dict[str, str] = {}
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        key = key.strip()
        if not sep:
            if first:
                break  # the blank line after the first CPU's block
            continue
        first.setdefault(key, value.strip())
    family, model = first.get("cpu family"), first.get("model")
    return {
        "model name": first.get("model name"),
        "generation": f"family {family} model {model}" if family and model else None,
        "flags": set(first.get("flags", "").split()),
    }
