"""The contract every policy meets: build, train step, inference without concepts, save/load."""

import pytest
import torch

from conceptact.constants import CONCEPTS, image_key
from conceptact.policies import CONCEPT_METHODS, load_policy
from conceptact.policies.common.pretrained import CheckpointError
from conceptact.testing import synthetic_batch

from .conftest import SCHEMA, tiny_config, tiny_policy


def _obs(batch, index=None):
    obs = {k: v for k, v in batch.items() if k.startswith("observation.") or k == "task"}
    return obs if index is None else {k: v[index] for k, v in obs.items()}


@pytest.mark.parametrize("cameras", [("scene",), ("scene", "wrist")])
def test_output_shapes(method, cameras):
    policy = tiny_policy(method, cameras=cameras)
    batch = synthetic_batch(policy.config, batch_size=3, schema=SCHEMA)
    loss, metrics = policy(batch)
    assert loss.dim() == 0 and torch.isfinite(loss)
    assert {"loss", "l1_loss", "kl_loss"} <= set(metrics)
    policy.eval()
    chunk = policy.predict_chunk(_obs(batch))
    assert chunk.shape == (3, 5, 6)
    assert policy.select_action(_obs(batch, 0)).shape == (6,)
    policy.reset()
    assert policy.select_action(_obs(batch)).shape == (3, 6)


def test_training_step_reports_concept_metrics(method):
    policy = tiny_policy(method)
    _, metrics = policy(synthetic_batch(policy.config, schema=SCHEMA))
    if method in CONCEPT_METHODS:
        assert "concept_loss" in metrics
        assert {f"concept_acc/{n}" for n in SCHEMA.names} <= set(metrics)
    else:
        assert "concept_loss" not in metrics


def test_inference_needs_no_concepts(method):
    policy = tiny_policy(method).eval()
    batch = synthetic_batch(policy.config, schema=SCHEMA)
    obs = _obs(batch)
    assert CONCEPTS not in obs
    action = policy.select_action(obs)
    assert torch.isfinite(action).all()
    if method in CONCEPT_METHODS:
        assert set(policy.last_concepts) == set(SCHEMA.names)


def test_concept_methods_require_concept_targets():
    policy = tiny_policy("conceptact")
    batch = synthetic_batch(policy.config)
    with pytest.raises(KeyError, match="concepts"):
        policy(batch)


def test_same_seed_same_output(method):
    outputs = []
    for _ in range(2):
        torch.manual_seed(7)
        policy = tiny_policy(method, dropout=0.1)
        batch = synthetic_batch(policy.config, schema=SCHEMA)
        torch.manual_seed(3)
        loss, _ = policy(batch)
        outputs.append((loss.detach(), policy.eval().predict_chunk(_obs(batch))))
    assert torch.equal(outputs[0][0], outputs[1][0])
    assert torch.equal(outputs[0][1], outputs[1][1])


def test_save_load_round_trip(method, tmp_path):
    policy = tiny_policy(method)
    stats = {
        "observation.state": {"mean": torch.arange(6.0), "std": torch.full((6,), 2.0)},
        "action": {"mean": torch.full((6,), -1.0), "std": torch.full((6,), 3.0)},
    }
    policy = type(policy)(policy.config, stats).eval()
    batch = synthetic_batch(policy.config, schema=SCHEMA)
    expected = policy.predict_chunk(_obs(batch))
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = load_policy(tmp_path / "ckpt").eval()
    assert type(loaded) is type(policy)
    assert loaded.config == policy.config
    torch.testing.assert_close(loaded.predict_chunk(_obs(batch)), expected)
    # Statistics travel with the checkpoint: un-normalised outputs are centred near the action mean.
    assert torch.equal(loaded.processor.stats["action"]["std"], torch.full((6,), 3.0))


def test_loading_another_policy_type_fails(tmp_path):
    tiny_policy("act").save_pretrained(tmp_path / "act")
    from conceptact.policies.conceptact import ConceptACTPolicy

    with pytest.raises(CheckpointError, match="'act' policy"):
        ConceptACTPolicy.from_pretrained(tmp_path / "act")


def test_corrupt_weights_fail_clearly(tmp_path):
    tiny_policy("act").save_pretrained(tmp_path / "ckpt")
    weights = tmp_path / "ckpt" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(CheckpointError, match="model.safetensors"):
        load_policy(tmp_path / "ckpt")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_policy(tmp_path / "nowhere")


def test_checkpoint_with_other_architecture_fails(tmp_path):
    tiny_policy("act").save_pretrained(tmp_path / "ckpt")
    cfg = tmp_path / "ckpt" / "config.json"
    cfg.write_text(cfg.read_text().replace('"dim_model": 32', '"dim_model": 64'))
    with pytest.raises(CheckpointError, match="do not match"):
        load_policy(tmp_path / "ckpt")


def test_bad_input_names_the_key():
    policy = tiny_policy("conceptact").eval()
    batch = synthetic_batch(policy.config, schema=SCHEMA)
    obs = _obs(batch)
    missing = {k: v for k, v in obs.items() if k != image_key("wrist")}
    with pytest.raises(KeyError, match="observation.images.wrist"):
        policy.select_action(missing)
    wrong_state = {**obs, "observation.state": torch.zeros(2, 7)}
    with pytest.raises(ValueError, match=r"observation.state.*\(B, 6\)"):
        policy.predict_chunk(wrong_state)
    bad = dict(batch)
    bad[CONCEPTS] = batch[CONCEPTS].clone()
    bad[CONCEPTS][0, 1] = 4  # color has 4 values: 0..3
    with pytest.raises(ValueError, match="'color': index 4 out of range"):
        policy(bad)


def test_uint8_hwc_frames_are_accepted_and_resized():
    policy = tiny_policy("act").eval()
    obs = {
        "observation.state": torch.zeros(6),
        image_key("scene"): torch.randint(0, 255, (96, 128, 3), dtype=torch.uint8),
        image_key("wrist"): torch.randint(0, 255, (96, 128, 3), dtype=torch.uint8),
    }
    chunk = policy.predict_chunk(obs)
    assert chunk.shape == (1, 5, 6)


def test_config_validation_names_field():
    with pytest.raises(ValueError, match="n_action_steps=1"):
        tiny_config("act", temporal_ensemble_coeff=0.01)
    with pytest.raises(ValueError, match="concept_loss='focal'"):
        tiny_config("conceptact", concept_loss="focal")
    with pytest.raises(ValueError, match="concept_schema"):
        tiny_config("conceptact-heads", concept_schema=None)


def test_the_registry_is_read_off_the_policy_classes():
    from conceptact.policies.common.concept_policy import ConceptPolicy
    from conceptact.policies.factory import POLICIES

    for name, (config_cls, policy_cls) in POLICIES.items():
        assert policy_cls.name == name and policy_cls.config_class is config_cls
        assert (name in CONCEPT_METHODS) == issubclass(policy_cls, ConceptPolicy)
    assert not hasattr(POLICIES["act"][1], "predict_concepts")  # plain ACT carries no concept hooks
