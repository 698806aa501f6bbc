"""``conceptact demo``: the main job. Until the end-to-end pipeline lands it is a real smoke run:
build each policy at the ``cpu`` preset, take one training step on synthetic data, print loss and size.
"""

from __future__ import annotations

import time


def register(sub) -> None:
    p = sub.add_parser("demo", help="end-to-end demo on the embedded default")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    import torch

    from conceptact.policies import CONCEPT_METHODS, POLICIES, count_parameters, make_config, make_policy
    from conceptact.policies.factory import PAPER_SCHEMAS
    from conceptact.seeding import set_seed
    from conceptact.testing import synthetic_batch

    schema = PAPER_SCHEMAS["sorting"]
    for method in POLICIES:
        set_seed(args.seed)
        config = make_config(method, "cpu", concept_schema=schema)
        policy = make_policy(config)
        optimizer = torch.optim.AdamW(policy.get_optim_params(), weight_decay=config.weight_decay)
        batch = synthetic_batch(config, batch_size=4, schema=schema if method in CONCEPT_METHODS else None)
        start = time.perf_counter()
        policy.train()
        loss, metrics = policy(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        step_s = time.perf_counter() - start
        action = policy.select_action({k: v[0] for k, v in batch.items() if k.startswith("observation.")})
        print(f"{method:<18} params {count_parameters(policy) / 1e6:6.2f}M  loss {metrics['loss']:9.3f}  "
              f"step {step_s:5.2f}s  action {tuple(action.shape)}")
    return 0
