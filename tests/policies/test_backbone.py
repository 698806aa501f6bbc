"""Backbones and initialisation: shapes, errors, and which parameters get Xavier."""

import math

import pytest
import torch

from conceptact.policies import CONCEPT_METHODS
from conceptact.policies.common.backbone import ConvBackbone

from .conftest import tiny_config, tiny_policy


def test_small_cnn_gives_resnet18s_feature_map_size():
    net = ConvBackbone((8, 8, 16, 16, 32))
    out = net(torch.zeros(2, 3, 96, 128))
    assert out.shape == (2, 32, 3, 4) and net.out_channels == 32


def test_small_cnn_policy_trains_and_learns(method):
    torch.manual_seed(0)
    policy = tiny_policy(method, vision_backbone="cnn", backbone_channels=(8, 16, 16), lr=1e-3, lr_backbone=1e-3)
    from conceptact.testing import synthetic_batch

    batch = synthetic_batch(policy.config, 4, policy.config.schema if method in CONCEPT_METHODS else None)
    optimizer = torch.optim.AdamW(policy.get_optim_params())
    losses = []
    for _ in range(15):
        loss, _ = policy(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.7 * losses[0]
    backbone = [g for g in policy.get_optim_params() if g["name"] == "backbone"][0]
    assert backbone["params"], "the CNN's parameters must land in the backbone group"


def test_cnn_backbone_errors_name_the_field():
    with pytest.raises(ValueError, match="pretrained_backbone=false"):
        tiny_policy("act", vision_backbone="cnn", pretrained_backbone=True)
    with pytest.raises(ValueError, match="backbone_channels"):
        tiny_policy("act", vision_backbone="cnn", backbone_channels=())
    with pytest.raises(ValueError, match="expected one of"):
        tiny_policy("act", vision_backbone="vgg")


def _xavier_bound(p: torch.Tensor) -> float:
    fan_out, fan_in = p.shape[0], p.shape[1] * (p[0][0].numel() if p.dim() > 2 else 1)
    return math.sqrt(6.0 / (fan_in + fan_out))


def test_xavier_only_on_transformer_layers_embeddings_stay_standard_normal(method):
    torch.manual_seed(0)
    model = tiny_policy(method, chunk_size=100, n_action_steps=100, dim_model=64).model
    # Queries: nn.Embedding's N(0, 1), as ACT/LeRobot leave them (Xavier would give std ≈ 0.14 here).
    assert 0.9 < float(model.query_pos.weight.detach().std()) < 1.1
    w = model.encoder.layers[0].ff.net[0].weight.detach()  # (ff, D): Xavier-uniform, so its bound is the Xavier bound
    assert float(w.abs().max()) <= _xavier_bound(w) + 1e-6
    assert float(w.abs().max()) > 0.9 * _xavier_bound(w)
    w = model.decoder.layers[0].ff.net[0].weight.detach()
    assert float(w.abs().max()) > 0.9 * _xavier_bound(w)
    # Input projections keep PyTorch's default (Kaiming-uniform, bound 1/sqrt(fan_in)), not Xavier.
    w = model.state_proj.weight.detach()  # (D, 6)
    assert float(w.abs().max()) <= 1 / math.sqrt(w.shape[1]) + 1e-6
    if method == "conceptact":
        w = model.concept_layer.proj.weight.detach()  # the concept layer is part of the encoder: Xavier
        assert float(w.abs().max()) > 0.9 * _xavier_bound(w)


def test_backbone_channels_round_trip_through_the_config():
    config = tiny_config("act", vision_backbone="cnn", backbone_channels=[8, 16])
    assert config.backbone_channels == (8, 16)
    assert type(config).from_dict(config.to_dict()) == config
