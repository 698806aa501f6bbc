"""Speed work must not change what the models compute: every method's loss terms, gradients and inference
chunk match the frozen reference (``make_numerics_reference.py``) to float32 round-off.

Tolerances: 1e-5 relative for losses and the chunk, 1e-4 relative (plus 1e-7 absolute) for gradient
summaries, whose sums over many terms reorder between kernels.
"""

from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from conceptact.policies import POLICIES
from tests.policies.numerics_cases import CASES, case_batch, case_policy, run_case

REFERENCE = load_file(Path(__file__).parent / "data" / "numerics_reference.safetensors")


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("method", sorted(POLICIES))
def test_loss_gradients_and_chunk_match_the_reference(method, case):
    policy = case_policy(method, case)
    got = run_case(policy, case_batch(policy.config))
    prefix = f"{case}/{method}/"
    expected = {k[len(prefix) :]: v for k, v in REFERENCE.items() if k.startswith(prefix)}
    assert sorted(got) == sorted(expected)  # the same metrics, and a gradient for the same parameters
    assert any(k.startswith("grad/backbone.") for k in got) and any(k.startswith("grad/vae_") for k in got)
    for key, want in expected.items():
        rtol, atol = (1e-4, 1e-7) if key.startswith("grad/") else (1e-5, 1e-7)
        torch.testing.assert_close(got[key], want, rtol=rtol, atol=atol, msg=lambda m, key=key: f"{key}: {m}")


@pytest.mark.parametrize("decoder_layers", [1, 2])
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("method", sorted(POLICIES))
def test_decoding_the_first_steps_only_gives_the_full_chunks_first_steps(method, case, decoder_layers):
    policy = case_policy(method, case, n_decoder_layers=decoder_layers).eval()
    obs = {k: v for k, v in case_batch(policy.config).items() if k.startswith("observation.") or k == "task"}
    full = policy.predict_chunk(obs)
    first = policy.predict_chunk(obs, steps=3)
    assert first.shape == (full.shape[0], 3, full.shape[2])
    torch.testing.assert_close(first, full[:, :3], rtol=1e-5, atol=1e-6)
