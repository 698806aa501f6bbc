"""The concept signal at initialisation: ‖∇ λ·L_concept‖ / ‖∇ L_action‖ on the shared trunk, per method and
option set, a mean over seeds, on real training batches (issue 49).

    .venv/bin/python benchmarks/bench_concept_signal.py --dataset outputs/demo_data --dataset outputs/ordering_small \
        [--seeds 0 1 2] [--variant "nll: --policy.concept_loss=nll" ...]

Each (dataset, method, variant, seed) builds the policy as ``conceptact train`` would (``cpu`` preset plus the
variant's overrides, the dataset's schema and statistics), draws one training batch of 8 with the seed, and
calls ``ConceptPolicy.concept_signal`` (``policies/common/concept_policy.py``). The table gives the mean and
the per-seed values. Variants apply to ConceptACT; Heads is measured as shipped, the reference.
"""

from __future__ import annotations

import argparse
import shlex
import statistics
import sys


def parse() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", action="append", required=True, help="one per task (sorting, ordering)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar='"NAME: --policy.FIELD=VALUE ..."',
        help="a ConceptACT option set (repeatable); 'as shipped' is always measured",
    )
    p.add_argument("--batch", type=int, default=8)
    return p.parse_args()


def signal(dataset: str, method: str, overrides: list[str], seed: int, batch_size: int) -> float:
    import torch

    from conceptact.policies import make_policy
    from conceptact.seeding import set_seed
    from conceptact.training import TrainConfig, apply_overrides
    from conceptact.training.setup import build_run_data, open_datasets, resolve_policy_config

    cfg = apply_overrides(TrainConfig(datasets=[dataset], method=method, seed=seed, holdout=0.0), overrides)
    set_seed(seed)
    datasets = open_datasets(cfg.datasets)
    policy_config = resolve_policy_config(cfg.method, cfg.preset, datasets, cfg.policy, cfg.concept_classes)
    data = build_run_data(datasets, policy_config, 1.0, 0.0, seed, None)
    policy = make_policy(policy_config, data.stats)
    g = torch.Generator().manual_seed(seed)
    picks = torch.randint(len(data.train), (batch_size,), generator=g).tolist()
    batch = torch.utils.data.default_collate([data.train[i] for i in picks])
    policy.training_step = 0
    policy.train()
    return policy.concept_signal(batch)


def main() -> int:
    args = parse()
    from conceptact.data import LeRobotDataset
    from conceptact.training.setup import simulated_task

    variants = [("as shipped", [])]
    for item in args.variant:
        name, _, flags = item.partition(":")
        variants.append((name.strip(), shlex.split(flags)))
    rows = ["| task | method | variant | signal (mean) | per seed |", "| --- | --- | --- | ---: | --- |"]
    for dataset in args.dataset:
        schema = LeRobotDataset(dataset, check_videos=False).concepts.schema
        task = simulated_task(schema) or dataset
        plan = [("conceptact-heads", "as shipped", [])] + [("conceptact", n, o) for n, o in variants]
        for method, name, overrides in plan:
            values = [signal(dataset, method, overrides, s, args.batch) for s in args.seeds]
            cells = ", ".join(f"{v:.4f}" for v in values)
            rows.append(f"| {task} | {method} | {name} | {statistics.mean(values):.4f} | {cells} |")
            print(rows[-1], flush=True)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
