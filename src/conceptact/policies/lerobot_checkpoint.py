"""Checkpoints written by ``lerobot-train`` with the ``lerobot_policy_conceptact`` plugin, loaded without
LeRobot: ``conceptact eval --checkpoint <LeRobot output dir>`` scores them in the simulator.

Such a checkpoint is LeRobot's layout: ``config.json`` (LeRobot fields plus the plugin's ``preset``,
``overrides`` and ``concept_schema``), ``model.safetensors`` (this project's network under ``inner.``) and the
pre-processor's normaliser statistics (``policy_preprocessor_step_*_normalizer_processor.safetensors``). The
plugin feeds the network mean/std-normalised state and action, exactly what this project's processor does
with those statistics, so the loaded policy acts as it did inside LeRobot.
"""

from __future__ import annotations

import json
from pathlib import Path

from conceptact.constants import ACTION, OBS_STATE, camera_name
from conceptact.policies.common.pretrained import CheckpointError, load_tensors
from conceptact.policies.common.processor import ACTProcessor
from conceptact.policies.registry import POLICIES, make_config

# LeRobot policy type → this project's method.
LEROBOT_TYPES = {"conceptact": "conceptact", "conceptact_heads": "conceptact-heads", "lav_act": "lav-act"}
WEIGHTS_PREFIX = "inner.model."
NORMALIZER_GLOB = "policy_preprocessor_step_*_normalizer_processor.safetensors"


def is_lerobot_checkpoint(directory: str | Path) -> bool:
    path = Path(directory) / "config.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return isinstance(data, dict) and data.get("type") in LEROBOT_TYPES and "input_features" in data


def resolve_lerobot_dir(path: Path) -> Path | None:
    """A LeRobot output directory (``checkpoints/last`` is a symlink there) or checkpoint → its policy dir."""
    for candidate in (path, path / "pretrained_model", path / "checkpoints" / "last" / "pretrained_model"):
        if is_lerobot_checkpoint(candidate):
            return candidate
    return None


def load_lerobot_checkpoint(directory: str | Path, map_location: str = "cpu"):
    directory = Path(directory)
    data = json.loads((directory / "config.json").read_text())
    method = LEROBOT_TYPES[data["type"]]
    inputs, outputs = data["input_features"], data.get("output_features") or {}
    cameras = [k for k, f in inputs.items() if f["type"] == "VISUAL"]
    if OBS_STATE not in inputs or ACTION not in outputs or not cameras:
        raise CheckpointError(f"{directory / 'config.json'}: expected observation.state, cameras and an action")
    derived = {
        "state_dim": int(inputs[OBS_STATE]["shape"][0]),
        "action_dim": int(outputs[ACTION]["shape"][0]),
        "cameras": tuple(camera_name(k) for k in cameras),
        "image_size": tuple(int(v) for v in inputs[cameras[0]]["shape"][-2:]),
    }
    if data.get("concept_schema"):
        derived["concept_schema"] = data["concept_schema"]
    try:
        config = make_config(method, data.get("preset", "paper"), **{**derived, **(data.get("overrides") or {})})
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"{directory / 'config.json'}: not a valid {method} config ({err})") from err
    weights = {k[len(WEIGHTS_PREFIX) :]: v for k, v in load_tensors(directory / "model.safetensors").items()}
    processor = ACTProcessor(config, _normalizer_stats(directory))
    where = f"{directory / 'model.safetensors'}: weights do not match {method}'s config"
    return POLICIES[method][1].from_weights(config, weights, processor, where).to(map_location)


def _normalizer_stats(directory: Path) -> dict[str, dict]:
    files = sorted(directory.glob(NORMALIZER_GLOB))
    if not files:
        raise CheckpointError(f"{directory}: no {NORMALIZER_GLOB} (the pre-processor's statistics)")
    flat = load_tensors(files[0])
    stats = {}
    for key in (OBS_STATE, ACTION):
        if f"{key}.mean" not in flat or f"{key}.std" not in flat:
            raise CheckpointError(f"{files[0]}: no mean/std for {key!r}")
        stats[key] = {"mean": flat[f"{key}.mean"], "std": flat[f"{key}.std"]}
    return stats
