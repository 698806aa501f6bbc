"""The concept-signal levers of ConceptACT's config (issue 49): each changes what it says and nothing else, and
configs saved before them load with the layer as it was.
"""

import dataclasses

import pytest
import torch

from conceptact.testing import synthetic_batch

from .conftest import SCHEMA, tiny_config, tiny_policy


def _obs(batch):
    return {k: v for k, v in batch.items() if k.startswith("observation.")}


def _built(**overrides):
    torch.manual_seed(0)
    return tiny_policy("conceptact", **overrides)


def test_normal_embedding_init_changes_the_embeddings_alone():
    base, normal = _built(), _built(concept_embedding_init="normal", concept_embedding_std=1.0)
    a, b = base.state_dict(), normal.state_dict()
    changed = {k for k in a if not torch.equal(a[k], b[k])}
    assert changed == {f"model.concept_layer.classes.{j}.embeddings" for j in range(len(SCHEMA.classes))}
    stds = torch.cat([c.embeddings.flatten() for c in normal.model.concept_layer.classes]).detach().std()
    xavier = torch.cat([c.embeddings.flatten() for c in base.model.concept_layer.classes]).detach().std()
    assert 0.8 < float(stds) < 1.2 and float(xavier) < 0.5  # Xavier on (C, 32) starts them far smaller
    small = _built(concept_embedding_init="normal", concept_embedding_std=0.1)
    assert float(torch.cat([c.embeddings.flatten() for c in small.model.concept_layer.classes]).std()) < 0.15


@pytest.mark.parametrize("arrangement", ["after", "beside"])
def test_residual_projection_init_passes_x_and_opens_the_concept_blocks(arrangement):
    xavier = _built(concept_arrangement=arrangement, concept_proj_init="xavier")
    residual = _built(concept_arrangement=arrangement, concept_proj_init="residual").eval()
    a, b = xavier.state_dict(), residual.state_dict()
    changed = {k for k in a if not torch.equal(a[k], b[k])}
    assert changed == {"model.concept_layer.proj.weight", "model.concept_layer.proj.bias"}  # the same draws else
    proj = residual.model.concept_layer.proj
    torch.testing.assert_close(proj.weight[:, :32], torch.eye(32))  # X (beside: A) passes unchanged
    assert not proj.bias.any()
    torch.testing.assert_close(proj.weight[:, 32:], xavier.model.concept_layer.proj.weight[:, 32:])  # Xavier's
    obs = _obs(synthetic_batch(residual.config, batch_size=2))
    residual.intervene({"target": "A"})
    forced_a = residual.predict_chunk(obs)
    residual.intervene({"target": "B"})
    assert (residual.predict_chunk(obs) - forced_a).abs().max() > 1e-4  # the branch reaches the chunk at once
    with pytest.raises(ValueError, match="concept_proj_init='open': expected one of 'xavier', 'identity', 'residual'"):
        tiny_config("conceptact", concept_proj_init="open")


def test_positions_in_the_concept_queries_change_the_readings_not_the_shapes():
    base = _built().eval()
    placed = _built(concept_query_position=True).eval()
    placed.load_state_dict(base.state_dict())  # the same weights: only the queries differ
    obs = _obs(synthetic_batch(base.config, batch_size=3))
    a, b = base.predict_concepts(obs), placed.predict_concepts(obs)
    assert all(a[k].shape == b[k].shape for k in a)
    assert any(not torch.allclose(a[k], b[k]) for k in a)
    assert base.predict_chunk(obs).shape == placed.predict_chunk(obs).shape


@pytest.mark.parametrize("pool", ["first", "scene"])
def test_the_pooled_token_set_is_the_one_named(pool):
    policy = _built(concept_pool=pool).eval()
    cls = policy.model.concept_layer.classes[1]
    captured = {}

    def keep(*args):
        captured["attn"] = type(cls).attention(cls, *args)
        return captured["attn"]

    cls.attention = keep  # on the instance: the layer's call goes through it
    probs = policy.predict_concepts(_obs(synthetic_batch(policy.config)))["color"]
    del cls.attention
    attn = captured["attn"]  # (B, S, C): [latent, state, scene's 2×2 tokens, wrist's 2×2]
    expected = attn[:, :1].mean(1) if pool == "first" else attn[:, 2:6].mean(1)
    torch.testing.assert_close(probs, expected)
    assert not torch.allclose(probs, attn.mean(1))


def test_the_options_are_checked_and_old_configs_load_as_before():
    with pytest.raises(ValueError, match="concept_pool='scene': no camera named 'scene'"):
        tiny_config("conceptact", concept_pool="scene", cameras=("top",))
    with pytest.raises(ValueError, match="concept_embedding_std"):
        tiny_config("conceptact", concept_embedding_std=0.0)
    config = tiny_config("conceptact")
    saved = config.to_dict()
    new = {"concept_embedding_init", "concept_embedding_std", "concept_query_position", "concept_pool"}
    new |= {"concept_arrangement"}
    assert new <= set(saved)
    old = type(config).from_dict({k: v for k, v in saved.items() if k not in new})  # written before the levers
    assert dataclasses.asdict(old) == dataclasses.asdict(config)
    assert (old.concept_embedding_init, old.concept_query_position, old.concept_pool) == ("xavier", False, "all")
    assert old.concept_arrangement == "after"


def test_the_beside_arrangement_is_the_hand_computed_layer():
    """One post-norm layer by hand: self-attention beside the pooled, broadcast class features (the fork's)."""
    policy = _built(concept_arrangement="beside", concept_query_position=True).eval()
    layer = policy.model.concept_layer
    x, pos = torch.randn(2, 10, 32), torch.randn(2, 10, 32)
    q = x + pos
    attended = layer.self_attn(q, q, x)
    features, attention = [], []
    for cls in layer.classes:
        k, v = cls.k(cls.embeddings), cls.v(cls.embeddings)
        a = torch.softmax(cls.q(q) @ k.T / 32**0.5, dim=-1)  # the queries carry the positions
        attention.append(a)
        features.append(cls.out(a @ v)[:, 2:6].mean(1))  # pooled over the named tokens only
    summary = layer.combine(torch.cat(features, -1))[:, None].expand(-1, 10, -1)
    h = layer.norm1(x + torch.relu(layer.proj(torch.cat([attended, summary], -1))))
    expected = layer.norm2(h + layer.ff(h))
    y, got = layer(x, pos, slice(2, 6))
    torch.testing.assert_close(y, expected)
    for a, b in zip(got, attention):
        torch.testing.assert_close(a, b)


def test_beside_trains_every_concept_component_and_its_concepts_reach_the_chunk():
    policy = _built(concept_arrangement="beside")
    assert not hasattr(policy.model.concept_layer, "base")  # the layer is its own encoder layer
    loss, _ = policy(synthetic_batch(policy.config, schema=SCHEMA))
    loss.backward()
    layer = policy.model.concept_layer
    for name, p in layer.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, f"{name} gets no gradient"
    policy.eval()
    obs = _obs(synthetic_batch(policy.config, batch_size=2))
    base = policy.predict_chunk(obs)
    policy.intervene({"target": "A"})
    forced_a = policy.predict_chunk(obs)
    policy.intervene({"target": "B"})
    forced_b = policy.predict_chunk(obs)
    policy.intervene({})
    torch.testing.assert_close(policy.predict_chunk(obs), base)
    assert (forced_a - forced_b).abs().max() > 1e-4  # the broadcast summary carries the forced value


def test_beside_with_the_identity_init_starts_with_its_concept_half_closed():
    policy = _built(concept_arrangement="beside", concept_proj_init="identity").eval()
    weight = policy.model.concept_layer.proj.weight  # (D, 2D)
    torch.testing.assert_close(weight[:, :32], torch.eye(32))
    assert not weight[:, 32:].any()
    obs = _obs(synthetic_batch(policy.config, batch_size=2))
    policy.intervene({"target": "A"})
    forced_a = policy.predict_chunk(obs)
    policy.intervene({"target": "B"})
    torch.testing.assert_close(policy.predict_chunk(obs), forced_a)  # no concept reaches the actions yet


def test_beside_is_checked_and_has_no_trunk_parameter_in_its_layer():
    with pytest.raises(ValueError, match="concept_arrangement='side'"):
        tiny_config("conceptact", concept_arrangement="side")
    policy = _built(concept_arrangement="beside")
    names = {n for n, p in policy.named_parameters() if any(p is q for q in policy.trunk_parameters())}
    assert names and not any(n.startswith("model.concept_layer.") for n in names)
    assert policy.concept_signal(synthetic_batch(policy.config, schema=SCHEMA)) > 0
