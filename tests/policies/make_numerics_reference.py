"""Writes ``data/numerics_reference.safetensors``: the frozen numerics of every method that
``test_numerics.py`` holds later code to (loss terms, every gradient, the inference chunk).

Run it only when a change is *meant* to alter the arithmetic, and say so in the commit:

    .venv/bin/python -m tests.policies.make_numerics_reference
"""

from pathlib import Path

import torch
from safetensors.torch import save_file

import conceptact  # noqa: F401  (the thread policy, as the CLI sets it)
from conceptact.policies import POLICIES
from tests.policies.numerics_cases import CASES, case_batch, case_policy, run_case

OUT = Path(__file__).parent / "data" / "numerics_reference.safetensors"


def main() -> None:
    tensors: dict[str, torch.Tensor] = {}
    for case in CASES:
        for method in POLICIES:
            policy = case_policy(method, case)
            for k, v in run_case(policy, case_batch(policy.config)).items():
                tensors[f"{case}/{method}/{k}"] = v.contiguous()
    OUT.parent.mkdir(exist_ok=True)
    save_file(tensors, OUT, metadata={"torch": torch.__version__})
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB, {len(tensors)} tensors)")


if __name__ == "__main__":
    main()
