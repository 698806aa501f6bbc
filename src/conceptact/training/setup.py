"""Everything a run needs before its first step: datasets and splits, the policy config, the policy."""

from __future__ import annotations

import dataclasses
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from conceptact.concepts import ConceptSchema
from conceptact.constants import ACTION, OBS_STATE, camera_name
from conceptact.data import EpisodeFrameDataset, LeRobotDataset, combined_stats, split_episodes
from conceptact.policies import CONCEPT_METHODS, make_config
from conceptact.policies.act.configuration_act import ACTConfig
from conceptact.run_layout import CONFIG_FILE


@dataclass
class RunData:
    datasets: list[LeRobotDataset]
    train: EpisodeFrameDataset
    val: EpisodeFrameDataset | None
    train_episodes: list[list[int]]
    val_episodes: list[list[int]]
    schema: ConceptSchema | None
    stats: dict


def open_datasets(paths: list[str]) -> list[LeRobotDataset]:
    if not paths:
        raise ValueError("no dataset given: pass --dataset DIR (one or more)")
    return [LeRobotDataset(p) for p in paths]


def dataset_schema(datasets: list[LeRobotDataset]) -> ConceptSchema | None:
    schemas = [ds.concepts.schema if ds.concepts is not None else None for ds in datasets]
    first = schemas[0]
    for ds, s in zip(datasets[1:], schemas[1:]):
        if s != first:
            raise ValueError(
                f"{ds.root}: concept schema {s.names if s else None} differs from "
                f"{datasets[0].root}'s {first.names if first else None}"
            )
    return first


def resolve_policy_config(
    method: str,
    preset: str,
    datasets: list[LeRobotDataset],
    overrides: dict[str, Any],
    concept_classes: list[str] | None = None,
) -> ACTConfig:
    """Policy config whose features match the datasets (state/action size, cameras, image size); a concept
    method's schema is the data's, or the ``concept_classes`` of it.
    """
    ds = datasets[0]
    schema = select_classes(dataset_schema(datasets), concept_classes, ds.root)
    if method in CONCEPT_METHODS and schema is None:
        raise ValueError(
            f"method {method!r} trains on concept annotations, but {ds.root} has no "
            "meta/concepts.json; add them with `conceptact annotate` or use --method act"
        )
    if not ds.camera_keys:
        raise ValueError(f"{ds.root}: no camera features; ACT-family policies need at least one camera")
    height, width = ds.features[ds.camera_keys[0]]["shape"][:2]
    derived = {
        "state_dim": int(ds.features[OBS_STATE]["shape"][0]),
        "action_dim": int(ds.features[ACTION]["shape"][0]),
        "cameras": tuple(camera_name(k) for k in ds.camera_keys),
        "image_size": (int(height), int(width)),
    }
    if schema is not None:
        derived["concept_schema"] = schema
    if method == "lav-act" and "generic_description" not in overrides:
        task = simulated_task(schema)  # the simulator's tasks name their own generic description
        if task is not None:
            from conceptact.sim.tasks import get_task

            derived["generic_description"] = get_task(task).generic_description
    return make_config(method, preset, **{**derived, **overrides})


def select_classes(schema: ConceptSchema | None, names: list[str] | None, where) -> ConceptSchema | None:
    """``schema`` restricted to ``names`` (in the schema's order); unknown names are an error naming both."""
    if names is None or schema is None:
        return schema
    unknown = [n for n in names if n not in schema.names]
    if unknown:
        raise ValueError(f"concept_classes {unknown} are not annotated in {where}; its classes: {schema.names}")
    return ConceptSchema(tuple(c for c in schema.classes if c.name in names))


def simulated_task(schema: ConceptSchema | None) -> str | None:
    """The simulated task a dataset's concept classes belong to (sorting or ordering), or None."""
    names = set(schema.names) if schema is not None else set()
    if "ordering" in names:
        return "ordering"
    if "target" in names:
        return "sorting"
    return None


def dataset_rule(datasets: list[LeRobotDataset], task: str) -> str | None:
    """The rule ``task``'s concepts in the datasets were made under: the ``source`` their concepts.json
    records, else (files written before it was recorded) the one sorting rule their targets agree with;
    None when the data cannot tell. Datasets that disagree are refused: one run learns one rule.
    """
    from conceptact.sim.tasks import get_task

    found: dict[str, str] = {}
    for ds in datasets:
        ann = ds.concepts
        if ann is None:
            continue
        source = ann.source or {}
        if source.get("task") == task and source.get("rule"):
            found[str(ds.root)] = get_task(task, source["rule"]).rule
        elif task == "sorting":
            from conceptact.sim.sorting import consistent_rules

            rules = consistent_rules(ann.get(e) for e in ann.episodes)
            if len(rules) == 1:
                found[str(ds.root)] = rules[0]
    if len(set(found.values())) > 1:
        raise ValueError(f"the datasets follow different {task} rules ({found}); train on datasets of one rule")
    return next(iter(found.values()), None)


def resolve_eval_target(cfg, datasets: list[LeRobotDataset]):
    """``cfg`` with the simulated task and rule its evaluations use made explicit (saved in config.json): the
    task from the concept classes, the rule from the data. A rule asked for that differs from the data's is
    allowed (a deliberate test) but warned about: the policy learnt the other rule's targets.
    """
    task = cfg.eval.task or simulated_task(dataset_schema(datasets))
    if task is None:
        return cfg  # not a simulated task's data: nothing to evaluate in (the trainer says so if asked to)
    from conceptact.sim.tasks import get_task

    learnt = dataset_rule(datasets, task)
    rule = get_task(task, cfg.eval.rule or learnt).rule
    if learnt is not None and rule != learnt:
        warnings.warn(
            f"evaluating under the {task} rule {rule!r}, but {datasets[0].root} was collected under {learnt!r}: "
            "the policy learnt that rule's targets",
            stacklevel=2,
        )
    return dataclasses.replace(cfg, eval=cfg.eval.replace(task=task, rule=rule))


def check_resumed_rule(run_dir: Path, cfg) -> None:
    """A run is resumed under the rule it started with, or not at all (its evaluations would mix two rules)."""
    path = run_dir / CONFIG_FILE
    if cfg.eval.task != "sorting" or not path.is_file():
        return
    from conceptact.sim.sorting import LEGACY_RULE

    saved = json.loads(path.read_text()).get("train", {}).get("eval", {})
    before = saved.get("rule") or LEGACY_RULE  # configs saved before the rule was recorded: the default then
    if before != cfg.eval.rule:
        raise ValueError(
            f"{run_dir} was started under the sorting rule {before!r} and cannot be resumed under "
            f"{cfg.eval.rule!r}: its evaluations would mix two rules; start a new run (another --out)"
        )


def check_compatible(config: ACTConfig, datasets: list[LeRobotDataset], where: str) -> None:
    """A checkpoint and datasets must agree on state/action size and cameras; name both when they don't."""
    for ds in datasets:
        state = int(ds.features[OBS_STATE]["shape"][0])
        action = int(ds.features[ACTION]["shape"][0])
        cams = tuple(camera_name(k) for k in ds.camera_keys)
        if state != config.state_dim or action != config.action_dim:
            raise ValueError(
                f"{where} expects state/action sizes {config.state_dim}/{config.action_dim}, "
                f"but {ds.root} has {state}/{action}"
            )
        missing = [c for c in config.cameras if c not in cams]
        if missing:
            raise ValueError(
                f"{where} expects cameras {list(config.cameras)}, but {ds.root} has {list(cams)} (missing {missing})"
            )


def build_run_data(
    datasets: list[LeRobotDataset],
    config: ACTConfig,
    fraction: float,
    holdout: float,
    seed: int,
    concept_classes: list[str] | None = None,
) -> RunData:
    """Episode splits and frame datasets. A concept policy's targets are its schema's classes; annotated
    classes outside it are an error unless the run chose a subset (``concept_classes``).
    """
    train_eps, val_eps = [], []
    for ds in datasets:
        train, val = split_episodes(ds.num_episodes, fraction=fraction, holdout=holdout, seed=seed)
        if not train:
            raise ValueError(
                f"{ds.root}: {ds.num_episodes} episodes leave none for training with "
                f"data_fraction={fraction}, holdout={holdout}"
            )
        train_eps.append(list(train))
        val_eps.append(list(val))
    schema = getattr(config, "concept_schema", None)
    size = tuple(config.image_size)
    annotated = dataset_schema(datasets)
    chosen = concept_classes is not None and schema is not None and annotated is not None
    left_out = [n for n in annotated.names if n not in schema.names] if chosen else []
    frames = dict(image_size=size, concept_schema=schema, ignore_classes=left_out)
    train_ds = EpisodeFrameDataset(datasets, config.chunk_size, episodes=train_eps, **frames)
    val_ds = None
    if any(val_eps):
        val_ds = EpisodeFrameDataset(datasets, config.chunk_size, episodes=val_eps, **frames)
    return RunData(
        datasets,
        train_ds,
        val_ds,
        train_eps,
        val_eps,
        dataset_schema(datasets),  # the data's concepts, also for a plain-ACT run (tells the task apart)
        combined_stats(datasets, keys=[OBS_STATE, ACTION]),
    )
