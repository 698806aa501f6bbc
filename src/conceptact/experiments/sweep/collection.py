"""Demonstrations an experiment needs, collected once by the scripted demonstrator and then reused."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def ensure_demonstrations(
    task: str,
    path: Path,
    episodes_per_config: int,
    configs: Sequence[str] | None = None,
    seed: int = 0,
    progress: bool = True,
    rule: str | None = None,
    workers: int | None = None,
    noise: float = 0.0,
) -> Path:
    """A LeRobot dataset of ``task``'s training configurations at ``path``: reused when it already holds the
    expected number of episodes under the same rule and demonstrator noise (collection is deterministic in
    ``seed``), else collected afresh.
    """
    from conceptact.data import LeRobotDataset
    from conceptact.sim import get_task
    from conceptact.sim.collect import collect_demonstrations, noise_source
    from conceptact.training.setup import dataset_rule

    resolved = get_task(task, rule)
    configs = list(configs or [c.id for c in resolved.configurations_for("train")])
    expected = len(configs) * episodes_per_config
    if path.exists():
        try:
            ds = LeRobotDataset(path)
            source = (ds.concepts.source if ds.concepts is not None else None) or {}
            same_noise = {k: v for k, v in source.items() if k.startswith("demonstrator_noise")} == noise_source(noise)
            if ds.num_episodes == expected and dataset_rule([ds], task) in (resolved.rule, None) and same_noise:
                print(f"reusing {path} ({ds.num_episodes} episodes, rule {resolved.rule})", flush=True)
                return path
        except (ValueError, FileNotFoundError, KeyError):
            pass  # incomplete or from other settings: collect afresh
    print(
        collect_demonstrations(
            task,
            path,
            split="train",
            episodes_per_config=episodes_per_config,
            configs=configs,
            seed=seed,
            rule=resolved.rule,
            overwrite=True,
            progress=progress,
            workers=workers,
            noise=noise,
        ),
        flush=True,
    )
    return path
