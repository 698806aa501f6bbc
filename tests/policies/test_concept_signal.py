"""The concept signal: how hard the concept loss pushes on the shared trunk, against the action loss."""

import pytest
import torch

from conceptact.testing import synthetic_batch

from .conftest import SCHEMA, tiny_policy


def _signal(policy, batch, seed=0):
    torch.manual_seed(seed)  # the VAE's sample: each call sees the same draw
    return policy.concept_signal(batch)


@pytest.mark.parametrize("method", ["conceptact", "conceptact-heads"])
def test_the_signal_is_zero_at_lambda_zero_and_linear_in_lambda(method):
    values = {}
    for weight in (0.0, 0.1, 0.3):
        policy = tiny_policy(method, concept_weight=weight)
        torch.manual_seed(1)
        policy.load_state_dict(tiny_policy(method).state_dict())  # the same weights at every λ
        values[weight] = _signal(policy, synthetic_batch(policy.config, batch_size=4, schema=SCHEMA))
    assert values[0.0] == 0.0
    assert values[0.1] > 0 and values[0.3] == pytest.approx(3 * values[0.1], rel=1e-6)


def test_the_signal_leaves_the_gradients_and_counts_only_the_trunk():
    policy = tiny_policy("conceptact", concept_weight=0.2)
    batch = synthetic_batch(policy.config, batch_size=4, schema=SCHEMA)
    for p in policy.parameters():
        p.grad = torch.ones_like(p)
    assert _signal(policy, batch) > 0
    assert all(torch.equal(p.grad, torch.ones_like(p)) for p in policy.parameters())
    names = {n for n, p in policy.named_parameters() if any(p is q for q in policy.trunk_parameters())}
    assert any(n.startswith("model.backbone.") for n in names) and any(n.startswith("model.encoder.") for n in names)
    assert not any(n.startswith(("model.decoder.", "model.concept_layer.classes.", "model.action_head")) for n in names)
    assert any(n.startswith("model.concept_layer.base.") for n in names)  # the concept layer's encoder layer
