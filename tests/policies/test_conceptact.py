"""ConceptACT-Transformer and ConceptACT-Heads: concept layer maths, gradients, losses, masking."""

import math

import pytest
import torch

from conceptact.policies.common.concept_loss import concept_loss, smoothed_targets
from conceptact.policies.factory import CONCEPT_METHODS, PAPER_PARAMETER_COUNTS, parameter_table
from conceptact.testing import synthetic_batch

from .conftest import SCHEMA, tiny_policy


def _obs(batch):
    return {k: v for k, v in batch.items() if k.startswith("observation.") or k == "task"}


@pytest.mark.parametrize("method", CONCEPT_METHODS)
def test_concept_predictions_are_distributions(method):
    policy = tiny_policy(method).eval()
    probs = policy.predict_concepts(_obs(synthetic_batch(policy.config, batch_size=3)))
    assert list(probs) == SCHEMA.names
    for name, size in zip(SCHEMA.names, SCHEMA.sizes):
        assert probs[name].shape == (3, size)
        torch.testing.assert_close(probs[name].sum(-1), torch.ones(3))


def test_concept_prediction_is_mean_pooled_attention():
    policy = tiny_policy("conceptact").eval()
    batch = synthetic_batch(policy.config)
    model = policy.model
    cls = model.concept_layer.classes[1]
    captured = {}

    def keep(*args):
        captured["attn"] = type(cls).attention(cls, *args)
        return captured["attn"]

    cls.attention = keep  # on the instance: the layer's call goes through it
    probs = policy.predict_concepts(_obs(batch))
    del cls.attention
    attn = captured["attn"]  # (B, S, C)
    n_tokens = 2 + 2 * 2 * 2  # latent + state + 2 cameras × (64/32)²
    assert attn.shape == (2, n_tokens, 4)
    torch.testing.assert_close(probs["color"], attn.mean(dim=1))


def test_gradients_reach_every_concept_component():
    policy = tiny_policy("conceptact")
    loss, _ = policy(synthetic_batch(policy.config, schema=SCHEMA))
    loss.backward()
    layer = policy.model.concept_layer
    for j, cls in enumerate(layer.classes):
        for name, p in cls.named_parameters():
            assert p.grad is not None and p.grad.abs().sum() > 0, f"class {j} {name} gets no gradient"
    assert layer.proj.weight.grad.abs().sum() > 0


def test_concept_loss_alone_trains_the_concept_embeddings():
    policy = tiny_policy("conceptact", concept_loss="nll")
    batch = synthetic_batch(policy.config, schema=SCHEMA)
    out = policy.model(*policy.processor.observation(batch, torch.device("cpu")), want_concepts=True)
    targets = batch["concepts"]
    loss, _ = concept_loss(out.concepts["probs"], targets, 0.1, "probs")
    loss.backward()
    assert all(c.embeddings.grad.abs().sum() > 0 for c in policy.model.concept_layer.classes)


def test_smoothed_targets_match_the_paper():
    q = smoothed_targets(torch.tensor([2]), 4, 0.1)
    torch.testing.assert_close(q, torch.tensor([[0.025, 0.025, 0.925, 0.025]]))


def test_paper_and_nll_losses_hand_computed():
    p = torch.tensor([[0.7, 0.2, 0.1]])
    t = torch.tensor([[0]])
    q = [1 - 0.1 + 0.1 / 3, 0.1 / 3, 0.1 / 3]
    nll, _ = concept_loss([p], t, 0.1, "probs")
    assert float(nll) == pytest.approx(-sum(qi * math.log(pi) for qi, pi in zip(q, [0.7, 0.2, 0.1])))
    ce, _ = concept_loss([p], t, 0.1, "logits")
    z = sum(math.exp(v) for v in [0.7, 0.2, 0.1])
    assert float(ce) == pytest.approx(-sum(qi * (pi - math.log(z)) for qi, pi in zip(q, [0.7, 0.2, 0.1])))


def test_unknown_concepts_are_masked_out():
    scores = [torch.tensor([[2.0, 0.0], [0.0, 2.0]])]
    full, _ = concept_loss(scores, torch.tensor([[0], [0]]), 0.0, "logits")
    masked, _ = concept_loss(scores, torch.tensor([[0], [-1]]), 0.0, "logits")
    assert float(masked) == pytest.approx(float(torch.nn.functional.cross_entropy(scores[0][:1], torch.tensor([0]))))
    assert float(masked) != pytest.approx(float(full))
    none, _ = concept_loss(scores, torch.tensor([[-1], [-1]]), 0.1, "logits")
    assert float(none) == 0.0


@pytest.mark.parametrize("method", CONCEPT_METHODS)
def test_episode_without_concepts_trains(method):
    policy = tiny_policy(method)
    batch = synthetic_batch(policy.config, schema=SCHEMA)
    batch["concepts"][:] = -1
    loss, metrics = policy(batch)
    assert torch.isfinite(loss) and metrics["concept_loss"] == 0.0


def test_paper_and_nll_give_different_losses():
    torch.manual_seed(0)
    a = tiny_policy("conceptact", concept_loss="paper")
    b = tiny_policy("conceptact", concept_loss="nll")
    b.load_state_dict(a.state_dict())
    batch = synthetic_batch(a.config, schema=SCHEMA)
    assert a(batch)[1]["concept_loss"] != pytest.approx(b(batch)[1]["concept_loss"])


def test_heads_cost_nothing_when_not_asked():
    policy = tiny_policy("conceptact-heads").eval()
    calls = []
    hook = policy.model.concept_heads[0].register_forward_hook(lambda *a: calls.append(1))
    policy.predict_chunk(_obs(synthetic_batch(policy.config)))
    assert not calls
    policy.predict_concepts(_obs(synthetic_batch(policy.config)))
    hook.remove()
    assert calls == [1]


def test_parameter_counts_match_the_paper_within_one_percent():
    table = parameter_table("paper")
    for task, methods in PAPER_PARAMETER_COUNTS.items():
        for method, reference in methods.items():
            if method == "lav-act":  # the paper counts its frozen Voltron; ours is ACT + FiLM (PARAMETER_NOTES)
                film = 2 * (384 * 512 + 512 + 512 * 512 + 512)  # γ and β MLPs, 384-d embedding → 512 channels
                assert table[task][method] == table[task]["act"] + film
                continue
            assert abs(table[task][method] - reference) / reference < 0.01, (task, method, table[task][method])


def test_identity_projection_init_starts_as_the_plain_encoder_layer():
    torch.manual_seed(0)
    policy = tiny_policy("conceptact", concept_proj_init="identity").eval()
    layer = policy.model.concept_layer
    x = torch.randn(2, 6, 32)
    y, _ = layer(x)
    torch.testing.assert_close(y, layer.base(x))  # Y = [I 0 … 0][X; o] = X, the base layer's output
    with pytest.raises(ValueError, match="concept_proj_init='eye'"):
        tiny_policy("conceptact", concept_proj_init="eye")


def test_identity_projection_blocks_get_gradient():
    policy = tiny_policy("conceptact", concept_proj_init="identity")
    loss, _ = policy(synthetic_batch(policy.config, schema=SCHEMA))
    loss.backward()
    grad = policy.model.concept_layer.proj.weight.grad  # (D, (K+1)·D)
    assert grad[:, 32:].abs().sum() > 0  # the concept outputs' blocks learn from the first step


def test_cpu_preset_concept_fields_do_not_reach_plain_act():
    from conceptact.policies import make_config
    from conceptact.policies.act.configuration_act import PRESETS

    PRESETS["_test"] = {"concept_proj_init": "identity", "dim_model": 64, "n_heads": 4}
    try:
        assert make_config("act", "_test", pretrained_backbone=False).dim_model == 64
        assert make_config("conceptact", "_test", concept_schema=SCHEMA).concept_proj_init == "identity"
        with pytest.raises(ValueError, match="policy.concept_proj_init: no such policy field of ACTConfig"):
            make_config("act", "_test", concept_proj_init="identity")  # an explicit override is not filtered
    finally:
        del PRESETS["_test"]


def test_chunk_execution_override_turns_off_the_presets_ensembling():
    from conceptact.policies import make_config

    ensembled = make_config("act", "cpu")
    assert ensembled.temporal_ensemble_coeff == 0.01 and ensembled.n_action_steps == 1
    chunked = make_config("act", "cpu", n_action_steps=5)
    assert chunked.n_action_steps == 5 and chunked.temporal_ensemble_coeff is None
    with pytest.raises(ValueError, match="needs n_action_steps=1"):  # both asked for explicitly: a conflict
        make_config("act", "cpu", n_action_steps=5, temporal_ensemble_coeff=0.01)


def test_cpu_preset_lowers_the_concept_weight_of_concept_methods_only():
    from conceptact.policies import make_config

    for method in ("conceptact", "conceptact-heads"):
        assert make_config(method, "cpu", concept_schema=SCHEMA).concept_weight == 0.05
        assert make_config(method, "paper", concept_schema=SCHEMA).concept_weight == 0.2  # the paper's λ
        assert make_config(method, "cpu", concept_schema=SCHEMA, concept_weight=0.2).concept_weight == 0.2
    assert not hasattr(make_config("act", "cpu"), "concept_weight")


@pytest.mark.parametrize("pre_norm", [True, False])
def test_memory_is_normalised_after_the_concept_layer_in_either_norm_placement(pre_norm):
    torch.manual_seed(0)
    policy = tiny_policy("conceptact", pre_norm=pre_norm, concept_proj_init="xavier").eval()
    model = policy.model
    assert isinstance(model.encoder.norm, torch.nn.Identity)  # no norm between the standard layers and it
    tokens = 3.0 * torch.randn(2, 6, 32) + 1.0
    memory, _ = model.encode(tokens, torch.zeros_like(tokens), want_concepts=False)
    if pre_norm:  # the stack's final LayerNorm acts on what the decoder reads
        torch.testing.assert_close(memory.mean(-1), torch.zeros(2, 6), atol=1e-5, rtol=0)
        torch.testing.assert_close(memory.std(-1, unbiased=False), torch.ones(2, 6), atol=1e-3, rtol=0)
    else:  # post-norm layers end normalised themselves; the projection's output is the memory as is
        y, _ = model.concept_layer(model.encoder(tokens, pos=torch.zeros_like(tokens)), torch.zeros_like(tokens))
        torch.testing.assert_close(memory, y)


@pytest.mark.parametrize("method", CONCEPT_METHODS)
def test_concept_weight_schedule_along_the_steps(method):
    """λ = 0.05 until step 1000, linear to 0.2 at step 3000, then 0.2; the loss uses the trainer's step."""
    policy = tiny_policy(method, concept_weight=0.2, concept_weight_start=0.05, concept_weight_ramp=[1000, 3000])
    cfg = policy.config
    assert cfg.concept_weight_ramp == (1000, 3000)
    expected = {0: 0.05, 1000: 0.05, 1500: 0.0875, 2000: 0.125, 3000: 0.2, 5000: 0.2, None: 0.2}
    for step, weight in expected.items():
        assert cfg.concept_weight_at(step) == pytest.approx(weight), step
    batch = synthetic_batch(cfg, batch_size=2, schema=SCHEMA)
    for step in (0, 2000, 4000):
        policy.training_step = step
        torch.manual_seed(0)
        loss, metrics = policy(batch)
        assert metrics["concept_weight"] == pytest.approx(cfg.concept_weight_at(step))
        act_part = metrics["l1_loss"] + cfg.kl_weight * metrics["kl_loss"]
        assert loss.item() == pytest.approx(act_part + metrics["concept_weight"] * metrics["concept_loss"], rel=1e-5)
    constant = tiny_policy(method, concept_weight=0.2).config
    assert constant.concept_weight_at(0) == constant.concept_weight_at(10**6) == 0.2


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"concept_weight_start": 0.05}, "go together"),
        ({"concept_weight_ramp": [0, 10]}, "go together"),
        ({"concept_weight_start": 0.05, "concept_weight_ramp": [10, 5]}, r"0 ≤ first ≤ last"),
        ({"concept_weight_start": -1.0, "concept_weight_ramp": [0, 5]}, "concept_weight_start ≥ 0"),
    ],
)
def test_concept_weight_schedule_errors_name_the_fields(fields, message):
    with pytest.raises(ValueError, match=message):
        tiny_policy("conceptact", **fields)


def test_lr_concept_puts_the_concept_attention_in_its_own_group():
    policy = tiny_policy("conceptact", lr=2e-4, lr_concept=5e-3)
    groups = {g["name"]: g for g in policy.get_optim_params()}
    assert sorted(groups) == ["backbone", "concept", "main"]
    concept = {id(p) for p in policy.model.concept_layer.classes.parameters()}
    assert {id(p) for p in groups["concept"]["params"]} == concept and groups["concept"]["lr"] == 5e-3
    assert not concept & {id(p) for p in groups["main"]["params"]}  # no parameter stepped twice
    seen = [id(p) for g in groups.values() for p in g["params"]]
    assert sorted(seen) == sorted(id(p) for p in policy.parameters() if p.requires_grad)
    assert id(policy.model.concept_layer.proj.weight) in {id(p) for p in groups["main"]["params"]}
    assert [g["name"] for g in tiny_policy("conceptact").get_optim_params()] == ["main", "backbone"]  # unset
    with pytest.raises(ValueError, match="lr_concept=0"):
        tiny_policy("conceptact", lr_concept=0)


def test_the_concept_layer_is_the_papers_formula_in_its_cheaper_order():
    """Y = W_proj [X; W_O(α^(1) V_1) + b_O; …] + b, written out token by token, against the layer's folded
    computation (the D × D maps applied to the values), for free and for forced attention.
    """
    policy = tiny_policy("conceptact").eval()
    layer = policy.model.concept_layer
    x, pos = torch.randn(2, 10, 32), torch.randn(2, 10, 32)
    h = layer.base(x, pos=pos)
    outputs = [h]
    for cls in layer.classes:
        q, k, v = cls.q(h), cls.k(cls.embeddings), cls.v(cls.embeddings)
        outputs.append(cls.out(torch.softmax(q @ k.T / math.sqrt(32), dim=-1) @ v))
    y, _ = layer(x, pos)
    torch.testing.assert_close(y, layer.proj(torch.cat(outputs, dim=-1)), rtol=1e-5, atol=1e-5)
    policy.intervene({"target": "B", "color": "uniform"})
    forced = [h]
    for cls in layer.classes:
        attn = cls.forced.expand(2, 10, -1) if cls.forced is not None else None
        if attn is None:
            attn = torch.softmax(cls.q(h) @ cls.k(cls.embeddings).T / math.sqrt(32), dim=-1)
        forced.append(cls.out(attn @ cls.v(cls.embeddings)))
    y, _ = layer(x, pos)
    torch.testing.assert_close(y, layer.proj(torch.cat(forced, dim=-1)), rtol=1e-5, atol=1e-5)
