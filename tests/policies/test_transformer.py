"""The hand-written transformer pieces against what they replace: torch's attention and dropout."""

import pytest
import torch
from torch import nn

from conceptact.policies.common import transformer
from conceptact.policies.common.dropout import Dropout, dropout, keep_mask
from conceptact.policies.common.transformer import Attention, Encoder, EncoderLayer

D, H = 16, 4


def _pair(dropout_p: float = 0.0) -> tuple[Attention, nn.MultiheadAttention]:
    torch.manual_seed(0)
    ours = Attention(D, H, dropout_p)
    torch.manual_seed(0)
    theirs = nn.MultiheadAttention(D, H, dropout=dropout_p, batch_first=True)
    return ours, theirs


def test_attention_initialises_and_names_parameters_as_torch_does():
    ours, theirs = _pair()
    assert ours.state_dict().keys() == theirs.state_dict().keys()  # checkpoints and LeRobot weights load
    for name, value in theirs.state_dict().items():
        assert torch.equal(ours.state_dict()[name], value), name  # same draws in the same order


@pytest.mark.parametrize("kind", ["self", "cross"])
@pytest.mark.parametrize("training", [False, True])
def test_attention_matches_torch_multihead_attention(kind, training):
    ours, theirs = _pair()
    ours.train(training)
    theirs.train(training)
    g = torch.Generator().manual_seed(1)
    x = torch.randn(3, 7, D, generator=g, requires_grad=True)
    pos = torch.randn(3, 7, D, generator=g)
    memory = torch.randn(3, 5, D, generator=g)
    pad = torch.zeros(3, 5 if kind == "cross" else 7, dtype=torch.bool)
    pad[1, -2:] = True
    if kind == "self":
        q = k = x + pos
        args = (q, k, x)
    else:
        args = (x + pos, memory + 1.0, memory)
    got = ours(*args, key_padding_mask=pad)
    want = theirs(*args, key_padding_mask=pad, need_weights=False)[0]
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    (g_ours,) = torch.autograd.grad(got.square().sum(), x)
    (g_theirs,) = torch.autograd.grad(want.square().sum(), x)
    torch.testing.assert_close(g_ours, g_theirs, rtol=1e-5, atol=1e-6)


def test_attention_dropout_path_is_softmax_attention_when_nothing_is_dropped(monkeypatch):
    ours, _ = _pair(dropout_p=0.5)
    x = torch.randn(2, 6, D)
    pad = torch.tensor([[False] * 6, [False] * 4 + [True] * 2])
    ours.eval()
    want = ours(x, x, x, key_padding_mask=pad)  # scaled_dot_product_attention, no dropout
    ours.train()
    monkeypatch.setattr(transformer, "dropout", lambda t, p: t)
    torch.testing.assert_close(ours(x, x, x, key_padding_mask=pad), want, rtol=1e-5, atol=1e-6)


def test_attention_dropout_drops_weights_in_training_only():
    ours, _ = _pair(dropout_p=0.5)
    x = torch.randn(2, 6, D)
    ours.train()
    assert not torch.allclose(ours(x, x, x), ours(x, x, x))
    ours.eval()
    torch.testing.assert_close(ours(x, x, x), ours(x, x, x))


@pytest.mark.parametrize("pre_norm", [False, True])
def test_rows_gives_the_first_rows_of_the_full_output(pre_norm):
    torch.manual_seed(0)
    encoder = Encoder([EncoderLayer(D, H, 32, 0.0, "relu", pre_norm) for _ in range(3)], D, pre_norm)
    x, pos = torch.randn(4, 9, D), torch.randn(4, 9, D)
    pad = torch.zeros(4, 9, dtype=torch.bool)
    pad[0, -3:] = True
    full = encoder(x, pos=pos, key_padding_mask=pad)
    first = encoder(x, pos=pos, key_padding_mask=pad, rows=1)
    assert first.shape == (4, 1, D)
    torch.testing.assert_close(first, full[:, :1], rtol=1e-5, atol=1e-6)


# --- dropout ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("p", [0.1, 0.5, 0.9])
def test_keep_mask_keeps_each_entry_with_probability_one_minus_p(p):
    torch.manual_seed(0)
    n = 1_000_001  # odd: the last int32 draw is half used
    keep = keep_mask((n,), p).double()
    sigma = (p * (1 - p) / (n / 2)) ** 0.5
    # Both int16 halves of each draw (the low and the high one have different thresholds) on their own,
    # and neighbours independent of each other.
    assert abs(keep[0::2].mean() - (1 - p)) < 5 * sigma
    assert abs(keep[1::2].mean() - (1 - p)) < 5 * sigma
    both = (keep[0:-1:2] * keep[1::2]).mean()
    assert abs(both - (1 - p) ** 2) < 5 * sigma


def test_dropout_preserves_the_mean_and_routes_gradients_through_kept_entries():
    torch.manual_seed(0)
    x = torch.full((400, 500), 2.0, requires_grad=True)
    y = dropout(x, 0.1)
    kept = y != 0
    assert abs(float(y.detach().mean()) - 2.0) < 0.01
    assert torch.allclose(y[kept], y[kept][0]) and float(y[kept][0].detach()) == pytest.approx(2.0 / 0.9, rel=1e-4)
    y.sum().backward()
    assert torch.equal(x.grad != 0, kept)


def test_dropout_is_the_identity_in_eval_and_at_zero_and_reproducible_from_the_seed():
    x = torch.randn(33, 17)
    module = Dropout(0.3)
    assert isinstance(module, nn.Dropout) and module.p == 0.3
    module.eval()
    assert module(x) is x
    assert dropout(x, 0.0) is x
    torch.manual_seed(5)
    a = dropout(x, 0.3)
    torch.manual_seed(5)
    assert torch.equal(a, dropout(x, 0.3))
    assert dropout(x, 1.0).abs().sum() == 0
