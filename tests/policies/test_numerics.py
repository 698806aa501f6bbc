"""Speed work must not change what the models compute: every method's loss terms, gradients and inference
chunk match the frozen reference (``make_numerics_reference.py``) to float32 round-off.

Tolerances: 1e-5 relative for losses and the chunk; for each gradient, 1e-4 relative (plus 1e-7 absolute) on
its norm and 1e-4 of that norm on its projection, since sums over many terms reorder between kernels and CPUs.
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

        def msg(m, key=key):
            return f"{key}: {m}"

        if key.startswith("grad/"):  # [norm, projection on a fixed random direction]
            torch.testing.assert_close(got[key][0], want[0], rtol=1e-4, atol=1e-7, msg=msg)
            # The projection's spread is the norm: measured against its own value, a near-cancelling draw
            # (0.0007 for a norm of 0.42) turns the CPU's rounding into a relative error of 2e-4.
            torch.testing.assert_close(got[key][1], want[1], rtol=0, atol=1e-4 * float(want[0]) + 1e-7, msg=msg)
        else:
            torch.testing.assert_close(got[key], want, rtol=1e-5, atol=1e-7, msg=msg)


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
