"""LAV-ACT's parts: the offline text encoder, the embedding cache, FiLM."""

import socket

import pytest
import torch

from conceptact.policies.lav_act import text_encoder
from conceptact.policies.lav_act.film import FiLM
from conceptact.policies.lav_act.text_encoder import DescriptionEmbeddings, TextEncoderUnavailable

pytest.importorskip("transformers", reason="the language extra is part of the dev install")


@pytest.fixture
def no_network(monkeypatch):
    """Any attempt to open a connection fails the test: the encoder must come from local files."""

    def refuse(*args, **kwargs):
        raise AssertionError(f"network access attempted: {args[:2]}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("TRANSFORMERS_OFFLINE", "1")


def test_minilm_loads_offline_and_embeds_sentences_by_meaning(no_network):
    embed = DescriptionEmbeddings("minilm")
    e = embed(
        [
            "Pick up the red cube and place it in area A",
            "Grab the red cube and put it into zone A",
            "The weather in Paris is mild today",
        ]
    )
    assert e.shape == (3, 384) and e.dtype == torch.float32
    torch.testing.assert_close(e.norm(dim=-1), torch.ones(3))
    similar, unrelated = float(e[0] @ e[1]), float(e[0] @ e[2])
    assert similar > 0.8 and unrelated < 0.3


class _Counting:
    dim = 4

    def __init__(self):
        self.calls = []

    def __call__(self, texts):
        self.calls.append(list(texts))
        return torch.stack([torch.full((4,), float(len(t))) for t in texts])


def test_each_distinct_description_is_encoded_once(monkeypatch):
    fake = _Counting()
    monkeypatch.setattr(text_encoder, "load_text_encoder", lambda name: fake)
    embed = DescriptionEmbeddings("minilm")
    first = embed(["a b", "abc", "a b"])
    second = embed(["abc", "a b"])
    assert fake.calls == [["a b", "abc"]]  # one batch of the two distinct ones, never again
    torch.testing.assert_close(first[0], second[1])
    restored = DescriptionEmbeddings("minilm", known=embed.known)  # as from a checkpoint
    restored(["a b"])
    assert len(fake.calls) == 1  # known descriptions need no encoder at all


def test_missing_descriptions_and_unavailable_encoders_fail_clearly():
    embed = DescriptionEmbeddings("minilm", known={"x": torch.zeros(384)})
    with pytest.raises(ValueError, match="non-empty task description"):
        embed(["x", ""])
    with pytest.raises(ValueError, match="non-empty task description"):
        embed([None])
    with pytest.raises(TextEncoderUnavailable, match="voltron.*offline.*text_encoder=minilm"):
        DescriptionEmbeddings("voltron")(["pick up the cube"])
    with pytest.raises(ValueError, match="expected one of"):
        DescriptionEmbeddings("bert")


def test_film_starts_as_the_identity_and_then_depends_on_the_condition():
    torch.manual_seed(0)
    film = FiLM(cond_dim=8, channels=5, hidden=16)
    x, cond = torch.randn(3, 5, 2, 4), torch.randn(3, 8)
    assert torch.equal(film(x, cond), x)
    optimizer = torch.optim.SGD(film.parameters(), lr=0.1)
    for _ in range(3):
        optimizer.zero_grad()
        (film(x, cond) - 2.0).square().mean().backward()
        optimizer.step()
    out = film(x, cond)
    assert not torch.allclose(out, x)
    assert not torch.allclose(film(x, cond.flip(0))[0], out[0])  # another condition, another modulation


# --- the policy -----------------------------------------------------------------------------------------
def _lav(**overrides):
    from .conftest import tiny_policy

    return tiny_policy("lav-act", **overrides)


def _obs(batch, task=None):
    obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
    if task is not None:
        obs["task"] = [task] * len(batch["observation.state"])
    return obs


def test_two_descriptions_give_two_behaviours_after_a_few_steps():
    from conceptact.testing import SYNTHETIC_DESCRIPTIONS, synthetic_batch

    torch.manual_seed(0)
    policy = _lav(lr=3e-3, use_vae=False)  # no style latent to explain the targets: only the description can
    batch = synthetic_batch(policy.config, 4)  # samples alternate between the two descriptions
    batch = {k: v[:1].repeat(4, *([1] * (v.dim() - 1))) if torch.is_tensor(v) else v for k, v in batch.items()}
    sign = torch.tensor([1.0, -1.0, 1.0, -1.0])[:, None, None]
    batch["action"] = sign.expand_as(batch["action"]).clone()  # one observation; A → +1, B → −1
    policy.eval()
    a, b = (policy.predict_chunk(_obs(batch, t)) for t in SYNTHETIC_DESCRIPTIONS)
    torch.testing.assert_close(a, b)  # FiLM starts as the identity: the description changes nothing yet
    optimizer = torch.optim.AdamW(policy.get_optim_params())
    policy.train()
    for _ in range(30):
        loss, _ = policy(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.eval()
    a, b = (policy.predict_chunk(_obs(batch, t)) for t in SYNTHETIC_DESCRIPTIONS)
    assert float((a - b).mean()) > 0.5  # the same images and state, told apart by the description alone


def test_generic_mode_gives_every_episode_one_embedding():
    from conceptact.testing import SYNTHETIC_DESCRIPTIONS, synthetic_batch

    policy = _lav(description_mode="generic", generic_description="Pick up the object").eval()
    batch = synthetic_batch(policy.config, 3)
    assert policy.descriptions(batch) == ["Pick up the object"] * 3
    a, b = (policy.predict_chunk(_obs(batch, t)) for t in SYNTHETIC_DESCRIPTIONS)
    assert torch.equal(a, b)
    assert set(policy.embeddings.known) == {"Pick up the object"}
    policy.reset()
    policy.select_action(_obs(batch))  # no task field needed in generic mode


def test_a_missing_description_at_deployment_is_a_clear_error():
    from conceptact.testing import synthetic_batch

    policy = _lav().eval()
    batch = synthetic_batch(policy.config, 1)
    with pytest.raises(KeyError, match="needs each episode's description in the 'task' field"):
        policy.select_action({k: v[0] for k, v in _obs(batch).items()})
    with pytest.raises(ValueError, match="non-empty task description"):
        policy.select_action({**{k: v[0] for k, v in _obs(batch).items()}, "task": "  "})


def test_a_checkpoint_carries_its_embeddings(tmp_path, monkeypatch):
    from conceptact.policies import load_policy
    from conceptact.testing import SYNTHETIC_DESCRIPTIONS, synthetic_batch

    policy = _lav().eval()
    batch = synthetic_batch(policy.config, 2)
    obs = _obs(batch, SYNTHETIC_DESCRIPTIONS[1])
    expected = policy.predict_chunk(obs)
    policy.save_pretrained(tmp_path / "ckpt")

    def no_encoder(name):
        raise AssertionError("a description seen in training must not need the text encoder")

    monkeypatch.setattr(text_encoder, "load_text_encoder", no_encoder)
    loaded = load_policy(tmp_path / "ckpt")
    torch.testing.assert_close(loaded.predict_chunk(obs), expected)
    assert loaded.config.description_mode == "specific"
